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

use super::common::{
    Discretization, GainError, impact_estimate, implicit_sign, positive, predict, twisting_gain,
    twisting_pair,
};
use super::ekf::{MEASUREMENT_VARIANCE_FLOOR, MeasurementNoise};
use super::observability::{self, ObservabilityMap};
use super::{Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::robots::three_link::trig::TrigCache;
use crate::robots::three_link::{BipedModel, StateVector};
use nalgebra::{SVector, Vector2};
use serde::{Deserialize, Serialize};

/// How observer 1 crosses the observability singularity `det dΦ/dx = 0`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Singularity {
    /// Proposition 2: no correction (a pure estimator) while `|det| < threshold`.
    Prop2 {
        /// `|det dΦ/dx|` below which the correction is switched off (default 0.5, as
        /// `--singularity prop2`).
        #[serde(default = "default_prop2_threshold")]
        threshold: f64,
    },
    /// Proposition 3, eq. (27): correction scaled by `|det| / D_min` while `|det| < D_min`.
    Prop3 {
        /// `D_min` (the paper: 5, the default).
        #[serde(default = "default_d_min")]
        d_min: f64,
    },
}

fn default_prop2_threshold() -> f64 {
    0.5
}
fn default_d_min() -> f64 {
    5.0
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
    /// Adaptive scaling of the twisting gains to the measurement noise ([`AdaptiveGains`]);
    /// absent: the paper's constant gains. The `smo-adaptive` estimator always adapts, with
    /// these settings or their defaults.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveGains>,
}

/// The gain adaptation of Plestan, Shtessel, Brégeault & Poznyak, "New methodologies for
/// adaptive sliding mode control", Int. J. Control 83(9), 2010, eq. (9) in its relative form:
/// each twisting pair `(λ_m, λ_M)` is multiplied by a scale `k ∈ [min_scale, 1]` with
/// `k̇ = k sign(|ē| - ε) / time_constant`, `ē` the measured-velocity error low-pass filtered
/// over `time_constant`. The gain grows while the error is outside the accuracy band `ε` (the
/// transient: the paper's gains) and shrinks while it is inside, towards the smallest gain that
/// keeps it there, so that the injection stops amplifying the noise once the estimate has
/// converged. `ε` is matched to the noise: one standard deviation of the velocity reading's
/// error as the EKF models it ([`crate::observer::ekf::MeasurementNoise::from_sensor`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdaptiveGains {
    /// The accuracy band `ε` on `|δ̂̇ - δ̇|` (rad/s); absent: matched to the sensor.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    /// Time constant of the scale's growth and decay and of the error filter (s).
    pub time_constant: f64,
    /// The smallest scale.
    pub min_scale: f64,
}

impl Default for AdaptiveGains {
    fn default() -> Self {
        Self {
            epsilon: None,
            // A tenth of the paper's step (about 0.5 s): the gains come back within a fraction
            // of a step when the error leaves its band.
            time_constant: 0.05,
            // λ_m = 0.1, λ_M = 0.5 on the paper's gains: in a probe run under the angle guard,
            // observer 1 with these constant gains, started at the true state, walked 20 steps
            // on 4096-count encoders with differentiated velocities, and with gains 10 times
            // smaller fell. That guard turned out not to judge the estimate (the same observer
            // "walks" 60 steps there with e_ψ = 0.77 rad at the impacts; docs/decisions.md §22),
            // so the floor rests on a weak probe; it is the one number taken from a run.
            min_scale: 0.01,
        }
    }
}

impl AdaptiveGains {
    fn validate(&self) -> Result<(), GainError> {
        if let Some(e) = self.epsilon {
            positive("adaptive.epsilon", e)?;
        }
        positive("adaptive.time_constant", self.time_constant)?;
        positive("adaptive.min_scale", self.min_scale)?;
        if self.min_scale > 1.0 {
            return Err(GainError {
                field: "adaptive.min_scale".into(),
                value: self.min_scale,
                reason: "must be <= 1 (the scale multiplies the paper's gains)".into(),
            });
        }
        Ok(())
    }
}

/// The adaptation's state for the two measured velocities.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Adaptation {
    settings: AdaptiveGains,
    /// `ε` (rad/s), resolved.
    epsilon: f64,
    /// Scales of `(λ_m2, λ_M2)` and `(λ_m4, λ_M4)`.
    scale: [f64; 2],
    /// Filtered `|e1|`, `|e3|` (rad/s).
    filtered: [f64; 2],
}

