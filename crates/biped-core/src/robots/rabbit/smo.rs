//! Observer 1 on RABBIT: the paper's second-order sliding-mode (twisting) observer (section
//! IV.2, eqs. 16-27) generalised from two joints to four, estimating the torso's `ψ` and `ψ̇`
//! from the four joint angles and rates.
//!
//! In the coordinates `z = Φ_ab(x)` of [`super::observability`] (two joints `a`, `b` with index
//! 2, every other measured coordinate index 1) the correction is, for each joint `j`:
//!
//! * `j ∈ {a, b}`: the twisting pair of eqs. (20)-(22) on the rate error `e_j = q̂̇_j - q̇_j`,
//!   `χ = -Λ_j sign(e_j)` on the acceleration row, `Λ_j = λ_M` if `e_j ė_j > 0` else `λ_m`
//!   (`λ_M > 3 λ_m`, eq. 22);
//! * `j ∉ {a, b}`: a first-order term `-λ_r sign(e_j)` on the rate itself (the rate has index
//!   1: it is not needed to reconstruct `ψ`, so it is only kept on the measurement);
//! * every angle: the first-order term `-λ_q sign(q̂_j - q_j)` of eq. (17).
//!
//! In the original coordinates `x̂̇ = f(x̂) + g Γ + c Θ χ` (eq. 26), `Θ = [dΦ_ab/dx]⁻¹`
//! ([`super::observability::RabbitMapEval::solve`]) and `c = min(1, |det|/D_min)`
//! (Proposition 3, eq. 27). The sign terms are discretised implicitly (Acary & Brogliato, as
//! the three-link observer's default, `observer::common::Discretization::Implicit`): the
//! multiplier in `[-1, 1]` that zeroes the predicted error is taken inside the boundary. At a
//! sensed contact the estimate is predicted to it and crosses the impact map (eq. 25).

use super::observability::{RabbitMapEval, finite_or_fault};
use crate::observer::common::{implicit_sign, positive, twisting_gain, twisting_pair};
use crate::observer::generic::{fault_at, impact_estimate, predict};
use crate::observer::{GainError, Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::robots::rabbit::{Rabbit, RabbitState};
use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

/// Gains of observer 1 on RABBIT (`docs/decisions.md`, RABBIT's estimators, derives each
/// default from the gait and the initial errors).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RabbitSmoParams {
    /// The two joints whose accelerations are rows of the map (0 = δ1, 1 = δ2, 2 = κ1,
    /// 3 = κ2); the default is the pair whose determinant stays farthest from zero along the
    /// optimised gait ([`super::observability::best_pair`]).
    pub pair: [usize; 2],
    /// `λ_m` (rad/s²): the twisting gain while the rate error moves towards zero.
    pub lambda_m: f64,
    /// `λ_M` (rad/s²): while it moves away (must exceed `3 λ_m`, eq. 22).
    #[serde(rename = "lambda_M")]
    pub lambda_big_m: f64,
    /// `λ_r` (rad/s²): the first-order gain on the other two joints' rates.
    pub lambda_rate: f64,
    /// `λ_q` (rad/s): the first-order gain on the four angles (must exceed the largest rate
    /// error, eq. 19).
    pub lambda_angle: f64,
    /// `D_min` of Proposition 3 (eq. 27): the correction is scaled by `|det|/D_min` below it.
    pub d_min: f64,
}

impl Default for RabbitSmoParams {
    fn default() -> Self {
        Self {
            pair: DEFAULT_PAIR,
            lambda_m: 5.0,
            lambda_big_m: 25.0,
            lambda_rate: 5.0,
            lambda_angle: 1.0,
            d_min: 1.0,
        }
    }
}

/// The default pair: `(δ1, κ1)`, the stance hip and the stance knee (joints 0 and 2 of
/// `[δ1, δ2, κ1, κ2]`; see [`RabbitSmoParams::pair`]; a test checks that it is
/// [`super::observability::best_pair`] on the stored gait).
pub const DEFAULT_PAIR: [usize; 2] = [0, 2];

impl RabbitSmoParams {
    /// Checks the gains (eq. 22 for the twisting pair) and the pair, naming the field
    /// (`smo.` followed by its key).
    pub fn validate(&self) -> Result<(), GainError> {
        twisting_pair(
            "smo.lambda_m",
            self.lambda_m,
            "smo.lambda_M",
            self.lambda_big_m,
        )?;
        positive("smo.lambda_rate", self.lambda_rate)?;
        positive("smo.lambda_angle", self.lambda_angle)?;
        positive("smo.d_min", self.d_min)?;
        let [a, b] = self.pair;
        if a >= 4 || b >= 4 || a == b {
            return Err(GainError {
                field: "smo.pair".into(),
                value: if a >= 4 || a == b { a as f64 } else { b as f64 },
                reason: "must be two different joints among 0..=3 (delta1, delta2, kappa1, kappa2)"
                    .into(),
            });
        }
        Ok(())
    }
}

