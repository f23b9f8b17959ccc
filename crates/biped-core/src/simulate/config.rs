//! The settings of a closed-loop run: the sample rate, the friction, the integrator's
//! tolerances and work budget, the sensor, the convergence thresholds, the fault bounds, what
//! ends a step ([`Guard`]) and where a run starts ([`StartAt`]).

use super::{SensorConfig, Tolerances};
use crate::robots::ModelError;
use serde::{Deserialize, Serialize};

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
    /// The robot's own guard ([`Robot::guard`](crate::robots::Robot::guard); for the
    /// three-link biped the paper's `δ2 + ψ = δ2f + ψ_d`, a condition on the true orientation
    /// that no robot senses).
    #[default]
    Angle,
    /// The first instant with the swing leg at or past the step angle
    /// ([`Robot::guard`](crate::robots::Robot::guard) >= 0) *and* the swing foot within
    /// `ground_tolerance` of the ground: the foot landing, as a robot's contact switch meets it.
    /// A foot still above the ground at the step angle lands later; one already below it lands
    /// at the step angle (the scuffing the paper ignores).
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
/// See [`SimConfig::friction_velocity`] (`docs/decisions.md` §12).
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

/// A quarter turn: an estimated orientation further than that from the truth carries no
/// information about it (the sample-rate study has the paper's observers walking with
/// residual errors up to about 1.2 rad at 500 Hz, see `docs/results.md`).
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
