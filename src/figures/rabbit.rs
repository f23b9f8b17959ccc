//! RABBIT's figures (issue 16, item 5), drawn from [`RabbitComputed`]: the walk as stick
//! figures and as an animation, the virtual constraints with the loop's joints along them, the
//! torques, λ beside the zero dynamics' λ, and the sensor matrix of RABBIT's estimators. Each
//! writes `<id>.svg`, `<id>.png` and the data behind it as `<id>.csv`, as the paper's figures do.

use super::robot::smil;
use super::style::{self, render};
use crate::computed::rabbit::{RabbitComputed, RabbitRun};
use crate::output::{write_atomic, write_csv};
use crate::paper::FigureDoc;
use crate::{legend, mesh};
use anyhow::Result;
use biped_core::robots::rabbit::{RabbitModel, RabbitState};
use nalgebra::SVector;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One registered RABBIT figure.
#[derive(Debug)]
pub struct RabbitFigure {
    /// How the report presents it.
    pub doc: FigureDoc,
    /// Writes it and its CSV into the directory.
    pub render: fn(&RabbitComputed, &Path) -> Result<()>,
}

/// RABBIT's figures, in the report's order.
pub const RABBIT_FIGURES: [RabbitFigure; 5] = [
    RabbitFigure {
        doc: FigureDoc {
            id: "rabbit01",
            label: "RABBIT: the walk",
            caption: None,
            reading: "The first two steps of the optimised gait (0.7 m/s) under the paper's finite-time feedback on four virtual constraints, from the built-in push (scenario rabbit, [initial]); a stick figure every 80 ms, stance leg dark, swing leg light, torso grey. The animation of the first three steps is rabbit_animation.svg.",
            extra_csv: &[],
        },
        render: walk,
    },
    RabbitFigure {
        doc: FigureDoc {
            id: "rabbit02",
            label: "RABBIT: virtual constraints and torques",
            caption: None,
            reading: "Top: the four actuated joints against the phase s of the virtual stance leg, the Bézier constraints h_d(s) of the optimised gait (black) and the loop's joints in steps 1 (orange), 2 (blue) and the last (dashed green): the feedback brings the outputs to zero within the first step. Bottom: the four torques over the first three steps, the torque bound dotted.",
            extra_csv: &["rabbit02_torques"],
        },
        render: constraints_and_torques,
    },
    RabbitFigure {
        doc: FigureDoc {
            id: "rabbit03",
            label: "RABBIT: the restricted Poincaré map λ",
            caption: None,
            reading: "λ: θ̇⁻ of the virtual stance leg before an impact to the next one, from the closed loop started on the zero-dynamics manifold (points) and from the hybrid zero dynamics alone (line; no controller), with the identity. They cross at the gait's fixed point, with slope δ² < 1: the gait is exponentially stable.",
            extra_csv: &[],
        },
        render: lambda,
    },
    RabbitFigure {
        doc: FigureDoc {
            id: "rabbit04",
            label: "RABBIT: the gait converging",
            caption: None,
            reading: "From the built-in push, each step's period (top) and |θ̇⁻ − θ̇⁻*| (bottom, log scale), the distance to the closed loop's fixed point (λ's), against the step: it shrinks by δ² a step, the slope of λ, because the finite-time feedback leaves only the zero dynamics' error once the outputs have converged.",
            extra_csv: &[],
        },
        render: convergence,
    },
    RabbitFigure {
        doc: FigureDoc {
            id: "rabbit05",
            label: "RABBIT: which estimator on which sensors",
            caption: None,
            reading: "The sensor benchmark on RABBIT: every RABBIT estimator (rows) feeding the controller on each sensor grade of issue 13 (columns; encoders with no tachometer, their rates by Levant's differentiator), the nominal plant, from the gait's fixed point with IV.2.1's error on ψ, ψ̇ at 1 kHz (biped benchmark --robot rabbit --quick runs this matrix with 20 steps). A cell's colour is the RMS of ψ − ψ̂ at the impacts from the third on (log scale: green at 1e-6 rad or less, yellow near 3e-4, red at 1e-1 or more), grey if the loop fell; its text the steps walked and that RMS. One seed; docs/results.md has the 4-seed matrix with friction and model error (cargo run --release -p biped-core --example rabbit_estimators).",
            extra_csv: &[],
        },
        render: sensor_matrix,
    },
];

