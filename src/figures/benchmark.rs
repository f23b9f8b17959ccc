//! The sensor benchmark (issue 13): walk rates of every estimator on every sensor grade and
//! plant (fig18), and the estimation error against the encoders' resolution (fig19).

use super::style::{self, render};
use crate::computed::Computed;
use crate::output::{fmt_num, write_atomic};
use crate::{legend, mesh};
use anyhow::Result;
use biped_core::analysis::benchmark::CellSummary;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The cells under the contact guard (the benchmark's own; the angle guard is in its CSV).
fn contact_cells(d: &Computed) -> Vec<&CellSummary> {
    d.benchmark
        .cells
        .iter()
        .filter(|c| c.guard == "contact")
        .collect()
}

/// Red (no seed walks) through yellow to green (every seed on the cycle).
fn rate_colour(c: &CellSummary) -> RGBColor {
    let n = c.seeds.max(1) as f64;
    let w = c.walks as f64 / n;
    let o = c.on_cycle as f64 / n;
    // Walking counts half, walking on the cycle the other half.
    let t = 0.5 * w + 0.5 * o;
    let lerp = |a: u8, b: u8, t: f64| (a as f64 + (b as f64 - a as f64) * t).round() as u8;
    if t < 0.5 {
        let u = t / 0.5;
        RGBColor(lerp(214, 240, u), lerp(39, 200, u), lerp(40, 60, u))
    } else {
        let u = (t - 0.5) / 0.5;
        RGBColor(lerp(240, 44, u), lerp(200, 160, u), lerp(60, 44, u))
    }
}

fn fig18_draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Computed) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let m = &d.benchmark.matrix;
    let area = style::titled(
        root,
        &format!(
            "Sensor benchmark: walks / on the cycle of {} seeds, {} steps, contact guard",
            m.seeds, m.steps
        ),
    )?;
    let conds: Vec<(f64, f64)> = m
        .model_errors
        .iter()
        .flat_map(|&e| m.frictions.iter().map(move |&f| (f, e)))
        .collect();
    let cols = m.frictions.len();
    let rows = m.model_errors.len();
    let panels = area.split_evenly((rows, cols));
    let cells = contact_cells(d);
    let (ne, ng) = (m.estimators.len(), m.grades.len());
    for (panel, &(friction, error)) in panels.iter().zip(&conds) {
        // The estimators' names need more room than numbers.
        let mut c = style::chart_with_y_labels(
            panel,
            &format!(
                "{friction} N·m friction, {} % model error",
                fmt_num(error * 100.0)
            ),
            -0.5..ng as f64 - 0.5,
            -0.5..ne as f64 - 0.5,
            104,
        )?;
        let grade = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < ng {
                m.grades[i as usize].name.to_string()
            } else {
                String::new()
            }
        };
        let est = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < ne {
                m.estimators[i as usize].to_string()
            } else {
                String::new()
            }
        };
        c.configure_mesh()
            .disable_mesh()
            .x_labels(ng)
            .y_labels(ne)
            .x_label_formatter(&grade)
            .y_label_formatter(&est)
            .y_label_style(style::tick_font())
            // Five grade names side by side: a smaller font keeps them apart.
            .x_label_style((style::FAMILY, 12).into_font().color(&BLACK))
            .draw()?;
        for (gi, g) in m.grades.iter().enumerate() {
            for (ei, e) in m.estimators.iter().enumerate() {
                let Some(cell) = cells.iter().find(|c| {
                    c.estimator == *e
                        && c.grade == g.name
                        && c.friction == friction
                        && c.model_error == error
                }) else {
                    continue;
                };
                let (x, y) = (gi as f64, ei as f64);
                c.draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.48, y - 0.45), (x + 0.48, y + 0.45)],
                    rate_colour(cell).filled(),
                )))?;
                c.draw_series(std::iter::once(Text::new(
                    format!("{}/{}", cell.walks, cell.on_cycle),
                    (x - 0.15, y + 0.1),
                    style::tick_font(),
                )))?;
            }
        }
    }
    Ok(())
}

