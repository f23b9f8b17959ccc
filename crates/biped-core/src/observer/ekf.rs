//! An extended Kalman filter on the hybrid model, from the joint encoders only (issue 13,
//! item 4b).
//!
//! The filter runs at the sample period `h` on the nominal model (the one the controller
//! uses), with the state `x = [δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]` and its covariance `P`:
//!
//! * **Prediction** (eq. 3 of the paper under the held torque `Γ`): one classical RK4 step
//!   `x⁺ = φ_h(x) = x + h/6 (k1 + 2 k2 + 2 k3 + k4)` of `ẋ = f(x) + g(x) Γ`, the prediction
//!   every observer of the crate makes, and
//!   `P⁺ = F P Fᵀ + Q` with `F = ∂φ_h/∂x` the **exact** Jacobian of that discrete step, by the
//!   chain rule through the stages: with `J_i = ∂(f + g Γ)/∂x` at stage `i`
//!   ([`BipedModel::flow_jacobian_cached`], dual numbers over the velocities and the closed-form
//!   angle derivatives),
//!   `K1 = J1`, `K2 = J2 (I + h/2 K1)`, `K3 = J3 (I + h/2 K2)`, `K4 = J4 (I + h K3)`,
//!   `F = I + h/6 (K1 + 2 K2 + 2 K3 + K4)`. A test compares `F` with dual numbers
//!   (`DualSVec64<6>`) pushed through the whole RK4 step of the generic model.
//! * **Process noise** `Q`: an unmodelled generalised force `w` (white, spectral density
//!   `σ_τ²` on each of the three equations of motion) enters as `q̈ = D⁻¹(B Γ - C q̇ - G + w)`,
//!   so the accelerations carry the noise density `W = σ_τ² D⁻²` (`D` at the estimate), and
//!   over one period (Van Loan, to first order in `h J`)
//!   `Q = [h W, h²/2 W; h²/2 W, h³/3 W]` in the ordering `[q̇; q]`.
//! * **Update** with `y = [δ1, δ2]` (and `[δ̇1, δ̇2]` when the measurement carries them):
//!   `H` selects those coordinates, the innovation of an angle is taken modulo 2π
//!   ([`crate::robots::angle_diff`]: angles have no chart), `S = H P Hᵀ + R`,
//!   `K = P Hᵀ S⁻¹` (Cholesky of `S`), `x += K ν`, and the Joseph form
//!   `P = (I - K H) P (I - K H)ᵀ + K R Kᵀ`, symmetrised, which stays positive definite under
//!   rounding (Bucy & Joseph 1968; Grewal & Andrews, *Kalman Filtering*, §6.4).
//! * **Impact** (the contact switch, `dt` after the last sample): prediction over `dt`, then
//!   the impact map (eq. 25) `x̂⁺ = Δ(x̂⁻)` and `P⁺ = J_Δ P J_Δᵀ + Q_Δ`, `J_Δ` the exact Jacobian
//!   of the impact map (dual numbers through [`BipedModel::impact`]) and `Q_Δ` an optional
//!   velocity variance for an imperfect impact model.
//!
//! **Measurement noise** from the sensor model ([`crate::simulate::SensorConfig`]): a joint
//! angle read from a motor-side encoder of `c` counts per revolution behind a gear of ratio `N`
//! is quantized at `q = 2π/(c N)`, an error uniform on `[-q/2, q/2]` of variance `q²/12`, plus
//! the additive noise `σ²`: `R_angle = max(q²/12 + σ², 1e-12 rad²)`. The floor keeps `S`
//! invertible with ideal sensors (a standard deviation of 1e-6 rad, far below any encoder).
//! Joint velocities from tachometers: `R_velocity = max(σ_v², 1e-12 (rad/s)²)`; differentiated
//! from the encoders: the differentiator's best worst-case error (see
//! [`MeasurementNoise::from_sensor`]). The filter reads them from the scenario when it is built.
//!
//! What the filter assumes (see `docs/decisions.md`): the model is known (masses, lengths,
//! inertias: the plant may differ, then `Q` is what absorbs it), the torque applied is the one
//! commanded, the contact is sensed at the impact; it needs no flat ground (it never uses the
//! two-feet-on-the-ground relation).

