//! The extended Kalman filter on the hybrid model, from the joint encoders only (issue 13,
//! item 4b), written once for every robot (issue 22, item 2): [`Ekf`]`<R>` for any robot
//! implementing [`EkfModel`], whose default methods are the general forms ([`general`]) and
//! which a robot may override with a closed-form fast path (the three-link biped's:
//! `robots/three_link/ekf.rs`, tested equal to the defaults).
//!
//! The filter runs at the sample period `h` on the nominal model (the one the controller
//! uses), with the state `x = [q̇; q]` of size `S = 2N` (`[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]` for the
//! three-link biped, `[δ̇1, δ̇2, κ̇1, κ̇2, ψ̇, δ1, δ2, κ1, κ2, ψ]` for RABBIT) and its covariance
//! `P`:
//!
//! * **Prediction** (eq. 3 of the paper under the held torque `Γ`): one classical RK4 step
//!   `x⁺ = φ_h(x) = x + h/6 (k1 + 2 k2 + 2 k3 + k4)` of `ẋ = f(x) + g(x) Γ`, the prediction
//!   every observer of the crate makes, and
//!   `P⁺ = F P Fᵀ + Q` with `F = ∂φ_h/∂x` the **exact** Jacobian of that discrete step
//!   ([`EkfModel::step_with_jacobian`]; by default `DualSVec64<S>` pushed through the four
//!   stages of the swing model, [`crate::observer::generic::rk4_with_jacobian`]).
//! * **Process noise** `Q`: an unmodelled generalised force `w` (white, spectral density
//!   `σ_τ²` on each of the `N` equations of motion) enters as `q̈ = D⁻¹(B Γ - C q̇ - G + w)`,
//!   so the accelerations carry the noise density `W = σ_τ² D⁻²` (`D` at the estimate), and
//!   over one period (Van Loan, to first order in `h J`)
//!   `Q = [h W, h²/2 W; h²/2 W, h³/3 W]` in the ordering `[q̇; q]`
//!   ([`EkfModel::process_noise`]).
//! * **Update** with the `U` joint angles `y` (and their velocities when the measurement
//!   carries them): `H` selects those coordinates, the innovation of an angle is taken modulo
//!   2π ([`crate::robots::angle_diff`]: angles have no chart), `S = H P Hᵀ + R`,
//!   `K = P Hᵀ S⁻¹` (Cholesky of `S`), `x += K ν`, and the Joseph form
//!   `P = (I - K H) P (I - K H)ᵀ + K R Kᵀ`, symmetrised, which stays positive definite under
//!   rounding (Bucy & Joseph 1968; Grewal & Andrews, *Kalman Filtering*, §6.4). The rates are
//!   a second, sequential update ([`EkfModel::encoder_update`]; `R` is diagonal, so the two
//!   equal one joint update, which the three-link robot makes).
//! * **Impact** (the contact switch, `dt` after the last sample): prediction over `dt`, then
//!   the impact map (eq. 25) `x̂⁺ = Δ(x̂⁻)` and `P⁺ = J_Δ P J_Δᵀ + Q_Δ`, `J_Δ` the exact Jacobian
//!   of the impact map with its relabelling (dual numbers through [`EkfModel::impact_map`]),
//!   `Q_Δ` an optional velocity variance for an imperfect impact model and the widening for a
//!   contact sensed up to a sample late.
//! * **`ekf-geometry`** ([`Ekf::with_contact_geometry`]): at each sensed contact, before the
//!   impact map, the swing foot's height is zero (both feet on flat ground) as a scalar
//!   pseudo-measurement of the angles, `0 = z_foot(q̂)`, linearised by dual numbers
//!   ([`EkfModel::swing_foot_height_gradient`]).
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
//! What the filter assumes (see `docs/decisions.md` §20, §28): the model is known (masses,
//! lengths, inertias: the plant may differ, then `Q` is what absorbs it), the torque applied is
//! the one commanded, the contact is sensed at the impact; `ekf` needs no flat ground (it never
//! uses the two-feet-on-the-ground relation), `ekf-geometry` does.

