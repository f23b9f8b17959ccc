//! Hybrid-zero-dynamics virtual constraints for RABBIT (issue 16 item 2, first part; Westervelt,
//! Grizzle & Koditschek, "Hybrid zero dynamics of planar biped walkers", IEEE TAC 48(1), 2003,
//! sections IV-V): the four actuated joints as Bézier polynomials of a monotone phase variable,
//! `y = h(q) = H0 q - h_d(s(q))`, and the construction of the coefficients that make the zero
//! dynamics manifold `Z = {y = 0, ẏ = 0}` invariant under the impact map.
//!
//! # The phase variable
//!
//! `θ(q)` is the absolute angle of the virtual stance leg, the line from the stance foot to the
//! hip (from the upward vertical, counter-clockwise; [`Robot::stance_leg_rate`](crate::robots::Robot::stance_leg_rate) is `θ̇`).
//! WGK 2003 use the linear approximation `-q1 - q31 - q41/2` of the same angle. The exact angle is
//! 2π-periodic in every coordinate, so no angle needs a chart, and `ψ` enters it with slope 1
//! (rotating the whole robot about the stance foot rotates the line), so `q` is recovered from
//! the joints and `θ` in closed form. It decreases through a forward step, from `θ⁺` after an
//! impact to `θ⁻` before the next, and `s = (θ - θ⁺) / (θ⁻ - θ⁺)` runs from 0 to 1.
//!
//! # Impact invariance (WGK 2003, Theorem 4 and eq. (79) ff.)
//!
//! With `h_d(s) = Σ_k α_k b_k(s)` of degree `M`, `h_d(1) = α_M`, `h_d'(1) = M (α_M - α_{M-1})`,
//! `h_d(0) = α_0`, `h_d'(0) = M (α_1 - α_0)`. `α_M` fixes the joints at impact; the swing foot on
//! the ground ahead then fixes `ψ`, hence `q⁻` and `θ⁻`. The relabelled `q⁺ = R q⁻` must be on
//! `Z` at `s = 0`, so `α_0 = H0 q⁺` and `θ⁺ = θ(q⁺)`. On `Z` the velocity is proportional to `θ̇`,
//! and the impact map is linear in the velocity, so `q̇⁺ = Δ_q̇(q⁻) q̇⁻` is proportional to `θ̇⁻`.
//! `ẏ⁺ = 0` then requires `α_1 = α_0 + (θ⁻ - θ⁺) / M · H0 q̇⁺ / θ̇⁺` for every `θ̇⁻`. Given
//! `α_2, ..., α_M` ([`impact_invariant`]), `α_0` and `α_1` follow, and every solution of the
//! closed loop that is on `Z` before an impact is on `Z` after it.

use super::{RabbitModel, RabbitState};
use crate::ad::Scalar;
use crate::robots::wrap_angle_scalar;
use nalgebra::SVector;
use thiserror::Error;

/// Why virtual constraints cannot be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum HzdError {
    /// Impact invariance fixes `α_0` and `α_1` and needs `α_{M-1}` free: degree at least 3.
    #[error(
        "Bézier degree {degree}: impact-invariant virtual constraints need degree >= 3 (alpha_0 and alpha_1 are fixed by the impact, alpha_(M-1) and alpha_M are free)"
    )]
    DegreeTooLow {
        /// The degree asked for.
        degree: usize,
    },
    /// A coefficient is not finite.
    #[error("Bézier coefficient alpha_{index}[{joint}] = {value}: must be finite")]
    NonFinite {
        /// Which coefficient.
        index: usize,
        /// Which joint (0..4: hip 1, hip 2, knee 1, knee 2).
        joint: usize,
        /// Its value.
        value: f64,
    },
    /// The posture at impact cannot touch the ground with the foot ahead (a foot at the stance
    /// foot, or a hip at or below the ground once the swing foot is down).
    #[error(
        "the joint angles at impact alpha_M = {alpha_m:?} give no double-support posture with the swing foot ahead: {reason}"
    )]
    NoTouchdown {
        /// `α_M`.
        alpha_m: [f64; 4],
        /// What fails, with the number.
        reason: String,
    },
    /// The impact map is singular at the pre-impact posture.
    #[error("the impact map is singular at the pre-impact posture")]
    SingularImpact,
    /// The phase variable would not increase through the step, or not after the impact.
    #[error("the phase variable is not monotone: {reason}")]
    NotMonotone {
        /// What fails, with the numbers.
        reason: String,
    },
}

