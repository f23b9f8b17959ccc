//! The extended Kalman filter on RABBIT's hybrid model, from the joint encoders only (issue 16
//! item 4; the three-link robot's filter is `observer::ekf`, whose module documentation gives
//! the equations, unchanged here but for the sizes).
//!
//! * State `x = [δ̇1, δ̇2, κ̇1, κ̇2, ψ̇, δ1, δ2, κ1, κ2, ψ]`, covariance `P` (10×10).
//! * **Prediction**: one RK4 step `φ_h` of the nominal model under the held torques and
//!   `P⁺ = F P Fᵀ + Q`, `F = ∂φ_h/∂x` **exact**: `DualSVec64<10>` pushed through the four
//!   stages of the generic swing model ([`crate::observer::generic::rk4_with_jacobian`]; a
//!   test compares it with central differences). `Q` from a white generalised force of density
//!   `σ_τ²` on each of the five equations, `W = σ_τ² D⁻²`
//!   ([`crate::observer::generic::process_noise`]).
//! * **Update** with the four joint angles (innovations modulo 2π), and the four joint rates
//!   as a second, sequential update when the filter asks for them
//!   ([`crate::observer::ekf::EkfParams::velocities`]; the two updates equal one joint update
//!   since `R` is diagonal); Joseph form (`observer::ekf::joseph_update`, shared).
//! * **Impact**: prediction to the sensed contact, then `x̂⁺ = Δ(x̂⁻)`, `P⁺ = J_Δ P J_Δᵀ`
//!   with `J_Δ` exact by dual numbers through [`crate::robots::rabbit::RabbitModel::impact`],
//!   widened for a contact sensed up to a sample late
//!   (`observer::ekf::widen_for_late_contact`, shared).
//! * **Measurement noise** from the sensor model, [`MeasurementNoise::from_sensor`] with
//!   RABBIT's gear ratio (50).
//! * **`ekf-geometry`**: at each sensed contact, before the impact map, the swing foot's height
//!   is zero (both feet on flat ground) as a pseudo-measurement of the angles, with the
//!   contact's own variance (`observer::ekf::contact_update`, shared). On RABBIT the impact
//!   *is* the swing foot reaching the ground (the guard is its height), so the relation holds at
//!   every simulated impact to the ground tolerance: unlike the three-link robot's angle guard,
//!   no guard puts the true `ψ` into the impact instant.

