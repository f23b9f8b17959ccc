//! Stability: the restricted Poincaré map λ (Fig. 7), the basin of attraction (Fig. 8) and the
//! eigenvalues of the full return map (fig17).

use super::style::{self, render};
use crate::computed::{Computed, label};
use crate::output::write_csv;
use crate::paper;
use crate::{legend, mesh};
use anyhow::Result;
use biped_core::analysis::poincare::{LambdaMap, ReturnMap};
use biped_core::scenario::FeedbackKind;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

fn defined(m: &LambdaMap) -> Vec<(f64, f64)> {
    m.points
        .iter()
        .filter_map(|p| p.thetadot1.zip(p.lambda))
        .collect()
}

fn fig07_draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Computed) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(
        root,
        &format!(
            "Fig. 7 — restricted Poincaré map λ of {}'s loop and the identity",
            label(d.smo.feedback)
        ),
    )?;
    let a = defined(&d.lambda);
    let b = defined(&d.lambda_errors);
    let r = style::range(
        a.iter()
            .chain(&b)
            .flat_map(|p| [p.0, p.1])
            .chain(paper::LAMBDA_DOMAIN),
        0.08,
    );
    let mut c = style::chart(&area, "", r.clone(), r.clone())?;
    mesh!(
        c,
        "estimated stance-leg rate dθˆ1/dt at T_I¹ (rad/s)",
        "λ = dθˆ1/dt at T_I² (rad/s)"
    );
    for x in paper::LAMBDA_DOMAIN {
        c.draw_series(DashedLineSeries::new(
            [(x, r.start), (x, r.end)],
            6,
            5,
            style::thin(style::GREEN),
        ))?;
    }
    c.draw_series(std::iter::once(PathElement::new(
        [(r.start, r.start)],
        style::thin(style::GREEN),
    )))?
    .label(format!(
        "paper: λ defined on [{}, {}] rad/s",
        paper::typeset(paper::LAMBDA_DOMAIN[0]),
        paper::typeset(paper::LAMBDA_DOMAIN[1])
    ))
    .legend(|(x, y)| {
        PathElement::new(
            [(x + 10, y - 8), (x + 10, y + 8)],
            style::thin(style::GREEN),
        )
    });
    c.draw_series(LineSeries::new(
        [(r.start, r.start), (r.end, r.end)],
        BLACK.stroke_width(3),
    ))?
    .label("identity (bold)")
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(3)));
    let st = style::TRUE.stroke_width(2);
    c.draw_series(DashedLineSeries::new(a.clone(), 3, 4, st))?
        .label("λ, no initial error on ψ, dψ/dt (dotted)")
        .legend(move |(x, y)| {
            plotters::element::DashedPathElement::new([(x, y), (x + 20, y)], 2, 3, st)
        });
    c.draw_series(a.iter().map(|&p| Circle::new(p, 3, style::TRUE.filled())))?;
    let st2 = style::ESTIMATE.stroke_width(2);
    let (ep, ed) = (d.lambda_errors.errors[0], d.lambda_errors.errors[1]);
    c.draw_series(LineSeries::new(b.clone(), st2))?
        .label(format!(
            "λ, scenario's errors e_ψ = {ep:.4} rad, e_dψ = {ed:.2} rad/s"
        ))
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], st2));
    c.draw_series(
        b.iter()
            .map(|&p| TriangleMarker::new(p, 4, style::ESTIMATE.filled())),
    )?;
    if let (Some(x), Some(s)) = (d.lambda.fixed_point, d.lambda.slope) {
        c.draw_series(std::iter::once(Circle::new(
            (x, x),
            8,
            style::ERROR.stroke_width(3),
        )))?
        .label(format!("fixed point {x:.4} rad/s, slope {s:.3}"))
        .legend(|(x, y)| Circle::new((x + 10, y), 6, style::ERROR.stroke_width(3)));
    }
    c.draw_series(std::iter::once(Cross::new(
        (paper::FIXED_POINT, paper::FIXED_POINT),
        8,
        style::PURPLE.stroke_width(3),
    )))?
    .label(format!(
        "paper's fixed point ≈ {} rad/s",
        paper::typeset(paper::FIXED_POINT)
    ))
    .legend(|(x, y)| Cross::new((x + 10, y), 6, style::PURPLE.stroke_width(3)));
    legend!(c, plotters::chart::SeriesLabelPosition::UpperLeft);
    Ok(())
}

