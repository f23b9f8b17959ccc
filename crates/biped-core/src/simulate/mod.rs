//! The hybrid, sampled-data closed loop (eq. 7 with the controller of section III and an
//! observer of section IV), with outcomes reported as values.
//!
//! Generic over the [`Robot`] (the three-link biped by default). The plant is integrated by an
//! error-controlled Dormand-Prince 5(4) method with dense output; the impact is the upward zero
//! crossing of the robot's guard (for the three-link biped `δ2 + ψ - (δ2f + ψ_d)`) with the
//! swing foot ahead of the stance foot, located by root finding on the dense output. The observer
//! and controller run at a fixed sample rate with zero-order hold; the foot contact is sensed
//! at once (a contact switch), so the sampling clock restarts at each impact.

pub mod dopri;
pub(crate) mod sensor;

pub use dopri::{DensePolynomial, DenseStep, Dopri5, IntegrationFailure, Tolerances};
pub use sensor::{ContactSensing, Sensor, SensorConfig, VelocitySource};

use crate::control::{ControlError, Controller};
use crate::observer::{ObserverDiagnostics, StateObserver};
use crate::robots::three_link::ThreeLinkBiped;
use crate::robots::{ModelError, OdeState, Robot, angle_diff};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize, Serializer};

/// Settings of a closed-loop run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Rate of the observer/controller loop (Hz).
    pub sample_rate: f64,
    /// A step that lasts longer than this without an impact ends the run (s).
    pub max_step_duration: f64,
    /// Coulomb friction `Γ_rot` in the hip joints of the plant (eq. 47), N·m.
    #[serde(default)]
    pub friction: f64,
    /// Joint speed (rad/s) below which the Coulomb friction is regularised: `Γ_rot sat(v / v_s)`
    /// instead of `Γ_rot sign(v)` (`docs/decisions.md` §12: a stuck joint creeps at most at this
    /// speed; exact Coulomb friction above it).
    #[serde(default = "default_friction_velocity")]
    pub friction_velocity: f64,
    /// Work budget: right-hand-side evaluations of the integrator allowed per simulated second
    /// (deterministic, independent of the machine); a run that needs more ends with
    /// `integration_failed` and says so.
    #[serde(default = "default_evaluation_budget")]
    pub max_evaluations_per_second: f64,
    /// Integrator tolerances.
    #[serde(default)]
    pub tolerances: Tolerances,
    /// Sensor imperfections.
    #[serde(default)]
    pub sensor: SensorConfig,
    /// Convergence threshold on `|ψ - ψ̂|` (rad), the paper's `T_O` criterion.
    #[serde(default = "default_psi_tol")]
    pub psi_tolerance: f64,
    /// Convergence threshold on `|ψ̇ - ψ̂̇|` (rad/s).
    #[serde(default = "default_dpsi_tol")]
    pub dpsi_tolerance: f64,
    /// Convergence threshold on the outputs `|v_i|` (rad), the paper's `T_C` criterion.
    #[serde(default = "default_psi_tol")]
    pub output_tolerance: f64,
    /// An estimate whose angle error (taken modulo 2π) exceeds this bound (rad) has diverged:
    /// the run ends with an observer fault naming the angle and the error.
    #[serde(default = "default_max_estimation_error")]
    pub max_estimation_error: f64,
    /// A swing foot deeper than this below the ground (m) has been driven into it: a fall.
    #[serde(default = "default_max_foot_penetration")]
    pub max_foot_penetration: f64,
    /// What ends a step: the paper's angle condition, or the swing foot reaching the ground.
    #[serde(default)]
    pub guard: Guard,
    /// With the contact guard, the height of the swing foot above the ground (m) at which it
    /// touches it: a sole or a compliance of about a millimetre. Without one the controller can
    /// hold the foot a fraction of a millimetre above the ground for ever.
    #[serde(default = "default_ground_tolerance")]
    pub ground_tolerance: f64,
}

/// What ends a step (issue 13, item 2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Guard {
    /// The robot's own guard ([`Robot::guard`]; for the three-link biped the paper's
    /// `δ2 + ψ = δ2f + ψ_d`, a condition on the true orientation that no robot senses).
    #[default]
    Angle,
    /// The first instant with the swing leg at or past the step angle ([`Robot::guard`] >= 0)
    /// *and* the swing foot within `ground_tolerance` of the ground: the foot landing, as a
    /// robot's contact switch meets it. A foot still above the ground at the step angle lands
    /// later; one already below it lands at the step angle (the scuffing the paper ignores).
    Contact,
}

