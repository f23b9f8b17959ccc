//! The decoupling controller of section III: outputs `v = h(x) = [ψ - ψ_d, θ1 + θ2]`,
//! `Γ = (L_g L_f h)⁻¹ (-L_f² h + w)` (eq. 8), with the finite-time feedback `w` of Bhat and
//! Bernstein (eqs. 9-10) and saturation at the actuators' bound.
//!
//! The Lie derivatives come from nested dual numbers: one evaluation of the drift on
//! `DualSVec64<6>` gives `f` and `∂f/∂x`; the output evaluated on `Dual<DualSVec64<6>>` along
//! `f` gives `L_f h` and its gradient, hence `L_f² h` and `L_g L_f h` exactly.
//!
//! [`rabbit`] generalises the law to RABBIT's four virtual constraints.

pub mod rabbit;

use crate::ad::{Scalar, solve_vec};
use crate::robots::three_link::trig::TrigCache;
use crate::robots::three_link::{BipedModel, Gait, State, StateVector, ThreeLinkBiped};
use crate::robots::{OdeState, Robot, wrap_angle_scalar};
use nalgebra::{Matrix2, SVector, Vector2, Vector3};
use num_dual::{Derivative, Dual, DualSVec64};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How the paper's `ε` scales the finite-time feedback (section III is ambiguous; see
/// `docs/decisions.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EpsilonScaling {
    /// `w = ε² Υ(v, v̇/ε)`: the time scaling of refs. 26 and 32 (`w = ε'⁻² Υ(v, ε' v̇)`) with
    /// `ε' = 1/ε`, so `ε = 20` makes the closed-loop outputs settle 20 times faster than the
    /// unit-time Bhat-Bernstein law. The default: the only reading that converges before the
    /// impact (see `docs/decisions.md`).
    #[default]
    Rate,
    /// `w = (1/ε) Υ(v, ε v̇)`, eq. (9) as printed.
    Literal,
    /// `w = ε⁻² Υ(v, ε v̇)` of refs. 26 and 32 with the paper's `ε = 20` taken literally.
    RefsSquared,
}

/// Gains and set points of the controller (section IV.2.1 / IV.3.2 values by default).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerParams {
    /// `α` in `(0, 1)`: exponent of the finite-time feedback.
    pub alpha: f64,
    /// `ε > 0`: settling-time parameter.
    pub epsilon: f64,
    /// How `ε` enters the feedback.
    #[serde(default)]
    pub epsilon_scaling: EpsilonScaling,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            alpha: 0.9,
            epsilon: 20.0,
            epsilon_scaling: EpsilonScaling::Rate,
        }
    }
}

/// Errors of the control layer.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ControlError {
    /// A controller parameter is out of range.
    #[error("invalid controller parameter `{field}` = {value}: {reason}")]
    InvalidParameter {
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: f64,
        /// Reason.
        reason: &'static str,
    },
    /// The decoupling matrix `L_g L_f h` is singular at this state.
    #[error("decoupling matrix L_g L_f h is singular (det = {det:e})")]
    SingularDecoupling {
        /// Its determinant.
        det: f64,
    },
    /// The estimate handed to the controller is not finite.
    #[error("non-finite state given to the controller")]
    NonFinite,
}

impl ControllerParams {
    /// Eq. (9) for one output `v` with derivative `v̇`, under the chosen reading of `ε`
    /// ([`EpsilonScaling`]; `Rate`: `ε² Υ(v, v̇/ε)`), with eq. (10)'s [`upsilon`]. Shared by
    /// the three-link controller and RABBIT's ([`rabbit::RabbitController`]).
    pub fn finite_time_feedback(&self, v: f64, vdot: f64) -> f64 {
        let e = self.epsilon;
        match self.epsilon_scaling {
            EpsilonScaling::Literal => upsilon(v, e * vdot, self.alpha) / e,
            EpsilonScaling::RefsSquared => upsilon(v, e * vdot, self.alpha) / (e * e),
            EpsilonScaling::Rate => e * e * upsilon(v, vdot / e, self.alpha),
        }
    }

    /// Refuses out-of-range gains, naming the field.
    pub fn validate(&self) -> Result<(), ControlError> {
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(ControlError::InvalidParameter {
                field: "alpha",
                value: self.alpha,
                reason: "must lie in (0, 1)",
            });
        }
        if !(self.epsilon > 0.0 && self.epsilon.is_finite()) {
            return Err(ControlError::InvalidParameter {
                field: "epsilon",
                value: self.epsilon,
                reason: "must be > 0 and finite",
            });
        }
        Ok(())
    }
}