/// A Bézier curve in `R^D` of degree `M = coefficients.len() - 1` on `s ∈ [0, 1]`:
/// `b(s) = Σ_k α_k C(M, k) s^k (1 - s)^(M - k)` (WGK 2003, eq. (64)).
#[derive(Clone, Debug, PartialEq)]
pub struct Bezier<const D: usize> {
    coefficients: Vec<SVector<f64, D>>,
}

impl<const D: usize> Bezier<D> {
    /// The curve with coefficients `α_0, ..., α_M` (at least one).
    pub fn new(coefficients: Vec<SVector<f64, D>>) -> Self {
        assert!(
            !coefficients.is_empty(),
            "a Bézier curve needs a coefficient"
        );
        Self { coefficients }
    }

    /// The coefficients `α_0, ..., α_M`.
    pub fn coefficients(&self) -> &[SVector<f64, D>] {
        &self.coefficients
    }

    /// The degree `M`.
    pub fn degree(&self) -> usize {
        self.coefficients.len() - 1
    }

    /// `b(s)` by de Casteljau's algorithm (stable, exact at the ends), over any scalar. Up to
    /// degree 15 the work array is on the stack: the feedback evaluates the constraints twice
    /// a sample, and the loop allocates nothing per sample (`tests/alloc.rs`).
    pub fn eval<T: Scalar>(&self, s: T) -> SVector<T, D> {
        const STACK: usize = 16;
        let n = self.coefficients.len();
        if n <= STACK {
            let mut b = [SVector::<T, D>::from_element(T::zero()); STACK];
            for (bi, a) in b.iter_mut().zip(&self.coefficients) {
                *bi = a.map(T::c);
            }
            Self::de_casteljau(&mut b[..n], s)
        } else {
            let mut b: Vec<SVector<T, D>> = self.coefficients.iter().map(|a| a.map(T::c)).collect();
            Self::de_casteljau(&mut b, s)
        }
    }

    /// De Casteljau's recursion on the control points `b`, in place; returns `b(s)`.
    fn de_casteljau<T: Scalar>(b: &mut [SVector<T, D>], s: T) -> SVector<T, D> {
        let one_minus = T::one() - s;
        for level in (1..b.len()).rev() {
            for i in 0..level {
                b[i] = b[i] * one_minus + b[i + 1] * s;
            }
        }
        b[0]
    }

    /// The derivative `b'(s)`, a curve of degree `M - 1` with coefficients `M (α_{k+1} - α_k)`
    /// (the zero curve for a constant).
    pub fn derivative(&self) -> Bezier<D> {
        let m = self.degree();
        if m == 0 {
            return Bezier::new(vec![SVector::zeros()]);
        }
        Bezier::new(
            self.coefficients
                .windows(2)
                .map(|w| (w[1] - w[0]) * m as f64)
                .collect(),
        )
    }
}

/// The absolute angle `θ(q)` of the virtual stance leg (the stance foot to the hip) from the
/// upward vertical, counter-clockwise: `atan2(-x_h, z_h)`.
pub fn stance_leg_angle<T: Scalar>(model: &RabbitModel, q: &SVector<T, 5>) -> T {
    let h = model.kinematics(q).hip;
    (-h[0]).atan2(h[1])
}

/// `∂θ/∂q` (the row of [`stance_leg_angle`]'s gradient): `(x_h ∂z_h - z_h ∂x_h) / |p_h|²`; its
/// last entry, on `ψ`, is 1.
pub fn stance_leg_angle_gradient(model: &RabbitModel, q: &SVector<f64, 5>) -> SVector<f64, 5> {
    let h = model.kinematics(q).hip;
    let j = model.hip_jacobian(q);
    let n = h.norm_squared();
    SVector::from_fn(|i, _| (h[0] * j[(1, i)] - h[1] * j[(0, i)]) / n)
}

/// RABBIT's virtual constraints: the joints `H0 q = [δ1, δ2, κ1, κ2]` follow `h_d(s)` of the phase
/// `s = (θ(q) - θ⁺) / (θ⁻ - θ⁺)` (module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct VirtualConstraints {
    model: RabbitModel,
    curve: Bezier<4>,
    /// `θ⁺`, the stance leg's angle at the start of the step (rad).
    theta_plus: f64,
    /// `θ⁻`, the stance leg's angle at the end of the step (rad).
    theta_minus: f64,
}