/// The points of a RABBIT stick figure (m, world frame): stance foot, stance knee, hip, swing
/// knee, swing foot, head.
#[derive(Clone, Copy, Debug)]
struct Stick5 {
    foot: (f64, f64),
    stance_knee: (f64, f64),
    hip: (f64, f64),
    swing_knee: (f64, f64),
    swing_foot: (f64, f64),
    head: (f64, f64),
}

impl Stick5 {
    fn of(model: &RabbitModel, x: &RabbitState, offset: f64) -> Self {
        let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
        let k = model.kinematics(&q);
        let p = |v: nalgebra::Vector2<f64>| (v[0] + offset, v[1]);
        Self {
            foot: (offset, 0.0),
            stance_knee: p(k.stance_knee),
            hip: p(k.hip),
            swing_knee: p(k.swing_knee),
            swing_foot: p(k.swing_foot),
            head: p(k.head),
        }
    }

    /// The five links as segments: stance shin, stance thigh, swing thigh, swing shin, torso.
    fn links(&self) -> [smil::Segment; 5] {
        [
            (self.foot, self.stance_knee),
            (self.stance_knee, self.hip),
            (self.hip, self.swing_knee),
            (self.swing_knee, self.swing_foot),
            (self.hip, self.head),
        ]
    }

    fn columns(&self) -> [f64; 12] {
        let mut c = [0.0; 12];
        for (i, p) in [
            self.foot,
            self.stance_knee,
            self.hip,
            self.swing_knee,
            self.swing_foot,
            self.head,
        ]
        .iter()
        .enumerate()
        {
            c[2 * i] = p.0;
            c[2 * i + 1] = p.1;
        }
        c
    }
}

const STICK5_COLUMNS: [&str; 12] = [
    "stance_foot_x_m",
    "stance_foot_z_m",
    "stance_knee_x_m",
    "stance_knee_z_m",
    "hip_x_m",
    "hip_z_m",
    "swing_knee_x_m",
    "swing_knee_z_m",
    "swing_foot_x_m",
    "swing_foot_z_m",
    "head_x_m",
    "head_z_m",
];

fn offsets(run: &RabbitRun) -> Vec<f64> {
    super::robot::step_offsets(&run.steps)
}

use super::robot::offset_of as offset;

/// Samples of `run` in its first `steps` steps, one every `dt` seconds.
fn frames(
    run: &RabbitRun,
    steps: usize,
    dt: f64,
) -> Vec<&biped_core::simulate::Sample<RabbitState, nalgebra::Vector4<f64>>> {
    let mut out = Vec::new();
    let mut next = 0.0;
    for s in run.samples.iter().filter(|s| s.step <= steps) {
        if s.t + 1e-9 >= next {
            out.push(s);
            next += dt;
        }
    }
    out
}

const STANCE: RGBColor = RGBColor(31, 119, 180);
const SWING: RGBColor = RGBColor(23, 190, 207);
const TORSO: RGBColor = RGBColor(60, 60, 60);

fn model(d: &RabbitComputed) -> Result<RabbitModel> {
    Ok(d.scenario.robot_model()?.model().clone())
}

fn walk_draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, sticks: &[Stick5]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(
        root,
        "RABBIT, optimised gait at 0.7 m/s under the finite-time feedback: the first two steps from the push",
    )?;
    let xr = style::range(
        sticks
            .iter()
            .flat_map(|s| [s.foot.0, s.swing_foot.0, s.head.0]),
        0.04,
    );
    let zr = -0.05..1.55;
    let mut c = style::chart(&area, "", xr.clone(), zr.clone())?;
    mesh!(c, "x (m)", "z (m)");
    c.draw_series(std::iter::once(Rectangle::new(
        [(xr.start, zr.start), (xr.end, 0.0)],
        RGBColor(235, 225, 205).filled(),
    )))?;
    for s in sticks {
        let l = s.links();
        for (i, seg) in l.iter().enumerate() {
            let color = match i {
                0 | 1 => STANCE,
                2 | 3 => SWING,
                _ => TORSO,
            };
            c.draw_series(LineSeries::new([seg.0, seg.1], color.stroke_width(2)))?;
        }
    }
    Ok(())
}