/// Fig. 7: λ against its argument with the identity.
pub fn fig07(d: &Computed, dir: &Path) -> Result<()> {
    let nan = f64::NAN;
    let rows = [(0.0, &d.lambda), (1.0, &d.lambda_errors)]
        .into_iter()
        .flat_map(|(k, m)| {
            m.points.iter().map(move |p| {
                vec![
                    k,
                    m.errors[0],
                    m.errors[1],
                    p.thetadot1_initial,
                    p.thetadot1.unwrap_or(nan),
                    p.lambda.unwrap_or(nan),
                ]
            })
        });
    write_csv(
        &dir.join("fig07.csv"),
        &[
            "series",
            "e_psi_rad",
            "e_dpsi_rad_per_s",
            "thetadot1_initial_rad_per_s",
            "thetadot1_rad_per_s",
            "lambda_rad_per_s",
        ],
        rows,
    )?;
    render(
        dir,
        "fig07",
        (900, 820),
        |r| fig07_draw(r, d),
        |r| fig07_draw(r, d),
    )
}

/// Fill of the star of Fig. 8.
const STAR: RGBColor = RGBColor(255, 200, 0);

/// A five-pointed star of outer radius `r` px around the origin.
fn star(r: f64) -> Vec<(i32, i32)> {
    (0..10)
        .map(|i| {
            let a = std::f64::consts::PI * i as f64 / 5.0;
            let rr = if i % 2 == 0 { r } else { 0.45 * r };
            (
                (rr * a.sin()).round() as i32,
                (-rr * a.cos()).round() as i32,
            )
        })
        .collect()
}

/// Colour of a converged share in [0, 1]: red to green.
fn share_color(s: f64) -> RGBColor {
    let s = s.clamp(0.0, 1.0);
    let (r0, g0, b0) = (214.0, 39.0, 40.0);
    let (r1, g1, b1) = (44.0, 160.0, 44.0);
    RGBColor(
        (r0 + (r1 - r0) * s) as u8,
        (g0 + (g1 - g0) * s) as u8,
        (b0 + (b1 - b0) * s) as u8,
    )
}

/// A projection panel of Fig. 8: area, ordinate title, ordinate of a point (given ψ_d), its
/// range, the star's ordinate.
type Projection<'a, DB> = (
    &'a DrawingArea<DB, Shift>,
    &'a str,
    fn(&biped_core::analysis::basin::BasinPoint, f64) -> f64,
    std::ops::Range<f64>,
    f64,
);

