//! Observer 2: the step-by-step sliding-mode observer of section IV.3, eqs. (31)-(46), from the
//! joint angles only.
//!
//! In the triangular coordinates `z = Φ33(x) = [δ1, δ̇1, δ̈1, δ2, δ̇2, δ̈2]` (indices {3,3}),
//! switched to `z = Φ42(x) = [δ1, δ̇1, δ̈1, δ1⁽³⁾, δ2, δ̇2]` (indices {4,2}) when
//! `|det dΦ33/dx̂|` first falls to `D_SW` in a step ("Practical point-of-view", IV.3.1) and back
//! at the next impact, each output drives a chain of sliding modes:
//!
//! * stage 1 on the measured coordinate: `χ1 = -Λ1 sign(ẑ1 - y)` with the twisting schedule
//!   `Λ1 ∈ {λ_m, λ_M}` of eq. (34);
//! * stage `j ≥ 2`: `χj = -λj sign(ẑj - z̃j)` with `z̃j = ẑj + E(j-1) χ(j-1)_eq` (eqs. 35-36),
//!   where `χ(j-1)_eq` is the *equivalent* value of the previous injection: the low-pass
//!   filtered sign term (explicit discretization) or the set-valued multiplier itself (implicit
//!   discretization);
//! * `E_j` switches on once stage `j-1` has been on its sliding set for `dwell` seconds
//!   (the step-by-step activation of eqs. 38-42), and stays on.
//!
//! Eq. (33) prints the first stage as `χ̇1 = -Λ1 sign(e1)` (an integral), but its own
//! convergence condition (34), `λ_m > max |e2|`, is the condition of the direct form
//! `χ1 = -Λ1 sign(e1)` with `ė1 = e2 + χ1`; the integral form would need `λ_m > max |ė2|`. We
//! implement the form consistent with (34); see `docs/decisions.md`.

use super::common::{
    Discretization, GainError, impact_estimate, implicit_sign, positive, predict, twisting_gain,
    twisting_pair,
};
use super::observability::{self, ObservabilityMap};
use super::{Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::robots::three_link::trig::TrigCache;
use crate::robots::three_link::{BipedModel, StateVector};
use nalgebra::{SVector, Vector2};
use serde::{Deserialize, Serialize};

/// Gains for indices {3,3} (section IV.3.2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Gains33 {
    /// `λ_m¹` (stage 1 on `δ1`).
    pub lambda_m1: f64,
    /// `λ_M¹`.
    #[serde(rename = "lambda_M1")]
    pub lambda_big_m1: f64,
    /// `λ2` (stage 2 on `δ̇1`).
    pub lambda2: f64,
    /// `λ3` (stage 3 on `δ̈1`).
    pub lambda3: f64,
    /// `λ_m⁴` (stage 1 on `δ2`).
    pub lambda_m4: f64,
    /// `λ_M⁴`.
    #[serde(rename = "lambda_M4")]
    pub lambda_big_m4: f64,
    /// `λ5` (on `δ̇2`).
    pub lambda5: f64,
    /// `λ6` (on `δ̈2`).
    pub lambda6: f64,
}

impl Default for Gains33 {
    fn default() -> Self {
        Self {
            lambda_m1: 2.0,
            lambda_big_m1: 10.0,
            lambda2: 2.0,
            lambda3: 60.0,
            lambda_m4: 2.0,
            lambda_big_m4: 10.0,
            lambda5: 2.0,
            lambda6: 10.0,
        }
    }
}

/// Gains for indices {4,2} (section IV.3.2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Gains42 {
    /// `λ_m¹` (stage 1 on `δ1`).
    pub lambda_m1: f64,
    /// `λ_M¹`.
    #[serde(rename = "lambda_M1")]
    pub lambda_big_m1: f64,
    /// `λ2` (on `δ̇1`).
    pub lambda2: f64,
    /// `λ3` (on `δ̈1`).
    pub lambda3: f64,
    /// `λ4` (on `δ1⁽³⁾`).
    pub lambda4: f64,
    /// `λ_m⁵` (stage 1 on `δ2`).
    pub lambda_m5: f64,
    /// `λ_M⁵`.
    #[serde(rename = "lambda_M5")]
    pub lambda_big_m5: f64,
    /// `λ6` (on `δ̇2`).
    pub lambda6: f64,
}