/// `rabbit01`: stick figures of the first two steps, and `rabbit_animation.svg`.
fn walk(d: &RabbitComputed, dir: &Path) -> Result<()> {
    let m = model(d)?;
    let off = offsets(&d.walk);
    let stick = |s: &biped_core::simulate::Sample<RabbitState, nalgebra::Vector4<f64>>| {
        Stick5::of(&m, &s.x, offset(&off, s.step))
    };
    let picked = frames(&d.walk, 2, 0.08);
    let sticks: Vec<Stick5> = picked.iter().map(|s| stick(s)).collect();
    write_csv(
        &dir.join("rabbit01.csv"),
        &["t_s", "step"]
            .into_iter()
            .chain(STICK5_COLUMNS)
            .collect::<Vec<_>>(),
        picked.iter().zip(&sticks).map(|(s, k)| {
            let mut row = vec![s.t, s.step as f64];
            row.extend(k.columns());
            row
        }),
    )?;
    render(
        dir,
        "rabbit01",
        style::WIDE,
        |r| walk_draw(r, &sticks),
        |r| walk_draw(r, &sticks),
    )?;
    // The animation: the estimate-based walk's three steps every 10 ms, played four times
    // slower, the robot drawn from the estimate dashed over the true one.
    let run = &d.walk_estimated;
    let off_e = offsets(run);
    let anim = frames(run, 3, 0.01);
    if anim.is_empty() {
        anyhow::bail!("RABBIT's estimate-based walk recorded no samples");
    }
    let at = |s: &biped_core::simulate::Sample<RabbitState, nalgebra::Vector4<f64>>, est: bool| {
        Stick5::of(
            &m,
            if est { &s.x_hat } else { &s.x },
            offset(&off_e, s.step),
        )
    };
    let names = [
        "stance shin",
        "stance thigh",
        "swing thigh",
        "swing shin",
        "torso",
    ];
    let colors = ["#1f77b4", "#1f77b4", "#17becf", "#17becf", "#3c3c3c"];
    let mut tracks = Vec::new();
    for est in [false, true] {
        for i in 0..5 {
            tracks.push(smil::Track {
                title: format!("{} {}", if est { "estimated" } else { "true" }, names[i]),
                color: if est { "#ff7f0e" } else { colors[i] },
                width: if est { 3 } else { 6 },
                dashed: est,
                frames: anim.iter().map(|s| at(s, est).links()[i]).collect(),
            });
        }
    }
    let t_end = anim.last().map(|s| s.t).unwrap_or(0.0);
    let x_end = anim
        .iter()
        .map(|s| {
            let k = at(s, false);
            k.swing_foot.0.max(k.head.0)
        })
        .fold(0.0, f64::max);
    let e0 = anim.first().map(|s| s.x[9] - s.x_hat[9]).unwrap_or(0.0);
    let svg = smil::svg(
        smil::Window {
            x0: -0.5,
            x1: x_end + 0.5,
            z0: -0.1,
            z1: 1.6,
            scale: 300.0,
        },
        &format!("RABBIT fed by the {}: the first three steps", run.label),
        &format!(
            "RABBIT, {}: the estimate (dashed orange) starts {e0:+.3} rad off on the torso and joins the robot",
            run.label
        ),
        &format!(
            "simulated time 0 to {t_end:.2} s (played 4× slower); true robot: stance leg blue, swing leg cyan, torso grey; estimate x̂ dashed orange"
        ),
        t_end * 4.0,
        &tracks,
    );
    write_atomic(&dir.join("rabbit_animation.svg"), svg.as_bytes())
}