impl VirtualConstraints {
    /// The curve `h_d`.
    pub fn curve(&self) -> &Bezier<4> {
        &self.curve
    }

    /// `θ⁺` (rad).
    pub fn theta_plus(&self) -> f64 {
        self.theta_plus
    }

    /// `θ⁻` (rad).
    pub fn theta_minus(&self) -> f64 {
        self.theta_minus
    }

    /// The model the constraints were built on.
    pub fn model(&self) -> &RabbitModel {
        &self.model
    }

    /// `θ⁻ - θ⁺` taken modulo 2π into `[-π, π)` (negative for a forward step).
    fn span(&self) -> f64 {
        crate::robots::wrap_angle(self.theta_minus - self.theta_plus)
    }

    /// The phase `s(q) = wrap(θ(q) - θ⁺) / (θ⁻ - θ⁺)`, over any scalar.
    pub fn phase<T: Scalar>(&self, q: &SVector<T, 5>) -> T {
        wrap_angle_scalar(stance_leg_angle(&self.model, q) - T::c(self.theta_plus))
            * T::c(1.0 / self.span())
    }

    /// The outputs `y = H0 q - h_d(s(q))`, each taken modulo 2π (WGK 2003, eq. (62)), over any
    /// scalar.
    pub fn output<T: Scalar>(&self, q: &SVector<T, 5>) -> SVector<T, 4> {
        let hd = self.curve.eval(self.phase(q));
        SVector::from_fn(|i, _| wrap_angle_scalar(q[i] - hd[i]))
    }

    /// `ẏ = H0 q̇ - h_d'(s) ṡ` with `ṡ = θ̇ / (θ⁻ - θ⁺)` at `f64`.
    pub fn output_rate(&self, q: &SVector<f64, 5>, qd: &SVector<f64, 5>) -> SVector<f64, 4> {
        let s = self.phase(q);
        let sdot = stance_leg_angle_gradient(&self.model, q).dot(qd) / self.span();
        let d = self.curve.derivative().eval(s);
        SVector::from_fn(|i, _| qd[i] - d[i] * sdot)
    }

    /// The configuration on the constraints at phase `s`: the joints `h_d(s)` and the `ψ` that
    /// puts the stance leg at `θ⁺ + s (θ⁻ - θ⁺)`.
    pub fn configuration_at(&self, s: f64) -> SVector<f64, 5> {
        let hd = self.curve.eval(s);
        configuration_with(&self.model, &hd, self.theta_plus + s * self.span())
    }

    /// The state on the zero dynamics manifold `Z` at phase `s` with stance-leg rate `θ̇`: the
    /// configuration of [`Self::configuration_at`], the joint rates `h_d'(s) θ̇ / (θ⁻ - θ⁺)` and
    /// the `ψ̇` that gives `θ̇`.
    pub fn state_on_zero_dynamics(&self, s: f64, theta_dot: f64) -> RabbitState {
        let q = self.configuration_at(s);
        let d = self.curve.derivative().eval(s);
        velocity_on_zero_dynamics(&self.model, &q, &d, theta_dot / self.span(), theta_dot)
    }
}

/// `q` with joints `joints` and `ψ` such that the stance leg's angle is `theta`: `θ(q) = ψ + θ(q
/// with ψ = 0)`, exactly.
fn configuration_with(
    model: &RabbitModel,
    joints: &SVector<f64, 4>,
    theta: f64,
) -> SVector<f64, 5> {
    let mut q = SVector::<f64, 5>::from_fn(|i, _| if i < 4 { joints[i] } else { 0.0 });
    q[4] = theta - stance_leg_angle(model, &q);
    q
}

/// The state at `q` with joint rates `d sdot` and the `ψ̇` that makes `θ̇ = theta_dot`.
fn velocity_on_zero_dynamics(
    model: &RabbitModel,
    q: &SVector<f64, 5>,
    d: &SVector<f64, 4>,
    sdot: f64,
    theta_dot: f64,
) -> RabbitState {
    let grad = stance_leg_angle_gradient(model, q);
    let mut x = RabbitState::zeros();
    let mut joint_part = 0.0;
    for i in 0..4 {
        x[i] = d[i] * sdot;
        joint_part += grad[i] * x[i];
    }
    x[4] = (theta_dot - joint_part) / grad[4];
    for i in 0..5 {
        x[5 + i] = q[i];
    }
    x
}

