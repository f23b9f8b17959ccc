//! Observer 2's first steps, the true robot and the robot drawn from the estimate: an animated
//! SVG (`walk_animation.svg`) and a strip of frames (`walk_frames.svg/png`).

use super::{
    GROUND, LEG_A, LEG_B, STICK_COLUMNS, STICK_HAT_COLUMNS, Stick, TORSO, legs, offset_of, offsets,
    smil, stick,
};
use crate::computed::{Computed, Run, capitalized};
use crate::figures::style::{self, render};
use crate::output::{write_atomic, write_csv};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Steps shown by the animation and the frame strip.
const ANIM_STEPS: usize = 3;
/// Time between animation frames (s of simulated time).
const ANIM_DT: f64 = 0.01;
/// Playback slows the walk down by this factor.
const SLOWDOWN: f64 = 4.0;

/// A frame: time, step, the true and the estimated stick figure.
#[derive(Clone, Copy)]
struct Frame {
    t: f64,
    step: usize,
    /// `ψ - ψ̂` (rad).
    e_psi: f64,
    truth: Stick,
    estimate: Stick,
}

fn frames(run: &Run, dt: f64) -> Result<Vec<Frame>> {
    let model = run.scenario.biped()?;
    let off = offsets(run);
    let t_end = run
        .steps
        .get(ANIM_STEPS - 1)
        .or(run.steps.last())
        .map(|r| r.t_impact)
        .unwrap_or(0.0);
    let mut out = Vec::new();
    let mut next = 0.0;
    for s in run.samples.iter().filter(|s| s.t <= t_end) {
        if s.t + 1e-9 >= next {
            let o = offset_of(&off, s.step);
            out.push(Frame {
                t: s.t,
                step: s.step,
                e_psi: s.x[5] - s.x_hat[5],
                truth: stick(&model, s.x.as_slice(), o),
                estimate: stick(&model, s.x_hat.as_slice(), o),
            });
            next += dt;
        }
    }
    Ok(out)
}

fn frames_csv(path: &Path, frames: &[Frame]) -> Result<()> {
    // The true robot's columns, then the estimated robot's (`_hat` before the unit).
    let header: Vec<&str> = ["t_s", "step", "psi_error_rad", "stance_foot_x_m"]
        .into_iter()
        .chain(STICK_COLUMNS)
        .chain(STICK_HAT_COLUMNS)
        .collect();
    write_csv(
        path,
        &header,
        frames.iter().map(|f| {
            let mut row = vec![f.t, f.step as f64, f.e_psi, f.truth.foot.0];
            row.extend(f.truth.columns());
            row.extend(f.estimate.columns());
            row
        }),
    )
}

/// `walk_animation.svg`: the first steps of observer 2's walk, true robot solid, estimated
/// robot dashed, animated with SMIL `<animate>` on the line coordinates ([`smil`]). Also writes
/// `walk_animation.csv`.
pub fn animation(d: &Computed, dir: &Path) -> Result<()> {
    let run = &d.walk_sbs;
    let fr = frames(run, ANIM_DT)?;
    if fr.is_empty() {
        anyhow::bail!("{}'s walk recorded no samples", run.label());
    }
    frames_csv(&dir.join("walk_animation.csv"), &fr)?;
    let win = smil::Window {
        x0: -0.7,
        x1: 2.1,
        z0: -0.1,
        z1: 1.75,
        scale: 320.0,
    };
    let dur = fr.last().map(|f| f.t).unwrap_or(1.0) * SLOWDOWN;
    // One animated line per link and robot.
    type Seg = fn(&Stick, usize) -> smil::Segment;
    let segs: [(&str, Seg); 3] = [
        ("leg A", |st, step| legs(st, step)[0]),
        ("leg B", |st, step| legs(st, step)[1]),
        ("torso", |st, _| (st.hip, st.head)),
    ];
    let mut tracks = Vec::new();
    for est in [false, true] {
        for (i, (name, seg)) in segs.iter().enumerate() {
            tracks.push(smil::Track {
                title: format!("{} {name}", if est { "estimated" } else { "true" }),
                color: match (est, i) {
                    (false, 0) => "#1f77b4",
                    (false, 1) => "#17becf",
                    (false, _) => "#3c3c3c",
                    (true, _) => "#ff7f0e",
                },
                width: if est { 4 } else { 7 },
                dashed: est,
                frames: fr
                    .iter()
                    .map(|f| seg(if est { &f.estimate } else { &f.truth }, f.step))
                    .collect(),
            });
        }
    }
    let joined = match run.steps.first().and_then(|r| r.observer_converged_at) {
        Some(t) => format!("the estimate has joined the robot from t = {t:.3} s (T_O¹)"),
        None => "the estimate has not converged in the first step".into(),
    };
    let s = smil::svg(
        win,
        &format!(
            "{}: the first three steps, true robot (solid) and estimated robot (dashed)",
            capitalized(&run.title())
        ),
        &format!(
            "{}, first {ANIM_STEPS} steps: {joined}",
            capitalized(run.label())
        ),
        &format!(
            "simulated time 0 to {:.2} s (played {SLOWDOWN}× slower); true robot solid (legs blue/cyan, torso grey), estimate x̂ dashed orange",
            fr.last().map(|f| f.t).unwrap_or(0.0)
        ),
        dur,
        &tracks,
    );
    write_atomic(&dir.join("walk_animation.svg"), s.as_bytes())
}