impl Guard {
    /// Its name in scenario files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Guard::Angle => "angle",
            Guard::Contact => "contact",
        }
    }
}

fn default_ground_tolerance() -> f64 {
    1e-3
}

/// Largest accepted `sample_rate` (Hz).
const MAX_SAMPLE_RATE: f64 = 1e7;
/// Largest accepted `max_step_duration` (s).
const MAX_STEP_DURATION: f64 = 100.0;

fn default_psi_tol() -> f64 {
    1e-3
}
fn default_dpsi_tol() -> f64 {
    1e-2
}
/// A quarter turn: an estimated orientation further than that from the truth carries no
/// information about it (the sample-rate study has the paper's observers walking with
/// residual errors up to about 1.2 rad at 500 Hz, see `docs/results.md`).
fn default_friction_velocity() -> f64 {
    1e-3
}
/// About 30 times what the paper's loop needs at 10 kHz (7e4 per simulated second): one
/// simulated second costs at most a few tenths of a second of CPU.
fn default_evaluation_budget() -> f64 {
    2e6
}
/// Largest accepted `max_evaluations_per_second`: no run may take more than seconds of CPU per
/// simulated second.
const MAX_EVALUATION_BUDGET: f64 = 1e8;

fn default_max_estimation_error() -> f64 {
    std::f64::consts::FRAC_PI_2
}
/// Kneeless legs scuff the ground by about 1e-5 m on the paper's gait (`docs/results.md`) and
/// by millimetres in transients; 5 cm (6 % of a leg) is a foot driven into the ground.
fn default_max_foot_penetration() -> f64 {
    0.05
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            sample_rate: 10_000.0,
            max_step_duration: 3.0,
            friction: 0.0,
            friction_velocity: default_friction_velocity(),
            max_evaluations_per_second: default_evaluation_budget(),
            tolerances: Tolerances::default(),
            sensor: SensorConfig::default(),
            psi_tolerance: 1e-3,
            dpsi_tolerance: 1e-2,
            output_tolerance: 1e-3,
            max_estimation_error: default_max_estimation_error(),
            max_foot_penetration: default_max_foot_penetration(),
            guard: Guard::Angle,
            ground_tolerance: default_ground_tolerance(),
        }
    }
}

impl SimConfig {
    /// Refuses impossible settings, naming the field.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |field: &'static str, value: f64, reason: &str| {
            Err(ModelError::InvalidParameter {
                field,
                value,
                reason: reason.to_string(),
            })
        };
        if !(self.sample_rate > 0.0 && self.sample_rate.is_finite()) {
            return bad("sample_rate", self.sample_rate, "must be > 0 Hz and finite");
        }
        // Upper bounds that keep a run finite: a faster loop or a longer step would take hours.
        if self.sample_rate > MAX_SAMPLE_RATE {
            return bad(
                "sample_rate",
                self.sample_rate,
                "must be at most 1e7 Hz (1000 times the paper's 10 kHz)",
            );
        }
        if !(self.max_step_duration > 0.0 && self.max_step_duration.is_finite()) {
            return bad(
                "max_step_duration",
                self.max_step_duration,
                "must be > 0 s and finite",
            );
        }
        if self.max_step_duration > MAX_STEP_DURATION {
            return bad(
                "max_step_duration",
                self.max_step_duration,
                "must be at most 100 s (the paper's steps last about 0.5 s)",
            );
        }
        if !(self.friction >= 0.0 && self.friction.is_finite()) {
            return bad("friction", self.friction, "must be >= 0 N.m and finite");
        }
        if !(self.friction_velocity > 0.0 && self.friction_velocity <= 1.0) {
            return bad(
                "friction_velocity",
                self.friction_velocity,
                "must be > 0 and at most 1 rad/s (the speed below which Coulomb friction is regularised)",
            );
        }
        if !(self.max_evaluations_per_second >= 1e4
            && self.max_evaluations_per_second <= MAX_EVALUATION_BUDGET)
        {
            return bad(
                "max_evaluations_per_second",
                self.max_evaluations_per_second,
                "must lie in [1e4, 1e8] integrator evaluations per simulated second",
            );
        }
        let t = &self.tolerances;
        for (f, v) in [
            ("tolerances.rtol", t.rtol),
            ("tolerances.atol", t.atol),
            ("tolerances.h_min", t.h_min),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(f, v, "must be > 0 and finite");
            }
        }
        for (f, v) in [
            ("psi_tolerance", self.psi_tolerance),
            ("dpsi_tolerance", self.dpsi_tolerance),
            ("output_tolerance", self.output_tolerance),
            ("max_estimation_error", self.max_estimation_error),
            ("max_foot_penetration", self.max_foot_penetration),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(f, v, "must be > 0 and finite");
            }
        }
        if !(self.ground_tolerance >= 0.0 && self.ground_tolerance <= 0.05) {
            return bad(
                "ground_tolerance",
                self.ground_tolerance,
                "must lie in [0, 0.05] m (the height at which the swing foot touches the ground; about 1e-3 for a sole)",
            );
        }
        self.sensor.validate()
    }
}