/// The double-support posture with joints `alpha_m`: `ψ` turns the rigid robot about its stance
/// foot until the swing foot is on the ground ahead of it.
pub fn touchdown_configuration(
    model: &RabbitModel,
    alpha_m: &SVector<f64, 4>,
) -> Result<SVector<f64, 5>, HzdError> {
    let fail = |reason: String| HzdError::NoTouchdown {
        alpha_m: [alpha_m[0], alpha_m[1], alpha_m[2], alpha_m[3]],
        reason,
    };
    let mut q = SVector::<f64, 5>::from_fn(|i, _| if i < 4 { alpha_m[i] } else { 0.0 });
    let foot = model.kinematics(&q).swing_foot;
    if foot.norm() < 1e-9 {
        return Err(fail("the swing foot is at the stance foot".into()));
    }
    // The foot's direction from the stance foot, as an angle from the upward vertical; on the
    // ground ahead it is -π/2 (along +x).
    let beta = (-foot[0]).atan2(foot[1]);
    q[4] = crate::robots::wrap_angle(-std::f64::consts::FRAC_PI_2 - beta);
    let hip = model.kinematics(&q).hip;
    if hip[1] <= 0.0 {
        return Err(fail(format!(
            "the hip would be {:.3} m above the ground",
            hip[1]
        )));
    }
    Ok(q)
}

/// Impact-invariant virtual constraints from the free coefficients `α_2, ..., α_M`
/// (`free[k] = α_{k+2}`, degree `M = free.len() + 1 >= 3`): `α_0`, `α_1`, `θ⁺` and `θ⁻` follow
/// from the impact map (module documentation). Also returns the pre-impact state on `Z` for
/// `θ̇⁻ = -1 rad/s` and its impact, to judge feasibility (the impulse's normal component, the
/// friction ratio and the lift-off scale with `θ̇⁻`, their signs and ratio do not).
pub fn impact_invariant(
    model: &RabbitModel,
    free: &[SVector<f64, 4>],
) -> Result<(VirtualConstraints, super::RabbitImpact), HzdError> {
    let degree = free.len() + 1;
    if degree < 3 {
        return Err(HzdError::DegreeTooLow { degree });
    }
    for (k, a) in free.iter().enumerate() {
        for j in 0..4 {
            if !a[j].is_finite() {
                return Err(HzdError::NonFinite {
                    index: k + 2,
                    joint: j,
                    value: a[j],
                });
            }
        }
    }
    let alpha_m = free[free.len() - 1];
    let alpha_m1 = free[free.len() - 2];
    let q_minus = touchdown_configuration(model, &alpha_m)?;
    let theta_minus = stance_leg_angle(model, &q_minus);
    // The relabelled posture is the next step's start.
    let mut x = RabbitState::zeros();
    for i in 0..5 {
        x[5 + i] = q_minus[i];
    }
    let q_plus = SVector::<f64, 5>::from_fn(|i, _| RabbitModel::relabel(&x)[5 + i]);
    let alpha_0 = SVector::<f64, 4>::from_fn(|i, _| q_plus[i]);
    let theta_plus = stance_leg_angle(model, &q_plus);
    let span = crate::robots::wrap_angle(theta_minus - theta_plus);
    if span >= 0.0 {
        return Err(HzdError::NotMonotone {
            reason: format!(
                "the stance leg would turn from theta+ = {theta_plus:.4} to theta- = {theta_minus:.4} rad, not forward (clockwise)"
            ),
        });
    }
    // The pre-impact velocity on Z for θ̇⁻ = -1, then through the impact.
    let m = degree as f64;
    let d_end = (alpha_m - alpha_m1) * m;
    let theta_dot = -1.0;
    let x_minus = velocity_on_zero_dynamics(model, &q_minus, &d_end, theta_dot / span, theta_dot);
    let imp = model.impact(&x_minus).ok_or(HzdError::SingularImpact)?;
    let qd_plus = SVector::<f64, 5>::from_fn(|i, _| imp.x_plus[i]);
    let theta_dot_plus = stance_leg_angle_gradient(model, &q_plus).dot(&qd_plus);
    if theta_dot_plus >= 0.0 {
        return Err(HzdError::NotMonotone {
            reason: format!(
                "after the impact the stance leg turns at {theta_dot_plus:.4} rad/s for theta-dot- = -1 rad/s: backwards"
            ),
        });
    }
    let alpha_1 =
        alpha_0 + SVector::<f64, 4>::from_fn(|i, _| qd_plus[i]) * (span / (m * theta_dot_plus));
    let mut coefficients = vec![alpha_0, alpha_1];
    coefficients.extend_from_slice(free);
    Ok((
        VirtualConstraints {
            model: model.clone(),
            curve: Bezier::new(coefficients),
            theta_plus,
            theta_minus,
        },
        imp,
    ))
}

