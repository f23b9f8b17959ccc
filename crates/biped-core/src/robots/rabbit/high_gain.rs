//! A high-gain observer of RABBIT from the joint angles only (the three-link robot's
//! `observer::high_gain`, issue 13 item 4c, on four joints).
//!
//! **Form.** `D` and `B` depend on the joint angles only, so `g(x) = D⁻¹(q) B` is a function of
//! the measurement, and in the coordinates of the angles-only map with indices {3, 3, 2, 2},
//! `z = [y_j, ẏ_j (j = 0..3), ÿ_a, ÿ_b]` (the pair `a, b` of index 3), RABBIT is in the
//! block-triangular observable form of Hammouri & Farza (2003): two chains of three integrators
//! (`y, ẏ, ÿ` of `a` and `b`) and two of two (`y, ẏ` of the other joints). The rows are those of
//! observer 1's map `Φ_ab` ([`super::observability`]): the same Jacobian, the same determinant,
//! the same solve. The observer of Gauthier, Hammouri & Othman (1992) in the original
//! coordinates is
//!
//! `x̂̇ = f(x̂) + g(x̂) Γ + [∂Φ_ab/∂x(x̂)]⁻¹ K_θ (y - ŷ)`,
//!
//! `K_θ` per chain `[3θ, 3θ², θ³]` (index 3) or `[2θ, θ²]` (index 2): every pole of the linear
//! part of the error dynamics at `-θ`. Near the map's singularity the correction is scaled by
//! `min(1, |det|/D_min)` (as observer 1's Proposition 3); on the default pair the determinant
//! stays above 4.4 along the gait.
//!
//! **Discretization.** The model is predicted over the sample by RK4 with the torque held; the
//! correction is then added over the period at the predicted state with the new sample (an
//! explicit Euler step of the correction, stable for `θ h < 2` on poles at `-θ`: `θ ≤ 2000 rad/s`
//! at 1 kHz; [`RabbitHighGainParams::validate_at`]).

use super::observability::{RabbitMapEval, finite_or_fault};
use super::smo::DEFAULT_PAIR;
use crate::observer::common::positive;
use crate::observer::generic::{fault_at, impact_estimate, predict};
use crate::observer::{GainError, Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::robots::angle_diff;
use crate::robots::rabbit::{Rabbit, RabbitState};
use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

/// Settings of RABBIT's high-gain observer (`[observer.high_gain]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RabbitHighGainParams {
    /// `θ` (rad/s): every pole of the linear error dynamics at `-θ`. The three-link robot's
    /// default (70), not re-tuned.
    pub theta: f64,
    /// The two joints of index 3 (observer 1's pair, [`DEFAULT_PAIR`]).
    pub pair: [usize; 2],
    /// `D_min`: the correction is scaled by `|det|/D_min` below it.
    pub d_min: f64,
}

impl Default for RabbitHighGainParams {
    fn default() -> Self {
        Self {
            theta: 70.0,
            pair: DEFAULT_PAIR,
            d_min: 1.0,
        }
    }
}

impl RabbitHighGainParams {
    /// Checks the settings, naming the field (`high_gain.` followed by its key).
    pub fn validate(&self) -> Result<(), GainError> {
        positive("high_gain.theta", self.theta)?;
        positive("high_gain.d_min", self.d_min)?;
        let [a, b] = self.pair;
        if a >= 4 || b >= 4 || a == b {
            return Err(GainError {
                field: "high_gain.pair".into(),
                value: if a >= 4 || a == b { a as f64 } else { b as f64 },
                reason: "must be two different joints among 0..=3 (delta1, delta2, kappa1, kappa2)"
                    .into(),
            });
        }
        Ok(())
    }

    /// [`Self::validate`], and the explicit correction's stability at the sample period `h`:
    /// `θ h < 2`.
    pub fn validate_at(&self, h: f64) -> Result<(), GainError> {
        self.validate()?;
        let z = self.theta * h;
        if z.is_nan() || z >= 2.0 {
            return Err(GainError {
                field: "high_gain.theta".into(),
                value: self.theta,
                reason: format!(
                    "the explicit correction over a {h:e} s period is unstable on poles at \
                     -theta: theta h = {z:.3} must be < 2 (raise the sample rate)"
                ),
            });
        }
        Ok(())
    }
}

/// RABBIT's high-gain observer (module documentation).
#[derive(Clone, Debug)]
pub struct RabbitHighGain {
    robot: Rabbit,
    params: RabbitHighGainParams,
    x_hat: RabbitState,
    x_hat0: RabbitState,
    diag: ObserverDiagnostics,
}

impl RabbitHighGain {
    /// A new observer with initial estimate `x_hat0` (just before an impact) for the sample
    /// period `h`.
    pub fn new(
        robot: Rabbit,
        params: RabbitHighGainParams,
        x_hat0: RabbitState,
        h: f64,
    ) -> Result<Self, GainError> {
        params.validate_at(h)?;
        Ok(Self {
            robot,
            params,
            x_hat: x_hat0,
            x_hat0,
            diag: ObserverDiagnostics::NONE,
        })
    }
}

impl StateObserver<Rabbit> for RabbitHighGain {
    fn name(&self) -> &'static str {
        crate::observer::high_gain::NAME
    }

    fn uses_velocities(&self) -> bool {
        false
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
        let p = self.params;
        let th = p.theta;
        let pred = predict(&self.robot, &self.x_hat, torque, dt);
        let ev = RabbitMapEval::new(&self.robot, p.pair, &pred, torque)
            .ok_or_else(|| fault_at("inertia matrix singular at the estimate", &pred))?;
        let det = ev.det();
        let c = (det.abs() / p.d_min).min(1.0);
        let mut dx_measured = [0.0; 8];
        let mut dz_acc = [0.0; 2];
        for j in 0..4 {
            // The output error y - ŷ (angles: modulo 2π).
            let e = angle_diff(m.q_rel[j], pred[5 + j]);
            match p.pair.iter().position(|&a| a == j) {
                Some(k) => {
                    dx_measured[4 + j] = dt * 3.0 * th * e;
                    dx_measured[j] = dt * 3.0 * th * th * e;
                    dz_acc[k] = dt * th * th * th * e;
                }
                None => {
                    dx_measured[4 + j] = dt * 2.0 * th * e;
                    dx_measured[j] = dt * th * th * e;
                }
            }
        }
        self.x_hat = ev.corrected(&pred, &dx_measured, dz_acc, c)?;
        self.diag.det = Some(det);
        self.diag.correction_scale = c;
        finite_or_fault(&self.x_hat, det)
    }

    fn impact(&mut self, torque: &Vector4<f64>, dt: f64) -> Result<RabbitState, ObserverFault> {
        let (pred, plus) = impact_estimate(&self.robot, &self.x_hat, torque, dt)?;
        self.x_hat = plus;
        Ok(pred)
    }

    fn diagnostics(&self) -> ObserverDiagnostics {
        self.diag
    }

    fn reset(&mut self, x_hat0: &RabbitState) {
        self.x_hat = *x_hat0;
        self.diag = ObserverDiagnostics::NONE;
    }
}