/// Observer 1 on RABBIT.
#[derive(Clone, Debug)]
pub struct RabbitSmo {
    robot: Rabbit,
    params: RabbitSmoParams,
    x_hat: RabbitState,
    x_hat0: RabbitState,
    /// Last rate errors of the pair (the sign of `ė` in the twisting gain).
    prev_err: [f64; 2],
    diag: ObserverDiagnostics,
}

impl RabbitSmo {
    /// A new observer with initial estimate `x_hat0` (just before an impact, as the paper's).
    pub fn new(
        robot: Rabbit,
        params: RabbitSmoParams,
        x_hat0: RabbitState,
    ) -> Result<Self, GainError> {
        params.validate()?;
        Ok(Self {
            robot,
            params,
            x_hat: x_hat0,
            x_hat0,
            prev_err: [0.0; 2],
            diag: ObserverDiagnostics::NONE,
        })
    }

    /// The gains (validated when the observer was built).
    pub fn params(&self) -> &RabbitSmoParams {
        &self.params
    }
}

impl StateObserver<Rabbit> for RabbitSmo {
    fn name(&self) -> &'static str {
        crate::observer::twisting::NAME
    }

    fn uses_velocities(&self) -> bool {
        true
    }

    fn estimate(&self) -> RabbitState {
        self.x_hat
    }

    fn initial_estimate(&self) -> RabbitState {
        self.x_hat0
    }

    fn update(
        &mut self,
        m: &Measurement<Vector4<f64>>,
        torque: &Vector4<f64>,
        dt: f64,
    ) -> Result<(), ObserverFault> {
        let qd = m.qdot_rel.ok_or_else(|| ObserverFault {
            cause: "observer 1 needs the joint velocities".into(),
        })?;
        let p = self.params;
        let pred = predict(&self.robot, &self.x_hat, torque, dt);
        let ev = RabbitMapEval::new(&self.robot, p.pair, &pred, torque)
            .ok_or_else(|| fault_at("inertia matrix singular at the estimate", &pred))?;
        let det = ev.det();
        let c = (det.abs() / p.d_min).min(1.0);
        let mut dx_measured = [0.0; 8];
        let mut dz_acc = [0.0; 2];
        for j in 0..4 {
            let e = pred[j] - qd[j];
            if let Some(k) = p.pair.iter().position(|&a| a == j) {
                let l = twisting_gain(e, e - self.prev_err[k], p.lambda_m, p.lambda_big_m);
                // Semi-implicit Euler of ż = (rate, acceleration): a correction h χ on the
                // acceleration row moves the rate by h² χ within the period; the multiplier
                // puts the new rate error on the boundary or at zero.
                let chi = -l * implicit_sign(e, dt * dt * c * l);
                dx_measured[j] = dt * dt * chi;
                dz_acc[k] = dt * chi;
                self.prev_err[k] = e;
            } else {
                dx_measured[j] = -dt * p.lambda_rate * implicit_sign(e, dt * c * p.lambda_rate);
            }
            let eq = pred[5 + j] - m.q_rel[j];
            dx_measured[4 + j] = -dt * p.lambda_angle * implicit_sign(eq, dt * c * p.lambda_angle);
        }
        self.x_hat = ev.corrected(&pred, &dx_measured, dz_acc, c)?;
        self.diag.det = Some(det);
        self.diag.correction_scale = c;
        finite_or_fault(&self.x_hat, det)
    }

    fn impact(&mut self, torque: &Vector4<f64>, dt: f64) -> Result<RabbitState, ObserverFault> {
        let (pred, plus) = impact_estimate(&self.robot, &self.x_hat, torque, dt)?;
        self.x_hat = plus;
        self.prev_err = [0.0; 2];
        Ok(pred)
    }

    fn diagnostics(&self) -> ObserverDiagnostics {
        self.diag
    }

    fn reset(&mut self, x_hat0: &RabbitState) {
        self.x_hat = *x_hat0;
        self.prev_err = [0.0; 2];
        self.diag = ObserverDiagnostics::NONE;
    }
}