/// Where the controller's state comes from.
pub enum Feedback<R: Robot = ThreeLinkBiped> {
    /// The controller reads the plant's true state (the reference case).
    TrueState,
    /// The controller reads an observer's estimate; the observer reads only [`Sensor`] output.
    Observer(Box<dyn StateObserver<R>>),
}

impl<R: Robot> std::fmt::Debug for Feedback<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Feedback::TrueState => write!(f, "TrueState"),
            Feedback::Observer(o) => write!(f, "Observer({})", o.name()),
        }
    }
}

/// How a run ended. A fall is a result, not an error.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    /// The requested number of steps was walked.
    Walking,
    /// The robot fell, judged physically by [`Robot::fall`] (hip below half a leg, torso past
    /// horizontal, swing foot driven into the ground).
    Fell {
        /// Time (s).
        t: f64,
        /// What happened, with its numbers.
        cause: String,
    },
    /// No impact within `max_step_duration` (the robot stopped or walked backwards).
    NoImpact {
        /// Time (s).
        t: f64,
    },
    /// The integrator failed (step-size collapse or a non-finite value).
    IntegrationFailed {
        /// Time (s).
        t: f64,
        /// Cause.
        cause: String,
    },
    /// The controller could not compute a torque (singular decoupling matrix, non-finite
    /// estimate).
    ControlFault {
        /// Time (s).
        t: f64,
        /// Cause.
        cause: String,
    },
    /// The observer failed: singular observability map with no fallback, a non-finite
    /// estimate, or a diverged one, judged physically: the estimated orientation (the torso)
    /// past horizontal, or an angle's estimation error, taken modulo 2π, above
    /// `max_estimation_error`.
    ObserverFault {
        /// Time (s).
        t: f64,
        /// Cause.
        cause: String,
    },
    /// The impact map could not be solved.
    ImpactFault {
        /// Time (s).
        t: f64,
    },
}

impl Outcome {
    /// The short name used in JSON (`"walking"`, `"fell"`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::Walking => "walking",
            Outcome::Fell { .. } => "fell",
            Outcome::NoImpact { .. } => "no_impact",
            Outcome::IntegrationFailed { .. } => "integration_failed",
            Outcome::ControlFault { .. } => "control_fault",
            Outcome::ObserverFault { .. } => "observer_fault",
            Outcome::ImpactFault { .. } => "impact_fault",
        }
    }

    /// One sentence: what happened and when.
    pub fn describe(&self) -> String {
        match self {
            Outcome::Fell { t, cause } => format!("fell at t = {t:.4} s ({cause})"),
            Outcome::NoImpact { t } => format!("no impact before t = {t:.4} s"),
            Outcome::IntegrationFailed { t, cause } => {
                format!("integration failed at t = {t:.4} s: {cause}")
            }
            Outcome::ControlFault { t, cause } => {
                format!("control fault at t = {t:.4} s: {cause}")
            }
            Outcome::ObserverFault { t, cause } => {
                format!("observer fault at t = {t:.4} s: {cause}")
            }
            Outcome::ImpactFault { t } => format!("impact map singular at t = {t:.4} s"),
            Outcome::Walking => "walking".into(),
        }
    }
}

