//! What an estimator of any robot shares, written once over the swing model
//! ([`SwingDynamics`]) and the robot seam ([`Robot`]): the flow over any scalar, one RK4 step
//! of it and its exact Jacobian by dual numbers, the Jacobian of any map by dual numbers, and
//! the prediction and impact of an estimate. RABBIT's estimators ([`crate::robots::rabbit::estimators`]) and the
//! EKF's default methods ([`super::ekf::general`]) are built from these; the three-link
//! robot's estimators keep their closed-form fast paths (`robots/three_link/ekf.rs`,
//! `observer::common`), which `tests/ekf.rs` compares with these general forms (and
//! `tests/rabbit_observers.rs` the flow).
//!
//! A state is `x = [q̇; q]` of size `S = 2N` (`N` the configuration size). Stable Rust cannot
//! write `2N` as a const expression, so `S` is a const parameter of its own and each function
//! checks `S == 2N` (a programming error otherwise: it panics in debug builds, as a
//! `debug_assert`).

use super::ObserverFault;
use crate::Scalar;
use crate::ad::solve_vec;
use crate::robots::{Friction, OdeState, Robot, SwingDynamics};
use nalgebra::{SMatrix, SVector};
use num_dual::{Derivative, DualSVec64};

/// `ẋ = [q̈; q̇]` with `q̈ = D⁻¹ (B Γ - C q̇ - G)` (the swing model, eq. 3 of the paper for any
/// robot), over any scalar, for the held torques `torque`. `None` if `D` is singular.
pub fn swing_flow<R, T, const N: usize, const U: usize, const S: usize>(
    r: &R,
    x: &SVector<T, S>,
    torque: &SVector<f64, U>,
) -> Option<SVector<T, S>>
where
    R: SwingDynamics<N, U>,
    T: Scalar,
{
    debug_assert_eq!(S, 2 * N, "a state is [q̇; q]");
    let q = SVector::<T, N>::from_fn(|i, _| x[N + i]);
    let qd = SVector::<T, N>::from_fn(|i, _| x[i]);
    let tau = r.input_matrix() * torque;
    let bias = r.coriolis_vector(&q, &qd) + r.gravity(&q);
    let rhs = SVector::<T, N>::from_fn(|i, _| T::c(tau[i]) - bias[i]);
    let qdd = solve_vec(&r.mass_matrix(&q), &rhs)?;
    Some(SVector::from_fn(
        |i, _| if i < N { qdd[i] } else { qd[i - N] },
    ))
}

/// One classical RK4 step of [`swing_flow`] over `h`, over any scalar.
pub fn rk4_step<R, T, const N: usize, const U: usize, const S: usize>(
    r: &R,
    x: &SVector<T, S>,
    torque: &SVector<f64, U>,
    h: f64,
) -> Option<SVector<T, S>>
where
    R: SwingDynamics<N, U>,
    T: Scalar,
{
    let at = |x: &SVector<T, S>, k: &SVector<T, S>, c: f64| {
        SVector::<T, S>::from_fn(|i, _| x[i] + k[i] * T::c(c))
    };
    let k1 = swing_flow::<R, T, N, U, S>(r, x, torque)?;
    let k2 = swing_flow::<R, T, N, U, S>(r, &at(x, &k1, h / 2.0), torque)?;
    let k3 = swing_flow::<R, T, N, U, S>(r, &at(x, &k2, h / 2.0), torque)?;
    let k4 = swing_flow::<R, T, N, U, S>(r, &at(x, &k3, h), torque)?;
    Some(SVector::from_fn(|i, _| {
        x[i] + (k1[i] + k2[i] * T::c(2.0) + k3[i] * T::c(2.0) + k4[i]) * T::c(h / 6.0)
    }))
}