/// The hybrid zero dynamics of [`VirtualConstraints`] (WGK 2003, section V: Theorem 5 and
/// Corollary 2), in the generalised momentum conjugate to the unactuated `ψ`, the angular
/// momentum about the stance foot `σ = (D(q) q̇)_ψ`.
///
/// On `Z` the velocity is `q̇ = λ(θ) θ̇` (`λ = dq/dθ` along the constraints), so `σ = I(θ) θ̇`
/// with `I = (D λ)_ψ`. Lagrange's equation for `ψ` is `σ̇ = -G_ψ(q)`: `D` does not depend on `ψ`,
/// and no motor acts on it. Hence `ζ = ½ σ²` obeys `dζ/dθ = -G_ψ I` and
/// `ζ(θ) = ζ⁺ - V(θ)`, `V(θ) = ∫_{θ⁺}^{θ} G_ψ I dθ`. The impact is linear in the velocity:
/// `σ⁺ = δ σ⁻`. The restricted Poincaré map is `ζ⁻_{k+1} = δ² ζ⁻_k - V(θ⁻)`. Its fixed point
/// `ζ⁻* = -V(θ⁻) / (1 - δ²)` is exponentially stable when `δ² < 1`, and is a gait when the step
/// completes, `δ² ζ⁻* > max V`.
#[derive(Clone, Debug, PartialEq)]
pub struct ZeroDynamics {
    constraints: VirtualConstraints,
    /// `δ = σ⁺ / σ⁻` (dimensionless).
    delta: f64,
    /// `V` at the nodes `s_k = k / n` (kg²·m⁴/s²).
    v: Vec<f64>,
}

/// What the hybrid zero dynamics' periodic orbit is, if it exists.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZeroDynamicsOrbit {
    /// `ζ⁻*`, half the squared angular momentum about the stance foot before impact.
    pub zeta_minus: f64,
    /// `σ⁻` (kg·m²/s), negative for a forward step.
    pub sigma_minus: f64,
    /// `σ⁺ = δ σ⁻` (kg·m²/s).
    pub sigma_plus: f64,
    /// The restricted Poincaré map's slope `δ²` (< 1: exponentially stable).
    pub slope: f64,
    /// The step's duration (s).
    pub period: f64,
    /// The step length (m): the swing foot's distance ahead at impact.
    pub step_length: f64,
    /// Mean forward speed, step length over period (m/s).
    pub speed: f64,
}

impl VirtualConstraints {
    /// `I(s) = (D(q) λ)_ψ` and `G_ψ(q)` at phase `s`, with `λ = dq/dθ` on `Z`.
    fn zero_dynamics_terms(&self, s: f64) -> (f64, f64) {
        let lambda = self.state_on_zero_dynamics(s, 1.0);
        let (q, qd) = (
            SVector::<f64, 5>::from_fn(|i, _| lambda[5 + i]),
            SVector::<f64, 5>::from_fn(|i, _| lambda[i]),
        );
        let d = self.model.mass_matrix(&q);
        let inertia = (0..5).map(|j| d[(4, j)] * qd[j]).sum::<f64>();
        (inertia, self.model.gravity(&q)[4])
    }