impl Default for Gains42 {
    fn default() -> Self {
        Self {
            lambda_m1: 2.0,
            lambda_big_m1: 10.0,
            lambda2: 2.0,
            lambda3: 60.0,
            lambda4: 600.0,
            lambda_m5: 2.0,
            lambda_big_m5: 10.0,
            lambda6: 2.0,
        }
    }
}

/// Settings of observer 2.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepByStepParams {
    /// Gains with indices {3,3}.
    pub gains33: Gains33,
    /// Gains with indices {4,2}.
    pub gains42: Gains42,
    /// `D_SW`: `|det dΦ33/dx̂|` at which the indices switch to {4,2} (the paper: 5).
    pub d_sw: f64,
    /// Discretization of the sign terms.
    pub discretization: Discretization,
    /// Time constant of the low-pass filter that extracts the equivalent injection from a sign
    /// term in the explicit discretization (s).
    pub filter_time_constant: f64,
    /// How long a stage must stay on its sliding set before the next stage switches on (s).
    pub dwell: f64,
    /// With the implicit discretization, low-pass filter every equivalent injection (not only
    /// the fourth stage's input): slower, but less sensitive to measurement noise.
    pub filter_all_equivalents: bool,
}

impl Default for StepByStepParams {
    fn default() -> Self {
        Self {
            gains33: Gains33::default(),
            gains42: Gains42::default(),
            d_sw: 5.0,
            discretization: Discretization::default(),
            filter_time_constant: 2e-3,
            dwell: 2e-3,
            filter_all_equivalents: false,
        }
    }
}

impl StepByStepParams {
    /// Checks the gains against the paper's conditions.
    pub fn validate(&self) -> Result<(), GainError> {
        let g = &self.gains33;
        twisting_pair(
            "gains33.lambda_m1",
            g.lambda_m1,
            "gains33.lambda_M1",
            g.lambda_big_m1,
        )?;
        twisting_pair(
            "gains33.lambda_m4",
            g.lambda_m4,
            "gains33.lambda_M4",
            g.lambda_big_m4,
        )?;
        for (f, v) in [
            ("gains33.lambda2", g.lambda2),
            ("gains33.lambda3", g.lambda3),
            ("gains33.lambda5", g.lambda5),
            ("gains33.lambda6", g.lambda6),
        ] {
            positive(f, v)?;
        }
        let g = &self.gains42;
        twisting_pair(
            "gains42.lambda_m1",
            g.lambda_m1,
            "gains42.lambda_M1",
            g.lambda_big_m1,
        )?;
        twisting_pair(
            "gains42.lambda_m5",
            g.lambda_m5,
            "gains42.lambda_M5",
            g.lambda_big_m5,
        )?;
        for (f, v) in [
            ("gains42.lambda2", g.lambda2),
            ("gains42.lambda3", g.lambda3),
            ("gains42.lambda4", g.lambda4),
            ("gains42.lambda6", g.lambda6),
        ] {
            positive(f, v)?;
        }
        positive("d_sw", self.d_sw)?;
        positive("filter_time_constant", self.filter_time_constant)?;
        if !(self.dwell >= 0.0 && self.dwell.is_finite()) {
            return Err(GainError {
                field: "dwell".into(),
                value: self.dwell,
                reason: "must be >= 0 and finite".into(),
            });
        }
        Ok(())
    }
}

/// One chain of sliding modes on one measured output (at most 4 stages).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Chain {
    /// Number of stages (observability index of this output).
    len: usize,
    /// `E_j` latches.
    active: [bool; 4],
    /// Time each stage has been sliding (s).
    sliding_for: [f64; 4],
    /// Equivalent injections `χj_eq`.
    equivalent: [f64; 4],
    /// Previous measured error (for the twisting schedule).
    prev_e: f64,
    /// Previous sliding variable of each stage (explicit sliding detection by sign changes).
    prev_sigma: [f64; 4],
}

impl Chain {
    fn new(len: usize) -> Self {
        let mut c = Self {
            len,
            ..Default::default()
        };
        c.active[0] = true;
        c
    }

