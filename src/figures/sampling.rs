//! Residual estimation error against the sample rate, explicit vs implicit discretization
//! (fig16, an extension).

use super::style::{self, render};
use crate::computed::{Computed, RatePoint, label};
use crate::output::write_csv;
use crate::{legend, mesh};
use anyhow::Result;
use biped_core::scenario::FeedbackKind;
use biped_core::scenario::OBSERVERS;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Smallest residual drawn (rad, rad/s).
const FLOOR: f64 = 1e-16;

/// Colours of the observers, in the order the study lists them.
const PALETTE: [RGBColor; 2] = [style::TRUE, style::ESTIMATE];

/// Discretizations, each drawn solid or dashed.
const DISCRETIZATIONS: [(&str, bool); 2] = [("explicit", false), ("implicit", true)];

/// The observers of the study, in its order.
fn observers(pts: &[RatePoint]) -> Vec<FeedbackKind> {
    let mut out: Vec<FeedbackKind> = Vec::new();
    for p in pts {
        if !out.contains(&p.observer) {
            out.push(p.observer);
        }
    }
    out
}

/// The observer's number in the registry: `k` for observer `k`.
fn number(kind: FeedbackKind) -> usize {
    kind.observer()
        .and_then(|o| OBSERVERS.iter().position(|e| *e == o))
        .map_or(0, |i| i + 1)
}

/// Labels only at 1, 2 and 5 times a power of ten (plotters ticks every unit of a decade).
fn rate_label(v: &f64) -> String {
    let e = v.log10().floor();
    let m = v / 10f64.powf(e);
    if [1.0, 2.0, 5.0].iter().any(|k| (m - k).abs() < 1e-6) {
        format!("{}", v.round() as i64)
    } else {
        String::new()
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, pts: &[RatePoint]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(
        root,
        "Residual estimation error over steps 3–5 against the sample rate (× = the run fell)",
    )?;
    let panels = area.split_evenly((1, 2));
    let rates: Vec<f64> = pts.iter().map(|p| p.rate).collect();
    let lo = rates.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = rates.iter().copied().fold(0.0, f64::max);
    let xr = (lo / 1.4)..(hi * 1.4);
    type Get = fn(&RatePoint) -> Option<f64>;
    let quantities: [(&str, &str, Get); 2] = [
        ("max |ψ − ψˆ|", "max |ψ − ψˆ| (rad)", |p| {
            p.residual_psi
        }),
        (
            "max |dψ/dt − dψˆ/dt|",
            "max |dψ/dt − dψˆ/dt| (rad/s)",
            |p| p.residual_dpsi,
        ),
    ];
    for (panel, (caption, ylabel, get)) in panels.iter().zip(quantities) {
        let yr = style::log_range(pts.iter().filter_map(get), FLOOR);
        // A decade on top for the crosses, three below for the legend.
        let yr = yr.start / 1e3..yr.end * 10.0;
        let top = yr.end / 2.0;
        let mut c = style::chart(
            panel,
            caption,
            xr.clone().log_scale(),
            yr.clone().log_scale(),
        )?;
        mesh!(
            c,
            "sample rate (Hz)",
            ylabel,
            xfmt = &rate_label,
            yfmt = &style::log_label
        );
        let series = observers(pts).into_iter().enumerate().flat_map(|(i, obs)| {
            DISCRETIZATIONS.map(|(disc, dashed)| (obs, disc, PALETTE[i % PALETTE.len()], dashed))
        });
        for (obs, disc, color, dashed) in series {
            let s: Vec<&RatePoint> = pts
                .iter()
                .filter(|p| p.observer == obs && p.discretization == disc)
                .collect();
            let walked: Vec<(f64, f64)> = s
                .iter()
                .filter(|p| p.outcome == "walking")
                .filter_map(|p| get(p).map(|v| (p.rate, v.max(FLOOR))))
                .collect();
            let label = format!("{}, {disc}", label(obs));
            let st = color.stroke_width(2);
            if dashed {
                c.draw_series(DashedLineSeries::new(walked.clone(), 8, 5, st))?
                    .label(label)
                    .legend(move |(x, y)| {
                        plotters::element::DashedPathElement::new([(x, y), (x + 24, y)], 6, 3, st)
                    });
                c.draw_series(
                    walked
                        .iter()
                        .map(|&p| EmptyElement::at(p) + Rectangle::new([(-4, -4), (4, 4)], st)),
                )?;
            } else {
                c.draw_series(LineSeries::new(walked.clone(), st))?
                    .label(label)
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], st));
                c.draw_series(walked.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
            }
            // Falls: a cross at the residual reached before the fall, or at the top.
            let fell: Vec<(f64, f64)> = s
                .iter()
                .filter(|p| p.outcome != "walking")
                .map(|p| (p.rate, get(p).map(|v| v.max(FLOOR)).unwrap_or(top)))
                .collect();
            c.draw_series(
                fell.iter()
                    .map(|&p| Cross::new(p, 8, color.stroke_width(3))),
            )?;
        }
        legend!(c, plotters::chart::SeriesLabelPosition::LowerRight);
    }
    Ok(())
}

/// fig16: the sample-rate study.
pub fn fig16(d: &Computed, dir: &Path) -> Result<()> {
    let nan = f64::NAN;
    write_csv(
        &dir.join("fig16.csv"),
        &[
            "observer",
            "implicit",
            "rate_Hz",
            "walked",
            "steps_completed",
            "residual_psi_rad",
            "residual_dpsi_rad_per_s",
        ],
        d.rates.iter().map(|p| {
            vec![
                number(p.observer) as f64,
                if p.discretization == "implicit" {
                    1.0
                } else {
                    0.0
                },
                p.rate,
                if p.outcome == "walking" { 1.0 } else { 0.0 },
                p.steps_completed as f64,
                p.residual_psi.unwrap_or(nan),
                p.residual_dpsi.unwrap_or(nan),
            ]
        }),
    )?;
    let size = (1400, 620);
    render(
        dir,
        "fig16",
        size,
        |r| draw(r, &d.rates),
        |r| draw(r, &d.rates),
    )
}
