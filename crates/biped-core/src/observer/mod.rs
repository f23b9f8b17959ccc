//! State observers: the absolute orientation `ψ` and its velocity estimated from the joint
//! encoders only.
//!
//! An observer sees the robot through [`Measurement`] alone: the relative angles `δ1, δ2`, and
//! their velocities for observers that use them. A `Measurement` can only be built by
//! [`crate::simulate::Sensor`] (its fields are read-only outside this crate), so the true `ψ`
//! and `ψ̇` reach an observer, and through it the controller, by no path:
//!
//! ```compile_fail
//! use biped_core::observer::Measurement;
//! // There is no constructor taking the true state, and the fields are private.
//! let m = Measurement { t: 0.0, q_rel: [0.0, 0.0], qdot_rel: None };
//! ```

use crate::robots::Robot;
use crate::robots::three_link::ThreeLinkBiped;
use nalgebra::Vector2;
use serde::Serialize;

/// What the robot's encoders give at one sample, `J` the actuated joints' vector (the
/// three-link biped's `[δ1, δ2]` by default): never `ψ` nor `ψ̇`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<J = Vector2<f64>> {
    pub(crate) t: f64,
    pub(crate) q_rel: J,
    pub(crate) qdot_rel: Option<J>,
}

impl<J: Copy> Measurement<J> {
    /// Sample time (s).
    pub fn t(&self) -> f64 {
        self.t
    }
    /// Measured joint angles (`[δ1, δ2]` for the three-link biped, rad).
    pub fn q_rel(&self) -> J {
        self.q_rel
    }
    /// Measured joint velocities (rad/s), for observers that use them.
    pub fn qdot_rel(&self) -> Option<J> {
        self.qdot_rel
    }
}

/// A numerical fault of an observer, reported as an outcome of the run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObserverFault {
    /// What went wrong.
    pub cause: String,
}

/// Observer diagnostics at the last sample.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize)]
pub struct ObserverDiagnostics {
    /// Determinant of the observability map's Jacobian at the estimate.
    pub det: f64,
    /// Observability indices in use (e.g. `[2, 2]` for observer 1's `{2,2,1,1}`, `[3, 3]` or
    /// `[4, 2]` for the step-by-step observer).
    pub indices: [u8; 2],
    /// Whether the correction term was reduced or switched off near the singularity.
    pub correction_scale: f64,
}

/// An observer of a robot's state from its joint measurements (the three-link biped's by
/// default). Register it in [`registry`] to make it available by name.
pub trait StateObserver<R: Robot = ThreeLinkBiped>: Send + Sync {
    /// A short name for reports (its registry name).
    fn name(&self) -> &'static str;
    /// Whether the observer needs the joint velocities (observer 1) or only the angles
    /// (observer 2).
    fn uses_velocities(&self) -> bool;
    /// The current estimate `x̂` (`[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]` for the three-link biped).
    fn estimate(&self) -> R::State;
    /// The estimate the observer was built with (before an impact, as the paper's).
    fn initial_estimate(&self) -> R::State;
    /// Advances the estimate over one sample period `dt` during which `torque` was held, and
    /// corrects it with the measurement `m` taken at the end of the period.
    fn update(
        &mut self,
        m: &Measurement<R::Torque>,
        torque: &R::Torque,
        dt: f64,
    ) -> Result<(), ObserverFault>;
    /// The robot sensed a foot contact `dt` after the last sample: predict the estimate to the
    /// contact and apply the impact map to it (eq. 25), starting a new step. Returns the
    /// estimate just before the impact, `x̂⁻`.
    fn impact(&mut self, torque: &R::Torque, dt: f64) -> Result<R::State, ObserverFault>;
    /// Diagnostics at the last sample.
    fn diagnostics(&self) -> ObserverDiagnostics;
    /// Restarts from the estimate `x_hat0` (just before an impact) with no memory of earlier
    /// samples, so a closed loop can be run again from any point.
    fn reset(&mut self, x_hat0: &R::State);
}

/// An estimator that can be copied: what the registry builds, so that a prepared scenario
/// ([`crate::prepared::Prepared`]) holds one, checked once, and gives every closed loop built
/// from it (one per worker thread of a sweep) its own copy, without building again. Every
/// `Clone` observer is one.
pub trait ObserverPrototype<R: Robot>: StateObserver<R> {
    /// A copy in its current state.
    fn clone_observer(&self) -> Box<dyn StateObserver<R>>;
    /// A copy in its current state, as a prototype.
    fn clone_prototype(&self) -> Box<dyn ObserverPrototype<R>>;
}

impl<R: Robot, T: StateObserver<R> + Clone + 'static> ObserverPrototype<R> for T {
    fn clone_observer(&self) -> Box<dyn StateObserver<R>> {
        Box::new(self.clone())
    }
    fn clone_prototype(&self) -> Box<dyn ObserverPrototype<R>> {
        Box::new(self.clone())
    }
}

pub mod common;
pub mod ekf;
pub mod ekf_bias;
pub mod generic;
pub mod high_gain;
pub mod lie;
pub mod observability;
pub mod rabbit;
pub mod registry;
pub mod step_by_step;
pub mod twisting;

pub use common::{Discretization, GainError};
pub use ekf::{Ekf, EkfModel, EkfObserver, EkfParams};
pub use ekf_bias::{EkfBiasObserver, EkfBiasParams};
pub use high_gain::{HighGainObserver, HighGainParams, HighGainSingularity};
pub use observability::ObservabilityMap;
pub use step_by_step::{StepByStepObserver, StepByStepParams};
pub use twisting::{AdaptiveGains, Singularity, TwistingObserver, TwistingParams};
