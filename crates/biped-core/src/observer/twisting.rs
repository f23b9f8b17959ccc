//! Observer 1: the second-order sliding-mode (twisting) observer of section IV.2, eqs. (16)-(27),
//! from the joint angles and velocities.
//!
//! In the coordinates `z = Φ(x) = [δ̇1, δ̈1, δ̇2, δ̈2, δ1, δ2]` the correction is
//! `χ = [0, χ2, 0, χ4, χ5, χ6]` with the twisting terms `χ2 = -Λ2 sign(ẑ1 - y1)`,
//! `χ4 = -Λ4 sign(ẑ3 - y2)` (eqs. 20, 22) and the first-order terms `χ5 = -λ5 sign(ẑ5 - y3)`,
//! `χ6 = -λ6 sign(ẑ6 - y4)` (eq. 17); eq. (24) prints these four signs positive, an erratum
//! (with `+` the error dynamics are unstable). In the original coordinates
//! `x̂̇ = f(x̂) + g Γ + Θ χ` (eq. 26) with `Θ = [dΦ/dx]⁻¹`, reduced near the observability
//! singularity by Proposition 2 (switched off) or 3 (scaled by `|det|/D_min`, eq. 27).

use super::observability::{self, ObservabilityMap};
use super::{Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::control::generalised;
use crate::model::trig::TrigCache;
use crate::model::{BipedModel, StateVector};
use nalgebra::{SVector, Vector2};
use serde::{Deserialize, Serialize};

/// How the discontinuous terms are discretized at the sample rate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Discretization {
    /// The sign terms are evaluated at the last sample (forward Euler on the correction), as in
    /// the paper: chatters at the scale of `λ h`.
    Explicit,
    /// The sign is a set-valued map solved at the new sample (implicit discrete-time sliding
    /// mode, Acary & Brogliato): inside the boundary the multiplier takes the value in `[-1, 1]`
    /// that zeroes the measured error, so there is no numerical chattering.
    #[default]
    Implicit,
}

/// How observer 1 crosses the observability singularity `det dΦ/dx = 0`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Singularity {
    /// Proposition 2: no correction (a pure estimator) while `|det| < threshold`.
    Prop2 {
        /// `|det dΦ/dx|` below which the correction is switched off.
        threshold: f64,
    },
    /// Proposition 3, eq. (27): correction scaled by `|det| / D_min` while `|det| < D_min`.
    Prop3 {
        /// `D_min` (the paper: 5).
        d_min: f64,
    },
}

impl Default for Singularity {
    fn default() -> Self {
        Singularity::Prop3 { d_min: 5.0 }
    }
}

/// Gains of observer 1 (section IV.2.1 values by default).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TwistingParams {
    /// `λ_m²`: twisting gain on `e1 = δ̂̇1 - δ̇1` when the error is moving towards zero.
    pub lambda_m2: f64,
    /// `λ_M²`: twisting gain when it moves away (must exceed `3 λ_m²`, eq. 22).
    #[serde(rename = "lambda_M2")]
    pub lambda_big_m2: f64,
    /// `λ_m⁴` on `e3 = δ̂̇2 - δ̇2`.
    pub lambda_m4: f64,
    /// `λ_M⁴`.
    #[serde(rename = "lambda_M4")]
    pub lambda_big_m4: f64,
    /// `λ5`: first-order gain on `δ1` (must exceed `max |e1|`, eq. 19).
    pub lambda5: f64,
    /// `λ6`: first-order gain on `δ2`.
    pub lambda6: f64,
    /// Singularity handling.
    pub singularity: Singularity,
    /// Discretization of the sign terms.
    pub discretization: Discretization,
}

impl Default for TwistingParams {
    fn default() -> Self {
        Self {
            lambda_m2: 10.0,
            lambda_big_m2: 50.0,
            lambda_m4: 10.0,
            lambda_big_m4: 50.0,
            lambda5: 1.0,
            lambda6: 1.0,
            singularity: Singularity::default(),
            discretization: Discretization::default(),
        }
    }
}

/// A gain error: the field, the value and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid observer gain `{field}` = {value}: {reason}")]
pub struct GainError {
    /// Field name.
    pub field: String,
    /// Value.
    pub value: f64,
    /// Reason.
    pub reason: String,
}

pub(crate) fn positive(field: &str, value: f64) -> Result<(), GainError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(GainError {
            field: field.into(),
            value,
            reason: "must be > 0 and finite".into(),
        })
    }
}

pub(crate) fn twisting_pair(
    m_field: &str,
    m: f64,
    big_field: &str,
    big: f64,
) -> Result<(), GainError> {
    positive(m_field, m)?;
    positive(big_field, big)?;
    if big <= 3.0 * m {
        return Err(GainError {
            field: big_field.into(),
            value: big,
            reason: format!(
                "the twisting algorithm needs {big_field} > 3 {m_field} = {} (eq. 22)",
                3.0 * m
            ),
        });
    }
    Ok(())
}

