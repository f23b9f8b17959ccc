//! The robot itself: the diagram with its angle conventions (Fig. 1, [`diagram`]), the walks
//! as sequences of stick figures (Figs. 5, 13, [`walks`]), and observer 2's first steps as an
//! animated SVG and a frame strip, with the estimated robot drawn over the true one
//! ([`animation`](mod@animation)). This module holds the stick-figure geometry they share.

mod animation;
mod diagram;
pub(crate) mod smil;
mod walks;

pub use animation::{animation, frame_strip};
pub use diagram::fig01;
pub use walks::{fig05, fig13};

use super::style;
use crate::computed::Run;
use biped_core::BipedModel;
use nalgebra::Vector3;
use plotters::prelude::*;

/// Points of a stick figure in the world frame (m): stance foot, hip, swing foot, head.
#[derive(Clone, Copy, Debug)]
pub struct Stick {
    /// Stance foot.
    pub foot: (f64, f64),
    /// Hip.
    pub hip: (f64, f64),
    /// Swing foot.
    pub swing: (f64, f64),
    /// Top of the torso.
    pub head: (f64, f64),
}

/// CSV columns of a stick figure's points above the ground (m), in [`Stick::columns`]' order.
const STICK_COLUMNS: [&str; 6] = [
    "hip_x_m",
    "hip_z_m",
    "swing_foot_x_m",
    "swing_foot_z_m",
    "head_x_m",
    "head_z_m",
];

/// The same columns of the estimated robot's stick figure.
const STICK_HAT_COLUMNS: [&str; 6] = [
    "hip_x_hat_m",
    "hip_z_hat_m",
    "swing_foot_x_hat_m",
    "swing_foot_z_hat_m",
    "head_x_hat_m",
    "head_z_hat_m",
];

impl Stick {
    /// The values of [`STICK_COLUMNS`].
    fn columns(&self) -> [f64; 6] {
        [
            self.hip.0,
            self.hip.1,
            self.swing.0,
            self.swing.1,
            self.head.0,
            self.head.1,
        ]
    }
}

/// The stick figure of state `x` (paper ordering) with the stance foot at `offset` (m).
pub fn stick(model: &BipedModel, x: &[f64], offset: f64) -> Stick {
    let k = model.kinematics(&Vector3::new(x[3], x[4], x[5]));
    let p = |v: nalgebra::Vector2<f64>| (v[0] + offset, v[1]);
    Stick {
        foot: (offset, 0.0),
        hip: p(k.hip),
        swing: p(k.swing_foot),
        head: p(k.head),
    }
}

/// Position of the stance foot at each step: the accumulated step lengths of the steps before.
fn offsets(run: &Run) -> Vec<f64> {
    step_offsets(&run.steps)
}

/// [`offsets`] of any robot's step records.
pub(crate) fn step_offsets<S: biped_core::robots::OdeState>(
    steps: &[biped_core::simulate::StepRecord<S>],
) -> Vec<f64> {
    let mut o = vec![0.0];
    for r in steps {
        o.push(o.last().copied().unwrap_or(0.0) + r.step_length);
    }
    o
}

/// The stance foot's position in step `step` (from 1), from [`step_offsets`].
pub(crate) fn offset_of(offsets: &[f64], step: usize) -> f64 {
    offsets
        .get(step.saturating_sub(1))
        .or(offsets.last())
        .copied()
        .unwrap_or(0.0)
}

/// The two physical legs as (from, to) segments: in odd steps leg A stands, in even steps leg B.
fn legs(s: &Stick, step: usize) -> [((f64, f64), (f64, f64)); 2] {
    let stance = (s.foot, s.hip);
    let swing = (s.hip, s.swing);
    if step % 2 == 1 {
        [stance, swing]
    } else {
        [swing, stance]
    }
}

/// Colours of physical legs A and B and of the torso.
const LEG_A: RGBColor = style::TRUE;
const LEG_B: RGBColor = RGBColor(23, 190, 207);
const TORSO: RGBColor = RGBColor(60, 60, 60);
/// Colour of the ground under the robot.
const GROUND: RGBColor = RGBColor(235, 225, 205);

/// A chart in metres with equal scales on both axes: the figure's size follows the ranges.
fn metric_size(xr: &std::ops::Range<f64>, zr: &std::ops::Range<f64>, px_per_m: f64) -> (u32, u32) {
    // Label areas, margins and title (see style::chart and style::titled).
    let w = (xr.end - xr.start) * px_per_m + 78.0 + 12.0 + 24.0;
    let h = (zr.end - zr.start) * px_per_m + 52.0 + 24.0 + 40.0;
    (w.round() as u32, h.round() as u32)
}