/// fig18: the benchmark's walk rates, one panel per plant.
pub fn fig18(d: &Computed, dir: &Path) -> Result<()> {
    let mut s = String::from(
        "estimator,grade,friction_N_m,model_error,guard,seeds,walks,on_cycle,rms_e_psi_rad,cycle_offset_rad_per_s\n",
    );
    for c in &d.benchmark.cells {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            c.estimator,
            c.grade,
            fmt_num(c.friction),
            fmt_num(c.model_error),
            c.guard,
            c.seeds,
            c.walks,
            c.on_cycle,
            c.rms_e_psi.map(fmt_num).unwrap_or_default(),
            c.cycle_offset.map(fmt_num).unwrap_or_default(),
        ));
    }
    write_atomic(&dir.join("fig18.csv"), s.as_bytes())?;
    let m = &d.benchmark.matrix;
    let size = (
        420 * m.frictions.len() as u32 + 120,
        300 * m.model_errors.len() as u32 + 80,
    );
    render(
        dir,
        "fig18",
        size,
        |r| fig18_draw(r, d),
        |r| fig18_draw(r, d),
    )
}

/// One estimator's points of fig19: `(grade, joint resolution (rad), median RMS e_ψ (rad))`.
type ErrorCurve = (&'static str, Vec<(&'static str, f64, f64)>);

/// The points of fig19: per estimator, `(joint resolution, median RMS e_ψ)` of the encoder
/// grades without added noise, nominal plant, no friction, contact guard.
fn fig19_points(d: &Computed) -> Vec<ErrorCurve> {
    let m = &d.benchmark.matrix;
    let gear = biped_core::scenario::Scenario::paper_smo().model.gear_ratio;
    m.estimators
        .iter()
        .map(|&e| {
            let pts = m
                .grades
                .iter()
                .filter(|g| g.noise_std == 0.0)
                .filter_map(|g| {
                    let counts = g.encoder_counts?;
                    let res = std::f64::consts::TAU / (counts as f64 * gear);
                    let c = d.benchmark.cells.iter().find(|c| {
                        c.estimator == e
                            && c.grade == g.name
                            && c.friction == 0.0
                            && c.model_error == 0.0
                            && c.guard == "contact"
                    })?;
                    Some((g.name, res, c.rms_e_psi?))
                })
                .collect();
            (e, pts)
        })
        .collect()
}

fn fig19_draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Computed) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(
        root,
        "Sensor benchmark: estimation error against the encoders' resolution (nominal plant)",
    )?;
    let pts = fig19_points(d);
    let xs = style::log_range(pts.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)), 1e-7);
    let ys = style::log_range(pts.iter().flat_map(|(_, p)| p.iter().map(|q| q.2)), 1e-7);
    let mut c = style::chart(&area, "", xs.log_scale(), ys.log_scale())?;
    mesh!(
        c,
        "joint resolution 2π/(counts·N) (rad)",
        "median RMS e_ψ over the statistics steps (rad)",
        xfmt = &style::log_label,
        yfmt = &style::log_label
    );
    let colours = [
        style::TRUE,
        style::ESTIMATE,
        style::GREEN,
        style::PURPLE,
        style::ERROR,
        style::REFERENCE,
    ];
    for (i, (e, p)) in pts.iter().enumerate() {
        let colour = colours[i % colours.len()];
        let line: Vec<(f64, f64)> = p.iter().map(|q| (q.1, q.2)).collect();
        if line.is_empty() {
            continue;
        }
        c.draw_series(LineSeries::new(line.clone(), style::line(colour)))?
            .label(e.to_string())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style::line(colour)));
        c.draw_series(line.iter().map(|&q| Circle::new(q, 5, colour.filled())))?;
    }
    legend!(c, plotters::chart::SeriesLabelPosition::UpperLeft);
    Ok(())
}

/// fig19: RMS `e_ψ` against the encoders' resolution, per estimator.
pub fn fig19(d: &Computed, dir: &Path) -> Result<()> {
    let mut s = String::from("estimator,grade,resolution_rad,rms_e_psi_rad\n");
    for (e, p) in fig19_points(d) {
        for (g, res, rms) in p {
            s.push_str(&format!("{e},{g},{},{}\n", fmt_num(res), fmt_num(rms)));
        }
    }
    write_atomic(&dir.join("fig19.csv"), s.as_bytes())?;
    render(
        dir,
        "fig19",
        style::SINGLE,
        |r| fig19_draw(r, d),
        |r| fig19_draw(r, d),
    )
}