/// Serializes a fixed-size vector as a JSON array of its components.
fn ser_vec<S: Serializer, V: OdeState>(v: &V, s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.as_slice())
}

/// Everything measured over one step (from one impact to the next), for a robot with state
/// type `S` (the three-link biped's by default) and torque type `U`.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(bound(serialize = ""))]
pub struct StepRecord<S: OdeState = crate::robots::three_link::StateVector> {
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
    /// Largest applied torque magnitude during the step (N·m).
    pub max_abs_torque: f64,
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
    /// Orientation error `ψ - ψ̂` just before the impact (rad, modulo 2π).
    pub psi_error_at_impact: f64,
    /// `ψ̇ - ψ̂̇` just before the impact (rad/s).
    pub dpsi_error_at_impact: f64,
    /// Time after the step's start from which the estimation errors stayed below the
    /// thresholds until the impact (s), the paper's `T_O`; `None` if they never did.
    pub observer_converged_at: Option<f64>,
    /// Same for the outputs, the paper's `T_C`.
    pub controller_converged_at: Option<f64>,
    /// When the observer switched its observability indices (the step-by-step observer's
    /// {3,3} to {4,2}), in s after the start.
    pub switched_at: Option<f64>,
}

/// One recorded sample of the loop, for a robot with state type `S` and torque type `U`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(bound(serialize = ""))]
pub struct Sample<S: OdeState = crate::robots::three_link::StateVector, U: OdeState = Vector2<f64>>
{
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
    /// Observer diagnostics.
    pub det: f64,
    /// Swing foot height (m).
    pub swing_foot_height: f64,
}

/// Receives the run's data as it is produced; the default keeps nothing.
pub trait SimHooks<S: OdeState = crate::robots::three_link::StateVector, U: OdeState = Vector2<f64>>
{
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
pub struct Recorder<
    S: OdeState = crate::robots::three_link::StateVector,
    U: OdeState = Vector2<f64>,
> {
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

/// The summary of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(bound(serialize = ""))]
pub struct RunSummary<S: OdeState = crate::robots::three_link::StateVector> {
    /// How it ended.
    pub outcome: Outcome,
    /// Steps completed.
    pub steps_completed: usize,
    /// True state at the end of the run (post-impact if it ended on an impact).
    #[serde(serialize_with = "ser_vec")]
    pub final_state: S,
    /// Estimated state at the end.
    #[serde(serialize_with = "ser_vec")]
    pub final_estimate: S,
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

/// Tracks from when a condition has held without interruption.
#[derive(Clone, Copy, Default)]
struct Since(Option<f64>);
impl Since {
    fn update(&mut self, ok: bool, t: f64) {
        if !ok {
            self.0 = None;
        } else if self.0.is_none() {
            self.0 = Some(t);
        }
    }
}

/// The closed loop: plant, sensor, observer (or true-state feedback) and controller, for any
/// [`Robot`] (the three-link biped by default).
pub struct ClosedLoop<R: Robot = ThreeLinkBiped> {
    /// The plant. Observers and controllers carry their own models (equal to the plant's in
    /// the paper's scenarios; the plant alone has the joint friction).
    pub robot: R,
    /// The controller ([`crate::control::Passive`] for a passive robot).
    pub controller: Box<dyn Controller<R>>,
    /// The feedback path.
    pub feedback: Feedback<R>,
    /// Run settings.
    pub config: SimConfig,
}

impl<R: Robot> std::fmt::Debug for ClosedLoop<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClosedLoop")
            .field("robot", &self.robot)
            .field("controller", &self.controller.name())
            .field("feedback", &self.feedback)
            .field("config", &self.config)
            .finish()
    }
}

/// Which angle, if any, and by how much an estimate's error exceeds `bound` (rad, modulo 2π).
fn angle_error_beyond<R: Robot>(
    robot: &R,
    x: &R::State,
    xh: &R::State,
    bound: f64,
) -> Option<(usize, f64)> {
    let (a, b) = (x.as_slice(), xh.as_slice());
    robot
        .angle_indices()
        .map(|i| (i, angle_diff(a[i], b[i])))
        .find(|(_, e)| e.abs() > bound)
}

/// Where a run starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StartAt {
    /// Just before an impact (the paper's convention): the impact map comes first.
    #[default]
    BeforeImpact,
    /// Inside a step (the swing phase): no impact map first.
    Swing,
}