    /// The hybrid zero dynamics, `V` integrated over `n` steps of the phase (classical RK4 in
    /// `s`; `n` is rounded up to an even number, at least 2, for Simpson's rule in
    /// [`ZeroDynamics::duration`]).
    pub fn zero_dynamics(&self, n: usize) -> Result<ZeroDynamics, HzdError> {
        let n = n.max(2).div_ceil(2) * 2;
        let span = self.span();
        let dv = |s: f64| {
            let (i, g) = self.zero_dynamics_terms(s);
            (span * g * i, i)
        };
        let mut v = Vec::with_capacity(n + 1);
        v.push(0.0);
        let h = 1.0 / n as f64;
        let mut sign = None;
        for k in 0..n {
            let s = k as f64 * h;
            let (k1, i0) = dv(s);
            let (k2, i1) = dv(s + 0.5 * h);
            let (k4, i2) = dv(s + h);
            // V' does not depend on V: RK4 is Simpson's rule on each step.
            for i in [i0, i1, i2] {
                let sg = i > 0.0;
                if i == 0.0 || sign.is_some_and(|p| p != sg) {
                    return Err(HzdError::NotMonotone {
                        reason: format!(
                            "the zero dynamics' inertia I(s) = {i:.4e} changes sign near s = {s:.3}: theta-dot is not determined by the momentum there"
                        ),
                    });
                }
                sign = Some(sg);
            }
            let last = v[k];
            v.push(last + h / 6.0 * (k1 + 4.0 * k2 + k4));
        }
        let x_minus = self.state_on_zero_dynamics(1.0, -1.0);
        let x_plus = self
            .model
            .impact(&x_minus)
            .ok_or(HzdError::SingularImpact)?
            .x_plus;
        let sigma = |x: &RabbitState| {
            let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
            let d = self.model.mass_matrix(&q);
            (0..5).map(|j| d[(4, j)] * x[j]).sum::<f64>()
        };
        Ok(ZeroDynamics {
            constraints: self.clone(),
            delta: sigma(&x_plus) / sigma(&x_minus),
            v,
        })
    }
}

impl ZeroDynamics {
    /// `δ = σ⁺ / σ⁻`.
    pub fn delta(&self) -> f64 {
        self.delta
    }

    /// `V(θ⁻)`, the change of `ζ` over a step is `-V(θ⁻)`.
    pub fn v_end(&self) -> f64 {
        self.v[self.v.len() - 1]
    }

    /// `max V` over the step's nodes.
    pub fn v_max(&self) -> f64 {
        self.v.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v))
    }

    /// `ζ⁻` after one step from `ζ⁻` (the restricted Poincaré map), or `None` if the step
    /// does not complete (the momentum reaches zero: the robot falls back).
    pub fn step(&self, zeta_minus: f64) -> Option<f64> {
        let zeta_plus = self.delta * self.delta * zeta_minus;
        (zeta_plus > self.v_max()).then(|| zeta_plus - self.v_end())
    }

    /// `σ` at phase node `k` for the post-impact `ζ⁺` (sign: that of a forward step).
    fn sigma_at(&self, zeta_plus: f64, k: usize) -> f64 {
        let (i, _) = self.constraints.zero_dynamics_terms(0.0);
        // θ̇ < 0 forward, σ = I θ̇.
        -i.signum() * (2.0 * (zeta_plus - self.v[k])).max(0.0).sqrt()
    }

    /// The virtual constraints these are the zero dynamics of.
    pub fn constraints(&self) -> &VirtualConstraints {
        &self.constraints
    }

    /// The number of phase intervals `n` (the nodes are `s_k = k / n`, `k = 0..=n`).
    pub fn intervals(&self) -> usize {
        self.v.len() - 1
    }

    /// The state on `Z` at phase node `k` of the step that starts from `ζ⁺` (`θ̇ = σ / I`).
    pub fn state_at_node(&self, zeta_plus: f64, k: usize) -> RabbitState {
        let vc = &self.constraints;
        // The same arithmetic as the quadratures' nodes (`k h`, `h = 1 / n`).
        let s = k as f64 * (1.0 / self.intervals() as f64);
        let (inertia, _) = vc.zero_dynamics_terms(s);
        vc.state_on_zero_dynamics(s, self.sigma_at(zeta_plus, k) / inertia)
    }

    /// The periodic orbit's state just before its impact (phase 1, `θ̇ = σ⁻ / I(1)`): the gait's
    /// fixed point on the impact surface.
    pub fn pre_impact_state(&self, orbit: &ZeroDynamicsOrbit) -> RabbitState {
        self.state_at_node(orbit.slope * orbit.zeta_minus, self.intervals())
    }

    /// The restricted Poincaré map in the stance leg's rate before impact: `θ̇⁻ ↦ θ̇⁻` of the next
    /// step, from [`Self::step`] with `ζ⁻ = ½ (I(1) θ̇⁻)²` (rad/s); `None` if the step does not
    /// complete. At a fixed point its slope is `δ²`, as [`Self::step`]'s.
    pub fn lambda(&self, thetadot_minus: f64) -> Option<f64> {
        let (i1, _) = self.constraints.zero_dynamics_terms(1.0);
        let sigma = i1 * thetadot_minus;
        let next = self.step(0.5 * sigma * sigma)?;
        Some(thetadot_minus.signum() * (2.0 * next).sqrt() / i1.abs())
    }

    /// The step's duration from `ζ⁺`: `T = ∫ I / σ dθ` over the nodes (Simpson's rule; the
    /// integrand is finite when the step completes).
    pub fn duration(&self, zeta_plus: f64) -> f64 {
        let n = self.v.len() - 1;
        let span = self.constraints.span();
        let h = 1.0 / n as f64;
        let f = |k: usize| {
            let (i, _) = self.constraints.zero_dynamics_terms(k as f64 * h);
            span * i / self.sigma_at(zeta_plus, k)
        };
        // Simpson's rule on pairs of nodes (their number is even).
        (0..n / 2)
            .map(|j| h / 3.0 * (f(2 * j) + 4.0 * f(2 * j + 1) + f(2 * j + 2)))
            .sum()
    }

    /// The periodic orbit: the fixed point of [`Self::step`], if it exists (`δ² < 1`, `ζ⁻* > 0`,
    /// the step completes).
    pub fn orbit(&self) -> Option<ZeroDynamicsOrbit> {
        let slope = self.delta * self.delta;
        if slope >= 1.0 {
            return None;
        }
        let zeta_minus = -self.v_end() / (1.0 - slope);
        if zeta_minus <= 0.0 || slope * zeta_minus <= self.v_max() {
            return None;
        }
        let zeta_plus = slope * zeta_minus;
        let sigma_minus = self.sigma_at(zeta_plus, self.v.len() - 1);
        let period = self.duration(zeta_plus);
        let q = self.constraints.configuration_at(1.0);
        let step_length = self.constraints.model.kinematics(&q).swing_foot[0];
        Some(ZeroDynamicsOrbit {
            zeta_minus,
            sigma_minus,
            sigma_plus: self.delta * sigma_minus,
            slope,
            period,
            step_length,
            speed: step_length / period,
        })
    }
}

