//! What a run produces as it goes: one [`Sample`] per sample period and one [`StepRecord`]
//! per step, handed to [`SimHooks`] ([`Recorder`] keeps them, [`NoHooks`] nothing), and the
//! period-one cycle read off the last steps ([`LimitCycle`]).

use crate::observer::ObserverDiagnostics;
use crate::robots::OdeState;
use serde::{Serialize, Serializer};

/// Serializes a fixed-size vector as a JSON array of its components.
pub(super) fn ser_vec<S: Serializer, V: OdeState>(v: &V, s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.as_slice())
}

/// Everything measured over one step (from one impact to the next), for a robot with state
/// type `S` (the three-link biped's by default) and torque type `U`.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(bound(serialize = ""))]
pub struct StepRecord<S: OdeState> {
    /// Step number, from 1.
    pub index: usize,
    /// Time at the start of the step (s).
    pub t_start: f64,
    /// Time of the impact that ends the step (s).
    pub t_impact: f64,
    /// Duration (s).
    pub duration: f64,
    /// The true stance leg's absolute angular velocity just before the impact (rad/s; `θ̇1⁻ =
    /// δ̇1 + ψ̇` for the three-link biped, the abscissa of Fig. 7).
    pub thetadot1_minus: f64,
    /// True pre-impact state (`[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]` for the three-link biped).
    #[serde(serialize_with = "ser_vec")]
    pub x_minus: S,
    /// Estimated pre-impact state (the observer's estimate predicted to the contact instant;
    /// equal to `x_minus` for true-state feedback).
    #[serde(serialize_with = "ser_vec")]
    pub x_hat_minus: S,
    /// The estimated stance leg rate just before the impact (rad/s), the argument of the
    /// restricted Poincaré map λ (section IV.2.2).
    pub thetadot1_hat_minus: f64,
    /// Norm of the controller's true outputs `h(x)` at the impact (rad).
    pub output_norm_at_impact: f64,
    /// Largest applied torque magnitude during the step (N·m); `None` on a robot with no
    /// actuator (the passive compass gait).
    pub max_abs_torque: Option<f64>,
    /// Number of samples at which a torque was saturated.
    pub saturated_samples: usize,
    /// Distance between the feet along the ground at impact (m).
    pub step_length: f64,
    /// Height of the swing foot at the impact (m); zero on the mirror gait.
    pub swing_foot_height_at_impact: f64,
    /// Lowest height of the swing foot during the step (m): the scuffing of kneeless legs,
    /// ignored as in the paper.
    pub min_swing_foot_height: f64,
    /// Impulse on the new stance foot `[tangential, normal]` (N·s).
    pub impulse: [f64; 2],
    /// `|F_t| / F_n`, the friction coefficient the impact needs.
    pub friction_ratio: f64,
    /// Normal impulse positive and old stance foot lifting off.
    pub impact_feasible: bool,
    /// Orientation error `ψ - ψ̂` just before the impact (rad, modulo 2π); `None` when no
    /// estimator runs (true-state feedback: there is no estimate).
    pub psi_error_at_impact: Option<f64>,
    /// `ψ̇ - ψ̂̇` just before the impact (rad/s); `None` when no estimator runs.
    pub dpsi_error_at_impact: Option<f64>,
    /// Time after the step's start from which the estimation errors stayed below the
    /// thresholds until the impact (s), the paper's `T_O`; `None` if they never did, or when
    /// no estimator runs (true-state feedback; the run's `feedback` says which).
    pub observer_converged_at: Option<f64>,
    /// Same for the outputs, the paper's `T_C`.
    pub controller_converged_at: Option<f64>,
    /// When the observer switched its observability indices (the step-by-step observer's
    /// {3,3} to {4,2}), in s after the start.
    pub switched_at: Option<f64>,
}

impl<S: OdeState> StepRecord<S> {
    /// `(ψ - ψ̂, ψ̇ - ψ̂̇)` just before the impact, if an estimator ran.
    pub fn orientation_errors(&self) -> Option<(f64, f64)> {
        self.psi_error_at_impact.zip(self.dpsi_error_at_impact)
    }