use super::{GainError, Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::ad::spd3_inverse;
use crate::control::generalised;
use crate::robots::angle_diff;
use crate::robots::three_link::trig::TrigCache;
use crate::robots::three_link::{BipedModel, StateVector};
use crate::sensing::differentiator::{DifferentiatorSpec, optimal_worst_case_error};
use crate::simulate::{SensorConfig, VelocitySource};
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A 6×6 matrix (the covariance, the Jacobians).
pub type Matrix6 = SMatrix<f64, 6, 6>;

/// The smallest measurement variance (rad², or (rad/s)² for velocities): ideal sensors are
/// treated as a standard deviation of 1e-6, so `S` stays invertible.
pub const MEASUREMENT_VARIANCE_FLOOR: f64 = 1e-12;

/// Settings of the extended Kalman filter (`[observer.ekf]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EkfParams {
    /// `σ_τ`: spectral density of the unmodelled generalised force on each of the three
    /// equations of motion (N·m·√s), the process noise `Q` (module documentation). White noise
    /// of density `σ_τ` changes the momentum over a step of `T = 0.4` s as much as a constant
    /// torque error `τ_u = σ_τ / √T` does (`σ_τ² T = (τ_u T)²`), so a plant with an
    /// unmodelled torque `τ_u` calls for `σ_τ = τ_u √T` ([`EkfParams::force_noise_for`]):
    /// 0.316 for 0.5 N·m of friction. The default 0.01 (`τ_u` = 0.016 N·m, 1e-4 of the torque
    /// limit) is for the nominal plant, where the model is exact: it only keeps the filter
    /// from becoming certain (`docs/decisions.md` gives the trade-off against `σ_τ`).
    pub force_noise_density: f64,
    /// Standard deviation of the initial estimate's angles (rad); `P0` is diagonal. The default
    /// 0.1 rad covers the paper's initial errors (IV.2.1: at most 0.105 rad on ψ; IV.3.2:
    /// 0.079 rad).
    pub initial_angle_std: f64,
    /// Standard deviation of the initial estimate's velocities (rad/s). The default 0.3 rad/s
    /// covers the paper's (IV.2.1: 0.05 rad/s; IV.3.2: 0.225 rad/s).
    pub initial_velocity_std: f64,
    /// Standard deviation added to each velocity at an impact (rad/s): the impact map's own
    /// error (rigid, instantaneous). The default 0 trusts the model's map.
    pub impact_velocity_std: f64,
    /// Ask the sensor for the joint velocities (tachometers, or differentiated from the
    /// encoders, as `simulation.sensor.velocities` says) and use them as measurements.
    /// Default `false`: joint angles only.
    pub velocities: bool,
}

impl Default for EkfParams {
    fn default() -> Self {
        Self {
            force_noise_density: 0.01,
            initial_angle_std: 0.1,
            initial_velocity_std: 0.3,
            impact_velocity_std: 0.0,
            velocities: false,
        }
    }
}

fn non_negative(field: &str, value: f64) -> Result<(), GainError> {
    if value >= 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(GainError {
            field: field.into(),
            value,
            reason: "must be >= 0 and finite".into(),
        })
    }
}

impl EkfParams {
    /// `σ_τ = τ_u √T`: the force noise density whose effect on the momentum over a time `T`
    /// equals that of a constant unmodelled torque `τ_u` (N·m) over `T` (s).
    pub fn force_noise_for(torque_error: f64, duration: f64) -> f64 {
        torque_error * duration.sqrt()
    }

    /// Refuses negative or non-finite noise levels and a singular initial covariance, naming
    /// the field (`ekf.` followed by its key).
    pub fn validate(&self) -> Result<(), GainError> {
        non_negative("ekf.force_noise_density", self.force_noise_density)?;
        non_negative("ekf.impact_velocity_std", self.impact_velocity_std)?;
        for (field, v) in [
            ("ekf.initial_angle_std", self.initial_angle_std),
            ("ekf.initial_velocity_std", self.initial_velocity_std),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(GainError {
                    field: field.into(),
                    value: v,
                    reason: "must be > 0 and finite (the initial covariance must be positive \
                             definite)"
                        .into(),
                });
            }
        }
        Ok(())
    }

    /// The initial covariance `P0 = diag(σ_v², σ_v², σ_v², σ_q², σ_q², σ_q²)`.
    pub fn initial_covariance(&self) -> Matrix6 {
        let (v, a) = (
            self.initial_velocity_std.powi(2),
            self.initial_angle_std.powi(2),
        );
        Matrix6::from_diagonal(&SVector::<f64, 6>::from_column_slice(&[v, v, v, a, a, a]))
    }
}

/// Measurement variances derived from the sensor model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MeasurementNoise {
    /// Variance of each joint angle reading (rad²).
    pub angle: f64,
    /// Variance of each joint velocity reading ((rad/s)²).
    pub velocity: f64,
    /// How late the contact may be sensed (s): one sample period with a sampled contact switch,
    /// 0 when the observer learns of the impact at its instant.
    pub contact_delay: f64,
}