impl VirtualConstraints {
    /// The acceleration and the torques that keep the outputs' second derivative zero at `x`
    /// (the ideal input-output linearising feedback on `Z`, WGK 2003 eq. (71) with `v = 0`):
    /// `[[D, -B], [H0 - h_d'(s) ∇θ / Δ, 0]] [q̈; Γ] = [-C q̇ - G; h_d''(s) ṡ² + h_d'(s) q̇ᵀ∇²θ q̇ / Δ]`,
    /// `Δ = θ⁻ - θ⁺`. `None` if the system is singular (the decoupling matrix is).
    pub fn hold(&self, x: &RabbitState) -> Option<(SVector<f64, 5>, SVector<f64, 4>)> {
        use num_dual::Dual2_64;
        let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
        let qd = SVector::<f64, 5>::from_fn(|i, _| x[i]);
        let span = self.span();
        let s = self.phase(&q);
        let grad = stance_leg_angle_gradient(&self.model, &q);
        // q̇ᵀ ∇²θ q̇: the second derivative of θ along q̇.
        let along = SVector::<Dual2_64, 5>::from_fn(|i, _| Dual2_64::new(q[i], qd[i], 0.0));
        let curvature = stance_leg_angle(&self.model, &along).v2;
        let sdot = grad.dot(&qd) / span;
        let d1 = self.curve.derivative().eval(s);
        let d2 = self.curve.derivative().derivative().eval(s);
        let d = self.model.mass_matrix(&q);
        let bias = self.model.coriolis_vector(&q, &qd) + self.model.gravity(&q);
        let mut a = nalgebra::SMatrix::<f64, 9, 9>::zeros();
        let mut rhs = SVector::<f64, 9>::zeros();
        for r in 0..5 {
            for c in 0..5 {
                a[(r, c)] = d[(r, c)];
            }
            if r < 4 {
                a[(r, 5 + r)] = -1.0;
            }
            rhs[r] = -bias[r];
        }
        for r in 0..4 {
            for c in 0..5 {
                let h0 = if r == c { 1.0 } else { 0.0 };
                a[(5 + r, c)] = h0 - d1[r] * grad[c] / span;
            }
            rhs[5 + r] = d2[r] * sdot * sdot + d1[r] * curvature / span;
        }
        let sol = a.lu().solve(&rhs)?;
        if !sol.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some((
            SVector::from_fn(|i, _| sol[i]),
            SVector::from_fn(|i, _| sol[5 + i]),
        ))
    }
}

