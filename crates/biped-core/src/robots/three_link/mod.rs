//! The biped model: parameters, state, swing-phase dynamics, kinematics and energy.
//!
//! Conventions (see `docs/conventions.md`): `q = [δ1, δ2, ψ]`, with `δi` the relative angle
//! between the torso and leg `i` and `ψ` the absolute angle of the torso from the upward
//! vertical. Leg 1 is the stance leg (its foot pinned at the origin), leg 2 the swing leg.
//! `φi = ψ + δi` is leg `i`'s absolute angle from the upward vertical, and the paper's
//! `θi = φi + π` the same angle from the downward vertical, so the mirror gait is `θ1 + θ2 = 0`.
//! The state is ordered as the paper's `x = [q̇ᵀ, qᵀ]ᵀ = [δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]`.

pub mod analysis;
pub(crate) mod dynamics;
pub mod ekf;
pub mod estimators;
pub mod impact;
mod params;
mod robot;
pub mod trig;

pub use dynamics::{BipedModel, FlowTerms, Kinematics};
pub use impact::{Gait, ImpactResult};
pub use params::{BipedParams, ModelError};
pub use robot::{PlantCache, ThreeLinkBiped};

use nalgebra::{SVector, Vector3};
use serde::{Deserialize, Serialize};

/// Names of the state components in the paper's order, as in scenario files and CSV headers.
pub const STATE_NAMES: [&str; 6] = ["ddelta1", "ddelta2", "dpsi", "delta1", "delta2", "psi"];

/// Full state `x = [δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]` (the paper's ordering, eq. 3).
pub type StateVector<T = f64> = SVector<T, 6>;

/// A swing-phase state: configuration `q = [δ1, δ2, ψ]` (rad) and velocity `q̇` (rad/s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Configuration `[δ1, δ2, ψ]` (rad).
    pub q: Vector3<f64>,
    /// Velocities `[δ̇1, δ̇2, ψ̇]` (rad/s).
    pub qdot: Vector3<f64>,
}

impl State {
    /// Builds a state from the paper's ordering `[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]`.
    pub fn from_paper(x: [f64; 6]) -> Self {
        Self {
            qdot: Vector3::new(x[0], x[1], x[2]),
            q: Vector3::new(x[3], x[4], x[5]),
        }
    }

    /// Builds a state from a state vector in the paper's ordering.
    pub fn from_vector(x: &StateVector) -> Self {
        Self {
            qdot: Vector3::new(x[0], x[1], x[2]),
            q: Vector3::new(x[3], x[4], x[5]),
        }
    }

    /// The state vector `[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]`.
    pub fn to_vector(&self) -> StateVector {
        StateVector::new(
            self.qdot[0],
            self.qdot[1],
            self.qdot[2],
            self.q[0],
            self.q[1],
            self.q[2],
        )
    }

    /// The paper's ordering as an array.
    pub fn to_paper(&self) -> [f64; 6] {
        let x = self.to_vector();
        [x[0], x[1], x[2], x[3], x[4], x[5]]
    }

    /// Absolute angle of the stance leg from the downward vertical, `θ1 = δ1 + ψ + π` (rad).
    pub fn theta1(&self) -> f64 {
        self.q[0] + self.q[2] + std::f64::consts::PI
    }

    /// Absolute angle of the swing leg from the downward vertical, `θ2 = δ2 + ψ + π` (rad).
    pub fn theta2(&self) -> f64 {
        self.q[1] + self.q[2] + std::f64::consts::PI
    }

    /// `θ̇1 = δ̇1 + ψ̇` (rad/s), the stance leg's absolute angular velocity (the abscissa of the
    /// paper's Fig. 7).
    pub fn theta1_dot(&self) -> f64 {
        self.qdot[0] + self.qdot[2]
    }

    /// Checks that every component is finite. Any angle is accepted: the model is 2π-periodic
    /// in every angle (δ = ±π is a leg in line with the torso, not the edge of a domain).
    pub fn validate(&self, what: &str) -> Result<(), ModelError> {
        for (i, v) in self.to_paper().iter().enumerate() {
            if !v.is_finite() {
                return Err(ModelError::InvalidState {
                    what: what.to_string(),
                    field: STATE_NAMES[i],
                    value: *v,
                    reason: "must be finite".into(),
                });
            }
        }
        Ok(())
    }
}