fn fig08_draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Computed) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let b = &d.basin;
    let conv = b.points.iter().filter(|p| p.converged).count();
    let area = style::titled(
        root,
        &format!(
            "Fig. 8 — basin of attraction of {}'s loop: {conv} of {} grid points reach the cycle",
            label(d.smo.feedback),
            b.points.len()
        ),
    )?;
    let (left, right) = area.split_horizontally(area.dim_in_pixel().0 * 11 / 20);
    let psi_d = d.smo.gait.psi_d;
    let e = |p: &biped_core::analysis::basin::BasinPoint| {
        (p.coordinates[0] - psi_d, p.coordinates[1], p.coordinates[2])
    };
    let er = style::range(b.points.iter().map(|p| e(p).0).chain([b.star.0]), 0.1);
    let dr = style::range(
        b.points.iter().map(|p| p.coordinates[1]).chain([b.star.1]),
        0.1,
    );
    let tr = style::range(
        b.points.iter().map(|p| p.coordinates[2]).chain([b.star.2]),
        0.05,
    );

    // 3-D scatter: x = e_ψ, y (up) = θ̂̇1(T_I⁰), z = e_ψ̇.
    let mut c = ChartBuilder::on(&left)
        .margin(20)
        .caption("grid points (● converged, × not)", style::panel_font())
        .build_cartesian_3d(er.clone(), tr.clone(), dr.clone())?;
    c.with_projection(|mut p| {
        p.yaw = 0.6;
        p.pitch = 0.3;
        p.scale = 0.8;
        p.into_matrix()
    });
    c.configure_axes()
        .x_formatter(&style::tick)
        .y_formatter(&style::tick)
        .z_formatter(&style::tick)
        .label_style(style::tick_font())
        .light_grid_style(style::GRID_LIGHT)
        .max_light_lines(2)
        .draw()?;
    let lbl = |s: &str| Text::new(s.to_string(), (0, 0), style::axis_font());
    let lbl_at = |s: &str, dx: i32, dy: i32| Text::new(s.to_string(), (dx, dy), style::axis_font());
    let mid = |r: &std::ops::Range<f64>| 0.5 * (r.start + r.end);
    // Axis titles below the tick labels of the front edges (found for this projection).
    c.draw_series(std::iter::once(
        EmptyElement::at((mid(&er), tr.start, dr.end)) + lbl_at("e_ψ (rad)", -40, 32),
    ))?;
    c.draw_series(std::iter::once(
        EmptyElement::at((er.end, tr.start, mid(&dr))) + lbl_at("e_dψ (rad/s)", 40, 30),
    ))?;
    c.draw_series(std::iter::once(
        EmptyElement::at((er.start, tr.end, dr.start)) + lbl("dθˆ1/dt at T_I⁰ (rad/s)"),
    ))?;
    for p in &b.points {
        let (x, z, y) = e(p);
        if p.converged {
            c.draw_series(std::iter::once(Circle::new(
                (x, y, z),
                5,
                style::GREEN.filled(),
            )))?;
        } else {
            c.draw_series(std::iter::once(Cross::new(
                (x, y, z),
                5,
                style::ERROR.stroke_width(2),
            )))?;
        }
    }
    c.draw_series(std::iter::once(
        EmptyElement::at((b.star.0, b.star.2, b.star.1))
            + Polygon::new(star(16.0), BLACK.filled())
            + Polygon::new(star(12.0), STAR.filled()),
    ))?;

    // Two projections: the share of the hidden axis that converges.
    let (top, bottom) = right.split_vertically(right.dim_in_pixel().1 / 2);
    let g = &b.grid;
    let panels: [Projection<'_, DB>; 2] = [
        (
            &top,
            "e_ψ(T_I⁰) (rad)",
            |p, psi_d| p.coordinates[0] - psi_d,
            er.clone(),
            b.star.0,
        ),
        (
            &bottom,
            "e_dψ(T_I⁰) (rad/s)",
            |p, _| p.coordinates[1],
            dr.clone(),
            b.star.1,
        ),
    ];
    for (i, (panel, ylabel, axis, yr, ystar)) in panels.into_iter().enumerate() {
        let caption = if i == 0 {
            "share of the e_dψ values that converge (red 0 → green 1); ★ = scenario"
        } else {
            "share of the e_ψ values that converge; ★ = scenario"
        };
        let mut c = style::chart(panel, caption, tr.clone(), yr)?;
        mesh!(c, "dθˆ1/dt at T_I⁰ (rad/s)", ylabel);
        let mut cells: Vec<((f64, f64), usize, usize)> = Vec::new();
        for p in &b.points {
            let key = (p.coordinates[2], axis(p, psi_d));
            match cells.iter_mut().find(|c| c.0 == key) {
                Some(c) => {
                    c.1 += p.converged as usize;
                    c.2 += 1;
                }
                None => cells.push((key, p.converged as usize, 1)),
            }
        }
        let r = if g.n_theta > 8 { 6 } else { 8 };
        c.draw_series(
            cells
                .iter()
                .map(|&(k, n, m)| Circle::new(k, r, share_color(n as f64 / m as f64).filled())),
        )?;
        c.draw_series(std::iter::once(
            EmptyElement::at((b.star.2, ystar))
                + Polygon::new(star(15.0), BLACK.filled())
                + Polygon::new(star(11.0), STAR.filled()),
        ))?;
    }
    Ok(())
}