use crate::observer::ekf::{
    CONTACT_VARIANCE_FAULT, EkfParams, MeasurementNoise, check_filter, contact_height_variance,
    contact_update, fault, joseph_update, symmetrise, widen_for_late_contact_dof,
};
use crate::observer::generic::{dual_jacobian, process_noise, rk4_with_jacobian};
use crate::observer::{GainError, Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::robots::rabbit::{Rabbit, RabbitState};
use nalgebra::{SMatrix, SVector, Vector4};

/// A 10×10 matrix (RABBIT's covariance and Jacobians).
pub type Matrix10 = SMatrix<f64, 10, 10>;

/// The initial covariance `P0 = diag(σ_v² ×5, σ_q² ×5)` from the EKF's settings.
pub fn initial_covariance(params: &EkfParams) -> Matrix10 {
    let (v, a) = (
        params.initial_velocity_std.powi(2),
        params.initial_angle_std.powi(2),
    );
    Matrix10::from_diagonal(&SVector::<f64, 10>::from_fn(
        |i, _| if i < 5 { v } else { a },
    ))
}

/// The EKF on RABBIT (module documentation).
#[derive(Clone, Debug)]
pub struct RabbitEkf {
    robot: Rabbit,
    params: EkfParams,
    noise: MeasurementNoise,
    x_hat: RabbitState,
    p: Matrix10,
    x_hat0: RabbitState,
    p0: Matrix10,
    /// Variance of the swing foot's height at a sensed contact (m²) with the impact geometry;
    /// `None` otherwise.
    contact_height_var: Option<f64>,
    /// Whether a measurement has been read since the start: the impact a run starts with is
    /// not a contact the robot sensed, so it carries no geometry.
    measured: bool,
}

impl RabbitEkf {
    /// A new filter with initial estimate `x_hat0` (just before an impact) and measurement
    /// variances `noise`.
    pub fn new(
        robot: Rabbit,
        params: EkfParams,
        noise: MeasurementNoise,
        x_hat0: RabbitState,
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
        let p0 = initial_covariance(&params);
        Ok(Self {
            robot,
            params,
            noise,
            x_hat: x_hat0,
            p: p0,
            x_hat0,
            p0,
            contact_height_var: None,
            measured: false,
        })
    }

    /// Uses the double-support geometry at each sensed contact (`ekf-geometry`), with the
    /// variance of the foot's height at a contact for `ground_tolerance` (m) and the sample
    /// rate (Hz), as the three-link filter
    /// (`observer::ekf::EkfObserver::with_contact_geometry`).
    pub fn with_contact_geometry(mut self, ground_tolerance: f64, sample_rate: f64) -> Self {
        self.contact_height_var = Some(contact_height_variance(ground_tolerance, sample_rate));
        self
    }

    /// The covariance of the current estimate.
    pub fn covariance(&self) -> &Matrix10 {
        &self.p
    }

    /// The measurement variances in use.
    pub fn noise(&self) -> MeasurementNoise {
        self.noise
    }

    fn predict(&mut self, torque: &Vector4<f64>, h: f64) -> Result<(), ObserverFault> {
        if h == 0.0 {
            return Ok(());
        }
        let x = self.x_hat;
        let pd = || fault("inertia matrix not positive definite at the estimate", &x);
        let (x_next, f) =
            rk4_with_jacobian::<_, 5, 4, 10>(&self.robot, &x, torque, h).ok_or_else(pd)?;
        let q = SVector::<f64, 5>::from_fn(|i, _| x[5 + i]);
        let qn = process_noise::<_, 5, 4, 10>(&self.robot, &q, self.params.force_noise_density, h)
            .ok_or_else(pd)?;
        let mut p = f * self.p * f.transpose() + qn;
        symmetrise(&mut p);
        self.x_hat = x_next;
        self.p = p;
        Ok(())
    }

    /// The pseudo-measurement `0 = z_foot(q̂)`, its gradient by dual numbers through the
    /// kinematics.
    fn correct_contact(&mut self, r: f64) -> Result<(), ObserverFault> {
        let model = self.robot.model();
        let (z, g) = dual_jacobian(&self.x_hat, |xd| {
            let q = SVector::from_fn(|i, _| xd[5 + i]);
            let h = model.kinematics(&q).swing_foot[1];
            Some(SVector::from_fn(|i, _| if i == 0 { h } else { xd[i] }))
        })
        .ok_or_else(|| fault("non-finite swing foot height at the estimate", &self.x_hat))?;
        let h = g.row(0).transpose();
        contact_update(&mut self.x_hat, &mut self.p, &h, z[0], r)
            .map_err(|()| fault(CONTACT_VARIANCE_FAULT, &self.x_hat))
    }

    fn check(&self) -> Result<(), ObserverFault> {
        check_filter(&self.x_hat, &self.p, 10, &self.x_hat)
    }
}

/// The impact map at `x_minus` and its exact Jacobian (dual numbers in the ten directions).
pub fn impact_with_jacobian(
    robot: &Rabbit,
    x_minus: &RabbitState,
) -> Option<(RabbitState, Matrix10)> {
    dual_jacobian(x_minus, |xd| robot.model().impact(xd).map(|r| r.x_plus))
}

impl StateObserver<Rabbit> for RabbitEkf {
    fn name(&self) -> &'static str {
        if self.contact_height_var.is_some() {
            crate::observer::ekf::NAME_GEOMETRY
        } else {
            crate::observer::ekf::NAME
        }
    }

    fn uses_velocities(&self) -> bool {
        self.params.velocities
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
        self.predict(torque, dt)?;
        self.measured = true;
        let (ra, rv) = (self.noise.angle, self.noise.velocity);
        let not_pd =
            |x: &RabbitState| fault("innovation covariance H P Hᵀ + R not positive definite", x);
        let q = m.q_rel;
        joseph_update(
            &mut self.x_hat,
            &mut self.p,
            [5, 6, 7, 8],
            [q[0], q[1], q[2], q[3]],
            [ra; 4],
            [true; 4],
        )
        .map_err(|()| not_pd(&self.x_hat))?;
        if let Some(v) = m.qdot_rel {
            joseph_update(
                &mut self.x_hat,
                &mut self.p,
                [0, 1, 2, 3],
                [v[0], v[1], v[2], v[3]],
                [rv; 4],
                [false; 4],
            )
            .map_err(|()| not_pd(&self.x_hat))?;
        }
        self.check()
    }

    fn impact(&mut self, torque: &Vector4<f64>, dt: f64) -> Result<RabbitState, ObserverFault> {
        self.predict(torque, dt)?;
        if let Some(r) = self.contact_height_var
            && self.measured
        {
            self.correct_contact(r)?;
        }
        let x_minus = self.x_hat;
        let (x_plus, jd) = impact_with_jacobian(&self.robot, &x_minus)
            .ok_or_else(|| fault("impact map singular at the estimate", &x_minus))?;
        let mut p = jd * self.p * jd.transpose();
        widen_for_late_contact_dof(
            &mut p,
            5,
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

    fn reset(&mut self, x_hat0: &RabbitState) {
        self.x_hat = *x_hat0;
        self.p = self.p0;
        self.measured = false;
    }
}