impl TwistingParams {
    /// Checks the paper's convergence conditions on the gains.
    pub fn validate(&self) -> Result<(), GainError> {
        twisting_pair("lambda_m2", self.lambda_m2, "lambda_M2", self.lambda_big_m2)?;
        twisting_pair("lambda_m4", self.lambda_m4, "lambda_M4", self.lambda_big_m4)?;
        positive("lambda5", self.lambda5)?;
        positive("lambda6", self.lambda6)?;
        match self.singularity {
            Singularity::Prop2 { threshold } => positive("singularity.threshold", threshold),
            Singularity::Prop3 { d_min } => positive("singularity.d_min", d_min),
        }
    }
}

/// The twisting gain: `λ_M` if the error moves away from zero (`e ė > 0`), else `λ_m`.
#[inline]
pub(crate) fn twisting_gain(e: f64, de: f64, lm: f64, big: f64) -> f64 {
    if e * de > 0.0 { big } else { lm }
}

/// Implicit sign: the multiplier `s ∈ Sgn(e_pred - k s)` solved in closed form.
#[inline]
pub(crate) fn implicit_sign(e_pred: f64, k: f64) -> f64 {
    if k <= 0.0 {
        return e_pred.signum();
    }
    (e_pred / k).clamp(-1.0, 1.0)
}