use super::generic::{dual_jacobian, rk4_with_jacobian};
use super::{GainError, Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::Scalar;
use crate::robots::three_link::ThreeLinkBiped;
use crate::robots::{Robot, SwingDynamics, angle_diff};
use crate::sensing::differentiator::{DifferentiatorSpec, optimal_worst_case_error};
use crate::simulate::{SensorConfig, VelocitySource};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// A 6×6 matrix (the three-link biped's covariance and Jacobians).
pub type Matrix6 = SMatrix<f64, 6, 6>;

/// The smallest measurement variance (rad², or (rad/s)² for velocities): ideal sensors are
/// treated as a standard deviation of 1e-6, so `S` stays invertible.
pub const MEASUREMENT_VARIANCE_FLOOR: f64 = 1e-12;

/// Settings of the extended Kalman filter (`[observer.ekf]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EkfParams {
    /// `σ_τ`: spectral density of the unmodelled generalised force on each of the robot's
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

    /// The initial covariance of a state `[q̇; q]` of size `S`,
    /// `P0 = diag(σ_v², …, σ_v², σ_q², …, σ_q²)` (`S/2` of each).
    pub fn initial_covariance<const S: usize>(&self) -> SMatrix<f64, S, S> {
        let (v, a) = (
            self.initial_velocity_std.powi(2),
            self.initial_angle_std.powi(2),
        );
        SMatrix::from_diagonal(&SVector::<f64, S>::from_fn(
            |i, _| {
                if i < S / 2 { v } else { a }
            },
        ))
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
/// What the EKF needs of a robot beyond the seam: its impact map and swing foot over any
/// scalar (for their exact Jacobians), and the pieces of the filter a robot may compute in
/// closed form. `N` is the configuration size, `U` the number of actuated (and measured)
/// joints, `S = 2N` the state size (stable Rust cannot write `2N` as a const expression).
///
/// The default methods are the general forms of [`general`], written once over
/// [`SwingDynamics`] and dual numbers; a robot overrides one only with a fast path that
/// computes the same mathematics, tested equal to the default (the three-link biped:
/// `robots/three_link/ekf.rs`). The encoders read the first `U` coordinates of `q` and of
/// `q̇` (the actuated joints, in that order): [`Ekf::new`] checks it on the robot's
/// [`Robot::joint_angles`] and [`Robot::joint_velocities`].
pub trait EkfModel<const N: usize, const U: usize, const S: usize>:
    Robot<State = SVector<f64, S>, Torque = SVector<f64, U>> + SwingDynamics<N, U>
{
    /// What the robot's fast path keeps across samples (the three-link biped's `sin_cos`
    /// cache of the estimate's angles); `()` for the general forms. A filter starts, and
    /// restarts at [`StateObserver::reset`], from `Default`.
    type EkfCache: Clone + std::fmt::Debug + Default + Send + Sync + 'static;

    /// The impact map with its relabelling, `x⁺ = Δ(x⁻)` (eq. 25; [`Robot::impact`]'s
    /// `x_plus`), over any scalar, so that dual numbers give its Jacobian. `None` if singular.
    fn impact_map<T: Scalar>(&self, x_minus: &SVector<T, S>) -> Option<SVector<T, S>>;

    /// The swing foot's height above the ground at the configuration `q` (m), over any
    /// scalar. The default reads it from [`SwingDynamics::landmarks`], which builds the list
    /// of the centres of mass (an allocation): a robot whose EKF must allocate nothing per
    /// sample overrides it with its kinematics.
    fn swing_foot_height<T: Scalar>(&self, q: &SVector<T, N>) -> T {
        self.landmarks(q).swing_foot[1]
    }

    /// `(φ_h(x), ∂φ_h/∂x)`: one RK4 step of the nominal swing model (no friction) under the
    /// held `torque` and its exact Jacobian. Default: `DualSVec64<S>` pushed through the four
    /// stages of the swing model, [`crate::observer::generic::rk4_with_jacobian`].
    fn step_with_jacobian(
        &self,
        cache: &mut Self::EkfCache,
        x: &SVector<f64, S>,
        torque: &SVector<f64, U>,
        h: f64,
    ) -> Option<(SVector<f64, S>, SMatrix<f64, S, S>)> {
        let _ = cache; // the general form keeps nothing between samples
        rk4_with_jacobian::<Self, N, U, S>(self, x, torque, h)
    }

    /// The process noise `Q` over `h` at the estimate `x` for the force noise density
    /// `sigma_tau` (module documentation). Default: [`general::process_noise`].
    fn process_noise(
        &self,
        cache: &mut Self::EkfCache,
        x: &SVector<f64, S>,
        sigma_tau: f64,
        h: f64,
    ) -> Option<SMatrix<f64, S, S>> {
        let _ = cache; // the general form keeps nothing between samples
        general::process_noise(self, x, sigma_tau, h)
    }

    /// `(Δ(x⁻), ∂Δ/∂x)`: the impact map at `x_minus` and its exact Jacobian. Default:
    /// [`general::impact_with_jacobian`].
    fn impact_with_jacobian(
        &self,
        x_minus: &SVector<f64, S>,
    ) -> Option<(SVector<f64, S>, SMatrix<f64, S, S>)> {
        general::impact_with_jacobian(self, x_minus)
    }

    /// `(z_foot(q), ∂z_foot/∂x)`: the swing foot's height at the angles of `x` and its
    /// gradient with respect to the state (zero on the velocities), the contact
    /// pseudo-measurement's `H`. Default: [`general::swing_foot_height_gradient`].
    fn swing_foot_height_gradient(&self, x: &SVector<f64, S>) -> Option<(f64, SVector<f64, S>)> {
        general::swing_foot_height_gradient(self, x)
    }

    /// The update of `x` and `p` with one sample of the encoders, with the variances of
    /// `noise`. Default: [`general::encoder_update`].
    fn encoder_update(
        &self,
        x: &mut SVector<f64, S>,
        p: &mut SMatrix<f64, S, S>,
        m: &Measurement<SVector<f64, U>>,
        noise: &MeasurementNoise,
    ) -> Result<(), ObserverFault> {
        general::encoder_update::<N, U, S>(x, p, m, noise)
    }
}

/// The general forms behind [`EkfModel`]'s default methods, for any robot (the step's is
/// [`crate::observer::generic::rk4_with_jacobian`]); callable on a robot that overrides them,
/// so a fast path can be tested against them.
pub mod general {
    use super::{EkfModel, MeasurementNoise, dual_jacobian, fault, joseph_update};
    use crate::observer::{Measurement, ObserverFault};
    use crate::robots::SwingDynamics;
    use nalgebra::{SMatrix, SVector};
    use num_dual::{Derivative, DualSVec64};

    /// The default of [`EkfModel::process_noise`]: a white unmodelled generalised force of
    /// spectral density `sigma_tau²` on each of the `N` equations of motion, at the angles `q`
    /// of `x`: `W = σ_τ² D⁻²` (`D⁻¹` by Cholesky), `Q = [h W, h²/2 W; h²/2 W, h³/3 W]` in the
    /// ordering `[q̇; q]` (Van Loan to first order in `h J`: module documentation). `None` if
    /// `D` is not positive definite.
    pub fn process_noise<R, const N: usize, const U: usize, const S: usize>(
        robot: &R,
        x: &SVector<f64, S>,
        sigma_tau: f64,
        h: f64,
    ) -> Option<SMatrix<f64, S, S>>
    where
        R: SwingDynamics<N, U>,
    {
        debug_assert_eq!(S, 2 * N, "a state is [q̇; q]");
        let q = SVector::<f64, N>::from_fn(|i, _| x[N + i]);
        let dinv = robot.mass_matrix(&q).cholesky()?.inverse();
        let w = dinv * dinv * sigma_tau.powi(2);
        let mut out = SMatrix::<f64, S, S>::zeros();
        for (a, b, c) in [
            (0, 0, h),
            (0, N, h * h / 2.0),
            (N, 0, h * h / 2.0),
            (N, N, h * h * h / 3.0),
        ] {
            for i in 0..N {
                for j in 0..N {
                    out[(a + i, b + j)] = w[(i, j)] * c;
                }
            }
        }
        Some(out)
    }

    /// The default of [`EkfModel::impact_with_jacobian`]: value and Jacobian of
    /// [`EkfModel::impact_map`] in one evaluation on `DualSVec64<S>`; `None` where the map
    /// is singular or either is not finite.
    pub fn impact_with_jacobian<R, const N: usize, const U: usize, const S: usize>(
        robot: &R,
        x_minus: &SVector<f64, S>,
    ) -> Option<(SVector<f64, S>, SMatrix<f64, S, S>)>
    where
        R: EkfModel<N, U, S>,
    {
        dual_jacobian(x_minus, |xd| robot.impact_map(xd))
    }

    /// The default of [`EkfModel::swing_foot_height_gradient`]: [`EkfModel::swing_foot_height`]
    /// on `DualSVec64<N>` over the angles, the gradient placed in the angles' columns; `None`
    /// if the height or its gradient is not finite.
    pub fn swing_foot_height_gradient<R, const N: usize, const U: usize, const S: usize>(
        robot: &R,
        x: &SVector<f64, S>,
    ) -> Option<(f64, SVector<f64, S>)>
    where
        R: EkfModel<N, U, S>,
    {
        let q = SVector::<DualSVec64<N>, N>::from_fn(|i, _| {
            DualSVec64::<N>::from_re(x[N + i]).derivative(i)
        });
        let z = robot.swing_foot_height(&q);
        let mut h = SVector::<f64, S>::zeros();
        if let Derivative(Some(d)) = &z.eps {
            for i in 0..N {
                h[N + i] = d[i];
            }
        }
        (z.re.is_finite() && h.iter().all(|v| v.is_finite())).then_some((z.re, h))
    }

    /// The default of [`EkfModel::encoder_update`]: the `U` joint angles (state indices
    /// `N..N+U`, innovations modulo 2π) in one Joseph update, then, when the measurement
    /// carries them, the `U` joint rates (indices `0..U`) in a second one. `R` is diagonal, so
    /// the two equal one joint update of `2U` measurements, which a const size `U + U` cannot
    /// be written for.
    pub fn encoder_update<const N: usize, const U: usize, const S: usize>(
        x: &mut SVector<f64, S>,
        p: &mut SMatrix<f64, S, S>,
        m: &Measurement<SVector<f64, U>>,
        noise: &MeasurementNoise,
    ) -> Result<(), ObserverFault> {
        let not_pd = |x: &SVector<f64, S>| {
            fault("innovation covariance H P Hᵀ + R not positive definite", x)
        };
        let q = m.q_rel;
        joseph_update(
            x,
            p,
            std::array::from_fn(|j| N + j),
            std::array::from_fn(|j| q[j]),
            [noise.angle; U],
            [true; U],
        )
        .map_err(|()| not_pd(x))?;
        if let Some(v) = m.qdot_rel {
            joseph_update(
                x,
                p,
                std::array::from_fn(|j| j),
                std::array::from_fn(|j| v[j]),
                [noise.velocity; U],
                [false; U],
            )
            .map_err(|()| not_pd(x))?;
        }
        Ok(())
    }
}

/// The extended Kalman filter of robot `R` (see the module documentation for its equations).
#[derive(Clone, Debug)]
pub struct Ekf<R: EkfModel<N, U, S>, const N: usize, const U: usize, const S: usize> {
    /// The nominal robot the filter predicts with.
    robot: R,
    /// Settings (validated by [`Ekf::new`]).
    params: EkfParams,
    noise: MeasurementNoise,
    x_hat: SVector<f64, S>,
    p: SMatrix<f64, S, S>,
    x_hat0: SVector<f64, S>,
    p0: SMatrix<f64, S, S>,
    /// The robot's fast-path memory, kept across samples ([`EkfModel::EkfCache`]).
    cache: R::EkfCache,
    /// Variance of the swing foot's height at a sensed contact (m²) when the impact geometry
    /// is a pseudo-measurement; `None` otherwise.
    contact_height_var: Option<f64>,
    /// Whether a measurement has been read since the filter started: the impact a run starts
    /// with (the paper's initial condition, taken just before an impact) is not a contact the
    /// robot sensed, so it carries no geometry (the paper's own initial state has the swing
    /// foot 6.6 cm under the ground).
    measured: bool,
}

/// The three-link biped's EKF (its closed-form fast path, `robots/three_link/ekf.rs`).
pub type EkfObserver = Ekf<ThreeLinkBiped, 3, 2, 6>;

impl<R: EkfModel<N, U, S>, const N: usize, const U: usize, const S: usize> Ekf<R, N, U, S> {
    /// A new filter with initial estimate `x_hat0` (just before an impact, as the paper's: the
    /// closed loop applies the impact map to it and to `P0` first) and the measurement
    /// variances `noise`.
    ///
    /// # Panics
    /// If the robot's encoders do not read the first `U` coordinates of `q` and `q̇`
    /// ([`EkfModel`]): a robot implementation's error, not a user's.
    pub fn new(
        robot: R,
        params: EkfParams,
        noise: MeasurementNoise,
        x_hat0: SVector<f64, S>,
    ) -> Result<Self, GainError> {
        // The encoder update's selection: joint j is q[j] at state index N + j.
        let probe = SVector::<f64, S>::from_fn(|i, _| i as f64);
        assert!(
            S == 2 * N
                && (0..U).all(|j| {
                    robot.joint_angles(&probe)[j] == (N + j) as f64
                        && robot.joint_velocities(&probe)[j] == j as f64
                }),
            "{}: the EKF needs x = [q̇; q] with the encoders on the first U coordinates",
            robot.name()
        );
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
            robot,
            params,
            noise,
            x_hat: x_hat0,
            p: p0,
            x_hat0,
            p0,
            cache: R::EkfCache::default(),
            contact_height_var: None,
            measured: false,
        })
    }

    /// Uses the impact geometry at each contact (`ekf-geometry`): the swing foot's height is
    /// zero to within the contact's own uncertainty, `σ² = tol²/3 + (v h)²/3` with `tol` the
    /// ground tolerance (the foot touches anywhere in `[0, tol]`) and `v h` how far a foot
    /// landing at `v = 1` m/s moves in one sample period `h = 1 / sample_rate` (the contact is
    /// sensed up to one sample late).
    pub fn with_contact_geometry(mut self, ground_tolerance: f64, sample_rate: f64) -> Self {
        self.contact_height_var = Some(contact_height_variance(ground_tolerance, sample_rate));
        self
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
    pub fn covariance(&self) -> &SMatrix<f64, S, S> {
        &self.p
    }

    /// Prediction of the estimate and its covariance over `h` under the held `torque`.
    fn predict(&mut self, torque: &SVector<f64, U>, h: f64) -> Result<(), ObserverFault> {
        if h == 0.0 {
            return Ok(());
        }
        let x = self.x_hat;
        let not_pd = || fault("inertia matrix not positive definite at the estimate", &x);
        let (x_next, f) = self
            .robot
            .step_with_jacobian(&mut self.cache, &x, torque, h)
            .ok_or_else(not_pd)?;
        let q = self
            .robot
            .process_noise(&mut self.cache, &x, self.params.force_noise_density, h)
            .ok_or_else(not_pd)?;
        let mut p = f * self.p * f.transpose() + q;
        symmetrise(&mut p);
        self.x_hat = x_next;
        self.p = p;
        Ok(())
    }

    /// The pseudo-measurement `0 = z_foot(q̂)` (Joseph form, scalar innovation).
    fn correct_contact(&mut self, r: f64) -> Result<(), ObserverFault> {
        let (z, h) = self
            .robot
            .swing_foot_height_gradient(&self.x_hat)
            .ok_or_else(|| fault("non-finite swing foot height at the estimate", &self.x_hat))?;
        contact_update(&mut self.x_hat, &mut self.p, &h, z, r)
            .map_err(|()| fault(CONTACT_VARIANCE_FAULT, &self.x_hat))
    }

    /// Non-finite estimate or covariance, or a variance that is not positive: a fault.
    fn check(&self) -> Result<(), ObserverFault> {
        check_filter(&self.x_hat, &self.p, S, &self.x_hat)
    }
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

/// The Joseph-form update of the estimate `x` and covariance `p` (any state size `N`) with
/// `M` measured coordinates `idx` of the state, values `y`, variances `r`, angle or not
/// (innovation modulo 2π). `Err` if `H P Hᵀ + R` is not positive definite.
// Inlined into each caller, as it was when the three-link filter was its only caller (a call
// copies the 6×6 covariance in and out: about 50 instructions a sample).
#[inline]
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
/// Widens the covariance `p` just after the impact map (any state size `N`, the state's first
/// `2 dof` entries `[q̇; q]` of a robot of `dof` coordinates) for a contact sensed up to
/// `contact_delay` late, plus the impact model's own velocity variance `impact_velocity_var`
/// (module documentation).
pub(crate) fn widen_for_late_contact<const N: usize>(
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

/// The variance of the swing foot's height at a sensed contact (m²):
/// [`Ekf::with_contact_geometry`].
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

impl<R: EkfModel<N, U, S>, const N: usize, const U: usize, const S: usize> StateObserver<R>
    for Ekf<R, N, U, S>
{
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

    fn estimate(&self) -> SVector<f64, S> {
        self.x_hat
    }

    fn initial_estimate(&self) -> SVector<f64, S> {
        self.x_hat0
    }

    fn update(
        &mut self,
        m: &Measurement<SVector<f64, U>>,
        torque: &SVector<f64, U>,
        dt: f64,
    ) -> Result<(), ObserverFault> {
        self.predict(torque, dt)?;
        self.measured = true;
        self.robot
            .encoder_update(&mut self.x_hat, &mut self.p, m, &self.noise)?;
        self.check()
    }

    fn impact(
        &mut self,
        torque: &SVector<f64, U>,
        dt: f64,
    ) -> Result<SVector<f64, S>, ObserverFault> {
        self.predict(torque, dt)?;
        if let Some(r) = self.contact_height_var
            && self.measured
        {
            self.correct_contact(r)?;
        }
        let x_minus = self.x_hat;
        let (x_plus, jd) = self
            .robot
            .impact_with_jacobian(&x_minus)
            .ok_or_else(|| fault("impact map singular at the estimate", &x_minus))?;
        let mut p = jd * self.p * jd.transpose();
        widen_for_late_contact(
            &mut p,
            N,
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

    fn reset(&mut self, x_hat0: &SVector<f64, S>) {
        self.x_hat = *x_hat0;
        self.p = self.p0;
        self.cache = R::EkfCache::default();
        self.measured = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robots::three_link::{BipedModel, Gait};
    use nalgebra::Vector2;

    fn observer() -> EkfObserver {
        let x0 = crate::State::from_paper([-1.5, 1.5, 0.0, -2.8798, -2.3562, -0.5236]).to_vector();
        EkfObserver::new(
            ThreeLinkBiped::new(BipedModel::paper(), Gait::default()),
            EkfParams::default(),
            MeasurementNoise::from_sensor(&SensorConfig::default(), 50.0, 1e-4),
            x0,
        )
        .unwrap()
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