enum Integration<S> {
    Reached(S),
    Impact { t: f64, x_minus: S },
    Failed(Outcome),
}

impl<R: Robot> ClosedLoop<R> {
    /// Why the estimate `e` cannot be used, judged physically: not finite, the estimated
    /// orientation (ψ̂, the torso) past horizontal, or an angle error (modulo 2π) above
    /// `max_estimation_error`. The controller would silently act on a diverged estimate
    /// otherwise.
    fn estimate_fault(&self, x: &R::State, e: &R::State) -> Option<String> {
        if !e.is_finite() {
            return Some("non-finite estimate".into());
        }
        let names = self.robot.state_names();
        let io = self.robot.orientation_index();
        // cos ψ̂ ≤ 0, without the cosine: ψ̂ taken into [-π, π) is at least π/2 from 0.
        let psi_hat = crate::robots::wrap_angle(e.as_slice()[io]);
        if psi_hat.abs() >= std::f64::consts::FRAC_PI_2 {
            return Some(format!(
                "estimate diverged: {}_hat = {psi_hat:.3} rad (modulo 2 pi) is past horizontal",
                names[io]
            ));
        }
        angle_error_beyond(&self.robot, x, e, self.config.max_estimation_error).map(|(i, err)| {
            format!(
                "estimate diverged: error on {} = {:.3} rad (modulo 2 pi), above the bound {:.4} rad",
                names[i], err, self.config.max_estimation_error
            )
        })
    }

    /// A fall at `x`: the robot's own criteria ([`Robot::fall`]), or the swing foot deeper than
    /// `max_foot_penetration` below the ground.
    fn fall(&self, x: &R::State, pose: &crate::robots::Pose) -> Option<String> {
        self.robot.fall(x, pose).or_else(|| {
            let depth = -pose.swing_foot_height;
            (depth > self.config.max_foot_penetration).then(|| {
                format!(
                    "swing foot driven {depth:.3} m into the ground (limit {} m)",
                    self.config.max_foot_penetration
                )
            })
        })
    }

    /// Integrates the plant from `x0` at `t0` to `t1` under a held torque, stopping at an impact.
    #[allow(clippy::too_many_arguments)]
    fn integrate(
        &self,
        ig: &mut Dopri5<R::State>,
        (t0, t1): (f64, f64),
        x0: &R::State,
        torque: &R::Torque,
        min_foot: &mut f64,
        cache: &mut R::Cache,
    ) -> Integration<R::State> {
        // One cache serves the stages, the step-end pose and the next samples (for the
        // three-link biped the anchor moves only when an angle has moved 1/64 rad from it).
        let robot = &self.robot;
        let friction = crate::robots::Friction {
            torque: self.config.friction,
            velocity: self.config.friction_velocity,
        };
        let mut t = t0;
        let mut x = *x0;
        let mut k = robot.flow(&x, torque, friction, cache);
        // The step's event function: the robot's guard, or with the contact guard
        // `min(guard, tol - swing foot height)`, which becomes >= 0 at the first instant both
        // the step angle is reached and the foot is within `tol` of the ground. Its own cache,
        // so locating an event does not disturb the flow's.
        let contact = self.config.guard == Guard::Contact;
        let tol = self.config.ground_tolerance;
        let mut event_cache = R::Cache::default();
        let mut event = |x: &R::State| -> (f64, f64) {
            let a = robot.guard(x);
            if contact {
                let h = robot.pose(x, &mut event_cache).swing_foot_height;
                (a, a.min(tol - h))
            } else {
                (a, a)
            }
        };
        let (mut a0, mut g0) = event(&x);
        while t < t1 {
            let mut f = |_t: f64, x: &R::State| robot.flow(x, torque, friction, cache);
            let (ds, k1) = match ig.step(&mut f, t, &x, &k, t1) {
                Ok(r) => r,
                Err(e) => {
                    return Integration::Failed(Outcome::IntegrationFailed {
                        t,
                        cause: e.to_string(),
                    });
                }
            };
            // The work budget, counted from the run's start: a joint chattering in friction or
            // a stiff state would otherwise crawl without reaching h_min.
            let used = ig.evaluations() as f64;
            let allowed = self.config.max_evaluations_per_second * (ds.t1() + t1 - t0);
            if used > allowed {
                return Integration::Failed(Outcome::IntegrationFailed {
                    t: ds.t1(),
                    cause: format!(
                        "work budget exceeded: {used:.0} integrator evaluations by t = {:.4} s, more than {:.0e} per simulated second (a stiff or chattering state; simulation.max_evaluations_per_second raises the budget)",
                        ds.t1(),
                        self.config.max_evaluations_per_second
                    ),
                });
            }
            let x1 = ds.y1();
            let (a1, g1) = event(&x1);
            // A guard on angles is 2π-periodic (wrapped): its jump of about 2π at the wrap is
            // not a crossing; one integrator step moves it far less than π.
            if g0 < 0.0 && g1 >= 0.0 && (a1 - a0).abs() < std::f64::consts::PI {
                let poly = ds.polynomial();
                let ti = dopri::find_root(|s| event(&poly.eval(s)).1, ds.t0, ds.t1(), 1e-13);
                let xm = poly.eval(ti);
                if robot.is_foot_strike(&xm) {
                    return Integration::Impact { t: ti, x_minus: xm };
                }
            }
            let pose = robot.pose(&x1, cache);
            *min_foot = min_foot.min(pose.swing_foot_height);
            if let Some(reason) = self.fall(&x1, &pose) {
                return Integration::Failed(Outcome::Fell {
                    t: ds.t1(),
                    cause: reason,
                });
            }
            t = ds.t1();
            x = x1;
            k = k1;
            (a0, g0) = (a1, g1);
        }
        Integration::Reached(x)
    }

