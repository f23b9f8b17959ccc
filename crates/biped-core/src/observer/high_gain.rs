//! A high-gain observer from the joint angles only, on observer 2's observability map
//! `z = Φ33(x) = [δ1, δ̇1, δ̈1, δ2, δ̇2, δ̈2]` (issue 13, item 4c).
//!
//! **Form.** The mass matrix and the input matrix depend on the joint angles only, so
//! `g(x) = D⁻¹(δ) B` is a function of the measurement, and in the coordinates `z = Φ33(x)` the
//! biped is in the block-triangular observable form of Hammouri & Farza (2003) with indices
//! {3,3}: `ż = A z + φ(z, u)`, `y = C z = [z1, z4]`, `A` two chains of three integrators,
//! `φ2 = g_1(y) u`, `φ5 = g_2(y) u` functions of the output only, `φ3`, `φ6` of everything. The
//! observer of Gauthier, Hammouri & Othman (1992, IEEE TAC 37(6)) for that form, written in the
//! original coordinates, is
//!
//! `x̂̇ = f(x̂) + g(x̂) Γ + [∂Φ33/∂x(x̂)]⁻¹ K_θ (y − C Φ33(x̂))`,
//!
//! with `K_θ = Δ_θ⁻¹ S_1⁻¹ Cᵀ = S_θ⁻¹ Cᵀ` (`S_θ` the solution of `θ S + Aᵀ S + S A = Cᵀ C`): per
//! chain `[3θ, 3θ², θ³]`, every pole of the linear part of the error dynamics at `-θ`. Since the
//! outputs are joint angles, `C Φ33(x̂) = [δ̂1, δ̂2]`. Grizzle, Choi, Hammouri & Morris (MMAR
//! 2007) stabilised RABBIT-like gaits without orientation measurement with observers of this
//! kind.
//!
//! **Singularity.** `det ∂Φ33/∂x` crosses zero once in every step (0.264 s after the impact on
//! the cycle, `docs/results.md`). [`HighGainSingularity`] chooses how it is crossed: by
//! switching to `Φ42` as observer 2 does (the default, with the gains of chains of four and two
//! integrators, again all poles at `-θ`), or by a damped inverse of the 2×2 block of the
//! Jacobian on `(ψ̇, ψ)` that stays bounded through the singularity.
//!
//! **Discretization.** Between two samples the observer ODE is integrated by classical RK4
//! (`substeps` steps per period) with the torque held, the measured angles interpolated
//! linearly between the two samples (in the first period after an impact, from the estimate's
//! own angles `δ̂⁺` at the contact, since the velocities jump there), and the correction's matrix `[∂Φ/∂x]⁻¹ K_θ`
//! evaluated once per period at the estimate of the last sample. The linear part of the error
//! dynamics has a triple (or quadruple) pole at `-θ`, on which RK4 is stable for
//! `θ h_sub < 2.785` (`h_sub = h / substeps`): at 10 kHz with one substep, up to
//! `θ ≈ 27 800 rad/s`, far above any `θ` the noise allows (`docs/decisions.md`).

use super::common::{GainError, impact_estimate, positive};
use super::observability::{self, MapEval, ObservabilityMap};
use super::{Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::control::generalised;
use crate::robots::three_link::trig::TrigCache;
use crate::robots::three_link::{BipedModel, StateVector};
use nalgebra::{SVector, Vector2};
use serde::{Deserialize, Serialize};

/// RK4's stability limit on the negative real axis: `|R(z)| < 1` for `z ∈ (-2.785, 0)`.
pub const RK4_REAL_STABILITY_LIMIT: f64 = 2.785;

/// How the high-gain observer crosses the singularity of `Φ33`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum HighGainSingularity {
    /// Observer 2's answer: at the first sample of a step where `|det ∂Φ33/∂x̂| <= d_sw`, switch
    /// to `Φ42 = [δ1, δ̇1, δ̈1, δ1⁽³⁾, δ2, δ̇2]` (never singular on the gait) with gains
    /// `[4θ, 6θ², 4θ³, θ⁴]` and `[2θ, θ²]`; back to `Φ33` at the impact.
    Switch {
        /// `|det ∂Φ33/∂x̂|` at which the map switches (observer 2's `D_SW`: 5).
        #[serde(default = "default_d_sw")]
        d_sw: f64,
    },
    /// Stay on `Φ33` and solve the 2×2 block `B` of `∂Φ33/∂x` on `(ψ̇, ψ)` by the damped
    /// inverse `Bᵀ (B Bᵀ + μ² I)⁻¹`: the exact inverse where `B`'s singular values are large
    /// against `μ`, and no correction along the direction that becomes unobservable, so the
    /// correction stays bounded and continuous through `det = 0`.
    Damped {
        /// `μ`, in the units of `B`'s singular values (rad/s² per rad).
        #[serde(default = "default_mu")]
        mu: f64,
    },
}