const JOINTS: [&str; 4] = ["δ1 (rad)", "δ2 (rad)", "κ1 (rad)", "κ2 (rad)"];

fn constraints_draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &RabbitComputed,
    phases: &[(usize, f64, [f64; 4])],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(
        root,
        "RABBIT: the virtual constraints h_d(s) and the loop's joints (top), the torques of the first three steps (bottom)",
    )?;
    let (top, bottom) = area.split_vertically((area.dim_in_pixel().1 as f64 * 0.55) as u32);
    let panels = top.split_evenly((1, 4));
    let curve = d.constraints.curve();
    let last = d.walk.steps.len();
    for (j, p) in panels.iter().enumerate() {
        let desired: Vec<(f64, f64)> = (0..=100)
            .map(|i| {
                let s = i as f64 / 100.0;
                (s, curve.eval(s)[j])
            })
            .collect();
        let yr = style::range(
            desired
                .iter()
                .map(|v| v.1)
                .chain(phases.iter().map(|p| p.2[j])),
            0.05,
        );
        let mut c = style::chart(p, "", -0.02..1.02, yr)?;
        mesh!(c, "phase s", JOINTS[j]);
        c.draw_series(LineSeries::new(desired, BLACK.stroke_width(3)))?
            .label("h_d(s)")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(3)));
        for (step, color, name) in [(1, style::ESTIMATE, "step 1"), (2, style::TRUE, "step 2")] {
            c.draw_series(LineSeries::new(
                phases.iter().filter(|p| p.0 == step).map(|p| (p.1, p.2[j])),
                color.stroke_width(2),
            ))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        c.draw_series(DashedLineSeries::new(
            phases.iter().filter(|p| p.0 == last).map(|p| (p.1, p.2[j])),
            6,
            4,
            style::GREEN.stroke_width(2),
        ))?
        .label(format!("step {last}"))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], style::GREEN.stroke_width(2)));
        if j == 0 {
            legend!(c);
        }
    }
    let s: Vec<_> = d.walk.samples.iter().filter(|s| s.step <= 3).collect();
    let limit = d.scenario.model.torque_limit;
    let xr = style::range(s.iter().map(|s| s.t), 0.01);
    let yr = style::range(
        s.iter()
            .flat_map(|s| s.torque.iter().copied().collect::<Vec<_>>())
            .chain([limit, -limit]),
        0.05,
    );
    let mut c = style::chart(&bottom, "", xr.clone(), yr)?;
    mesh!(c, "t (s)", "torque (N·m)");
    let names = [
        "Γ hip 1 (stance)",
        "Γ hip 2 (swing)",
        "Γ knee 1 (stance)",
        "Γ knee 2 (swing)",
    ];
    let colors = [style::TRUE, style::ESTIMATE, style::GREEN, style::PURPLE];
    for j in 0..4 {
        let color = colors[j];
        c.draw_series(LineSeries::new(
            s.iter().map(|s| (s.t, s.torque[j])),
            color.stroke_width(2),
        ))?
        .label(names[j])
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    for v in [limit, -limit] {
        c.draw_series(DashedLineSeries::new(
            [(xr.start, v), (xr.end, v)],
            3,
            4,
            style::REFERENCE.stroke_width(1),
        ))?;
    }
    legend!(c);
    Ok(())
}