/// Bound on the joints' accelerations (rad/s²): the paper's gait reaches 72
/// (`tests/sensor_chain.rs`), the differentiators' default bound is the same 100.
pub const JOINT_ACCELERATION_BOUND: f64 = 100.0;
/// Bound on the jump of a joint velocity at an impact (rad/s): about 2 on the paper's gait
/// (`δ̇` from ∓1.5 before to ±0.5 after), with margin.
pub const IMPACT_VELOCITY_JUMP_BOUND: f64 = 3.0;

impl MeasurementNoise {
    /// `R` for the sensor `cfg` behind gears of ratio `gear_ratio`, sampled every
    /// `sample_period`: quantization `q²/12` with `q = 2π/(counts · N)`, plus the additive noise
    /// variance, at least [`MEASUREMENT_VARIANCE_FLOOR`]. Velocities from tachometers: their
    /// noise variance. Velocities differentiated from the encoders: `b²/3` (an error uniform
    /// within `±b`) with `b = 2√(2 N L) + L Δ/2` the best worst-case error of any first-order
    /// differentiator ([`optimal_worst_case_error`]) for the noise bound `N = q/2 + 3σ`, the
    /// Levant spec's `L` (100 rad/s², the gait's hip bound, for the filtered difference) and
    /// `Δ = sample_period`. That error is correlated in time, not white: the filter's default
    /// reads angles only.
    pub fn from_sensor(cfg: &SensorConfig, gear_ratio: f64, sample_period: f64) -> Self {
        let q = cfg
            .encoder_counts
            .map_or(0.0, |c| std::f64::consts::TAU / (c as f64 * gear_ratio));
        let velocity = match cfg.velocities {
            VelocitySource::Measured => cfg.velocity_noise_std.powi(2),
            VelocitySource::Differentiated => {
                let lipschitz = match cfg.differentiator {
                    DifferentiatorSpec::Levant(p) => p.lipschitz,
                    DifferentiatorSpec::FilteredDifference(_) => 100.0,
                };
                let noise_bound = q / 2.0 + 3.0 * cfg.noise_std;
                optimal_worst_case_error(noise_bound, lipschitz, sample_period).powi(2) / 3.0
            }
        };
        Self {
            angle: (q * q / 12.0 + cfg.noise_std.powi(2)).max(MEASUREMENT_VARIANCE_FLOOR),
            velocity: velocity.max(MEASUREMENT_VARIANCE_FLOOR),
            contact_delay: match cfg.contact {
                crate::simulate::ContactSensing::Exact => 0.0,
                crate::simulate::ContactSensing::Sampled => sample_period,
            },
        }
    }
}

/// Its registry name.
pub const NAME: &str = "ekf";
/// Its registry name with the impact geometry as a pseudo-measurement.
pub const NAME_GEOMETRY: &str = "ekf-geometry";

/// The extended Kalman filter (see the module documentation for its equations).
#[derive(Clone, Debug)]
pub struct EkfObserver {
    model: BipedModel,
    /// Settings (validated by [`EkfObserver::new`]).
    params: EkfParams,
    noise: MeasurementNoise,
    x_hat: StateVector,
    p: Matrix6,
    x_hat0: StateVector,
    p0: Matrix6,
    /// `sin_cos` of the estimate's angles, kept across samples (see [`TrigCache`]).
    trig: TrigCache,
    /// Variance of the swing foot's height at a sensed contact (m²) when the impact geometry
    /// is a pseudo-measurement; `None` otherwise.
    contact_height_var: Option<f64>,
    /// Whether a measurement has been read since the filter started: the impact a run starts
    /// with (the paper's initial condition, taken just before an impact) is not a contact the
    /// robot sensed, so it carries no geometry (the paper's own initial state has the swing
    /// foot 6.6 cm under the ground).
    measured: bool,
}

/// `J M` for a Jacobian of the flow `J = [[A, B], [I, 0]]` (its lower half is `∂q̇/∂x`):
/// the upper half is a 3×6 by 6×6 product, the lower half the upper rows of `M`.
#[inline]
fn flow_jacobian_times(j: &Matrix6, m: &Matrix6) -> Matrix6 {
    let top = j.fixed_rows::<3>(0) * m;
    let mut out = Matrix6::zeros();
    out.fixed_rows_mut::<3>(0).copy_from(&top);
    out.fixed_rows_mut::<3>(3).copy_from(&m.fixed_rows::<3>(0));
    out
}

pub(crate) fn symmetrise<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in (i + 1)..N {
            let v = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}