/// Fig. 8: the basin of attraction.
pub fn fig08(d: &Computed, dir: &Path) -> Result<()> {
    let psi_d = d.smo.gait.psi_d;
    write_csv(
        &dir.join("fig08.csv"),
        &[
            "index",
            "psi_rad",
            "dpsi_rad_per_s",
            "e_psi_rad",
            "e_dpsi_rad_per_s",
            "thetadot1_initial_rad_per_s",
            "converged",
            "steps_to_cycle",
        ],
        d.basin.points.iter().map(|p| {
            vec![
                p.index as f64,
                p.coordinates[0],
                p.coordinates[1],
                p.coordinates[0] - psi_d,
                p.coordinates[1],
                p.coordinates[2],
                p.converged as u8 as f64,
                p.steps.map(|s| s as f64).unwrap_or(f64::NAN),
            ]
        }),
    )?;
    render(
        dir,
        "fig08",
        (1400, 780),
        |r| fig08_draw(r, d),
        |r| fig08_draw(r, d),
    )
}

fn fig17_draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &Computed) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(
        root,
        "Eigenvalues of the return map's Jacobian at its fixed point",
    )?;
    let r = -1.15..1.15;
    let mut c = style::chart(&area, "", r.clone(), r.clone())?;
    mesh!(c, "Re μ", "Im μ");
    let circle: Vec<(f64, f64)> = (0..=360)
        .map(|i| {
            let a = (i as f64).to_radians();
            (a.cos(), a.sin())
        })
        .collect();
    c.draw_series(LineSeries::new(circle, style::line(style::REFERENCE)))?
        .label("unit circle")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], style::line(style::REFERENCE)));
    let series: [(&ReturnMap, &str, RGBColor, bool); 2] = [
        (
            &d.return_true,
            label(FeedbackKind::TrueState),
            style::TRUE,
            true,
        ),
        (&d.return_smo, label(d.smo.feedback), style::ESTIMATE, false),
    ];
    for (m, name, color, circle) in series {
        let pts: Vec<(f64, f64)> = m.eigenvalues.iter().map(|e| (e.re, e.im)).collect();
        let label = format!(
            "{name}: {} eigenvalues, spectral radius {:.4}",
            pts.len(),
            m.spectral_radius
        );
        if circle {
            c.draw_series(
                pts.iter()
                    .map(|&p| Circle::new(p, 9, color.stroke_width(3))),
            )?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 7, color.stroke_width(3)));
        } else {
            c.draw_series(pts.iter().map(|&p| Cross::new(p, 6, color.stroke_width(2))))?
                .label(label)
                .legend(move |(x, y)| Cross::new((x + 10, y), 6, color.stroke_width(2)));
        }
    }
    if let Some(s) = d.lambda.slope {
        c.draw_series(std::iter::once(TriangleMarker::new(
            (s, 0.0),
            7,
            style::fill(style::GREEN),
        )))?
        .label(format!("slope of λ at its fixed point: {s:.4}"))
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, style::fill(style::GREEN)));
    }
    legend!(c, plotters::chart::SeriesLabelPosition::LowerLeft);
    Ok(())
}

/// fig17: the return map's eigenvalues in the complex plane.
pub fn fig17(d: &Computed, dir: &Path) -> Result<()> {
    let rows = [(0.0, &d.return_true), (1.0, &d.return_smo)]
        .into_iter()
        .flat_map(|(k, m)| {
            m.eigenvalues
                .iter()
                .map(move |e| vec![k, e.re, e.im, e.re.hypot(e.im)])
        });
    write_csv(
        &dir.join("fig17.csv"),
        &["feedback", "re", "im", "modulus"],
        rows,
    )?;
    render(
        dir,
        "fig17",
        (860, 860),
        |r| fig17_draw(r, d),
        |r| fig17_draw(r, d),
    )
}