/// `rabbit02`: the four constraints against the phase, the loop's joints on them, the torques.
fn constraints_and_torques(d: &RabbitComputed, dir: &Path) -> Result<()> {
    let last = d.walk.steps.len();
    let phases: Vec<(usize, f64, [f64; 4])> = d
        .walk
        .samples
        .iter()
        .filter(|s| s.step <= 2 || s.step == last)
        .map(|s| {
            let q = SVector::<f64, 5>::from_fn(|i, _| s.x[5 + i]);
            (s.step, d.constraints.phase(&q), [q[0], q[1], q[2], q[3]])
        })
        .collect();
    write_csv(
        &dir.join("rabbit02.csv"),
        &[
            "step",
            "phase",
            "delta1_rad",
            "delta2_rad",
            "kappa1_rad",
            "kappa2_rad",
            "hd_delta1_rad",
            "hd_delta2_rad",
            "hd_kappa1_rad",
            "hd_kappa2_rad",
        ],
        phases.iter().map(|p| {
            let hd = d.constraints.curve().eval(p.1);
            vec![
                p.0 as f64, p.1, p.2[0], p.2[1], p.2[2], p.2[3], hd[0], hd[1], hd[2], hd[3],
            ]
        }),
    )?;
    write_csv(
        &dir.join("rabbit02_torques.csv"),
        &[
            "t_s",
            "step",
            "torque_hip1_N_m",
            "torque_hip2_N_m",
            "torque_knee1_N_m",
            "torque_knee2_N_m",
        ],
        d.walk.samples.iter().filter(|s| s.step <= 3).map(|s| {
            vec![
                s.t,
                s.step as f64,
                s.torque[0],
                s.torque[1],
                s.torque[2],
                s.torque[3],
            ]
        }),
    )?;
    render(
        dir,
        "rabbit02",
        (1500, 900),
        |r| constraints_draw(r, d, &phases),
        |r| constraints_draw(r, d, &phases),
    )
}

fn lambda_draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &RabbitComputed) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(
        root,
        "RABBIT: λ of the closed loop (points) and of the hybrid zero dynamics (line)",
    )?;
    let loop_pts: Vec<(f64, f64)> = d
        .lambda
        .points
        .iter()
        .filter_map(|p| p.thetadot1.map(|y| (p.thetadot1_initial, y)))
        .collect();
    let zd_pts: Vec<(f64, f64)> = d
        .lambda_zero_dynamics
        .iter()
        .filter_map(|p| p.next.map(|y| (p.thetadot_minus, y)))
        .collect();
    let xr = style::range(
        d.lambda_zero_dynamics.iter().map(|p| p.thetadot_minus),
        0.03,
    );
    let yr = style::range(
        loop_pts
            .iter()
            .chain(&zd_pts)
            .map(|p| p.1)
            .chain([xr.start, xr.end]),
        0.03,
    );
    let mut c = style::chart(&area, "", xr.clone(), yr)?;
    mesh!(
        c,
        "θ̇⁻ before an impact (rad/s)",
        "θ̇⁻ before the next impact (rad/s)"
    );
    c.draw_series(DashedLineSeries::new(
        [(xr.start, xr.start), (xr.end, xr.end)],
        6,
        4,
        style::REFERENCE.stroke_width(1),
    ))?
    .label("identity")
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], style::REFERENCE.stroke_width(1)));
    c.draw_series(LineSeries::new(zd_pts, BLACK.stroke_width(2)))?
        .label(format!(
            "zero dynamics: fixed point {:.5} rad/s, slope δ² = {:.4}",
            d.orbit.thetadot_minus, d.orbit.slope
        ))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    let label = match (d.lambda.fixed_point, d.lambda.slope) {
        (Some(x), Some(s)) => {
            format!("closed loop (10 kHz): fixed point {x:.5} rad/s, slope {s:.4}")
        }
        _ => "closed loop (10 kHz): no fixed point bracketed".into(),
    };
    c.draw_series(
        loop_pts
            .iter()
            .map(|&p| Circle::new(p, 5, style::ESTIMATE.filled())),
    )?
    .label(label)
    .legend(|(x, y)| Circle::new((x + 10, y), 5, style::ESTIMATE.filled()));
    legend!(c, SeriesLabelPosition::UpperLeft);
    Ok(())
}

/// `rabbit03`: λ.
fn lambda(d: &RabbitComputed, dir: &Path) -> Result<()> {
    write_csv(
        &dir.join("rabbit03.csv"),
        &[
            "thetadot_minus_rad_per_s",
            "loop_next_rad_per_s",
            "zero_dynamics_next_rad_per_s",
        ],
        d.lambda
            .points
            .iter()
            .zip(&d.lambda_zero_dynamics)
            .map(|(l, z)| {
                vec![
                    l.thetadot1_initial,
                    l.thetadot1.unwrap_or(f64::NAN),
                    z.next.unwrap_or(f64::NAN),
                ]
            }),
    )?;
    render(
        dir,
        "rabbit03",
        style::SINGLE,
        |r| lambda_draw(r, d),
        |r| lambda_draw(r, d),
    )
}