/// One RK4 step of the flow under the generalised torque `tau` and the exact Jacobian of
/// the step, `(φ_h(x), ∂φ_h/∂x)` (module documentation).
pub(crate) fn rk4_with_jacobian(
    model: &BipedModel,
    trig: &mut TrigCache,
    x: &StateVector,
    tau: &Vector3<f64>,
    h: f64,
) -> Option<(StateVector, Matrix6)> {
    let (k1, j1) = model.flow_jacobian_cached(x, tau, trig)?;
    let (k2, j2) = model.flow_jacobian_cached(&(x + k1 * (h / 2.0)), tau, trig)?;
    let (k3, j3) = model.flow_jacobian_cached(&(x + k2 * (h / 2.0)), tau, trig)?;
    let (k4, j4) = model.flow_jacobian_cached(&(x + k3 * h), tau, trig)?;
    // K_i = ∂k_i/∂x by the chain rule through the stage points.
    let kk1 = j1;
    let kk2 = j2 + flow_jacobian_times(&j2, &kk1) * (h / 2.0);
    let kk3 = j3 + flow_jacobian_times(&j3, &kk2) * (h / 2.0);
    let kk4 = j4 + flow_jacobian_times(&j4, &kk3) * h;
    let x_next = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    let f = Matrix6::identity() + (kk1 + kk2 * 2.0 + kk3 * 2.0 + kk4) * (h / 6.0);
    Some((x_next, f))
}

/// The process noise over `h` at the estimate `x` for the force noise density `sigma_tau`
/// (module documentation).
pub(crate) fn process_noise(
    model: &BipedModel,
    trig: &mut TrigCache,
    sigma_tau: f64,
    x: &StateVector,
    h: f64,
) -> Option<Matrix6> {
    let t = trig.get(&[x[3], x[4], x[5]]);
    let [s1, s2, _] = t.s;
    let [c1, c2, _] = t.c;
    let d = model.mass_matrix_trig(c1 * c2 + s1 * s2, c1);
    let dinv: Matrix3<f64> = spd3_inverse(&d)?;
    let w = dinv * dinv * sigma_tau.powi(2);
    let mut q = Matrix6::zeros();
    q.fixed_view_mut::<3, 3>(0, 0).copy_from(&(w * h));
    q.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(w * (h * h / 2.0)));
    q.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(w * (h * h / 2.0)));
    q.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(w * (h * h * h / 3.0)));
    Some(q)
}

/// The Joseph-form update of the estimate `x` and covariance `p` (any state size `N`) with
/// `M` measured coordinates `idx` of the state, values `y`, variances `r`, angle or not
/// (innovation modulo 2π). `Err` if `H P Hᵀ + R` is not positive definite.
pub(crate) fn joseph_update<const N: usize, const M: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    idx: [usize; M],
    y: [f64; M],
    r: [f64; M],
    angle: [bool; M],
) -> Result<(), ()> {
    let mut s = SMatrix::<f64, M, M>::zeros();
    let mut pht = SMatrix::<f64, N, M>::zeros();
    let mut nu = SVector::<f64, M>::zeros();
    for a in 0..M {
        for b in 0..M {
            s[(a, b)] = p[(idx[a], idx[b])];
        }
        s[(a, a)] += r[a];
        for i in 0..N {
            pht[(i, a)] = p[(i, idx[a])];
        }
        nu[a] = if angle[a] {
            angle_diff(y[a], x[idx[a]])
        } else {
            y[a] - x[idx[a]]
        };
    }
    let chol = s.cholesky().ok_or(())?;
    // K = P Hᵀ S⁻¹, solved as S Kᵀ = H P.
    let k: SMatrix<f64, N, M> = chol.solve(&pht.transpose()).transpose();
    *x += k * nu;
    // Joseph form (I - K H) P (I - K H)ᵀ + K R Kᵀ, multiplied in that order but with the
    // selection H written out: A P = P - K (H P), then (A P) Aᵀ = A P - (A P Hᵀ) Kᵀ.
    let ap = *p - k * pht.transpose();
    let mut aph = SMatrix::<f64, N, M>::zeros();
    for (c, &i) in idx.iter().enumerate() {
        aph.set_column(c, &ap.column(i));
    }
    let mut kr = k;
    for (c, &rc) in r.iter().enumerate() {
        kr.column_mut(c).scale_mut(rc);
    }
    let mut p_new = ap - (aph - kr) * k.transpose();
    symmetrise(&mut p_new);
    *p = p_new;
    Ok(())
}

/// The swing foot's height at the angles of `x` and its gradient with respect to them, by
/// dual numbers through the kinematics: `(z_foot(q), ∂z_foot/∂q)`.
pub(crate) fn foot_height_gradient(model: &BipedModel, x: &StateVector) -> (f64, Vector3<f64>) {
    use num_dual::{Derivative, DualSVec64};
    let q: Vector3<DualSVec64<3>> =
        Vector3::from_fn(|i, _| DualSVec64::<3>::from_re(x[3 + i]).derivative(i));
    let z = model.kinematics(&q).swing_foot[1];
    let mut g = Vector3::zeros();
    if let Derivative(Some(d)) = &z.eps {
        for i in 0..3 {
            g[i] = d[i];
        }
    }
    (z.re, g)
}

