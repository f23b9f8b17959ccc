//! RABBIT, the five-link planar biped of Chevallereau et al. (IEEE Control Systems Magazine
//! 23(5), 2003), the prototype the paper's three-link robot was derived from: a torso, two
//! thighs, two shins, point feet, four actuated joints (two hips, two knees) and, in single
//! support, one unactuated degree of freedom.
//!
//! # Conventions
//!
//! The three-link biped's, extended by the knees (`docs/conventions.md`):
//!
//! * World frame: `x` forward, `z` up, the stance foot at the origin. A link at absolute angle
//!   `a` (from the **upward** vertical, counter-clockwise positive) points along
//!   `u(a) = (-sin a, cos a)`: the torso from the hip to its top, a thigh from the hip to its
//!   knee, a shin from its knee to its foot; hanging legs are at `a ≈ ±π`.
//! * `q = [δ1, δ2, κ1, κ2, ψ]`: `δi` the hip angle (thigh `i` relative to the torso), `κi` the
//!   knee angle (shin `i` relative to thigh `i`, zero for a straight leg), `ψ` the torso's
//!   absolute angle. The links' absolute angles are `ψ`, `ψ + δi` (thighs) and `ψ + δi + κi`
//!   (shins). The four joint coordinates are what the encoders read; `ψ` is not measured.
//! * Leg 1 is the stance leg (its foot pinned), leg 2 the swing leg; the impact relabels them.
//! * State `x = [q̇; q] = [δ̇1, δ̇2, κ̇1, κ̇2, ψ̇, δ1, δ2, κ1, κ2, ψ]` (velocities first, as
//!   for the other robots); torques `Γ = [Γ_hip1, Γ_hip2, Γ_knee1, Γ_knee2]`, each turning its
//!   joint's coordinate, so `B = [I₄; 0]`.
//! * The guard is the swing foot's height: the step ends when it reaches the ground with the
//!   foot ahead of the stance foot.
//!
//! Westervelt, Grizzle & Koditschek (2003) write the same coordinates as
//! `[q31, q32, q41, q42, q1]` with their absolute angle measured from the same vertical.
//!
//! The model is [`RabbitModel`] (`D`, `C q̇`, `G`, kinematics, energies, the impact map,
//! generic over the scalar); [`Rabbit`] is the robot behind the seam. [`hzd`] holds the
//! virtual constraints of a hybrid-zero-dynamics gait (Bézier polynomials of the stance leg's
//! angle, impact invariant) and their hybrid zero dynamics; [`gait`] the periodic gait by
//! optimisation over them. The feedback that holds the constraints, the paper's finite-time
//! decoupling law on RABBIT's four outputs, is [`crate::control::rabbit::RabbitController`]
//! (issue 16 item 3); [`crate::scenario::RabbitScenario::closed_loop`] joins them in a
//! [`crate::simulate::ClosedLoop`], fed by the true state or by one of RABBIT's estimators
//! ([`estimators`], issue 16 item 4); the CLI runs `simulate`, `return-map`, `poincare` and
//! `basin` on either.
//!
//! What is RABBIT's own among its estimators and analyses lives here:
//! [`observability`] (observer 1's map on four joints and its determinant along the gait),
//! [`smo`] (the twisting observer on it), [`high_gain`] (the high-gain observer on the same
//! map), [`geometry`] (`ψ` from the joint angles in double support), [`analysis`] (its basin
//! grid and λ's torso offset), [`benchmark`] (its sensor benchmark's matrix). Its EKF is the
//! one filter of every robot ([`crate::observer::ekf::Ekf`], its `EkfModel` in
//! [`estimators`]).

pub mod analysis;
pub mod benchmark;
pub mod estimators;
pub mod gait;
pub mod geometry;
pub mod high_gain;
pub mod hzd;
mod model;
pub mod observability;
mod params;
mod robot;
pub mod smo;

pub use model::{ABSOLUTE_FROM_JOINTS, LINK_NAMES, RabbitImpact, RabbitKinematics, RabbitModel};
pub use params::RabbitParams;
pub use robot::Rabbit;

use nalgebra::SVector;

/// Names of the state components, in order, as in CSV headers and error messages.
pub const STATE_NAMES: [&str; 10] = [
    "ddelta1", "ddelta2", "dkappa1", "dkappa2", "dpsi", "delta1", "delta2", "kappa1", "kappa2",
    "psi",
];

/// RABBIT's state `x = [δ̇1, δ̇2, κ̇1, κ̇2, ψ̇, δ1, δ2, κ1, κ2, ψ]`.
pub type RabbitState<T = f64> = SVector<T, 10>;