/// What one evaluation of a controller gives, `U` the robot's torque vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput<U> {
    /// Applied torques (`[Γ1, Γ2]` for the three-link biped) after saturation (N·m).
    pub torque: U,
    /// Torques the control law asked for, before saturation (N·m).
    pub demanded: U,
    /// Whether a torque hit its bound.
    pub saturated: bool,
    /// Outputs `v = h(x)` (rad).
    pub v: U,
    /// Their derivatives `v̇ = L_f h` (rad/s).
    pub vdot: U,
}

/// A controller: torques from the state it is given (an estimate, or the true state for
/// true-state feedback), for a robot `R` (the three-link biped by default).
pub trait Controller<R: Robot>: Send + Sync {
    /// A short name for reports.
    fn name(&self) -> &'static str;
    /// The torques for the state `x_hat`; `Err` if the law cannot be evaluated there.
    fn torque(&mut self, x_hat: &R::State) -> Result<ControlOutput<R::Torque>, ControlError>;
    /// The controlled outputs `h(x)` (rad; angles 2π-aware), zero on the gait; the loop times
    /// their convergence (the paper's `T_C`).
    fn outputs(&self, x: &R::State) -> R::Torque;
    /// Eq. (30): the point `p(θ̇1)` of the zero-dynamics manifold on the impact surface whose
    /// stance leg turns at `stance_leg_rate` (rad/s), just before the impact: where the
    /// restricted Poincaré map λ starts. `None` if the controller defines no zero dynamics.
    fn zero_dynamics_point(&self, _stance_leg_rate: f64) -> Option<R::State> {
        None
    }
    /// Forgets anything kept from earlier samples (a new run starts).
    fn reset(&mut self) {}
}

/// A controller that can be copied: what a prepared scenario ([`crate::prepared::Prepared`])
/// holds, built and checked once, giving every closed loop built from it its own copy. Every
/// `Clone` controller is one.
pub trait ControllerPrototype<R: Robot>: Controller<R> {
    /// A copy in its current state.
    fn clone_controller(&self) -> Box<dyn Controller<R>>;
}

impl<R: Robot, T: Controller<R> + Clone + 'static> ControllerPrototype<R> for T {
    fn clone_controller(&self) -> Box<dyn Controller<R>> {
        Box::new(self.clone())
    }
}

/// No control: a passive robot (zero torque). Its outputs are empty.
#[derive(Clone, Copy, Debug, Default)]
pub struct Passive;

impl<R: Robot> Controller<R> for Passive {
    fn name(&self) -> &'static str {
        "passive"
    }
    fn torque(&mut self, _x_hat: &R::State) -> Result<ControlOutput<R::Torque>, ControlError> {
        let z = R::Torque::zeros();
        Ok(ControlOutput {
            torque: z,
            demanded: z,
            saturated: false,
            v: z,
            vdot: z,
        })
    }
    fn outputs(&self, _x: &R::State) -> R::Torque {
        R::Torque::zeros()
    }
}

/// `sign(x) |x|^p`.
#[inline]
fn sig(x: f64, p: f64) -> f64 {
    x.signum() * x.abs().powf(p)
}

/// The Bhat-Bernstein finite-time feedback for a double integrator, eq. (10):
/// `Υ(v, s) = -sig(ϑ)^{α/(2-α)} - sig(s)^α` with `ϑ = v + sig(s)^{2-α}/(2-α)`.
pub fn upsilon(v: f64, s: f64, alpha: f64) -> f64 {
    if s == 0.0 && v == 0.0 {
        return 0.0;
    }
    // |s|^(2-α) = |s| t and |s|^α = |s| / t with t = |s|^(1-α): one `powf` instead of two.
    let (sig_2ma, sig_a) = if s == 0.0 {
        (0.0, 0.0)
    } else {
        let a = s.abs();
        let t = a.powf(1.0 - alpha);
        (s.signum() * (a * t), s.signum() * (a / t))
    };
    let vartheta = v + sig_2ma / (2.0 - alpha);
    -sig(vartheta, alpha / (2.0 - alpha)) - sig_a
}