fn convergence_draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &RabbitComputed,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(root, "RABBIT: from the push to the gait, step by step")?;
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 / 2);
    let steps = &d.walk.steps;
    let n = steps.len() as f64;
    let xr = 0.5..(n + 0.5);
    let periods: Vec<(f64, f64)> = steps.iter().map(|s| (s.index as f64, s.duration)).collect();
    let yr = style::range(periods.iter().map(|p| p.1).chain([d.orbit.period]), 0.05);
    let mut c = style::chart(&top, "", xr.clone(), yr)?;
    mesh!(c, "step", "period (s)");
    c.draw_series(LineSeries::new(periods, style::TRUE.stroke_width(2)))?
        .label("the loop's step period")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], style::TRUE.stroke_width(2)));
    c.draw_series(DashedLineSeries::new(
        [(xr.start, d.orbit.period), (xr.end, d.orbit.period)],
        6,
        4,
        BLACK.stroke_width(1),
    ))?
    .label(format!("zero dynamics' orbit: {:.4} s", d.orbit.period))
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    legend!(c);
    let cycle = cycle(d);
    let errs: Vec<(f64, f64)> = steps
        .iter()
        .map(|s| (s.index as f64, (s.thetadot1_minus - cycle).abs()))
        .collect();
    let yr = style::log_range(errs.iter().map(|p| p.1), 1e-12);
    let mut c = style::chart(&bottom, "", xr, yr.log_scale())?;
    mesh!(c, "step", "|θ̇⁻ − θ̇⁻*| (rad/s)", yfmt = &style::log_label);
    c.draw_series(LineSeries::new(
        errs.iter().map(|&(k, e)| (k, e.max(1e-12))),
        style::ERROR.stroke_width(2),
    ))?
    .label(format!(
        "distance to the loop's fixed point {cycle:.7} rad/s"
    ))
    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], style::ERROR.stroke_width(2)));
    if let Some(first) = errs.first() {
        let slope = d.orbit.slope;
        c.draw_series(DashedLineSeries::new(
            errs.iter()
                .map(|&(k, _)| (k, (first.1 * slope.powf(k - first.0)).max(1e-12))),
            6,
            4,
            BLACK.stroke_width(1),
        ))?
        .label(format!("δ² = {slope:.4} a step from step 1"))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    }
    legend!(c);
    Ok(())
}

/// The closed loop's `θ̇⁻*`: λ's fixed point, or the last step's rate if λ bracketed none. It
/// differs from the zero dynamics' by the zero-order hold's error (about 2e-5 rad/s at 10 kHz),
/// so the distance to the zero dynamics' fixed point would stop falling there.
fn cycle(d: &RabbitComputed) -> f64 {
    d.lambda
        .fixed_point
        .or(d.walk.steps.last().map(|s| s.thetadot1_minus))
        .unwrap_or(d.orbit.thetadot_minus)
}

/// `rabbit04`: the steps' periods and distance to the fixed point.
fn convergence(d: &RabbitComputed, dir: &Path) -> Result<()> {
    write_csv(
        &dir.join("rabbit04.csv"),
        &[
            "step",
            "period_s",
            "step_length_m",
            "thetadot_minus_rad_per_s",
            "distance_to_loop_fixed_point_rad_per_s",
        ],
        d.walk.steps.iter().map(|s| {
            vec![
                s.index as f64,
                s.duration,
                s.step_length,
                s.thetadot1_minus,
                (s.thetadot1_minus - cycle(d)).abs(),
            ]
        }),
    )?;
    render(
        dir,
        "rabbit04",
        style::DOUBLE,
        |r| convergence_draw(r, d),
        |r| convergence_draw(r, d),
    )
}