/// The impact map at `x_minus` and its exact Jacobian (dual numbers in the six directions).
pub(crate) fn impact_with_jacobian(
    model: &BipedModel,
    x_minus: &StateVector,
) -> Option<(StateVector, Matrix6)> {
    use num_dual::{Derivative, DualSVec64};
    let x_plus = model.impact(x_minus)?.x_plus;
    let xd: SVector<DualSVec64<6>, 6> =
        SVector::from_fn(|i, _| DualSVec64::<6>::from_re(x_minus[i]).derivative(i));
    let xd_plus = model.impact(&xd)?.x_plus;
    let mut jd = Matrix6::zeros();
    for i in 0..6 {
        if let Derivative(Some(g)) = &xd_plus[i].eps {
            for j in 0..6 {
                jd[(i, j)] = g[j];
            }
        }
    }
    Some((x_plus, jd))
}

/// Widens the covariance `p` just after the impact map (any state size `N`, the state's first
/// six entries `[q̇; q]`) for a contact sensed up to `contact_delay` late, plus the impact
/// model's own velocity variance `impact_velocity_var` (module documentation).
pub(crate) fn widen_for_late_contact<const N: usize>(
    p: &mut SMatrix<f64, N, N>,
    contact_delay: f64,
    impact_velocity_var: f64,
) {
    widen_for_late_contact_dof(p, 3, contact_delay, impact_velocity_var);
}

/// [`widen_for_late_contact`] for a robot of `dof` coordinates, the state's first `2 dof`
/// entries `[q̇; q]` (RABBIT's EKF: `dof = 5`).
pub(crate) fn widen_for_late_contact_dof<const N: usize>(
    p: &mut SMatrix<f64, N, N>,
    dof: usize,
    contact_delay: f64,
    impact_velocity_var: f64,
) {
    // A contact sensed up to `τ` late: the estimate crossed the impact map at the wrong
    // instant, by an unknown `u τ` with `u` uniform in [0, 1]; its velocities are off by at
    // most the accelerations' change times that, its angles by the velocity jump times it
    // (variances `(bound τ)² / 3`).
    let tau = contact_delay;
    let qd = impact_velocity_var + (2.0 * JOINT_ACCELERATION_BOUND * tau).powi(2) / 3.0;
    let qa = (IMPACT_VELOCITY_JUMP_BOUND * tau).powi(2) / 3.0;
    for i in 0..dof {
        p[(i, i)] += qd;
        p[(i + dof, i + dof)] += qa;
    }
}

/// The update with one sample of the encoders (any state size `N`, the state's first six
/// entries `[q̇; q]`): the joint angles, and the joint velocities when the measurement carries
/// them, with the variances of `noise`.
pub(crate) fn encoder_update<const N: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    m: &Measurement,
    noise: &MeasurementNoise,
) -> Result<(), ObserverFault> {
    let (ra, rv) = (noise.angle, noise.velocity);
    let res = match m.qdot_rel {
        Some(v) => joseph_update(
            x,
            p,
            [3, 4, 0, 1],
            [m.q_rel[0], m.q_rel[1], v[0], v[1]],
            [ra, ra, rv, rv],
            [true, true, false, false],
        ),
        None => joseph_update(
            x,
            p,
            [3, 4],
            [m.q_rel[0], m.q_rel[1]],
            [ra, ra],
            [true, true],
        ),
    };
    res.map_err(|()| {
        fault(
            "innovation covariance H P Hᵀ + R not positive definite",
            &x.fixed_rows::<6>(0).into_owned(),
        )
    })
}