/// Frames in the strip.
const STRIP_FRAMES: usize = 10;

fn strip_draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run,
    fr: &[Frame],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(
        root,
        &format!(
            "{}, first three steps: true robot (solid) and estimated robot xˆ (dashed orange)",
            capitalized(run.label())
        ),
    )?;
    let panels = area.split_evenly((2, STRIP_FRAMES / 2));
    for (p, f) in panels.iter().zip(fr) {
        let cx = f.truth.hip.0;
        let xr = (cx - 0.55)..(cx + 0.55);
        let zr = -0.05..1.55;
        let mut c = ChartBuilder::on(p)
            .margin(6)
            .caption(
                format!("t = {:.3} s, ψ − ψˆ = {:+.1e}", f.t, f.e_psi),
                style::legend_font(),
            )
            .x_label_area_size(28)
            .y_label_area_size(0)
            .build_cartesian_2d(xr.clone(), zr.clone())?;
        c.configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .x_labels(3)
            .x_label_formatter(&|v| format!("{v:.1}"))
            .label_style(style::tick_font())
            .bold_line_style(style::GRID)
            .light_line_style(style::GRID_LIGHT)
            .draw()?;
        c.draw_series(std::iter::once(Rectangle::new(
            [(xr.start, zr.start), (xr.end, 0.0)],
            GROUND.filled(),
        )))?;
        let [a, b] = legs(&f.truth, f.step);
        c.draw_series(LineSeries::new([a.0, a.1], LEG_A.stroke_width(5)))?;
        c.draw_series(LineSeries::new([b.0, b.1], LEG_B.stroke_width(5)))?;
        c.draw_series(LineSeries::new(
            [f.truth.hip, f.truth.head],
            TORSO.stroke_width(6),
        ))?;
        let e = f.estimate;
        for seg in [[e.foot, e.hip], [e.hip, e.swing], [e.hip, e.head]] {
            c.draw_series(DashedLineSeries::new(
                seg,
                8,
                5,
                style::ESTIMATE.stroke_width(3),
            ))?;
        }
    }
    Ok(())
}

/// `walk_frames.svg/png`: ten frames of the first three steps of observer 2's walk, closer
/// together at the start (at `T (k/9)²`) where the estimate converges.
pub fn frame_strip(d: &Computed, dir: &Path) -> Result<()> {
    let run = &d.walk_sbs;
    let all = frames(run, 0.0)?;
    let Some(last) = all.last() else {
        anyhow::bail!("{}'s walk recorded no samples", run.label());
    };
    let t_end = last.t;
    let picked: Vec<Frame> = (0..STRIP_FRAMES)
        .map(|k| {
            let u = k as f64 / (STRIP_FRAMES - 1) as f64;
            let t = t_end * u * u;
            // The first recorded sample at or after t.
            all.iter()
                .find(|f| f.t + 1e-9 >= t)
                .copied()
                .unwrap_or(*last)
        })
        .collect();
    frames_csv(&dir.join("walk_frames.csv"), &picked)?;
    // Panels 1.1 m wide and 1.6 m high at equal scales.
    let size = (5 * 250, 2 * 395 + 40);
    render(
        dir,
        "walk_frames",
        size,
        |r| strip_draw(r, run, &picked),
        |r| strip_draw(r, run, &picked),
    )
}
