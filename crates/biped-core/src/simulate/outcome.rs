//! How a run ended ([`Outcome`]: a fall is a result, not an error) and its summary.

use super::record::ser_vec;
use crate::robots::OdeState;
use serde::Serialize;

/// How a run ended. A fall is a result, not an error.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    /// The requested number of steps was walked.
    Walking,
    /// The robot fell, judged physically by [`Robot::fall`](crate::robots::Robot::fall) (hip
    /// below half a leg, torso past horizontal, swing foot driven into the ground).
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

/// The summary of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(bound(serialize = ""))]
pub struct RunSummary<S: OdeState> {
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