fn default_d_sw() -> f64 {
    5.0
}
fn default_mu() -> f64 {
    2.0
}

impl Default for HighGainSingularity {
    fn default() -> Self {
        HighGainSingularity::Switch { d_sw: 5.0 }
    }
}

/// Settings of the high-gain observer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HighGainParams {
    /// `θ` (rad/s): every pole of the linear part of the error dynamics is at `-θ`.
    pub theta: f64,
    /// How the singularity of `Φ33` is crossed.
    pub singularity: HighGainSingularity,
    /// RK4 steps per sample period.
    pub substeps: u32,
}

impl Default for HighGainParams {
    fn default() -> Self {
        Self {
            theta: 70.0,
            singularity: HighGainSingularity::default(),
            substeps: 1,
        }
    }
}

impl HighGainParams {
    /// Checks the settings; the RK4 stability bound on `θ` is checked by
    /// [`HighGainParams::validate_at`], which knows the sample period.
    pub fn validate(&self) -> Result<(), GainError> {
        positive("theta", self.theta)?;
        match self.singularity {
            HighGainSingularity::Switch { d_sw } => positive("singularity.d_sw", d_sw)?,
            HighGainSingularity::Damped { mu } => positive("singularity.mu", mu)?,
        }
        if self.substeps == 0 || self.substeps > 1000 {
            return Err(GainError {
                field: "substeps".into(),
                value: self.substeps as f64,
                reason: "must be in 1..=1000".into(),
            });
        }
        Ok(())
    }

    /// [`HighGainParams::validate`], and RK4's stability on the error dynamics' poles at `-θ`
    /// with the sample period `h`: `θ h / substeps < 2.785`.
    pub fn validate_at(&self, h: f64) -> Result<(), GainError> {
        self.validate()?;
        let z = self.theta * h / self.substeps as f64;
        if z.is_nan() || z >= RK4_REAL_STABILITY_LIMIT {
            return Err(GainError {
                field: "theta".into(),
                value: self.theta,
                reason: format!(
                    "RK4 with {} substep(s) of a {h:e} s period is unstable on poles at -theta: \
                     theta h / substeps = {z:.3} must be < {RK4_REAL_STABILITY_LIMIT} (raise \
                     substeps or the sample rate)",
                    self.substeps
                ),
            });
        }
        Ok(())
    }
}

/// Its registry name.
pub const NAME: &str = "high-gain";

/// Binomial gains `C(n, j) θʲ`, `j = 1..n`, of a chain of `n` integrators with every pole at
/// `-θ` (`S_θ⁻¹ Cᵀ` of Gauthier, Hammouri & Othman).
fn chain_gains(n: usize, theta: f64) -> [f64; 4] {
    let mut k = [0.0; 4];
    let mut binom = 1.0;
    let mut pow = 1.0;
    for (j, kj) in k.iter_mut().enumerate().take(n) {
        binom = binom * (n - j) as f64 / (j + 1) as f64;
        pow *= theta;
        *kj = binom * pow;
    }
    k
}

/// Rows of a map as `(row, state component)` for the four measured coordinates, and the two
/// computed rows.
fn rows(map: ObservabilityMap) -> ([(usize, usize); 4], [usize; 2]) {
    match map {
        // [δ1, δ̇1, δ̈1, δ2, δ̇2, δ̈2]
        ObservabilityMap::Phi33 => ([(0, 3), (1, 0), (3, 4), (4, 1)], [2, 5]),
        // [δ1, δ̇1, δ̈1, δ1⁽³⁾, δ2, δ̇2]
        ObservabilityMap::Phi42 => ([(0, 3), (1, 0), (4, 4), (5, 1)], [2, 3]),
        // [δ̇1, δ̈1, δ̇2, δ̈2, δ1, δ2] (not used by this observer)
        ObservabilityMap::Phi2211 => ([(0, 0), (2, 1), (4, 3), (5, 4)], [1, 3]),
    }
}

/// The columns `ψ̇, ψ` of the 2×2 block.
const FREE: [usize; 2] = [2, 5];