impl EkfObserver {
    /// A new filter with initial estimate `x_hat0` (just before an impact, as the paper's: the
    /// closed loop applies the impact map to it and to `P0` first) and the measurement
    /// variances `noise`.
    pub fn new(
        model: BipedModel,
        params: EkfParams,
        noise: MeasurementNoise,
        x_hat0: StateVector,
    ) -> Result<Self, GainError> {
        params.validate()?;
        for (field, v) in [("angle", noise.angle), ("velocity", noise.velocity)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(GainError {
                    field: format!("ekf measurement variance ({field})"),
                    value: v,
                    reason: "must be > 0 and finite".into(),
                });
            }
        }
        let p0 = params.initial_covariance();
        Ok(Self {
            model,
            params,
            noise,
            x_hat: x_hat0,
            p: p0,
            x_hat0,
            p0,
            trig: TrigCache::new(),
            contact_height_var: None,
            measured: false,
        })
    }

    /// The settings (validated when the filter was built).
    pub fn params(&self) -> &EkfParams {
        &self.params
    }

    /// The measurement variances in use.
    pub fn noise(&self) -> MeasurementNoise {
        self.noise
    }

    /// The covariance `P` of the current estimate.
    pub fn covariance(&self) -> &Matrix6 {
        &self.p
    }

    /// Prediction of the estimate and its covariance over `h` under the held `torque`.
    fn predict(&mut self, torque: &Vector2<f64>, h: f64) -> Result<(), ObserverFault> {
        if h == 0.0 {
            return Ok(());
        }
        let tau = generalised(torque);
        let x = self.x_hat;
        let (x_next, f) = rk4_with_jacobian(&self.model, &mut self.trig, &x, &tau, h)
            .ok_or_else(|| fault("inertia matrix not positive definite at the estimate", &x))?;
        let q = process_noise(
            &self.model,
            &mut self.trig,
            self.params.force_noise_density,
            &x,
            h,
        )
        .ok_or_else(|| fault("inertia matrix not positive definite at the estimate", &x))?;
        let mut p = f * self.p * f.transpose() + q;
        symmetrise(&mut p);
        self.x_hat = x_next;
        self.p = p;
        Ok(())
    }

    /// Non-finite estimate or covariance, or a variance that is not positive: a fault.
    fn check(&self) -> Result<(), ObserverFault> {
        check_filter(&self.x_hat, &self.p, 6, &self.x_hat)
    }
}

/// A filter's state `xi` and covariance `p` (any size `N`) checked: every entry finite and
/// the first `positive` variances positive; `x_hat` is the state the fault shows.
pub(crate) fn check_filter<const N: usize, const K: usize>(
    xi: &SVector<f64, N>,
    p: &SMatrix<f64, N, N>,
    positive: usize,
    x_hat: &SVector<f64, K>,
) -> Result<(), ObserverFault> {
    if !xi.iter().all(|v| v.is_finite()) {
        return Err(fault("non-finite estimate", x_hat));
    }
    if !p.iter().all(|v| v.is_finite()) {
        return Err(fault("non-finite covariance", x_hat));
    }
    if let Some(i) = (0..positive).find(|&i| p[(i, i)] <= 0.0) {
        return Err(ObserverFault {
            cause: format!(
                "covariance lost positive definiteness: P[{i}][{i}] = {:e}",
                p[(i, i)]
            ),
        });
    }
    Ok(())
}

pub(crate) fn fault<const K: usize>(what: &str, x: &SVector<f64, K>) -> ObserverFault {
    ObserverFault {
        cause: format!("{what} (x̂ = {:?})", x.as_slice()),
    }
}

impl EkfObserver {
    /// Uses the impact geometry at each contact: the swing foot's height is zero to within
    /// the contact's own uncertainty, `σ² = tol²/3 + (v h)²/3` with `tol` the ground tolerance
    /// (the foot touches anywhere in `[0, tol]`) and `v h` how far a foot landing at `v = 1`
    /// m/s moves in one sample period `h = 1 / sample_rate` (the contact is sensed up to one
    /// sample late).
    pub fn with_contact_geometry(mut self, ground_tolerance: f64, sample_rate: f64) -> Self {
        self.contact_height_var = Some(contact_height_variance(ground_tolerance, sample_rate));
        self
    }

    /// The pseudo-measurement `0 = z_foot(q̂)` (Joseph form, scalar innovation), its Jacobian
    /// by dual numbers through the kinematics.
    fn correct_contact(&mut self, r: f64) -> Result<(), ObserverFault> {
        let (z, g) = foot_height_gradient(&self.model, &self.x_hat);
        let mut h = SVector::<f64, 6>::zeros();
        h.fixed_rows_mut::<3>(3).copy_from(&g);
        contact_update(&mut self.x_hat, &mut self.p, &h, z, r)
            .map_err(|()| fault(CONTACT_VARIANCE_FAULT, &self.x_hat))
    }
}

/// The variance of the swing foot's height at a sensed contact (m²):
/// [`EkfObserver::with_contact_geometry`].
pub(crate) fn contact_height_variance(ground_tolerance: f64, sample_rate: f64) -> f64 {
    let timing = 1.0 / sample_rate;
    (ground_tolerance.powi(2) + timing.powi(2)) / 3.0 + 1e-12
}

pub(crate) const CONTACT_VARIANCE_FAULT: &str =
    "contact pseudo-measurement: innovation variance not positive";