impl Adaptation {
    fn new(settings: AdaptiveGains, epsilon: f64) -> Self {
        Self {
            settings,
            epsilon,
            scale: [1.0; 2],
            filtered: [0.0; 2],
        }
    }

    /// Advances the scales by one sample with the velocity errors `e` and returns them.
    fn advance(&mut self, e: [f64; 2], dt: f64) -> [f64; 2] {
        let tc = self.settings.time_constant;
        let a = (dt / tc).min(1.0);
        let grow = (dt / tc).exp();
        for i in 0..2 {
            self.filtered[i] += a * (e[i].abs() - self.filtered[i]);
            let k = if self.filtered[i] > self.epsilon {
                self.scale[i] * grow
            } else {
                self.scale[i] / grow
            };
            self.scale[i] = k.clamp(self.settings.min_scale, 1.0);
        }
        self.scale
    }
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
            adaptive: None,
        }
    }
}

impl TwistingParams {
    /// Checks the paper's convergence conditions on the gains.
    pub fn validate(&self) -> Result<(), GainError> {
        twisting_pair("lambda_m2", self.lambda_m2, "lambda_M2", self.lambda_big_m2)?;
        twisting_pair("lambda_m4", self.lambda_m4, "lambda_M4", self.lambda_big_m4)?;
        positive("lambda5", self.lambda5)?;
        positive("lambda6", self.lambda6)?;
        if let Some(a) = &self.adaptive {
            a.validate()?;
        }
        match self.singularity {
            Singularity::Prop2 { threshold } => positive("singularity.threshold", threshold),
            Singularity::Prop3 { d_min } => positive("singularity.d_min", d_min),
        }
    }
}

/// Observer 1's registry name.
pub const NAME: &str = "smo";
/// Observer 1 with adapted twisting gains: its registry name.
pub const NAME_ADAPTIVE: &str = "smo-adaptive";

impl TwistingObserver {
    /// Observer 1 as a scenario configures it: `adaptive` forces the gain adaptation on
    /// (`smo-adaptive`), which `[observer.smo.adaptive]` also turns on for `smo`; an absent
    /// adaptive `ε` is matched to the sensor, the standard deviation of its velocity error
    /// (`noise.velocity`, [`MeasurementNoise`]).
    pub fn configured(
        model: BipedModel,
        mut params: TwistingParams,
        noise: &MeasurementNoise,
        x0: StateVector,
        adaptive: bool,
    ) -> Result<Self, GainError> {
        if adaptive {
            params.adaptive = Some(params.adaptive.unwrap_or_default());
        }
        if let Some(a) = &mut params.adaptive {
            a.epsilon.get_or_insert_with(|| noise.velocity.sqrt());
        }
        let mut obs = TwistingObserver::new(model, params, x0)?;
        obs.adaptive_name = adaptive;
        Ok(obs)
    }
}