    /// Gains `(λm, λM, [λ2, λ3, λ4])` for this chain.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        z: &SVector<f64, 6>,
        base: usize,
        y: f64,
        gains: (f64, f64, [f64; 3]),
        dt: f64,
        p: &StepByStepParams,
        dz: &mut SVector<f64, 6>,
    ) {
        let (lm, big, lam) = gains;
        let implicit = p.discretization == Discretization::Implicit;
        let e1 = z[base] - y;
        let l1 = twisting_gain(e1, e1 - self.prev_e, lm, big);
        self.prev_e = e1;
        // Stage 1 on the measurement.
        let (chi1, sliding1) = if implicit {
            let s = implicit_sign(e1, dt * l1);
            (-l1 * s, s.abs() < 1.0)
        } else {
            // With explicit signs the variable chatters about zero: sliding shows as a sign
            // change from one sample to the next.
            (-l1 * e1.signum(), e1 * self.prev_sigma[0] <= 0.0)
        };
        self.prev_sigma[0] = e1;
        dz[base] = dt * chi1;
        let mut prev_chi = chi1;
        let mut sliding = [false; 4];
        sliding[0] = sliding1;
        for j in 1..self.len {
            // Equivalent value of the previous stage's injection. With implicit signs the
            // multiplier of a sliding stage already is that value, except for the input of the
            // fourth stage (δ1⁽³⁾, {4,2} only): that multiplier is a third finite difference of
            // the measurement, and feeding it raw makes the discrete cascade unstable (errors
            // grow from 1e-9 to 1e-2 rad/s after the switch), so it is low-pass filtered too.
            let eq_prev = if implicit && j < 3 && !p.filter_all_equivalents {
                prev_chi
            } else {
                let a = (dt / p.filter_time_constant).min(1.0);
                self.equivalent[j - 1] += a * (prev_chi - self.equivalent[j - 1]);
                self.equivalent[j - 1]
            };
            if !self.active[j] {
                prev_chi = 0.0;
                continue;
            }
            // ẑj - z̃j = -E(j-1) χ(j-1)_eq.
            let sigma = -eq_prev;
            let l = lam[j - 1];
            let (chi, sl) = if implicit {
                let s = implicit_sign(sigma, dt * l);
                (-l * s, s.abs() < 1.0)
            } else {
                (-l * sigma.signum(), sigma * self.prev_sigma[j] <= 0.0)
            };
            self.prev_sigma[j] = sigma;
            sliding[j] = sl;
            dz[base + j] = dt * chi;
            prev_chi = chi;
        }
        // Step-by-step activation: stage j+1 on once stage j has slid for `dwell`.
        for j in 0..self.len {
            if self.active[j] && sliding[j] {
                self.sliding_for[j] += dt;
            } else {
                self.sliding_for[j] = 0.0;
            }
            if j + 1 < self.len && self.active[j] && self.sliding_for[j] >= p.dwell {
                self.active[j + 1] = true;
            }
        }
    }
}

/// Its registry name.
pub const NAME: &str = "step-by-step";

/// Observer 2.
#[derive(Clone, Debug)]
pub struct StepByStepObserver {
    model: BipedModel,
    /// Settings (validated by [`StepByStepObserver::new`]).
    params: StepByStepParams,
    x_hat: StateVector,
    /// The initial estimate, for [`StateObserver::reset`].
    x_hat0: StateVector,
    /// `true` while in indices {4,2}.
    switched: bool,
    chains: [Chain; 2],
    last: Option<Measurement>,
    diag: ObserverDiagnostics,
    /// `sin_cos` of the estimate's angles, kept across samples (see [`TrigCache`]).
    trig: TrigCache,
}

impl StepByStepObserver {
    /// A new observer with initial estimate `x_hat0` (just before an impact).
    pub fn new(
        model: BipedModel,
        params: StepByStepParams,
        x_hat0: StateVector,
    ) -> Result<Self, GainError> {
        params.validate()?;
        Ok(Self {
            model,
            params,
            x_hat: x_hat0,
            x_hat0,
            switched: false,
            chains: [Chain::new(3), Chain::new(3)],
            last: None,
            diag: ObserverDiagnostics::NONE,
            trig: TrigCache::new(),
        })
    }

    /// The settings (validated when the observer was built).
    pub fn params(&self) -> &StepByStepParams {
        &self.params
    }

    fn map(&self) -> ObservabilityMap {
        if self.switched {
            ObservabilityMap::Phi42
        } else {
            ObservabilityMap::Phi33
        }
    }

    fn switch_to_42(&mut self) {
        self.switched = true;
        // Chain 1 gains a stage (δ1⁽³⁾), chain 2 loses δ̈2; the shared stages keep their state.
        self.chains[0].len = 4;
        self.chains[1].len = 2;
        self.chains[1].active[2] = false;
        self.chains[1].equivalent[2] = 0.0;
    }