    /// [`Self::orientation_errors`], zero on the true state (where the estimate is the state):
    /// for sums and bounds over runs of either kind, never for a reported value.
    pub fn orientation_errors_or_zero(&self) -> (f64, f64) {
        self.orientation_errors().unwrap_or((0.0, 0.0))
    }
}

/// One recorded sample of the loop, for a robot with state type `S` and torque type `U`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(bound(serialize = ""))]
pub struct Sample<S: OdeState, U: OdeState> {
    /// Time (s).
    pub t: f64,
    /// Step number, from 1.
    pub step: usize,
    /// True state.
    #[serde(serialize_with = "ser_vec")]
    pub x: S,
    /// Estimated state (equal to `x` for true-state feedback).
    #[serde(serialize_with = "ser_vec")]
    pub x_hat: S,
    /// Applied torques (N·m).
    #[serde(serialize_with = "ser_vec")]
    pub torque: U,
    /// The controller's true outputs `h(x)` (rad).
    #[serde(serialize_with = "ser_vec")]
    pub v: U,
    /// The observer's diagnostics at this sample ([`ObserverDiagnostics::NONE`] for
    /// true-state feedback).
    pub diagnostics: ObserverDiagnostics,
    /// Swing foot height (m).
    pub swing_foot_height: f64,
}

/// Receives the run's data as it is produced; the default keeps nothing.
pub trait SimHooks<S: OdeState, U: OdeState> {
    /// Whether [`SimHooks::sample`] wants to be called (building a `Sample` costs a little).
    fn wants_samples(&self) -> bool {
        true
    }
    /// Called at each sample (after the controller ran).
    fn sample(&mut self, _s: &Sample<S, U>) {}
    /// Called at each impact.
    fn step(&mut self, _r: &StepRecord<S>) {}
}

/// Hooks that keep nothing.
#[derive(Debug)]
pub struct NoHooks;
impl<S: OdeState, U: OdeState> SimHooks<S, U> for NoHooks {
    fn wants_samples(&self) -> bool {
        false
    }
}

/// Hooks that keep every step and every `every`-th sample.
#[derive(Debug)]
pub struct Recorder<S: OdeState, U: OdeState> {
    /// Keep one sample in `every` (0: keep none).
    pub every: usize,
    /// Kept samples.
    pub samples: Vec<Sample<S, U>>,
    /// All steps.
    pub steps: Vec<StepRecord<S>>,
    count: usize,
}

impl<S: OdeState, U: OdeState> Recorder<S, U> {
    /// Keeps every step and one sample in `every` (0 for none).
    pub fn new(every: usize) -> Self {
        Self {
            every,
            samples: Vec::new(),
            steps: Vec::new(),
            count: 0,
        }
    }
}

impl<S: OdeState, U: OdeState> SimHooks<S, U> for Recorder<S, U> {
    fn wants_samples(&self) -> bool {
        self.every > 0
    }
    fn sample(&mut self, s: &Sample<S, U>) {
        if self.every > 0 && self.count.is_multiple_of(self.every) {
            self.samples.push(*s);
        }
        self.count += 1;
    }
    fn step(&mut self, r: &StepRecord<S>) {
        self.steps.push(r.clone());
    }
}

/// The period-one limit cycle read off the last two steps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LimitCycle {
    /// The stance leg rate before impact on the cycle (`θ̇1⁻`, rad/s).
    pub thetadot1_minus: f64,
    /// Step period (s).
    pub period: f64,
    /// Step length (m).
    pub step_length: f64,
    /// Mean walking speed (m/s).
    pub speed: f64,
}

impl LimitCycle {
    /// A period-one cycle if the last two steps' `θ̇1⁻` differ by less than `tol` (rad/s).
    pub fn detect<S: OdeState>(steps: &[StepRecord<S>], tol: f64) -> Option<Self> {
        let n = steps.len();
        if n < 2 {
            return None;
        }
        let (a, b) = (&steps[n - 2], &steps[n - 1]);
        ((a.thetadot1_minus - b.thetadot1_minus).abs() < tol).then(|| LimitCycle {
            thetadot1_minus: b.thetadot1_minus,
            period: b.duration,
            step_length: b.step_length,
            speed: b.step_length / b.duration,
        })
    }
}