/// `[∂Φ/∂x]⁻¹ dz` with the 2×2 block on `(ψ̇, ψ)` inverted exactly (`mu = 0`) or by the damped
/// inverse `Bᵀ (B Bᵀ + μ² I)⁻¹`. Also returns the damping's factor on `B`'s weakest direction,
/// `σ_min² / (σ_min² + μ²)` (1 when exact). `None` if the block is singular and `mu = 0`.
fn solve(
    ev: &MapEval,
    map: ObservabilityMap,
    dz: &SVector<f64, 6>,
    mu: f64,
) -> Option<(SVector<f64, 6>, f64)> {
    let (meas, comp) = rows(map);
    let j = &ev.jacobian;
    let mut dx = SVector::<f64, 6>::zeros();
    for (r, c) in meas {
        dx[c] = dz[r];
    }
    let rhs = comp.map(|r| dz[r] - meas.iter().map(|&(_, c)| j[(r, c)] * dx[c]).sum::<f64>());
    let [a, b] = comp;
    let (b11, b12, b21, b22) = (
        j[(a, FREE[0])],
        j[(a, FREE[1])],
        j[(b, FREE[0])],
        j[(b, FREE[1])],
    );
    if mu == 0.0 {
        let det = b11 * b22 - b12 * b21;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        dx[FREE[0]] = (rhs[0] * b22 - b12 * rhs[1]) / det;
        dx[FREE[1]] = (b11 * rhs[1] - b21 * rhs[0]) / det;
        return Some((dx, 1.0));
    }
    // M = B Bᵀ + μ² I (symmetric), w = M⁻¹ rhs, block = Bᵀ w.
    let m2 = mu * mu;
    let (m11, m12, m22) = (
        b11 * b11 + b12 * b12 + m2,
        b11 * b21 + b12 * b22,
        b21 * b21 + b22 * b22 + m2,
    );
    let dm = m11 * m22 - m12 * m12;
    if dm <= 0.0 || !dm.is_finite() {
        return None;
    }
    let w = [
        (m22 * rhs[0] - m12 * rhs[1]) / dm,
        (m11 * rhs[1] - m12 * rhs[0]) / dm,
    ];
    dx[FREE[0]] = b11 * w[0] + b21 * w[1];
    dx[FREE[1]] = b12 * w[0] + b22 * w[1];
    // Smallest singular value of B from the eigenvalues of B Bᵀ.
    let (p11, p22) = (m11 - m2, m22 - m2);
    let tr = p11 + p22;
    let detp = p11 * p22 - m12 * m12;
    let s2 = 0.5 * (tr - (tr * tr - 4.0 * detp).max(0.0).sqrt());
    Some((dx, s2 / (s2 + m2)))
}

/// The high-gain observer.
#[derive(Clone, Debug)]
pub struct HighGainObserver {
    model: BipedModel,
    /// Settings (validated by [`HighGainObserver::new`]).
    params: HighGainParams,
    x_hat: StateVector,
    /// The initial estimate, for [`StateObserver::reset`].
    x_hat0: StateVector,
    /// `true` while on `Φ42` (switching mode).
    switched: bool,
    /// The joint angles at the start of the coming period: the last sample within a step, the
    /// estimate's own `δ̂⁺` after an impact, `None` before the first sample.
    last_y: Option<Vector2<f64>>,
    /// No sample seen since the observer was built or reset: the first one sets `δ̂ = y`.
    fresh: bool,
    diag: ObserverDiagnostics,
    /// `sin_cos` of the estimate's angles, kept across samples (see [`TrigCache`]).
    trig: TrigCache,
}

impl HighGainObserver {
    /// A new observer with initial estimate `x_hat0` (just before an impact).
    pub fn new(
        model: BipedModel,
        params: HighGainParams,
        x_hat0: StateVector,
    ) -> Result<Self, GainError> {
        params.validate()?;
        Ok(Self {
            model,
            params,
            x_hat: x_hat0,
            x_hat0,
            switched: false,
            last_y: None,
            fresh: true,
            diag: ObserverDiagnostics::NONE,
            trig: TrigCache::new(),
        })
    }

    /// The settings (validated when the observer was built).
    pub fn params(&self) -> &HighGainParams {
        &self.params
    }

    /// Whether the observer runs on `Φ42` (switching mode, after the switch in this step).
    pub fn is_switched(&self) -> bool {
        self.switched
    }

    fn map(&self) -> ObservabilityMap {
        if self.switched {
            ObservabilityMap::Phi42
        } else {
            ObservabilityMap::Phi33
        }
    }

