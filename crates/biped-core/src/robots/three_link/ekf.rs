//! The three-link biped's fast path behind the one EKF ([`crate::observer::ekf::Ekf`]): its
//! [`EkfModel`] implementation, in closed form where the general default is dual numbers
//! through the whole step.
//!
//! * **The RK4 step's Jacobian** by the chain rule through the stages: with
//!   `J_i = ∂(f + g Γ)/∂x` at stage `i` ([`BipedModel::flow_jacobian_cached`]: dual numbers over
//!   the three velocities for the quadratic forms of `C q̇`, the angle derivatives in closed
//!   form, `D⁻¹` by the adjugate), `K1 = J1`, `K2 = J2 (I + h/2 K1)`, `K3 = J3 (I + h/2 K2)`,
//!   `K4 = J4 (I + h K3)`, `F = I + h/6 (K1 + 2 K2 + 2 K3 + K4)`, and each `J_i K` formed as a
//!   3×6 by 6×6 product (the lower half of `J_i` is `[I, 0]`).
//! * **The process noise** `Q = [h W, h²/2 W; h²/2 W, h³/3 W]`, `W = σ_τ² D⁻²`, with `D⁻¹` by
//!   the adjugate of the 3×3 `D` and the estimate's `sin_cos` from the filter's [`TrigCache`]
//!   (the general default solves `D` by Cholesky).
//! * **The impact map's Jacobian**: dual numbers through [`BipedModel::impact`], as the
//!   default, but the post-impact state from the `f64` map (a dual number divides by
//!   multiplying with the reciprocal, so the default's value differs in the last bits).
//! * **The encoder update**: the two angles and, when measured, the two rates in one Joseph
//!   update of four measurements (the default makes two sequential updates, the same estimate in
//!   exact arithmetic: `R` is diagonal).
//!
//! `tests/ekf.rs` (`the_three_link_fast_path_equals_the_general_ekf_model`) checks every piece
//! against the general default on this robot to 1e-12, relative. The bias-estimating EKF
//! ([`crate::observer::ekf_bias`]) reuses these functions on its augmented state.

use super::trig::TrigCache;
use super::{BipedModel, StateVector, ThreeLinkBiped};
use crate::Scalar;
use crate::ad::spd3_inverse;
use crate::observer::ekf::{EkfModel, Matrix6, MeasurementNoise, fault, joseph_update};
use crate::observer::{Measurement, ObserverFault};
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};

/// `J M` for a Jacobian of the flow `J = [[A, B], [I, 0]]` (its lower half is `∂q̇/∂x`):
/// the upper half is a 3×6 by 6×6 product, the lower half the upper rows of `M`.
#[inline]
fn flow_jacobian_times(j: &Matrix6, m: &Matrix6) -> Matrix6 {
    let top = j.fixed_rows::<3>(0) * m;
    let mut out = Matrix6::zeros();
    out.fixed_rows_mut::<3>(0).copy_from(&top);
    out.fixed_rows_mut::<3>(3).copy_from(&m.fixed_rows::<3>(0));
    out
}

/// One RK4 step of the flow under the generalised torque `tau` and the exact Jacobian of
/// the step, `(φ_h(x), ∂φ_h/∂x)`, by the chain rule through the stages (module documentation).
pub(crate) fn rk4_with_jacobian(
    model: &BipedModel,
    trig: &mut TrigCache,
    x: &StateVector,
    tau: &Vector3<f64>,
    h: f64,
) -> Option<(StateVector, Matrix6)> {
    let (k1, j1) = model.flow_jacobian_cached(x, tau, trig)?;
    let (k2, j2) = model.flow_jacobian_cached(&(x + k1 * (h / 2.0)), tau, trig)?;
    let (k3, j3) = model.flow_jacobian_cached(&(x + k2 * (h / 2.0)), tau, trig)?;
    let (k4, j4) = model.flow_jacobian_cached(&(x + k3 * h), tau, trig)?;
    // K_i = ∂k_i/∂x by the chain rule through the stage points.
    let kk1 = j1;
    let kk2 = j2 + flow_jacobian_times(&j2, &kk1) * (h / 2.0);
    let kk3 = j3 + flow_jacobian_times(&j3, &kk2) * (h / 2.0);
    let kk4 = j4 + flow_jacobian_times(&j4, &kk3) * h;
    let x_next = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    let f = Matrix6::identity() + (kk1 + kk2 * 2.0 + kk3 * 2.0 + kk4) * (h / 6.0);
    Some((x_next, f))
}

/// The process noise over `h` at the estimate `x` for the force noise density `sigma_tau`
/// (`observer::ekf`'s module documentation), `D⁻¹` by the adjugate.
pub(crate) fn process_noise(
    model: &BipedModel,
    trig: &mut TrigCache,
    sigma_tau: f64,
    x: &StateVector,
    h: f64,
) -> Option<Matrix6> {
    let t = trig.get(&[x[3], x[4], x[5]]);
    let [s1, s2, _] = t.s;
    let [c1, c2, _] = t.c;
    let d = model.mass_matrix_trig(c1 * c2 + s1 * s2, c1);
    let dinv: Matrix3<f64> = spd3_inverse(&d)?;
    let w = dinv * dinv * sigma_tau.powi(2);
    let mut q = Matrix6::zeros();
    q.fixed_view_mut::<3, 3>(0, 0).copy_from(&(w * h));
    q.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(w * (h * h / 2.0)));
    q.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(w * (h * h / 2.0)));
    q.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(w * (h * h * h / 3.0)));
    Some(q)
}