/// Colour of an RMS error on a log scale: green at 1e-6 rad or less, yellow at 1e-3.5, red at
/// 1e-1 rad or more.
fn heat(rms: f64) -> RGBColor {
    let u = ((rms.max(1e-12).log10() + 6.0) / 5.0).clamp(0.0, 1.0);
    let lerp = |a: (f64, f64, f64), b: (f64, f64, f64), t: f64| {
        RGBColor(
            (a.0 + (b.0 - a.0) * t).round() as u8,
            (a.1 + (b.1 - a.1) * t).round() as u8,
            (a.2 + (b.2 - a.2) * t).round() as u8,
        )
    };
    let (green, yellow, red) = (
        (120.0, 200.0, 120.0),
        (245.0, 220.0, 110.0),
        (214.0, 80.0, 60.0),
    );
    if u < 0.5 {
        lerp(green, yellow, 2.0 * u)
    } else {
        lerp(yellow, red, 2.0 * u - 1.0)
    }
}

fn matrix_draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &RabbitComputed) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = style::titled(
        root,
        "RABBIT: each estimator on each sensor grade (nominal plant, 1 kHz, one seed)",
    )?;
    let grades: Vec<&str> = crate::computed::rabbit::grades()
        .iter()
        .map(|g| g.0)
        .collect();
    let estimators: Vec<&str> = biped_core::scenario::RABBIT_OBSERVERS
        .iter()
        .map(|e| e.name)
        .collect();
    let (w, h) = area.dim_in_pixel();
    let (left, top) = (150i32, 40i32);
    let cw = (w as i32 - left - 20) / grades.len() as i32;
    let ch = (h as i32 - top - 20) / estimators.len() as i32;
    let font = style::legend_font();
    for (j, g) in grades.iter().enumerate() {
        area.draw(&Text::new(
            g.to_string(),
            (left + j as i32 * cw + 10, top - 28),
            font.clone(),
        ))?;
    }
    for (i, e) in estimators.iter().enumerate() {
        area.draw(&Text::new(
            e.to_string(),
            (10, top + i as i32 * ch + ch / 2 - 8),
            font.clone(),
        ))?;
        for (j, g) in grades.iter().enumerate() {
            let Some(c) = d.matrix.iter().find(|c| c.estimator == *e && c.grade == *g) else {
                continue;
            };
            let walked = c.walks as u64 == c.seeds;
            let color = match (walked, c.rms_psi_error) {
                (true, Some(r)) => heat(r),
                _ => RGBColor(190, 190, 190),
            };
            let (x0, y0) = (left + j as i32 * cw, top + i as i32 * ch);
            area.draw(&Rectangle::new(
                [(x0 + 2, y0 + 2), (x0 + cw - 2, y0 + ch - 2)],
                color.filled(),
            ))?;
            area.draw(&Text::new(
                format!("{} of {} steps", c.median_steps, d.matrix_steps),
                (x0 + 10, y0 + ch / 2 - 20),
                font.clone(),
            ))?;
            let rms = match c.rms_psi_error {
                Some(r) => format!("RMS e_ψ {r:.1e} rad"),
                None => "fell before step 3".into(),
            };
            area.draw(&Text::new(rms, (x0 + 10, y0 + ch / 2 + 4), font.clone()))?;
        }
    }
    Ok(())
}

/// `rabbit05`: the sensor matrix as a heat map.
fn sensor_matrix(d: &RabbitComputed, dir: &Path) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "estimator",
        "grade",
        "steps",
        "requested",
        "rms_psi_error_rad",
        "outcome",
    ])?;
    for c in &d.matrix {
        w.write_record([
            c.estimator.to_string(),
            c.grade.to_string(),
            crate::output::fmt_num(c.median_steps),
            d.matrix_steps.to_string(),
            c.rms_psi_error
                .map(crate::output::fmt_num)
                .unwrap_or_default(),
            c.first_failure.clone().unwrap_or_else(|| "walking".into()),
        ])?;
    }
    write_atomic(&dir.join("rabbit05.csv"), &w.into_inner()?)?;
    render(
        dir,
        "rabbit05",
        (1300, 520),
        |r| matrix_draw(r, d),
        |r| matrix_draw(r, d),
    )
}