    /// The correction's matrix at `x`: the columns `[∂Φ/∂x]⁻¹ k_1` and `[∂Φ/∂x]⁻¹ k_2` that
    /// multiply the innovations `y1 - δ̂1`, `y2 - δ̂2`.
    fn gain_columns(
        &mut self,
        x: &StateVector,
    ) -> Result<(SVector<f64, 6>, SVector<f64, 6>), ObserverFault> {
        let p = self.params;
        let mut ev = observability::evaluate_cached(&self.model, self.map(), x, &mut self.trig);
        let switch = match p.singularity {
            HighGainSingularity::Switch { d_sw } => !self.switched && ev.det().abs() <= d_sw,
            HighGainSingularity::Damped { .. } => false,
        };
        if switch {
            self.switched = true;
            ev = observability::evaluate_cached(&self.model, self.map(), x, &mut self.trig);
        }
        let map = self.map();
        let mu = match p.singularity {
            HighGainSingularity::Damped { mu } => mu,
            HighGainSingularity::Switch { .. } => 0.0,
        };
        // Chain lengths and the first row of each chain.
        let (n1, n2, base2) = if self.switched { (4, 2, 4) } else { (3, 3, 3) };
        let (k1, k2) = (chain_gains(n1, p.theta), chain_gains(n2, p.theta));
        let mut dz1 = SVector::<f64, 6>::zeros();
        let mut dz2 = SVector::<f64, 6>::zeros();
        for j in 0..n1 {
            dz1[j] = k1[j];
        }
        for j in 0..n2 {
            dz2[base2 + j] = k2[j];
        }
        let det = ev.det();
        let singular = || ObserverFault {
            cause: format!(
                "observability Jacobian of {} singular (det = {det:e})",
                map.name()
            ),
        };
        let (m1, s) = solve(&ev, map, &dz1, mu).ok_or_else(singular)?;
        let (m2, _) = solve(&ev, map, &dz2, mu).ok_or_else(singular)?;
        self.diag = ObserverDiagnostics {
            det: Some(det),
            switched: switch,
            correction_scale: s,
        };
        Ok((m1, m2))
    }
}

impl StateObserver for HighGainObserver {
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
        let y1 = m.q_rel;
        if self.fresh {
            // The encoders give the joint angles: start the measured coordinates there, which
            // removes the largest source of peaking (an initial error on `z1`, `z4` is
            // multiplied by `θ²`, `θ³` in `ż3`, `ż6`).
            self.x_hat[3] = y1[0];
            self.x_hat[4] = y1[1];
            self.fresh = false;
        }
        // y(s) on the period, s ∈ [0, 1]: the line from the start value to this sample.
        let y0 = self.last_y.unwrap_or(y1);
        let (c1, c2) = self.gain_columns(&self.x_hat.clone())?;
        let tau = generalised(torque);
        let n = self.params.substeps;
        let hs = dt / n as f64;
        let mut x = self.x_hat;
        for i in 0..n {
            let s0 = i as f64 / n as f64;
            let ds = 1.0 / n as f64;
            let rhs = |x: &StateVector, s: f64, trig: &mut TrigCache| {
                let y = y0 + (y1 - y0) * s;
                self.model.flow_cached(x, &tau, trig) + c1 * (y[0] - x[3]) + c2 * (y[1] - x[4])
            };
            let k1 = rhs(&x, s0, &mut self.trig);
            let k2 = rhs(&(x + k1 * (hs / 2.0)), s0 + ds / 2.0, &mut self.trig);
            let k3 = rhs(&(x + k2 * (hs / 2.0)), s0 + ds / 2.0, &mut self.trig);
            let k4 = rhs(&(x + k3 * hs), s0 + ds, &mut self.trig);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (hs / 6.0);
        }
        self.x_hat = x;
        self.last_y = Some(y1);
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
        self.switched = false;
        // The angles are continuous through the impact but their velocities jump, so a line
        // through the last sample before it (relabelled) would misplace y by up to |Δδ̇| h
        // (about 1e-4 rad); the first period starts from the estimate's own angles instead.
        self.last_y = self.last_y.map(|_| Vector2::new(plus[3], plus[4]));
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
        self.last_y = None;
        self.fresh = true;
        self.diag = ObserverDiagnostics::NONE;
        self.trig = TrigCache::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_gains_are_binomial() {
        assert_eq!(chain_gains(3, 2.0), [6.0, 12.0, 8.0, 0.0]);
        assert_eq!(chain_gains(4, 2.0), [8.0, 24.0, 32.0, 16.0]);
        assert_eq!(chain_gains(2, 2.0), [4.0, 4.0, 0.0, 0.0]);
    }

    #[test]
    fn exact_block_solve_matches_the_map_solve() {
        let model = BipedModel::paper();
        let x = StateVector::from_column_slice(&[-1.4, 1.3, 0.1, -2.7, -2.4, -0.45]);
        let dz = SVector::<f64, 6>::from_column_slice(&[0.3, -1.0, 2.0, 0.5, -0.7, 1.1]);
        for map in [ObservabilityMap::Phi33, ObservabilityMap::Phi42] {
            let ev = observability::evaluate(&model, map, &x);
            let (a, s) = solve(&ev, map, &dz, 0.0).unwrap();
            let b = ev.solve(&dz).unwrap();
            assert!((a - b).amax() < 1e-12 * (1.0 + b.amax()), "{map:?}");
            assert_eq!(s, 1.0);
            // A tiny damping changes the solution by a tiny amount.
            let (c, s) = solve(&ev, map, &dz, 1e-6).unwrap();
            assert!((c - b).amax() < 1e-6 * (1.0 + b.amax()), "{map:?}");
            assert!(s > 0.999_999);
        }
    }
}