/// The scalar Joseph update with the pseudo-measurement `0 = z` of gradient `h` and variance
/// `r` (any state size `N`).
pub(crate) fn contact_update<const N: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    h: &SVector<f64, N>,
    z: f64,
    r: f64,
) -> Result<(), ()> {
    let ph = *p * h;
    let s = h.dot(&ph) + r;
    if !(s > 0.0 && s.is_finite()) {
        return Err(());
    }
    let k = ph / s;
    *x += k * (0.0 - z);
    let a = SMatrix::<f64, N, N>::identity() - k * h.transpose();
    let mut p_new = a * *p * a.transpose() + k * k.transpose() * r;
    symmetrise(&mut p_new);
    *p = p_new;
    Ok(())
}

impl StateObserver for EkfObserver {
    fn name(&self) -> &'static str {
        if self.contact_height_var.is_some() {
            NAME_GEOMETRY
        } else {
            NAME
        }
    }

    fn uses_velocities(&self) -> bool {
        self.params.velocities
    }

    fn estimate(&self) -> StateVector {
        self.x_hat
    }

    fn initial_estimate(&self) -> StateVector {
        self.x_hat0
    }

    fn update(
        &mut self,
        m: &Measurement,
        torque: &Vector2<f64>,
        dt: f64,
    ) -> Result<(), ObserverFault> {
        self.predict(torque, dt)?;
        self.measured = true;
        encoder_update(&mut self.x_hat, &mut self.p, m, &self.noise)?;
        self.check()
    }

    fn impact(&mut self, torque: &Vector2<f64>, dt: f64) -> Result<StateVector, ObserverFault> {
        self.predict(torque, dt)?;
        if let Some(r) = self.contact_height_var
            && self.measured
        {
            self.correct_contact(r)?;
        }
        let x_minus = self.x_hat;
        let (x_plus, jd) = impact_with_jacobian(&self.model, &x_minus)
            .ok_or_else(|| fault("impact map singular at the estimate", &x_minus))?;
        let mut p = jd * self.p * jd.transpose();
        widen_for_late_contact(
            &mut p,
            self.noise.contact_delay,
            self.params.impact_velocity_std.powi(2),
        );
        symmetrise(&mut p);
        self.x_hat = x_plus;
        self.p = p;
        self.check()?;
        Ok(x_minus)
    }

    fn diagnostics(&self) -> ObserverDiagnostics {
        // The filter inverts no observability map: no determinant, no indices to switch, a
        // correction never scaled.
        ObserverDiagnostics::NONE
    }

    fn reset(&mut self, x_hat0: &StateVector) {
        self.x_hat = *x_hat0;
        self.p = self.p0;
        self.trig = TrigCache::new();
        self.measured = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::{Derivative, DualSVec64};

    fn observer() -> EkfObserver {
        let x0 = crate::State::from_paper([-1.5, 1.5, 0.0, -2.8798, -2.3562, -0.5236]).to_vector();
        EkfObserver::new(
            BipedModel::paper(),
            EkfParams::default(),
            MeasurementNoise::from_sensor(&SensorConfig::default(), 50.0, 1e-4),
            x0,
        )
        .unwrap()
    }

    #[test]
    fn the_rk4_jacobian_is_the_dual_number_jacobian_of_the_step() {
        let mut o = observer();
        let model = BipedModel::paper();
        let x = crate::State::from_paper([-1.2, 0.9, 0.3, -2.9, -2.5, -0.45]).to_vector();
        let tau = Vector3::new(12.0, -7.0, 0.0);
        let h = 1e-3;
        let (xn, f) = rk4_with_jacobian(&o.model, &mut o.trig, &x, &tau, h).unwrap();
        type D = DualSVec64<6>;
        let xd: SVector<D, 6> = SVector::from_fn(|i, _| D::from_re(x[i]).derivative(i));
        let td = tau.map(D::from_re);
        let fl = |x: &SVector<D, 6>| model.flow(x, &td);
        let hd = D::from_re(h);
        let half = D::from_re(h / 2.0);
        let k1 = fl(&xd);
        let k2 = fl(&(xd + k1 * half));
        let k3 = fl(&(xd + k2 * half));
        let k4 = fl(&(xd + k3 * hd));
        let two = D::from_re(2.0);
        let step = xd + (k1 + k2 * two + k3 * two + k4) * (hd / D::from_re(6.0));
        for i in 0..6 {
            assert!((step[i].re - xn[i]).abs() < 1e-13, "x[{i}]");
            let Derivative(Some(g)) = &step[i].eps else {
                panic!("no derivative")
            };
            for j in 0..6 {
                assert!(
                    (g[j] - f[(i, j)]).abs() < 1e-11 * (1.0 + g[j].abs()),
                    "F[{i}][{j}]: {} vs {}",
                    f[(i, j)],
                    g[j]
                );
            }
        }
    }

    #[test]
    fn measurement_noise_comes_from_the_encoder_resolution() {
        let cfg = SensorConfig {
            encoder_counts: Some(4096),
            noise_std: 1e-5,
            ..Default::default()
        };
        let n = MeasurementNoise::from_sensor(&cfg, 50.0, 1e-4);
        let q = std::f64::consts::TAU / (4096.0 * 50.0);
        assert!((n.angle - (q * q / 12.0 + 1e-10)).abs() < 1e-24);
        assert_eq!(n.velocity, MEASUREMENT_VARIANCE_FLOOR);
        let ideal = MeasurementNoise::from_sensor(&SensorConfig::default(), 50.0, 1e-4);
        assert_eq!(ideal.angle, MEASUREMENT_VARIANCE_FLOOR);
        // Differentiated velocities: the best worst-case error of a differentiator, b²/3.
        let diff = SensorConfig {
            velocities: VelocitySource::Differentiated,
            ..cfg
        };
        let n = MeasurementNoise::from_sensor(&diff, 50.0, 1e-4);
        let b = optimal_worst_case_error(q / 2.0 + 3e-5, 100.0, 1e-4);
        assert!((n.velocity - b * b / 3.0).abs() < 1e-15, "{}", n.velocity);
    }

    #[test]
    fn bad_settings_name_the_field() {
        let p = EkfParams {
            initial_angle_std: 0.0,
            ..Default::default()
        };
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "ekf.initial_angle_std");
        assert!(e.to_string().contains("positive definite"), "{e}");
        let p = EkfParams {
            force_noise_density: f64::NAN,
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "ekf.force_noise_density");
        let p = EkfParams {
            impact_velocity_std: -1.0,
            ..Default::default()
        };
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "ekf.impact_velocity_std");
        assert_eq!(
            e.to_string(),
            "invalid observer gain `ekf.impact_velocity_std` = -1: must be >= 0 and finite"
        );
    }

    #[test]
    fn the_impact_covariance_uses_the_impact_maps_jacobian() {
        let mut o = observer();
        let p = *o.covariance();
        let x = o.estimate();
        o.impact(&Vector2::zeros(), 0.0).unwrap();
        // Central differences of the impact map.
        let model = BipedModel::paper();
        let mut jd = Matrix6::zeros();
        for j in 0..6 {
            let e = 1e-6;
            let mut a = x;
            let mut b = x;
            a[j] += e;
            b[j] -= e;
            let d =
                (model.impact(&a).unwrap().x_plus - model.impact(&b).unwrap().x_plus) / (2.0 * e);
            jd.set_column(j, &d);
        }
        let expected = jd * p * jd.transpose();
        let err = (o.covariance() - expected).amax();
        assert!(err < 1e-6 * expected.amax(), "{err}");
    }

    #[test]
    fn the_update_is_the_joseph_form() {
        let mut o = observer();
        // A full, well-conditioned covariance and a state off the measurement.
        let l = Matrix6::from_fn(|i, j| {
            if i >= j {
                0.1 + 0.01 * (i * 7 + j) as f64
            } else {
                0.0
            }
        });
        o.p = l * l.transpose() * 1e-2;
        let p = o.p;
        let x = o.x_hat;
        let y = [x[3] + 1e-3, x[4] - 2e-3, x[0] + 0.1, x[1] - 0.2];
        let r = [1e-8, 1e-8, 1e-4, 1e-4];
        joseph_update(
            &mut o.x_hat,
            &mut o.p,
            [3, 4, 0, 1],
            y,
            r,
            [true, true, false, false],
        )
        .unwrap();
        let mut h = SMatrix::<f64, 4, 6>::zeros();
        for (row, col) in [3, 4, 0, 1].into_iter().enumerate() {
            h[(row, col)] = 1.0;
        }
        let rm = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::from(r));
        let s = h * p * h.transpose() + rm;
        let k = p * h.transpose() * s.try_inverse().unwrap();
        let a = Matrix6::identity() - k * h;
        let expected = a * p * a.transpose() + k * rm * k.transpose();
        let nu = SVector::<f64, 4>::from_fn(|i, _| y[i] - (h * x)[i]);
        assert!((o.x_hat - (x + k * nu)).amax() < 1e-12);
        assert!(
            (o.p - expected).amax() < 1e-12 * p.amax(),
            "{}",
            (o.p - expected).amax()
        );
        assert_eq!(o.p, o.p.transpose());
        assert!(o.p.cholesky().is_some());
    }

    #[test]
    fn a_non_finite_measurement_is_a_fault_not_a_panic() {
        let mut o = observer();
        let m = Measurement {
            t: 1e-4,
            q_rel: Vector2::new(f64::NAN, 0.0),
            qdot_rel: None,
        };
        let e = o.update(&m, &Vector2::zeros(), 1e-4).unwrap_err();
        assert!(e.cause.contains("non-finite"), "{}", e.cause);
    }
}