    /// Runs the loop from the paper's kind of initial condition: the true state just *before*
    /// an impact (section IV.2.2, Fig. 6; see `docs/conventions.md`), the observer starting
    /// from the initial estimate it was built with. See [`Self::run_from`].
    pub fn run(
        &mut self,
        x0_minus: &R::State,
        steps: usize,
        hooks: &mut dyn SimHooks<R::State, R::Torque>,
    ) -> RunSummary<R::State> {
        let xh0 = match &self.feedback {
            Feedback::Observer(o) => o.initial_estimate(),
            Feedback::TrueState => *x0_minus,
        };
        self.run_from(x0_minus, &xh0, steps, hooks)
    }

    /// Runs the loop from the true state `x0_minus` and the estimate `x_hat0_minus`, both just
    /// before an impact: the impact map is applied to both (the observer restarts from
    /// `x_hat0_minus` with no memory of an earlier run), then `steps` steps are walked. The
    /// analyses call this for every grid point on one loop per thread. `x_hat0_minus` is
    /// ignored with true-state feedback.
    pub fn run_from(
        &mut self,
        x0_minus: &R::State,
        x_hat0_minus: &R::State,
        steps: usize,
        hooks: &mut dyn SimHooks<R::State, R::Torque>,
    ) -> RunSummary<R::State> {
        self.run_at(StartAt::BeforeImpact, x0_minus, x_hat0_minus, steps, hooks)
    }

    /// Runs the loop from a state inside a step (the swing phase, e.g. Drake's compass-gait
    /// initial condition with the legs together): no impact map first. The observer, if any,
    /// restarts from `x_hat0`.
    pub fn run_from_swing(
        &mut self,
        x0: &R::State,
        x_hat0: &R::State,
        steps: usize,
        hooks: &mut dyn SimHooks<R::State, R::Torque>,
    ) -> RunSummary<R::State> {
        self.run_at(StartAt::Swing, x0, x_hat0, steps, hooks)
    }