/// One RK4 step of the model `x̂̇ = f(x̂) + g(x̂) Γ` (the observer's prediction).
pub(crate) fn predict(
    model: &BipedModel,
    x: &StateVector,
    torque: &Vector2<f64>,
    dt: f64,
    trig: &mut TrigCache,
) -> StateVector {
    if dt == 0.0 {
        return *x;
    }
    let tau = generalised(torque);
    // The four stages are within `dt |q̇|` of each other and of the last samples: the cache
    // serves them from one anchor.
    let mut f = |x: &StateVector| model.flow_cached(x, &tau, trig);
    let k1 = f(x);
    let k2 = f(&(x + k1 * (dt / 2.0)));
    let k3 = f(&(x + k2 * (dt / 2.0)));
    let k4 = f(&(x + k3 * dt));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

/// Eq. (25): the estimate predicted over the `dt` since the last sample to the sensed contact,
/// then through the impact map. Returns `(x̂⁻, x̂⁺)`.
pub(crate) fn impact_estimate(
    model: &BipedModel,
    x_hat: &StateVector,
    torque: &Vector2<f64>,
    dt: f64,
    trig: &mut TrigCache,
) -> Result<(StateVector, StateVector), ObserverFault> {
    let pred = predict(model, x_hat, torque, dt, trig);
    let r = model.impact(&pred).ok_or_else(|| ObserverFault {
        cause: "impact map singular at the estimate".into(),
    })?;
    Ok((pred, r.x_plus))
}

/// Observer 1.
#[derive(Clone, Debug)]
pub struct TwistingObserver {
    model: BipedModel,
    /// Gains.
    pub params: TwistingParams,
    x_hat: StateVector,
    /// The initial estimate, for [`StateObserver::reset`].
    x_hat0: StateVector,
    /// Last measured-coordinate errors `[e1, e3]` (for the sign of `ė` in the twisting gain).
    prev_err: Vector2<f64>,
    /// Last measurement (the explicit scheme corrects with it).
    last: Option<Measurement>,
    diag: ObserverDiagnostics,
    /// `sin_cos` of the estimate's angles, kept across samples (see [`TrigCache`]).
    trig: TrigCache,
}

impl TwistingObserver {
    /// A new observer with initial estimate `x_hat0` (taken, like the paper's, just before an
    /// impact: the closed loop applies the impact map to it first).
    pub fn new(
        model: BipedModel,
        params: TwistingParams,
        x_hat0: StateVector,
    ) -> Result<Self, GainError> {
        params.validate()?;
        Ok(Self {
            model,
            params,
            x_hat: x_hat0,
            x_hat0,
            prev_err: Vector2::zeros(),
            last: None,
            diag: ObserverDiagnostics {
                indices: [2, 2],
                ..Default::default()
            },
            trig: TrigCache::new(),
        })
    }

    /// `Θ` scale of Propositions 2 and 3 for a determinant `det`.
    fn scale(&self, det: f64) -> f64 {
        match self.params.singularity {
            Singularity::Prop2 { threshold } => {
                if det.abs() < threshold {
                    0.0
                } else {
                    1.0
                }
            }
            Singularity::Prop3 { d_min } => (det.abs() / d_min).min(1.0),
        }
    }

    /// Applies `x̂ += c [dΦ/dx]⁻¹ Δz`.
    fn correct(
        &self,
        x: &StateVector,
        ev: &observability::MapEval,
        c: f64,
        dz: &SVector<f64, 6>,
    ) -> Result<StateVector, ObserverFault> {
        if c == 0.0 {
            return Ok(*x);
        }
        let dx = ev.solve(dz).ok_or_else(|| ObserverFault {
            cause: "observability Jacobian singular with a non-zero correction".into(),
        })?;
        Ok(x + dx * c)
    }
}

impl StateObserver for TwistingObserver {
    fn name(&self) -> &'static str {
        "smo"
    }

    fn uses_velocities(&self) -> bool {
        true
    }

    fn estimate(&self) -> StateVector {
        self.x_hat
    }

    fn update(
        &mut self,
        m: &Measurement,
        torque: &Vector2<f64>,
        dt: f64,
    ) -> Result<(), ObserverFault> {
        let qd = m.qdot_rel.ok_or_else(|| ObserverFault {
            cause: "observer 1 needs the joint velocities".into(),
        })?;
        let p = self.params;
        let y = [qd[0], qd[1], m.q_rel[0], m.q_rel[1]];
        match p.discretization {
            Discretization::Explicit => {
                // Correction evaluated at the last sample, held over the period.
                let Some(last) = self.last else {
                    self.x_hat = predict(&self.model, &self.x_hat, torque, dt, &mut self.trig);
                    self.last = Some(*m);
                    return Ok(());
                };
                let lq = last.qdot_rel.unwrap_or(qd);
                let ev = observability::evaluate_cached(
                    &self.model,
                    ObservabilityMap::Phi2211,
                    &self.x_hat,
                    &mut self.trig,
                );
                let det = ev.det();
                let c = self.scale(det);
                let e1 = ev.z[0] - lq[0];
                let e3 = ev.z[2] - lq[1];
                let e5 = ev.z[4] - last.q_rel[0];
                let e6 = ev.z[5] - last.q_rel[1];
                let l2 = twisting_gain(e1, e1 - self.prev_err[0], p.lambda_m2, p.lambda_big_m2);
                let l4 = twisting_gain(e3, e3 - self.prev_err[1], p.lambda_m4, p.lambda_big_m4);
                let chi = SVector::<f64, 6>::from_column_slice(&[
                    0.0,
                    -l2 * e1.signum(),
                    0.0,
                    -l4 * e3.signum(),
                    -p.lambda5 * e5.signum(),
                    -p.lambda6 * e6.signum(),
                ]);
                let pred = predict(&self.model, &self.x_hat, torque, dt, &mut self.trig);
                self.x_hat = self.correct(&pred, &ev, c, &(chi * dt))?;
                self.prev_err = Vector2::new(e1, e3);
                self.diag.det = det;
                self.diag.correction_scale = c;
            }
            Discretization::Implicit => {
                let pred = predict(&self.model, &self.x_hat, torque, dt, &mut self.trig);
                let ev = observability::evaluate_cached(
                    &self.model,
                    ObservabilityMap::Phi2211,
                    &pred,
                    &mut self.trig,
                );
                let det = ev.det();
                let c = self.scale(det);
                let e1 = ev.z[0] - y[0];
                let e3 = ev.z[2] - y[1];
                let e5 = ev.z[4] - y[2];
                let e6 = ev.z[5] - y[3];
                let l2 = twisting_gain(e1, e1 - self.prev_err[0], p.lambda_m2, p.lambda_big_m2);
                let l4 = twisting_gain(e3, e3 - self.prev_err[1], p.lambda_m4, p.lambda_big_m4);
                // Semi-implicit Euler of ż1 = z2: a correction h χ2 on z2 moves z1 by h² χ2
                // within the same period; the multiplier is solved so that the new error is on
                // the boundary or zero.
                let h2 = dt * dt * c;
                let s2 = implicit_sign(e1, h2 * l2);
                let s4 = implicit_sign(e3, h2 * l4);
                let s5 = implicit_sign(e5, dt * c * p.lambda5);
                let s6 = implicit_sign(e6, dt * c * p.lambda6);
                let chi2 = -l2 * s2;
                let chi4 = -l4 * s4;
                let dz = SVector::<f64, 6>::from_column_slice(&[
                    dt * dt * chi2,
                    dt * chi2,
                    dt * dt * chi4,
                    dt * chi4,
                    -dt * p.lambda5 * s5,
                    -dt * p.lambda6 * s6,
                ]);
                self.x_hat = self.correct(&pred, &ev, c, &dz)?;
                self.prev_err = Vector2::new(e1, e3);
                self.diag.det = det;
                self.diag.correction_scale = c;
            }
        }
        self.last = Some(*m);
        if !self.x_hat.iter().all(|v| v.is_finite()) {
            return Err(ObserverFault {
                cause: format!("non-finite estimate (det dPhi/dx = {:e})", self.diag.det),
            });
        }
        Ok(())
    }

    fn impact(&mut self, torque: &Vector2<f64>, dt: f64) -> Result<StateVector, ObserverFault> {
        let (pred, plus) = impact_estimate(&self.model, &self.x_hat, torque, dt, &mut self.trig)?;
        self.x_hat = plus;
        self.prev_err = Vector2::zeros();
        self.last = None;
        Ok(pred)
    }

    fn diagnostics(&self) -> ObserverDiagnostics {
        self.diag
    }

    fn reset(&mut self) {
        *self = Self::new(self.model.clone(), self.params, self.x_hat0)
            .expect("the gains were validated when the observer was built");
    }
}