/// Observer 1.
#[derive(Clone, Debug)]
pub struct TwistingObserver {
    model: BipedModel,
    /// Gains (validated by [`TwistingObserver::new`]).
    params: TwistingParams,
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
    /// The gain adaptation, when on.
    adaptation: Option<Adaptation>,
    /// Whether it was built as `smo-adaptive` (its name in outputs).
    adaptive_name: bool,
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
            diag: ObserverDiagnostics::NONE,
            trig: TrigCache::new(),
            // `ε` given, or (no sensor is known here) the ideal sensor's floor; the registry's
            // constructors match an absent `ε` to the scenario's sensor first.
            adaptation: params.adaptive.map(|a| {
                Adaptation::new(a, a.epsilon.unwrap_or(MEASUREMENT_VARIANCE_FLOOR.sqrt()))
            }),
            adaptive_name: false,
        })
    }

    /// The current scales of the two twisting pairs (1 without adaptation).
    pub fn gain_scales(&self) -> [f64; 2] {
        self.adaptation.map_or([1.0; 2], |a| a.scale)
    }

    /// The gains (validated when the observer was built).
    pub fn params(&self) -> &TwistingParams {
        &self.params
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

    /// The scales of the twisting pairs at this sample: advanced by the velocity errors `e`
    /// when adapting, else 1.
    fn scales(&mut self, e: [f64; 2], dt: f64) -> [f64; 2] {
        match &mut self.adaptation {
            Some(a) => a.advance(e, dt),
            None => [1.0; 2],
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
        if self.adaptive_name {
            NAME_ADAPTIVE
        } else {
            NAME
        }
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
                let k = self.scales([e1, e3], dt);
                let l2 =
                    k[0] * twisting_gain(e1, e1 - self.prev_err[0], p.lambda_m2, p.lambda_big_m2);
                let l4 =
                    k[1] * twisting_gain(e3, e3 - self.prev_err[1], p.lambda_m4, p.lambda_big_m4);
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
                self.diag.det = Some(det);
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
                let k = self.scales([e1, e3], dt);
                let l2 =
                    k[0] * twisting_gain(e1, e1 - self.prev_err[0], p.lambda_m2, p.lambda_big_m2);
                let l4 =
                    k[1] * twisting_gain(e3, e3 - self.prev_err[1], p.lambda_m4, p.lambda_big_m4);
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
                self.diag.det = Some(det);
                self.diag.correction_scale = c;
            }
        }
        self.last = Some(*m);
        if !self.x_hat.iter().all(|v| v.is_finite()) {
            return Err(ObserverFault {
                cause: format!(
                    "non-finite estimate (det dPhi/dx = {:e})",
                    self.diag.det_or_zero()
                ),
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

    fn initial_estimate(&self) -> StateVector {
        self.x_hat0
    }

    fn reset(&mut self, x_hat0: &StateVector) {
        self.x_hat = *x_hat0;
        self.prev_err = Vector2::zeros();
        self.last = None;
        self.diag = ObserverDiagnostics::NONE;
        self.trig = TrigCache::new();
        if let Some(a) = &mut self.adaptation {
            *a = Adaptation::new(a.settings, a.epsilon);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gain_scale_shrinks_inside_the_band_and_grows_outside_it() {
        let settings = AdaptiveGains {
            epsilon: Some(1e-2),
            time_constant: 0.05,
            min_scale: 0.01,
        };
        let dt = 1e-4;
        let mut a = Adaptation::new(settings, 1e-2);
        // Outside the band from the start: the scale stays at the paper's gains (clamped at 1).
        for _ in 0..1000 {
            a.advance([1.0, -1.0], dt);
        }
        assert_eq!(a.scale, [1.0, 1.0]);
        // Inside it: the filtered error decays below ε within a few time constants, then the
        // scale falls like exp(-t / T) down to the floor, and stays there.
        let mut a = Adaptation::new(settings, 1e-2);
        let mut n_inside = 0usize;
        for _ in 0..20_000 {
            a.advance([1e-3, 1e-3], dt);
            n_inside += 1;
            let expected = (-(n_inside as f64) * dt / settings.time_constant)
                .exp()
                .max(settings.min_scale);
            assert!(
                (a.scale[0] - expected).abs() < 1e-9 * expected.max(1e-3),
                "{} vs {expected} after {n_inside} samples",
                a.scale[0]
            );
        }
        assert_eq!(a.scale[0], settings.min_scale);
        // The error leaves the band: the filter follows within about T and the scale grows
        // back by e per time constant.
        let mut grew = None;
        for k in 1..=20_000 {
            a.advance([0.1, 1e-3], dt);
            if a.scale[0] >= 1.0 {
                grew = Some(k as f64 * dt);
                break;
            }
        }
        let t = grew.expect("the scale returns to the paper's gains");
        // ln(100) T = 0.23 s of growth, plus the filter's delay to cross ε (≈ 0.1 T).
        assert!(t > 0.23 && t < 0.25, "{t}");
        assert_eq!(a.scale[1], settings.min_scale);
    }

    #[test]
    fn bad_adaptation_settings_name_the_field() {
        let mut p = TwistingParams {
            adaptive: Some(AdaptiveGains {
                min_scale: 2.0,
                ..Default::default()
            }),
            ..Default::default()
        };
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "adaptive.min_scale");
        assert!(e.to_string().contains("must be <= 1"), "{e}");
        p.adaptive = Some(AdaptiveGains {
            epsilon: Some(-1.0),
            ..Default::default()
        });
        assert_eq!(p.validate().unwrap_err().field, "adaptive.epsilon");
    }
}
