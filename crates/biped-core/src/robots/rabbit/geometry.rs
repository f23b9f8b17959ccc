//! RABBIT's torso angle fixed by the joint angles when both feet are on flat ground: the
//! five-link form of the three-link robot's impact geometry (`sensing::impact_geometry`,
//! issue 13 item 4a).
//!
//! # Derivation
//!
//! Every link's absolute angle is `ψ` plus a sum of joint angles
//! ([`crate::robots::rabbit::ABSOLUTE_FROM_JOINTS`]), and every point of the robot is a sum of
//! the links' unit vectors `u(a) = (-sin a, cos a)` from the stance foot. Changing `ψ` with the
//! joints held therefore turns the whole robot rigidly about the stance foot: with `r₀ = (x₀,
//! z₀)` the swing foot's position at the same joints and `ψ = 0`, `r(ψ) = R(ψ) r₀`, `R(ψ)` the
//! counter-clockwise rotation (`u(a + ψ) = R(ψ) u(a)`). Both feet are on the ground with the
//! swing foot ahead exactly when `r(ψ)` points along `+x`:
//!
//! **`ψ = -atan2(z₀, x₀)`** (modulo 2π),
//!
//! unique: the other root of `z(ψ) = 0`, `ψ + π`, puts the swing foot behind (and the hip
//! below the ground for a standing posture). With the feet together (`r₀ = 0`) the relation
//! says nothing. Unlike the kneeless robot's, the relation is not linear in the joints, and it
//! holds for any legs (no equal-legs condition): it needs flat ground, point feet, the
//! model's link lengths and a contact sensor. Its error from the encoders is
//! `|∂ψ/∂y| · |e_y|` ([`psi_gradient`]).
//!
//! On RABBIT the impact is the swing foot reaching the ground (the guard is its height), so the
//! relation holds at every simulated impact to the ground tolerance: it carries the information
//! a robot's contact switch gives, not a simulator artefact.

use crate::robots::rabbit::RabbitModel;
use nalgebra::{SVector, Vector4};

/// `ψ` with both feet on flat ground and the swing foot ahead, from the joints `[δ1, δ2, κ1,
/// κ2]` (module documentation), in `[-π, π)`; `None` with the feet together.
pub fn double_support_psi(model: &RabbitModel, joints: &Vector4<f64>) -> Option<f64> {
    let q0 = SVector::<f64, 5>::new(joints[0], joints[1], joints[2], joints[3], 0.0);
    let r0 = model.kinematics(&q0).swing_foot;
    if r0.norm() < 1e-9 {
        return None;
    }
    Some(crate::robots::wrap_angle(-r0[1].atan2(r0[0])))
}

/// `∂ψ/∂y` of [`double_support_psi`] by dual numbers through the kinematics.
pub fn psi_gradient(model: &RabbitModel, joints: &Vector4<f64>) -> Vector4<f64> {
    use num_dual::{Derivative, DualSVec64};
    type D = DualSVec64<4>;
    let q = SVector::<D, 5>::from_fn(|i, _| {
        if i < 4 {
            D::from_re(joints[i]).derivative(i)
        } else {
            D::from_re(0.0)
        }
    });
    let r0 = model.kinematics(&q).swing_foot;
    let grad = |d: &D| match &d.eps {
        Derivative(Some(g)) => Vector4::new(g[0], g[1], g[2], g[3]),
        Derivative(None) => Vector4::zeros(),
    };
    // dψ = -(x dz - z dx) / (x² + z²).
    let (x, z) = (r0[0].re, r0[1].re);
    -(grad(&r0[1]) * x - grad(&r0[0]) * z) / (x * x + z * z)
}