/// The decoupling controller with finite-time feedback and saturation (eqs. 8-10).
#[derive(Clone, Debug)]
pub struct DecouplingController {
    model: BipedModel,
    /// Gains (validated by [`DecouplingController::new`]).
    params: ControllerParams,
    /// Set points (`ψ_d`).
    gait: Gait,
    /// Torque bound `U` (N·m), the model's.
    torque_limit: f64,
    /// `H0 = ∂h/∂q`, constant because the outputs are affine in `q`.
    h0: nalgebra::Matrix2x3<f64>,
    /// `sin_cos` of the last estimates (they move little between samples).
    trig: TrigCache,
}

impl DecouplingController {
    /// A controller for `model` after validating its gains.
    pub fn new(
        model: BipedModel,
        params: ControllerParams,
        gait: Gait,
    ) -> Result<Self, ControlError> {
        params.validate()?;
        let torque_limit = model.params().torque_limit;
        let mut ctl = Self {
            model,
            params,
            gait,
            torque_limit,
            h0: nalgebra::Matrix2x3::zeros(),
            trig: TrigCache::new(),
        };
        // ∂h/∂q by automatic differentiation (h does not depend on q̇).
        type D3 = DualSVec64<3>;
        let x: SVector<D3, 6> = SVector::from_fn(|i, _| {
            if i < 3 {
                D3::from_re(0.0)
            } else {
                D3::from_re(0.0).derivative(i - 3)
            }
        });
        let hv = ctl.output(&x);
        for k in 0..2 {
            if let Derivative(Some(m)) = &hv[k].eps {
                for j in 0..3 {
                    ctl.h0[(k, j)] = m[j];
                }
            }
        }
        Ok(ctl)
    }

    /// A controller for `robot`, on its model and its gait (one gait for the guard and the
    /// set points).
    pub fn for_robot(
        robot: &ThreeLinkBiped,
        params: ControllerParams,
    ) -> Result<Self, ControlError> {
        Self::new(robot.model().clone(), params, *robot.gait())
    }

    /// The controlled outputs `h(x) = [ψ - ψ_d, θ1 + θ2]` with `θi = δi + ψ + π` the legs'
    /// absolute angles from the downward vertical (so the mirror gait `θ2 = -θ1` is `h2 = 0`),
    /// each an angle taken into `[-π, π)`: a state written with an angle 2π away has the same
    /// outputs, and the controller does not swing a leg through the torso to undo a wrap.
    pub fn output<T: Scalar>(&self, x: &StateVector<T>) -> Vector2<T> {
        let pi = std::f64::consts::PI;
        Vector2::new(
            wrap_angle_scalar(x[5] - self.gait.psi_d),
            wrap_angle_scalar(x[3] + x[4] + x[5] * 2.0 + 2.0 * pi),
        )
    }

