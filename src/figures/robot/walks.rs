//! Figs. 5 and 13: a walk as a sequence of stick figures.

use super::{
    GROUND, LEG_A, LEG_B, STICK_COLUMNS, TORSO, legs, metric_size, offset_of, offsets, stick,
};
use crate::computed::{Computed, Run};
use crate::figures::style::{self, render};
use crate::output::write_csv;
use crate::{legend, mesh};
use anyhow::Result;
use biped_core::robots::three_link::StateVector;
use biped_core::simulate::Sample;
use nalgebra::Vector2;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One stick figure every this many seconds.
const STICK_EVERY: f64 = 0.05;

/// The samples drawn as stick figures: the first sample at or after each multiple of
/// [`STICK_EVERY`], plus the last one.
fn stick_samples(run: &Run) -> Vec<Sample<StateVector, Vector2<f64>>> {
    let mut out: Vec<Sample<StateVector, Vector2<f64>>> = Vec::new();
    let mut next = 0.0;
    for s in &run.samples {
        if s.t + 1e-9 >= next {
            out.push(*s);
            next += STICK_EVERY;
            while next <= s.t {
                next += STICK_EVERY;
            }
        }
    }
    if let (Some(l), Some(o)) = (run.samples.last(), out.last())
        && l.t > o.t
    {
        out.push(*l);
    }
    out
}

fn walk_draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    run: &Run,
    xr: std::ops::Range<f64>,
    zr: std::ops::Range<f64>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let model = run.scenario.biped()?;
    let off = offsets(run);
    let area = style::titled(root, title)?;
    let mut c = style::chart(&area, "", xr.clone(), zr.clone())?;
    mesh!(c, "x, forward (m)", "z, up (m)");
    c.draw_series(std::iter::once(Rectangle::new(
        [(xr.start, zr.start), (xr.end, 0.0)],
        GROUND.filled(),
    )))?;
    for s in stick_samples(run) {
        let st = stick(&model, s.x.as_slice(), offset_of(&off, s.step));
        let [a, b] = legs(&st, s.step);
        c.draw_series(LineSeries::new([a.0, a.1], LEG_A.mix(0.8).stroke_width(2)))?;
        c.draw_series(LineSeries::new([b.0, b.1], LEG_B.mix(0.8).stroke_width(2)))?;
        c.draw_series(LineSeries::new(
            [st.hip, st.head],
            TORSO.mix(0.8).stroke_width(2),
        ))?;
    }
    for (i, o) in off.iter().enumerate().take(run.steps.len() + 1) {
        c.draw_series(std::iter::once(TriangleMarker::new(
            (*o, 0.0),
            6,
            style::fill(style::ERROR),
        )))?;
        if i == 0 {
            c.draw_series(std::iter::once(PathElement::new(
                [(*o, 0.0)],
                style::fill(style::ERROR),
            )))?
            .label("foot contacts (measured step lengths)")
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, style::fill(style::ERROR)));
        }
    }
    for (colour, label) in [(LEG_A, "leg A"), (LEG_B, "leg B"), (TORSO, "torso")] {
        c.draw_series(std::iter::once(PathElement::new(
            [(0.0, 0.0)],
            style::thin(colour),
        )))?
        .label(label)
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3)));
    }
    legend!(c, plotters::chart::SeriesLabelPosition::UpperRight);
    Ok(())
}

fn walk_figure(dir: &Path, stem: &str, title: &str, run: &Run) -> Result<()> {
    let model = run.scenario.biped()?;
    let off = offsets(run);
    let samples = stick_samples(run);
    let header: Vec<&str> = ["t_s", "step", "stance_foot_x_m"]
        .into_iter()
        .chain(STICK_COLUMNS)
        .collect();
    write_csv(
        &dir.join(format!("{stem}.csv")),
        &header,
        samples.iter().map(|s| {
            let st = stick(&model, s.x.as_slice(), offset_of(&off, s.step));
            let mut row = vec![s.t, s.step as f64, st.foot.0];
            row.extend(st.columns());
            row
        }),
    )?;
    let x_end = off.last().copied().unwrap_or(1.0) + 0.7;
    let xr = -0.6..x_end;
    let zr = -0.08..1.75;
    let size = metric_size(&xr, &zr, 300.0);
    render(
        dir,
        stem,
        size,
        |r| walk_draw(r, title, run, xr.clone(), zr.clone()),
        |r| walk_draw(r, title, run, xr.clone(), zr.clone()),
    )
}

/// Fig. 5: observer 1's walk as stick figures.
pub fn fig05(d: &Computed, dir: &Path) -> Result<()> {
    walk_figure(
        dir,
        "fig05",
        &format!(
            "Fig. 5 — walking with {}: one stick figure every 50 ms",
            d.walk_smo.title()
        ),
        &d.walk_smo,
    )
}

/// Fig. 13: observer 2's walk as stick figures.
pub fn fig13(d: &Computed, dir: &Path) -> Result<()> {
    walk_figure(
        dir,
        "fig13",
        &format!(
            "Fig. 13 — walking with {}: one stick figure every 50 ms",
            d.walk_sbs.title()
        ),
        &d.walk_sbs,
    )
}
