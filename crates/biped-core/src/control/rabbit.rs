//! RABBIT's feedback (issue 16 item 3): the paper's decoupling law with the finite-time feedback
//! of eqs. (9)-(10), generalised from the three-link robot's two outputs to the four virtual
//! constraints of a hybrid-zero-dynamics gait ([`VirtualConstraints::output`]):
//!
//! `y = H0 q - h_d(s(q))` (four outputs, one per actuated joint), `ẏ = J q̇` with `J = ∂y/∂q`,
//!
//! `Γ = (L_g L_f y)⁻¹ (v - L_f² y)`, `L_g L_f y = J D⁻¹ B`, `L_f² y = J D⁻¹ (-C q̇ - G) + J̇ q̇`,
//!
//! `v_i = ε² Υ(y_i, ẏ_i / ε)` (eq. 9 under the `Rate` reading of `ε`, [`super::EpsilonScaling`]; eq. 10's
//! `Υ` is [`super::upsilon`]), then each torque saturated at the model's `torque_limit`. On the
//! zero-dynamics manifold `Z = {y = 0, ẏ = 0}` the law gives exactly the feed-forward torque
//! that holds the constraints, [`VirtualConstraints::hold`] (WGK 2003, eq. (71) with `v = 0`);
//! off it the outputs reach zero in finite time unless a torque saturates.
//!
//! `J` and `J̇ q̇` come from dual numbers on the generic output: one evaluation on
//! `DualSVec64<5>` gives `J`; one on `Dual2_64` along `q̇` gives `ẏ = J q̇` and `J̇ q̇ = q̇ᵀ ∇²y q̇`.
//! `D` is solved by Cholesky at `f64` (it is symmetric positive definite).

use super::{ControlError, ControlOutput, Controller, ControllerParams};
use crate::robots::rabbit::hzd::VirtualConstraints;
use crate::robots::rabbit::{Rabbit, RabbitModel, RabbitState};
use nalgebra::{Matrix4, SMatrix, SVector, Vector4};
use num_dual::{Derivative, Dual2_64, DualSVec64};

/// The exact terms of the decoupling law at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RabbitLieDerivatives {
    /// `y = h(q)` (rad).
    pub y: Vector4<f64>,
    /// `ẏ = L_f y = J q̇` (rad/s).
    pub ydot: Vector4<f64>,
    /// `L_f² y = J D⁻¹ (-C q̇ - G) + J̇ q̇` (rad/s²).
    pub lf2y: Vector4<f64>,
    /// The decoupling matrix `L_g L_f y = J D⁻¹ B` (rad/s² per N·m).
    pub lglfy: Matrix4<f64>,
}

/// The decoupling controller with finite-time feedback and saturation for RABBIT's virtual
/// constraints (module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct RabbitController {
    model: RabbitModel,
    constraints: VirtualConstraints,
    params: ControllerParams,
    torque_limit: f64,
}

impl RabbitController {
    /// The controller holding `constraints` on `model` with gains `params` (validated). The
    /// torque bound is the model's `torque_limit`.
    pub fn new(
        model: RabbitModel,
        constraints: VirtualConstraints,
        params: ControllerParams,
    ) -> Result<Self, ControlError> {
        params.validate()?;
        let torque_limit = model.params().torque_limit;
        Ok(Self {
            model,
            constraints,
            params,
            torque_limit,
        })
    }

    /// The virtual constraints held.
    pub fn constraints(&self) -> &VirtualConstraints {
        &self.constraints
    }

    /// The gains.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// The torque bound (N·m).
    pub fn torque_limit(&self) -> f64 {
        self.torque_limit
    }

    /// The outputs' Jacobian `J = ∂y/∂q` (4×5) at `q`, exactly (dual numbers).
    pub fn output_jacobian(&self, q: &SVector<f64, 5>) -> SMatrix<f64, 4, 5> {
        type D5 = DualSVec64<5>;
        let qs: SVector<D5, 5> = SVector::from_fn(|i, _| D5::from_re(q[i]).derivative(i));
        let y = self.constraints.output(&qs);
        let mut j = SMatrix::<f64, 4, 5>::zeros();
        for k in 0..4 {
            if let Derivative(Some(m)) = &y[k].eps {
                for c in 0..5 {
                    j[(k, c)] = m[c];
                }
            }
        }
        j
    }