    fn correction(
        &mut self,
        x: &StateVector,
        y: Vector2<f64>,
        dt: f64,
    ) -> Result<StateVector, ObserverFault> {
        let mut ev = observability::evaluate_cached(&self.model, self.map(), x, &mut self.trig);
        let switch = !self.switched && ev.det().abs() <= self.params.d_sw;
        if switch {
            self.switch_to_42();
            ev = observability::evaluate_cached(&self.model, self.map(), x, &mut self.trig);
        }
        let det = ev.det();
        let p = self.params;
        let mut dz = SVector::<f64, 6>::zeros();
        let (g1, g2, base2) = if self.switched {
            let g = p.gains42;
            (
                (
                    g.lambda_m1,
                    g.lambda_big_m1,
                    [g.lambda2, g.lambda3, g.lambda4],
                ),
                (g.lambda_m5, g.lambda_big_m5, [g.lambda6, 0.0, 0.0]),
                4,
            )
        } else {
            let g = p.gains33;
            (
                (g.lambda_m1, g.lambda_big_m1, [g.lambda2, g.lambda3, 0.0]),
                (g.lambda_m4, g.lambda_big_m4, [g.lambda5, g.lambda6, 0.0]),
                3,
            )
        };
        self.chains[0].step(&ev.z, 0, y[0], g1, dt, &p, &mut dz);
        self.chains[1].step(&ev.z, base2, y[1], g2, dt, &p, &mut dz);
        self.diag = ObserverDiagnostics {
            det: Some(det),
            switched: switch,
            correction_scale: 1.0,
        };
        let indices = if self.switched { [4, 2] } else { [3, 3] };
        let dx = ev.solve(&dz).ok_or_else(|| ObserverFault {
            cause: format!(
                "observability Jacobian of indices {indices:?} singular (det = {det:e})"
            ),
        })?;
        Ok(x + dx)
    }

    /// Whether the observer runs with indices {4,2}.
    pub fn is_switched(&self) -> bool {
        self.switched
    }
}

impl StateObserver for StepByStepObserver {
    fn name(&self) -> &'static str {
        NAME
    }

    fn uses_velocities(&self) -> bool {
        false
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
        match self.params.discretization {
            Discretization::Explicit => {
                let Some(last) = self.last else {
                    self.x_hat = predict(&self.model, &self.x_hat, torque, dt, &mut self.trig);
                    self.last = Some(*m);
                    return Ok(());
                };
                let x0 = self.x_hat;
                // Correction from the last sample, added to the prediction.
                let corrected = self.correction(&x0, last.q_rel, dt)?;
                let pred = predict(&self.model, &x0, torque, dt, &mut self.trig);
                self.x_hat = pred + (corrected - x0);
            }
            Discretization::Implicit => {
                let pred = predict(&self.model, &self.x_hat, torque, dt, &mut self.trig);
                self.x_hat = self.correction(&pred, m.q_rel, dt)?;
            }
        }
        self.last = Some(*m);
        if !self.x_hat.iter().all(|v| v.is_finite()) {
            return Err(ObserverFault {
                cause: format!("non-finite estimate (det = {:e})", self.diag.det_or_zero()),
            });
        }
        Ok(())
    }

    fn impact(&mut self, torque: &Vector2<f64>, dt: f64) -> Result<StateVector, ObserverFault> {
        let (pred, plus) = impact_estimate(&self.model, &self.x_hat, torque, dt, &mut self.trig)?;
        self.x_hat = plus;
        // Back to indices {3,3} for the new step; the activation latches are kept (the errors
        // have converged), the equivalent injections restart from zero.
        let keep = [self.chains[0].active, self.chains[1].active];
        self.chains = [Chain::new(3), Chain::new(3)];
        for c in 0..2 {
            for j in 0..3 {
                self.chains[c].active[j] = keep[c][j];
            }
        }
        self.switched = false;
        self.last = None;
        // The new step's first sample reads the estimate just relabelled: no switch at it.
        self.diag.switched = false;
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
        self.switched = false;
        self.chains = [Chain::new(3), Chain::new(3)];
        self.last = None;
        self.diag = ObserverDiagnostics::NONE;
        self.trig = TrigCache::new();
    }
}