    /// `(h, L_f h, L_f² h, L_g L_f h)` at `x`, exactly, using the structure of the outputs:
    /// `h` is affine in `q` with the constant Jacobian `H0 = ∂h/∂q` (taken once by automatic
    /// differentiation), so `L_f h = H0 q̇`, `L_f² h = H0 q̈(x, Γ = 0)` and
    /// `L_g L_f h = H0 D⁻¹ B`: one evaluation of the dynamics, no dual numbers in the loop.
    /// [`Self::lie_derivatives_ad`] computes the same from nested dual numbers for any output;
    /// a test checks that the two agree.
    pub fn lie_derivatives(
        &self,
        x: &StateVector,
    ) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>, Matrix2<f64>) {
        self.lie_derivatives_cached(x, &mut TrigCache::new())
    }

    /// [`Self::lie_derivatives`] with the angles' `sin_cos` from `trig`.
    pub fn lie_derivatives_cached(
        &self,
        x: &StateVector,
        trig: &mut TrigCache,
    ) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>, Matrix2<f64>) {
        let qd = Vector3::new(x[0], x[1], x[2]);
        let h0 = &self.h0;
        let (d, cq, g) = self.model.terms_cached(x, trig);
        let rhs = -cq - g;
        // q̈ = D⁻¹ (-C q̇ - G), and D⁻¹ B is the first two columns of D⁻¹ (B selects δ1, δ2;
        // the product D⁻¹ B would multiply by ones and add zeros, giving the same bits).
        let dinv =
            crate::ad::spd3_inverse(&d).unwrap_or_else(|| nalgebra::Matrix3::repeat(f64::NAN));
        let qdd = dinv * rhs;
        let dinv_b = dinv.fixed_view::<3, 2>(0, 0);
        (self.output(x), h0 * qd, h0 * qdd, h0 * dinv_b)
    }

    /// `(h, L_f h, L_f² h, L_g L_f h)` at `x`, exactly, by nested dual numbers (valid for any
    /// output function; the reference for [`Self::lie_derivatives`]).
    pub fn lie_derivatives_ad(
        &self,
        x: &StateVector,
    ) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>, Matrix2<f64>) {
        type D6 = DualSVec64<6>;
        let xs: SVector<D6, 6> = SVector::from_fn(|i, _| D6::from_re(x[i]).derivative(i));
        let fx = self.model.drift(&xs);
        let f_val = fx.map(|v| v.re);
        let xt: SVector<Dual<D6>, 6> = SVector::from_fn(|i, _| Dual::new(xs[i], fx[i]));
        let hv = self.output(&xt);
        let g = self.model.input_fields(x);
        let mut h = Vector2::zeros();
        let mut lfh = Vector2::zeros();
        let mut lf2h = Vector2::zeros();
        let mut lglfh = Matrix2::zeros();
        for k in 0..2 {
            h[k] = hv[k].re.re;
            lfh[k] = hv[k].eps.re;
            let grad: SVector<f64, 6> = match &hv[k].eps.eps {
                Derivative(Some(m)) => SVector::from_fn(|i, _| m[i]),
                Derivative(None) => SVector::zeros(),
            };
            lf2h[k] = grad.dot(&f_val);
            for j in 0..2 {
                lglfh[(k, j)] = grad.dot(&g.column(j));
            }
        }
        (h, lfh, lf2h, lglfh)
    }

    /// The finite-time feedback `w` for outputs `v` and derivatives `v̇` (eq. 9 under the chosen
    /// `ε` reading).
    pub fn feedback(&self, v: &Vector2<f64>, vdot: &Vector2<f64>) -> Vector2<f64> {
        v.zip_map(vdot, |vi, vdi| self.params.finite_time_feedback(vi, vdi))
    }

    /// Torques for the (estimated) state `x`: eq. (8) then saturation at `±U`.
    pub fn torque(&self, x: &StateVector) -> Result<ControlOutput<Vector2<f64>>, ControlError> {
        self.torque_cached(x, &mut TrigCache::new())
    }

    /// [`Self::torque`] with the angles' `sin_cos` from `trig` (the closed loop keeps one cache
    /// for the controller across samples: the estimate moves little between them).
    pub fn torque_cached(
        &self,
        x: &StateVector,
        trig: &mut TrigCache,
    ) -> Result<ControlOutput<Vector2<f64>>, ControlError> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite);
        }
        let (v, vdot, lf2h, a) = self.lie_derivatives_cached(x, trig);
        let w = self.feedback(&v, &vdot);
        let det = a.determinant();
        if !det.is_finite() || det.abs() < 1e-12 {
            return Err(ControlError::SingularDecoupling { det });
        }
        let demanded =
            solve_vec(&a, &(w - lf2h)).ok_or(ControlError::SingularDecoupling { det })?;
        let u = self.torque_limit;
        let torque = demanded.map(|t| t.clamp(-u, u));
        Ok(ControlOutput {
            torque,
            demanded,
            saturated: demanded.iter().any(|t| t.abs() > u),
            v,
            vdot,
        })
    }

    /// The model the controller was built on.
    pub fn model(&self) -> &BipedModel {
        &self.model
    }

    /// The gains (validated when the controller was built).
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// The set points (`ψ_d`).
    pub fn gait(&self) -> &Gait {
        &self.gait
    }

    /// The torque bound `U` (N·m): the model's `torque_limit`.
    pub fn torque_limit(&self) -> f64 {
        self.torque_limit
    }
}

impl Controller<ThreeLinkBiped> for DecouplingController {
    fn name(&self) -> &'static str {
        "decoupling"
    }
    fn torque(&mut self, x_hat: &StateVector) -> Result<ControlOutput<Vector2<f64>>, ControlError> {
        let mut trig = std::mem::take(&mut self.trig);
        let r = self.torque_cached(x_hat, &mut trig);
        self.trig = trig;
        r
    }
    fn outputs(&self, x: &StateVector) -> Vector2<f64> {
        self.output(x)
    }
    /// `p(θ̇1)`: `ψ = ψ_d`, `ψ̇ = 0`, `δ2 = δ2f`, the mirror `θ1 = -θ2` and `θ̇1 = -θ̇2`.
    fn zero_dynamics_point(&self, stance_leg_rate: f64) -> Option<StateVector> {
        Some(zero_dynamics_point(&self.gait, stance_leg_rate).to_vector())
    }
    fn reset(&mut self) {
        self.trig = TrigCache::new();
    }
}