/// One step on the zero dynamics from a post-impact `ζ⁺`, judged as the gait optimisation
/// judges it (issue 16 item 2): the torque cost and every constraint's value.
/// [`super::gait::optimise`] varies the free Bézier coefficients of [`impact_invariant`] and
/// evaluates the step of the periodic orbit ([`ZeroDynamics::evaluate`]; `docs/decisions.md`
/// §25).
#[derive(Clone, Debug, PartialEq)]
pub struct StepEvaluation {
    /// The step's duration (s).
    pub duration: f64,
    /// The step length (m).
    pub step_length: f64,
    /// `∫ Γᵀ Γ dt` over the step (N²·m²·s).
    pub torque_integral: f64,
    /// `∫ Γᵀ Γ dt / step length`, the cost (N²·m·s).
    pub cost: f64,
    /// The largest `|Γ_i|` at the phase nodes (N·m).
    pub max_torque: f64,
    /// The impact that ends the step: impulse, friction ratio, lift-off.
    pub impact: super::RabbitImpact,
    /// The swing foot's height at each phase node `s_k = k / n` (m), 0 at both ends.
    pub swing_foot_heights: Vec<f64>,
}

impl StepEvaluation {
    /// The lowest swing foot height at the interior phase nodes (m): negative if the foot
    /// passes through the ground.
    pub fn min_clearance(&self) -> f64 {
        let h = &self.swing_foot_heights;
        h[1..h.len() - 1]
            .iter()
            .fold(f64::INFINITY, |m, &v| m.min(v))
    }
}

impl ZeroDynamics {
    /// One step from `ζ⁺`: the torques [`VirtualConstraints::hold`] needs at each phase node
    /// (the state on `Z` with `θ̇ = σ / I`), their integral by Simpson's rule in the phase
    /// (`dt = Δ I / σ ds`), the impact at its end and the swing foot's clearance. `None` if the
    /// step does not complete or `hold` is singular.
    pub fn evaluate_step(&self, zeta_plus: f64) -> Option<StepEvaluation> {
        if zeta_plus <= self.v_max() {
            return None;
        }
        let vc = &self.constraints;
        let n = self.v.len() - 1;
        let h = 1.0 / n as f64;
        let span = vc.span();
        let mut integrand = Vec::with_capacity(n + 1);
        let mut heights = Vec::with_capacity(n + 1);
        let mut max_torque = 0.0f64;
        let mut x_end = RabbitState::zeros();
        for k in 0..=n {
            let s = k as f64 * h;
            let (inertia, _) = vc.zero_dynamics_terms(s);
            let sigma = self.sigma_at(zeta_plus, k);
            let x = self.state_at_node(zeta_plus, k);
            let (_, torque) = vc.hold(&x)?;
            max_torque = max_torque.max(torque.amax());
            integrand.push(torque.norm_squared() * span * inertia / sigma);
            let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
            heights.push(vc.model.kinematics(&q).swing_foot[1]);
            x_end = x;
        }
        let torque_integral: f64 = (0..n / 2)
            .map(|j| {
                h / 3.0 * (integrand[2 * j] + 4.0 * integrand[2 * j + 1] + integrand[2 * j + 2])
            })
            .sum();
        let q_end = SVector::<f64, 5>::from_fn(|i, _| x_end[5 + i]);
        let step_length = vc.model.kinematics(&q_end).swing_foot[0];
        Some(StepEvaluation {
            duration: self.duration(zeta_plus),
            step_length,
            torque_integral,
            cost: torque_integral / step_length,
            max_torque,
            impact: vc.model.impact(&x_end)?,
            swing_foot_heights: heights,
        })
    }

    /// The step of the periodic orbit ([`Self::orbit`]), if there is one.
    pub fn evaluate(&self) -> Option<(ZeroDynamicsOrbit, StepEvaluation)> {
        let orbit = self.orbit()?;
        let step = self.evaluate_step(orbit.slope * orbit.zeta_minus)?;
        Some((orbit, step))
    }
}