/// The swing foot's height at the angles of `x` and its gradient with respect to them, by
/// dual numbers through the kinematics: `(z_foot(q), ∂z_foot/∂q)`.
pub(crate) fn foot_height_gradient(model: &BipedModel, x: &StateVector) -> (f64, Vector3<f64>) {
    use num_dual::{Derivative, DualSVec64};
    let q: Vector3<DualSVec64<3>> =
        Vector3::from_fn(|i, _| DualSVec64::<3>::from_re(x[3 + i]).derivative(i));
    let z = model.kinematics(&q).swing_foot[1];
    let mut g = Vector3::zeros();
    if let Derivative(Some(d)) = &z.eps {
        for i in 0..3 {
            g[i] = d[i];
        }
    }
    (z.re, g)
}

/// The impact map at `x_minus` (at `f64`) and its exact Jacobian (dual numbers in the six
/// directions).
pub(crate) fn impact_with_jacobian(
    model: &BipedModel,
    x_minus: &StateVector,
) -> Option<(StateVector, Matrix6)> {
    use num_dual::{Derivative, DualSVec64};
    let x_plus = model.impact(x_minus)?.x_plus;
    let xd: SVector<DualSVec64<6>, 6> =
        SVector::from_fn(|i, _| DualSVec64::<6>::from_re(x_minus[i]).derivative(i));
    let xd_plus = model.impact(&xd)?.x_plus;
    let mut jd = Matrix6::zeros();
    for i in 0..6 {
        if let Derivative(Some(g)) = &xd_plus[i].eps {
            for j in 0..6 {
                jd[(i, j)] = g[j];
            }
        }
    }
    Some((x_plus, jd))
}

/// The update with one sample of the encoders (any state size `N`, the state's first six
/// entries `[q̇; q]`): the joint angles, and the joint velocities when the measurement carries
/// them, in one Joseph update, with the variances of `noise`.
#[inline]
pub(crate) fn encoder_update<const N: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    m: &Measurement,
    noise: &MeasurementNoise,
) -> Result<(), ObserverFault> {
    let (ra, rv) = (noise.angle, noise.velocity);
    let res = match m.qdot_rel {
        Some(v) => joseph_update(
            x,
            p,
            [3, 4, 0, 1],
            [m.q_rel[0], m.q_rel[1], v[0], v[1]],
            [ra, ra, rv, rv],
            [true, true, false, false],
        ),
        None => joseph_update(
            x,
            p,
            [3, 4],
            [m.q_rel[0], m.q_rel[1]],
            [ra, ra],
            [true, true],
        ),
    };
    res.map_err(|()| {
        fault(
            "innovation covariance H P Hᵀ + R not positive definite",
            &x.fixed_rows::<6>(0).into_owned(),
        )
    })
}

/// The three-link biped's closed forms (module documentation); its memory is the `sin_cos`
/// cache of the estimate's angles, kept across samples.
impl EkfModel<3, 2, 6> for ThreeLinkBiped {
    type EkfCache = TrigCache;

    fn impact_map<T: Scalar>(&self, x_minus: &SVector<T, 6>) -> Option<SVector<T, 6>> {
        self.model().impact(x_minus).map(|r| r.x_plus)
    }

    fn swing_foot_height<T: Scalar>(&self, q: &Vector3<T>) -> T {
        self.model().kinematics(q).swing_foot[1]
    }

    #[inline]
    fn step_with_jacobian(
        &self,
        cache: &mut TrigCache,
        x: &StateVector,
        torque: &Vector2<f64>,
        h: f64,
    ) -> Option<(StateVector, Matrix6)> {
        let tau = crate::control::generalised(torque);
        rk4_with_jacobian(self.model(), cache, x, &tau, h)
    }

    #[inline]
    fn process_noise(
        &self,
        cache: &mut TrigCache,
        x: &StateVector,
        sigma_tau: f64,
        h: f64,
    ) -> Option<Matrix6> {
        process_noise(self.model(), cache, sigma_tau, x, h)
    }

    fn impact_with_jacobian(&self, x_minus: &StateVector) -> Option<(StateVector, Matrix6)> {
        impact_with_jacobian(self.model(), x_minus)
    }

    fn swing_foot_height_gradient(&self, x: &StateVector) -> Option<(f64, StateVector)> {
        let (z, g) = foot_height_gradient(self.model(), x);
        let mut h = StateVector::zeros();
        h.fixed_rows_mut::<3>(3).copy_from(&g);
        Some((z, h))
    }

    #[inline]
    fn encoder_update(
        &self,
        x: &mut StateVector,
        p: &mut Matrix6,
        m: &Measurement,
        noise: &MeasurementNoise,
    ) -> Result<(), ObserverFault> {
        encoder_update(x, p, m, noise)
    }
}