/// Eq. (30), `p(θ̇1)`: the point of `Ŝ ∩ Ẑ` (impact surface, outputs and their derivatives
/// zero) whose stance leg turns at `θ̇1`: `ψ = ψ_d`, `ψ̇ = 0`, `δ2 = δ2f`, the mirror
/// `θ1 = -θ2` and `θ̇1 = -θ̇2`.
pub fn zero_dynamics_point(gait: &Gait, thetadot1: f64) -> State {
    let pi = std::f64::consts::PI;
    let delta1f = -gait.delta2f - 2.0 * gait.psi_d - 2.0 * pi;
    State::from_paper([
        thetadot1,
        -thetadot1,
        0.0,
        delta1f,
        gait.delta2f,
        gait.psi_d,
    ])
}

/// The generalised torque vector `B Γ` on `[δ1, δ2, ψ]`.
pub fn generalised(torque: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(torque[0], torque[1], 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decoupling_linearises_outputs() {
        let model = BipedModel::paper();
        let ctl =
            DecouplingController::new(model.clone(), ControllerParams::default(), Gait::default())
                .unwrap();
        let x = StateVector::from_column_slice(&[-1.4, 1.3, 0.1, -2.7, -2.4, -0.45]);
        let (_, _, lf2h, a) = ctl.lie_derivatives(&x);
        let gamma = Vector2::new(12.0, -7.0);
        // v̈ by finite differences of v̇ = L_f h along the closed-loop vector field.
        let flow = |x: &StateVector| model.flow(x, &generalised(&gamma));
        let vdot = |x: &StateVector| ctl.lie_derivatives(x).1;
        let hstep = 1e-6;
        let fx = flow(&x);
        let num = (vdot(&(x + fx * hstep)) - vdot(&(x - fx * hstep))) / (2.0 * hstep);
        let exact = lf2h + a * gamma;
        assert!((num - exact).norm() < 1e-6, "{num} vs {exact}");
    }

    #[test]
    fn structured_lie_derivatives_match_nested_dual_numbers() {
        let model = BipedModel::paper();
        let ctl =
            DecouplingController::new(model, ControllerParams::default(), Gait::default()).unwrap();
        for x in [
            [-1.4, 1.3, 0.1, -2.7, -2.4, -0.45],
            [-0.5, -0.6, -0.8, -2.35, -2.88, -0.52],
        ] {
            let x = StateVector::from_column_slice(&x);
            let a = ctl.lie_derivatives(&x);
            let b = ctl.lie_derivatives_ad(&x);
            assert!((a.0 - b.0).norm() < 1e-14);
            assert!((a.1 - b.1).norm() < 1e-12);
            assert!((a.2 - b.2).norm() < 1e-10, "{} vs {}", a.2, b.2);
            assert!((a.3 - b.3).norm() < 1e-12);
        }
    }

    #[test]
    fn upsilon_matches_its_definition_with_three_powers() {
        // Equal up to rounding, amplified where `ϑ = v + …` cancels (hence 1e-12, not 1e-15).
        let direct = |v: f64, s: f64, a: f64| {
            -sig(v + sig(s, 2.0 - a) / (2.0 - a), a / (2.0 - a)) - sig(s, a)
        };
        for &a in &[0.5, 0.9, 0.99] {
            for i in -20..=20 {
                for j in -20..=20 {
                    let v = 0.37 * i as f64 * 10f64.powi(i % 5 - 3);
                    let s = -0.23 * j as f64 * 10f64.powi(j % 7 - 4);
                    let (x, y) = (upsilon(v, s, a), direct(v, s, a));
                    assert!((x - y).abs() <= 1e-12 * y.abs(), "{v} {s} {a}: {x} {y}");
                }
            }
        }
    }

    #[test]
    fn upsilon_is_zero_at_origin_and_odd() {
        assert_eq!(upsilon(0.0, 0.0, 0.9), 0.0);
        let a = upsilon(0.1, -0.3, 0.9);
        let b = upsilon(-0.1, 0.3, 0.9);
        assert!((a + b).abs() < 1e-15);
    }
}