    /// `(y, ẏ, J̇ q̇)` at `(q, q̇)`: the output evaluated on `q + t q̇` in second-order dual numbers.
    fn output_along(
        &self,
        q: &SVector<f64, 5>,
        qd: &SVector<f64, 5>,
    ) -> (Vector4<f64>, Vector4<f64>, Vector4<f64>) {
        let qs: SVector<Dual2_64, 5> = SVector::from_fn(|i, _| Dual2_64::new(q[i], qd[i], 0.0));
        let y = self.constraints.output(&qs);
        (
            y.map(|v| v.re),
            y.map(|v| v.v1),
            // d²/dt² y(q + t q̇) at t = 0 is q̇ᵀ ∇²y q̇ = J̇ q̇.
            y.map(|v| v.v2),
        )
    }

    /// `y`, `L_f y`, `L_f² y` and `L_g L_f y` at `x`, exactly; `None` if `D` is not positive
    /// definite there (a non-finite state).
    pub fn lie_derivatives(&self, x: &RabbitState) -> Option<RabbitLieDerivatives> {
        let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
        let qd = SVector::<f64, 5>::from_fn(|i, _| x[i]);
        let j = self.output_jacobian(&q);
        let (y, ydot, jdot_qd) = self.output_along(&q, &qd);
        let d = self.model.mass_matrix(&q);
        let bias = self.model.coriolis_vector(&q, &qd) + self.model.gravity(&q);
        // D⁻¹ [B | -C q̇ - G] in one Cholesky solve (B = [I₄; 0]).
        let mut rhs = SMatrix::<f64, 5, 5>::zeros();
        for i in 0..4 {
            rhs[(i, i)] = 1.0;
        }
        for i in 0..5 {
            rhs[(i, 4)] = -bias[i];
        }
        let sol = d.cholesky()?.solve(&rhs);
        let dinv_b = sol.fixed_view::<5, 4>(0, 0);
        let qdd0 = sol.column(4);
        Some(RabbitLieDerivatives {
            y,
            ydot,
            lf2y: j * qdd0 + jdot_qd,
            lglfy: j * dinv_b,
        })
    }

    /// The finite-time feedback `v` for outputs `y` and rates `ẏ` (eq. 9 under the chosen reading
    /// of `ε`, component by component: [`ControllerParams::finite_time_feedback`]).
    pub fn feedback(&self, y: &Vector4<f64>, ydot: &Vector4<f64>) -> Vector4<f64> {
        y.zip_map(ydot, |yi, ydi| self.params.finite_time_feedback(yi, ydi))
    }

    /// The torques at `x`: the decoupling law, then saturation at `±torque_limit`.
    pub fn control(&self, x: &RabbitState) -> Result<ControlOutput<Vector4<f64>>, ControlError> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite);
        }
        let l = self
            .lie_derivatives(x)
            .ok_or(ControlError::SingularDecoupling { det: f64::NAN })?;
        let det = l.lglfy.determinant();
        if !det.is_finite() || det.abs() < 1e-12 {
            return Err(ControlError::SingularDecoupling { det });
        }
        let v = self.feedback(&l.y, &l.ydot);
        let demanded = l
            .lglfy
            .lu()
            .solve(&(v - l.lf2y))
            .filter(|t| t.iter().all(|g| g.is_finite()))
            .ok_or(ControlError::SingularDecoupling { det })?;
        let u = self.torque_limit;
        Ok(ControlOutput {
            torque: demanded.map(|t| t.clamp(-u, u)),
            demanded,
            saturated: demanded.iter().any(|t| t.abs() > u),
            v: l.y,
            vdot: l.ydot,
        })
    }
}

