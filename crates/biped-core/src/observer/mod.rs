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

/// What an estimator says about its last sample, in terms that fit every estimator: what an
/// estimator does not have is `None` or neutral ([`ObserverDiagnostics::NONE`]), never a
/// number made up to fill a field.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ObserverDiagnostics {
    /// Determinant of the observability map's Jacobian at the estimate, for the observers that
    /// invert one (observers 1 and 2, the high-gain observer, RABBIT's observer 1 and
    /// high-gain): `None` for the filters, which invert none, for an estimator that does not
    /// say, and before an observer's first evaluation of its map (an observer keeps its last
    /// value through an impact).
    pub det: Option<f64>,
    /// The observer switched its observability indices at this sample (the step-by-step and
    /// the high-gain observers' `{3,3}` to `{4,2}` near the singularity of `Φ33`): the
    /// observer says so itself, and the loop records a step's first switch as
    /// [`crate::simulate::StepRecord::switched_at`].
    pub switched: bool,
    /// The factor on the correction term near the singularity (Proposition 2 turns it off,
    /// Proposition 3 scales it by `|det|/D_min`, the damped high-gain inverse reduces it); 1
    /// when it is not reduced.
    pub correction_scale: f64,
}

impl ObserverDiagnostics {
    /// Nothing to report: no determinant, no switch, the correction not reduced.
    pub const NONE: Self = Self {
        det: None,
        switched: false,
        correction_scale: 1.0,
    };

    /// The determinant as the outputs that have a column for it write it (`trajectory.csv`,
    /// Python's `Run.det`, messages): 0 where there is none, as they always have.
    pub fn det_or_zero(&self) -> f64 {
        self.det.unwrap_or(0.0)
    }
}

impl Default for ObserverDiagnostics {
    fn default() -> Self {
        Self::NONE
    }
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
    /// Diagnostics at the last sample: what the estimator has of them
    /// ([`ObserverDiagnostics::NONE`] when it has nothing to report).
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
