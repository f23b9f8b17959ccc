//! # biped-core: the science of biped-observer
//!
//! A planar three-link biped (torso and two kneeless legs, RABBIT-derived parameters) walking
//! under a finite-time decoupling controller, with its absolute orientation estimated from the
//! joint encoders by finite-time sliding-mode observers. This crate reproduces and extends
//! Lebastard, Aoustin & Plestan, *Observer-based control of a walking biped robot without
//! orientation measurement*, Robotica 24 (2006).
//!
//! The workflow, module by module:
//!
//! 1. [`robots::three_link`]: parameters ([`BipedParams`]), the swing-phase Lagrangian dynamics
//!    `D(q) q̈ + C(q, q̇) q̇ + G(q) = B Γ` (eq. 2), kinematics and energy, generic over the scalar
//!    type so dual numbers give exact derivatives.
//! 2. [`robots::three_link::impact`]: the guard and the rigid inelastic impact map with leg relabelling (eqs. 4-6,
//!    49-50), `x⁺ = Δ(x⁻)`.
//! 3. [`control`]: the decoupling controller on `v = [ψ - ψ_d, θ1 + θ2]` with the Bhat-Bernstein
//!    finite-time feedback (eqs. 8-10).
//! 4. [`observer`]: observability maps by Lie derivatives, the twisting observer (eqs. 16-27)
//!    and the step-by-step observer (eqs. 31-46); the encoder-only estimators of a real robot
//!    (high-gain, EKF); RABBIT's estimators ([`robots::rabbit`]), built on the estimator
//!    pieces of any robot ([`observer::generic`]).
//! 5. [`simulate`]: the hybrid sampled-data closed loop: an error-controlled Dormand-Prince
//!    integrator with dense output, impacts located by root finding, observer and controller
//!    at a fixed rate with zero-order hold, outcomes as values.
//! 6. [`analysis`]: Poincaré maps, fixed points and basins of attraction.
//!
//! Conventions (angles, signs, which leg is which) are in `docs/conventions.md`.
//!
//! # Re-exports
//!
//! * [`nalgebra`], the linear algebra crate of every public type (states, torques, matrices),
//!   so a user names the same version as this crate without depending on it:
//!   `use biped_core::nalgebra::Vector2;`.
//! * At the root, the names most programs start from: [`Scalar`] (the scalar type of the
//!   generic models), and the paper's biped, [`BipedModel`], [`BipedParams`] and [`State`].

pub mod ad;
pub mod analysis;
pub mod control;
pub mod json;
pub mod observer;
pub mod prepared;
pub mod robots;
pub mod scenario;
pub mod sensing;
pub mod simulate;

pub use ad::Scalar;

/// The README's Rust examples are compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
/// The linear algebra crate of every public type, re-exported so users name the same version.
pub use nalgebra;
pub use robots::three_link::{BipedModel, BipedParams, State};