impl Controller<Rabbit> for RabbitController {
    fn name(&self) -> &'static str {
        "rabbit-decoupling"
    }
    fn torque(&mut self, x_hat: &RabbitState) -> Result<ControlOutput<Vector4<f64>>, ControlError> {
        self.control(x_hat)
    }
    /// The virtual constraints' outputs `y = H0 q - h_d(s(q))` (rad, each modulo 2π).
    fn outputs(&self, x: &RabbitState) -> Vector4<f64> {
        let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
        self.constraints.output(&q)
    }
    /// The pre-impact state on `Z` (phase `s = 1`) whose virtual stance leg turns at
    /// `stance_leg_rate` ([`VirtualConstraints::state_on_zero_dynamics`]).
    fn zero_dynamics_point(&self, stance_leg_rate: f64) -> Option<RabbitState> {
        Some(
            self.constraints
                .state_on_zero_dynamics(1.0, stance_leg_rate),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::RabbitScenario;

    fn controller() -> RabbitController {
        let sc = RabbitScenario::rabbit();
        let vc = sc.virtual_constraints().unwrap().unwrap();
        RabbitController::new(RabbitModel::rabbit(), vc, ControllerParams::default()).unwrap()
    }

    /// A state near the gait, off the constraints.
    fn off_gait() -> RabbitState {
        let c = controller();
        let mut x = c.constraints().state_on_zero_dynamics(0.4, -1.2);
        for (i, d) in [0.3, -0.2, 0.5, -0.4, 0.1, 0.02, -0.03, 0.04, -0.05, 0.01]
            .iter()
            .enumerate()
        {
            x[i] += 0.2 * d;
        }
        x
    }

    #[test]
    fn output_jacobian_matches_finite_differences() {
        let c = controller();
        let x = off_gait();
        let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
        let j = c.output_jacobian(&q);
        let h = 1e-6;
        for col in 0..5 {
            let mut qp = q;
            let mut qm = q;
            qp[col] += h;
            qm[col] -= h;
            let num = (c.constraints().output(&qp) - c.constraints().output(&qm)) / (2.0 * h);
            for r in 0..4 {
                assert!(
                    (num[r] - j[(r, col)]).abs() < 1e-7,
                    "J[{r},{col}] = {} vs {}",
                    j[(r, col)],
                    num[r]
                );
            }
        }
        // ẏ = J q̇ agrees with the constraints' own closed form.
        let qd = SVector::<f64, 5>::from_fn(|i, _| x[i]);
        let l = c.lie_derivatives(&x).unwrap();
        assert!((l.ydot - c.constraints().output_rate(&q, &qd)).norm() < 1e-12);
        assert!((l.ydot - j * qd).norm() < 1e-12);
    }

    #[test]
    fn the_law_linearises_the_outputs_on_the_full_dynamics() {
        // Slow reference: the torque through RABBIT's full 5x5 dynamics, ÿ by central differences
        // of ẏ along the resulting vector field, must equal v (no saturation here).
        let c = controller();
        let robot = Rabbit::new(RabbitModel::rabbit());
        let x = off_gait();
        let out = c.control(&x).unwrap();
        assert!(!out.saturated, "{:?}", out.demanded);
        let tau = SVector::<f64, 5>::from_fn(|i, _| if i < 4 { out.torque[i] } else { 0.0 });
        let field = |x: &RabbitState| {
            let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
            let qd = SVector::<f64, 5>::from_fn(|i, _| x[i]);
            let qdd = robot.acceleration(&q, &qd, &tau).unwrap();
            RabbitState::from_fn(|i, _| if i < 5 { qdd[i] } else { qd[i - 5] })
        };
        let ydot = |x: &RabbitState| {
            let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
            let qd = SVector::<f64, 5>::from_fn(|i, _| x[i]);
            c.constraints().output_rate(&q, &qd)
        };
        let f = field(&x);
        let h = 1e-6;
        let yddot = (ydot(&(x + f * h)) - ydot(&(x - f * h))) / (2.0 * h);
        let v = c.feedback(&out.v, &out.vdot);
        assert!((yddot - v).norm() < 1e-5, "ÿ = {yddot} vs v = {v}");
    }

    #[test]
    fn on_the_zero_dynamics_the_torque_is_the_feed_forward_of_the_gait() {
        let c = controller();
        for k in 0..=10 {
            let s = k as f64 / 10.0;
            let x = c.constraints().state_on_zero_dynamics(s, -1.3);
            let (_, hold) = c.constraints().hold(&x).unwrap();
            let out = c.control(&x).unwrap();
            assert!(out.v.norm() < 1e-12 && out.vdot.norm() < 1e-10);
            assert!(
                (out.demanded - hold).norm() < 1e-8 * (1.0 + hold.norm()),
                "s = {s}: {} vs {hold}",
                out.demanded
            );
        }
    }
}
