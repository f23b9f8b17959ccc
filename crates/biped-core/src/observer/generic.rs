//! What an estimator of any robot shares, written once over the swing model
//! ([`SwingDynamics`]) and the robot seam ([`Robot`]): the flow over any scalar, one RK4 step
//! of it and its exact Jacobian by dual numbers, the process noise of an unmodelled
//! generalised force, the Jacobian of any map by dual numbers, and the prediction and impact of
//! an estimate. RABBIT's estimators ([`super::rabbit`]) are built from these; the three-link
//! robot's keep their closed-form fast paths (`observer::ekf`, `observer::common`), which the
//! unit test below compares with these general forms (and `tests/rabbit_observers.rs` the
//! flow).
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

/// The process noise over `h` of a white unmodelled generalised force of spectral density
/// `sigma_tau²` on each of the `N` equations of motion, at the configuration `q`:
/// `W = σ_τ² D⁻²`, `Q = [h W, h²/2 W; h²/2 W, h³/3 W]` in the ordering `[q̇; q]` (Van Loan to
/// first order in `h J`, as the three-link EKF's, `observer::ekf`). `None` if `D` is not
/// positive definite.
pub fn process_noise<R, const N: usize, const U: usize, const S: usize>(
    r: &R,
    q: &SVector<f64, N>,
    sigma_tau: f64,
    h: f64,
) -> Option<SMatrix<f64, S, S>>
where
    R: SwingDynamics<N, U>,
{
    debug_assert_eq!(S, 2 * N, "a state is [q̇; q]");
    let dinv = r.mass_matrix(q).cholesky()?.inverse();
    let w = dinv * dinv * sigma_tau.powi(2);
    let mut out = SMatrix::<f64, S, S>::zeros();
    for (a, b, c) in [
        (0, 0, h),
        (0, N, h * h / 2.0),
        (N, 0, h * h / 2.0),
        (N, N, h * h * h / 3.0),
    ] {
        for i in 0..N {
            for j in 0..N {
                out[(a + i, b + j)] = w[(i, j)] * c;
            }
        }
    }
    Some(out)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::generalised;
    use crate::robots::three_link::trig::TrigCache;
    use crate::robots::three_link::{BipedModel, Gait, StateVector, ThreeLinkBiped};
    use nalgebra::Vector2;

    /// The general pieces on the three-link robot against its EKF's closed-form fast paths
    /// (`observer::ekf`): the same RK4 step, the same exact Jacobian, the same process noise.
    #[test]
    fn the_general_pieces_equal_the_three_link_fast_paths() {
        let model = BipedModel::paper();
        let robot = ThreeLinkBiped::new(model.clone(), Gait::default());
        let torque = Vector2::new(12.0, -7.0);
        let h = 1e-3;
        for x in [
            [-1.2, 0.9, 0.3, -2.9, -2.5, -0.45],
            [-1.4, 1.3, 0.1, -2.7, -2.4, -0.45],
            [0.5, -2.0, -0.8, -3.3, -2.2, -0.6],
        ] {
            let x = StateVector::from_column_slice(&x);
            let (xg, fg) = rk4_with_jacobian::<_, 3, 2, 6>(&robot, &x, &torque, h).unwrap();
            let mut trig = TrigCache::new();
            let (xf, ff) = crate::observer::ekf::rk4_with_jacobian(
                &model,
                &mut trig,
                &x,
                &generalised(&torque),
                h,
            )
            .unwrap();
            assert!((xg - xf).amax() < 1e-12, "step: {}", (xg - xf).amax());
            assert!(
                (fg - ff).amax() < 1e-9 * (1.0 + ff.amax()),
                "jacobian: {}",
                (fg - ff).amax()
            );
            let q = nalgebra::Vector3::new(x[3], x[4], x[5]);
            let qg = process_noise::<_, 3, 2, 6>(&robot, &q, 0.3, h).unwrap();
            let qf = crate::observer::ekf::process_noise(&model, &mut trig, 0.3, &x, h).unwrap();
            assert!(
                (qg - qf).amax() < 1e-10 * qf.amax(),
                "Q: {}",
                (qg - qf).amax()
            );
        }
    }
}