/// The value and the exact Jacobian of a map `g: ℝ^S → ℝ^S` at `x`, by one evaluation on
/// dual numbers with one direction per component (`DualSVec64<S>`). `None` where `g` is.
pub fn dual_jacobian<const S: usize>(
    x: &SVector<f64, S>,
    g: impl Fn(&SVector<DualSVec64<S>, S>) -> Option<SVector<DualSVec64<S>, S>>,
) -> Option<(SVector<f64, S>, SMatrix<f64, S, S>)> {
    let xd =
        SVector::<DualSVec64<S>, S>::from_fn(|i, _| DualSVec64::<S>::from_re(x[i]).derivative(i));
    let y = g(&xd)?;
    let mut jac = SMatrix::<f64, S, S>::zeros();
    for i in 0..S {
        if let Derivative(Some(d)) = &y[i].eps {
            for j in 0..S {
                jac[(i, j)] = d[j];
            }
        }
    }
    let value = SVector::<f64, S>::from_fn(|i, _| y[i].re);
    value
        .iter()
        .chain(jac.iter())
        .all(|v| v.is_finite())
        .then_some((value, jac))
}

/// `(φ_h(x), ∂φ_h/∂x)`: the RK4 step of the flow ([`rk4_step`]) and its exact Jacobian, the
/// dual numbers pushed through the four stages (the EKF's propagation, `observer::ekf` module
/// documentation, for any robot).
pub fn rk4_with_jacobian<R, const N: usize, const U: usize, const S: usize>(
    r: &R,
    x: &SVector<f64, S>,
    torque: &SVector<f64, U>,
    h: f64,
) -> Option<(SVector<f64, S>, SMatrix<f64, S, S>)>
where
    R: SwingDynamics<N, U>,
{
    dual_jacobian(x, |xd| rk4_step::<R, _, N, U, S>(r, xd, torque, h))
}

/// `(f(x), ∂f/∂x)`: the flow [`swing_flow`] and its exact Jacobian (the observability map's
/// acceleration rows).
pub fn flow_with_jacobian<R, const N: usize, const U: usize, const S: usize>(
    r: &R,
    x: &SVector<f64, S>,
    torque: &SVector<f64, U>,
) -> Option<(SVector<f64, S>, SMatrix<f64, S, S>)>
where
    R: SwingDynamics<N, U>,
{
    dual_jacobian(x, |xd| swing_flow::<R, _, N, U, S>(r, xd, torque))
}

/// One RK4 step of the robot's own flow (no friction: the estimators' nominal model) under the
/// held `torque`, at `f64`: the prediction of an estimator that needs no Jacobian.
pub fn predict<R: Robot>(robot: &R, x: &R::State, torque: &R::Torque, dt: f64) -> R::State {
    if dt == 0.0 {
        return *x;
    }
    let mut cache = R::Cache::default();
    let mut f = |x: &R::State| robot.flow(x, torque, Friction::NONE, &mut cache);
    let k1 = f(x);
    let k2 = f(&(*x + k1 * (dt / 2.0)));
    let k3 = f(&(*x + k2 * (dt / 2.0)));
    let k4 = f(&(*x + k3 * dt));
    *x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

/// Eq. (25) for any robot: the estimate predicted over the `dt` since the last sample to the
/// sensed contact, then through the robot's impact map. Returns `(x̂⁻, x̂⁺)`.
pub fn impact_estimate<R: Robot>(
    robot: &R,
    x_hat: &R::State,
    torque: &R::Torque,
    dt: f64,
) -> Result<(R::State, R::State), ObserverFault> {
    let pred = predict(robot, x_hat, torque, dt);
    let r = robot.impact(&pred).ok_or_else(|| ObserverFault {
        cause: "impact map singular at the estimate".into(),
    })?;
    Ok((pred, r.x_plus))
}

/// A fault naming what went wrong and the estimate, for any state.
pub(crate) fn fault_at<S: OdeState>(what: &str, x: &S) -> ObserverFault {
    ObserverFault {
        cause: format!("{what} (x̂ = {:?})", x.as_slice()),
    }
}