    /// Runs the loop from the true state `x0_minus` and the estimate `x_hat0_minus` taken where
    /// `start` says ([`Self::run_from`], [`Self::run_from_swing`]).
    pub fn run_at(
        &mut self,
        start: StartAt,
        x0_minus: &R::State,
        x_hat0_minus: &R::State,
        steps: usize,
        hooks: &mut dyn SimHooks<R::State, R::Torque>,
    ) -> RunSummary<R::State> {
        let h = 1.0 / self.config.sample_rate;
        let mut sensor = Sensor::new(self.config.sensor, self.robot.gear_ratio());
        let mut ig = Dopri5::<R::State>::new(self.config.tolerances, h);
        let mut cache = R::Cache::default();
        let uses_vel = match &self.feedback {
            Feedback::Observer(o) => o.uses_velocities(),
            Feedback::TrueState => true,
        };
        let io = self.robot.orientation_index();
        // x = [q̇; q]: the orientation's velocity sits N places before its angle.
        let iv = io - self.robot.angle_indices().len();
        let cfg = self.config;
        let mut t = 0.0;
        let finish = |outcome: Outcome, done: usize, x: &R::State, xh: &R::State| RunSummary {
            outcome,
            steps_completed: done,
            final_state: *x,
            final_estimate: *xh,
        };
        let mut x = match start {
            StartAt::Swing => *x0_minus,
            StartAt::BeforeImpact => match self.robot.impact(x0_minus) {
                Some(r) => r.x_plus,
                None => return finish(Outcome::ImpactFault { t }, 0, x0_minus, x0_minus),
            },
        };
        let mut torque = R::Torque::zeros();
        self.controller.reset();
        if let Feedback::Observer(o) = &mut self.feedback {
            // A run starts from the given estimate, whatever an earlier run left.
            o.reset(x_hat0_minus);
            if start == StartAt::BeforeImpact
                && let Err(e) = o.impact(&torque, 0.0)
            {
                return finish(
                    Outcome::ObserverFault { t, cause: e.cause },
                    0,
                    &x,
                    &o.estimate(),
                );
            }
        }
        // The physical start of the current step (its previous impact); with a sampled contact
        // switch the step's samples start at the first sample after it.
        let mut t_step = t;
        let sampled_contact = cfg.sensor.contact == ContactSensing::Sampled;
        for index in 1..=steps {
            let t_start = t;
            let mut k = 0usize;
            let mut obs_since = Since::default();
            let mut ctl_since = Since::default();
            let mut switched_at = None;
            let mut last_indices = None;
            let mut max_torque = 0.0f64;
            let mut saturated = 0usize;
            let mut min_foot = f64::INFINITY;
            let mut t_sample;
            let (t_i, x_minus) = loop {
                // Sample: measure, estimate, control.
                let mut diag = ObserverDiagnostics::default();
                let xhat = match &mut self.feedback {
                    Feedback::TrueState => x,
                    Feedback::Observer(o) => {
                        if k > 0 {
                            let m = sensor.measure(t, &self.robot, &x, uses_vel);
                            if let Err(e) = o.update(&m, &torque, h) {
                                return finish(
                                    Outcome::ObserverFault { t, cause: e.cause },
                                    index - 1,
                                    &x,
                                    &o.estimate(),
                                );
                            }
                        }
                        diag = o.diagnostics();
                        o.estimate()
                    }
                };
                if matches!(self.feedback, Feedback::Observer(_))
                    && let Some(cause) = self.estimate_fault(&x, &xhat)
                {
                    return finish(Outcome::ObserverFault { t, cause }, index - 1, &x, &xhat);
                }
                if let Some(prev) = last_indices
                    && prev != diag.indices
                    && switched_at.is_none()
                {
                    switched_at = Some(t - t_start);
                }
                last_indices = Some(diag.indices);
                let out = match self.controller.torque(&xhat) {
                    Ok(o) => o,
                    Err(e) => {
                        let cause = match e {
                            ControlError::SingularDecoupling { .. } | ControlError::NonFinite => {
                                e.to_string()
                            }
                            other => other.to_string(),
                        };
                        return finish(Outcome::ControlFault { t, cause }, index - 1, &x, &xhat);
                    }
                };
                torque = out.torque;
                max_torque = max_torque.max(torque.max_abs());
                saturated += out.saturated as usize;
                let tl = t - t_start;
                let (xs, xhs) = (x.as_slice(), xhat.as_slice());
                obs_since.update(
                    angle_diff(xs[io], xhs[io]).abs() < cfg.psi_tolerance
                        && (xs[iv] - xhs[iv]).abs() < cfg.dpsi_tolerance,
                    tl,
                );
                let v_true = self.controller.outputs(&x);
                ctl_since.update(v_true.max_abs() < cfg.output_tolerance, tl);
                if hooks.wants_samples() {
                    let pose = self.robot.pose(&x, &mut cache);
                    hooks.sample(&Sample {
                        t,
                        step: index,
                        x,
                        x_hat: xhat,
                        torque,
                        v: v_true,
                        det: diag.det,
                        swing_foot_height: pose.swing_foot_height,
                    });
                }
                // Hold the torque over one period.
                t_sample = t;
                let t_next = t_start + (k + 1) as f64 * h;
                match self.integrate(&mut ig, (t, t_next), &x, &torque, &mut min_foot, &mut cache) {
                    Integration::Reached(x1) => {
                        x = x1;
                        t = t_next;
                    }
                    Integration::Impact { t: ti, x_minus } => break (ti, x_minus),
                    Integration::Failed(o) => {
                        let xh = self.current_estimate(&x);
                        return finish(o, index - 1, &x, &xh);
                    }
                }
                k += 1;
                if t - t_start > cfg.max_step_duration {
                    let xh = self.current_estimate(&x);
                    return finish(Outcome::NoImpact { t }, index - 1, &x, &xh);
                }
            };
            // Impact: the plant's, then the observer's (it senses the contact at once).
            let Some(imp) = self.robot.impact(&x_minus) else {
                return finish(
                    Outcome::ImpactFault { t: t_i },
                    index - 1,
                    &x_minus,
                    &x_minus,
                );
            };
            // The contact as the estimator learns of it: at once, or at the next sample.
            let t_sensed = if sampled_contact { t_sample + h } else { t_i };
            let xhat_minus = match &mut self.feedback {
                Feedback::TrueState => x_minus,
                Feedback::Observer(o) => match o.impact(&torque, t_sensed - t_sample) {
                    Ok(e) => e,
                    Err(e) => {
                        return finish(
                            Outcome::ObserverFault {
                                t: t_i,
                                cause: e.cause,
                            },
                            index - 1,
                            &x_minus,
                            &o.estimate(),
                        );
                    }
                },
            };
            let pose = self.robot.pose(&x_minus, &mut R::Cache::default());
            let (xs, xhs) = (x_minus.as_slice(), xhat_minus.as_slice());
            let record = StepRecord {
                index,
                t_start: t_step,
                t_impact: t_i,
                duration: t_i - t_step,
                thetadot1_minus: self.robot.stance_leg_rate(&x_minus),
                x_minus,
                x_hat_minus: xhat_minus,
                thetadot1_hat_minus: self.robot.stance_leg_rate(&xhat_minus),
                output_norm_at_impact: self.controller.outputs(&x_minus).norm2(),
                max_abs_torque: max_torque,
                saturated_samples: saturated,
                step_length: pose.step_length,
                swing_foot_height_at_impact: pose.swing_foot_height,
                min_swing_foot_height: min_foot,
                impulse: imp.impulse,
                friction_ratio: imp.friction_ratio(),
                impact_feasible: imp.is_feasible(),
                psi_error_at_impact: angle_diff(xs[io], xhs[io]),
                dpsi_error_at_impact: xs[iv] - xhs[iv],
                observer_converged_at: obs_since.0,
                controller_converged_at: ctl_since.0,
                switched_at,
            };
            hooks.step(&record);
            sensor.relabel(&self.robot);
            x = imp.x_plus;
            t = t_i;
            t_step = t_i;
            if sampled_contact && t_sensed > t_i {
                // The plant walks on, under the torque held since the last sample, until the
                // sample at which the switch is read; the next step's samples start there.
                match self.integrate(
                    &mut ig,
                    (t_i, t_sensed),
                    &x,
                    &torque,
                    &mut min_foot,
                    &mut cache,
                ) {
                    Integration::Reached(x1) => {
                        x = x1;
                        t = t_sensed;
                    }
                    Integration::Impact { t: ti, .. } => {
                        let xh = self.current_estimate(&x);
                        return finish(Outcome::ImpactFault { t: ti }, index, &x, &xh);
                    }
                    Integration::Failed(o) => {
                        let xh = self.current_estimate(&x);
                        return finish(o, index, &x, &xh);
                    }
                }
            }
        }
        let xh = self.current_estimate(&x);
        finish(Outcome::Walking, steps, &x, &xh)
    }

    /// The controller's current input: the observer's estimate, or the true state `x`.
    fn current_estimate(&self, x: &R::State) -> R::State {
        match &self.feedback {
            Feedback::TrueState => *x,
            Feedback::Observer(o) => o.estimate(),
        }
    }
}
