//! The EKF with the unmodelled generalised forces as states, anchored by the impact geometry
//! (issue 13, goal 2's stretch: remove the bias a nominal-model estimator turns an unmodelled
//! torque into).
//!
//! A nominal-model estimator sees `ψ` only through the gravity-driven joint accelerations, so
//! an unmodelled torque (friction, a mass error) is read as a `ψ` offset. This filter adds the
//! unknown force to its state, `ξ = [x; w]`, `x` as in [`super::ekf`] and `w ∈ ℝ³` a generalised
//! force on the three equations of motion (N·m), `q̈ = D⁻¹(B Γ - C q̇ - G + w)`, modelled as a
//! random walk `ẇ = η_w` of spectral density `σ_w²` per component:
//!
//! * **Prediction**: the RK4 step of [`super::ekf`] under `B Γ + w` with `w` held, `w⁺ = w`;
//!   `F = [[∂φ/∂x, ∂φ/∂w], [0, I]]`, `∂φ/∂x` exact as in the EKF and `∂φ/∂w` exact by dual
//!   numbers in the three directions of `w` through the same RK4 step of the generic model;
//!   `Q = blockdiag(Q_x, σ_w² h I)`, `Q_x` the EKF's white force noise.
//! * **Updates**: the joint angles (and velocities when asked), as the EKF; at each sensed
//!   contact, before the impact map, the impact geometry `0 = z_foot(q̂)` as a
//!   pseudo-measurement, with the EKF's variance for it. That is the anchor: between impacts
//!   a constant `w` and a `ψ` offset are hard to tell apart (both change the joint
//!   accelerations), but at a contact the two feet on flat ground fix `ψ` from the joint
//!   angles, and the correlation the prediction built between `ψ` and `w` carries the
//!   correction into `w`.
//! * **Impact**: `x⁺ = Δ(x⁻)`, `w⁺ = w⁻`, `P⁺ = J P Jᵀ` with `J = blockdiag(J_Δ, I)`, widened for
//!   a late contact as the EKF. `w` is kept as it is across the relabelling: the legs are equal
//!   (a plant's legs stay equal, `docs/decisions.md` §13), so the unmodelled force repeats from
//!   step to step in the step's own coordinates (stance and swing), not the physical legs'.
//!
//! **Not in the registry.** It does not pass the shared harness: on the nominal plant with
//! ideal sensors it settles with `ψ` off by 2.4e-2 rad at the impacts (angle guard), because
//! between impacts a force on the three equations and a `ψ` offset explain the joint angles
//! equally well, and one anchor a step does not separate them; with the plant of issue 13's
//! second goal it falls in the first three steps in 8 of 8 seeds (`docs/results.md`, "Removing
//! the bias"). It is kept, with `examples/bias_ekf.rs`, to reproduce that negative result.
//!
//! What it assumes: flat ground (the anchor), a model whose error acts as a slowly varying
//! generalised force (friction, mass and inertia errors do, with a configuration-dependent
//! `w`: the random walk lets it vary within the step).

use super::ekf::{
    CONTACT_VARIANCE_FAULT, EkfParams, MeasurementNoise, check_filter, contact_height_variance,
    contact_update, fault, symmetrise, widen_for_late_contact,
};
use super::{GainError, Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use crate::control::generalised;
use crate::robots::three_link::ekf::{
    encoder_update, foot_height_gradient, impact_with_jacobian, process_noise, rk4_with_jacobian,
};
use crate::robots::three_link::trig::TrigCache;
use crate::robots::three_link::{BipedModel, StateVector};
use nalgebra::{SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A 9×9 matrix (the covariance of `[x; w]`).
pub type Matrix9 = SMatrix<f64, 9, 9>;

/// Settings of the bias-estimating EKF (`[observer.ekf_bias]`); the rest (the white force
/// noise, the initial state's standard deviations, velocities or not) are the EKF's
/// (`[observer.ekf]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EkfBiasParams {
    /// Standard deviation of the initial `w` (N·m): the unmodelled force is unknown at the
    /// start. The default 2 N·m covers the plants: 0.5 N·m of hip friction and a 5 %
    /// error on the gravity torques, which reach about 30 N·m on the stance leg (5 % of it is
    /// 1.5 N·m).
    pub initial_force_std: f64,
    /// `σ_w`: spectral density of the random walk of `w` (N·m/√s). The default 2 N·m/√s lets
    /// `w` move by 1.3 N·m within a step of 0.4 s (`σ_w √T`), the size of its change along the
    /// step for a 5 % mass error.
    pub force_random_walk: f64,
    /// Estimate the force on the two actuated joints only (friction, torque errors), not on
    /// the unactuated equation (`w3 = 0`, known): a mass error's gravity moment about the
    /// stance foot is then left to `ψ`.
    pub actuated_only: bool,
}

impl Default for EkfBiasParams {
    fn default() -> Self {
        Self {
            initial_force_std: 2.0,
            force_random_walk: 2.0,
            actuated_only: false,
        }
    }
}

impl EkfBiasParams {
    /// Refuses a non-positive or non-finite setting, naming the field.
    pub fn validate(&self) -> Result<(), GainError> {
        for (field, v) in [
            ("ekf_bias.initial_force_std", self.initial_force_std),
            ("ekf_bias.force_random_walk", self.force_random_walk),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(GainError {
                    field: field.into(),
                    value: v,
                    reason: "must be > 0 and finite".into(),
                });
            }
        }
        Ok(())
    }
}

/// The bias-estimating EKF (module documentation).
#[derive(Clone, Debug)]
pub struct EkfBiasObserver {
    model: BipedModel,
    params: EkfParams,
    bias: EkfBiasParams,
    noise: MeasurementNoise,
    /// Variance of the swing foot's height at a sensed contact (m²), as the EKF's.
    contact_height_var: f64,
    xi: SVector<f64, 9>,
    p: Matrix9,
    x_hat0: StateVector,
    p0: Matrix9,
    trig: TrigCache,
    /// Whether a measurement has been read (the run's initial impact is not a sensed contact).
    measured: bool,
}

impl EkfBiasObserver {
    /// A new filter from the estimate `x_hat0` (just before an impact) with `w = 0`;
    /// `contact = (ground_tolerance, sample_rate)` sets the contact pseudo-measurement's
    /// variance as [`super::Ekf::with_contact_geometry`] does.
    pub fn new(
        model: BipedModel,
        params: EkfParams,
        bias: EkfBiasParams,
        noise: MeasurementNoise,
        contact: (f64, f64),
        x_hat0: StateVector,
    ) -> Result<Self, GainError> {
        params.validate()?;
        bias.validate()?;
        let mut p0 = Matrix9::zeros();
        p0.fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&params.initial_covariance::<6>());
        for i in 6..9 {
            p0[(i, i)] = bias.initial_force_std.powi(2);
        }
        if bias.actuated_only {
            p0[(8, 8)] = 0.0;
        }
        let (tol, rate) = contact;
        let mut xi = SVector::<f64, 9>::zeros();
        xi.fixed_rows_mut::<6>(0).copy_from(&x_hat0);
        Ok(Self {
            model,
            params,
            bias,
            noise,
            contact_height_var: contact_height_variance(tol, rate),
            xi,
            p: p0,
            x_hat0,
            p0,
            trig: TrigCache::new(),
            measured: false,
        })
    }

    /// The estimated unmodelled generalised force `w` (N·m).
    pub fn force(&self) -> Vector3<f64> {
        self.xi.fixed_rows::<3>(6).into_owned()
    }

    /// The covariance of `[x; w]`.
    pub fn covariance(&self) -> &Matrix9 {
        &self.p
    }

    fn x(&self) -> StateVector {
        self.xi.fixed_rows::<6>(0).into_owned()
    }

    /// `∂φ_h/∂w`: the RK4 step of the generic model with dual numbers in the three
    /// directions of `w`.
    fn step_force_jacobian(
        &self,
        x: &StateVector,
        tau: &Vector3<f64>,
        h: f64,
    ) -> SMatrix<f64, 6, 3> {
        use num_dual::{Derivative, DualSVec64};
        type D = DualSVec64<3>;
        let xd: SVector<D, 6> = x.map(D::from_re);
        let td: Vector3<D> = Vector3::from_fn(|i, _| D::from_re(tau[i]).derivative(i));
        let fl = |x: &SVector<D, 6>| self.model.flow(x, &td);
        let (hd, half) = (D::from_re(h), D::from_re(h / 2.0));
        let k1 = fl(&xd);
        let k2 = fl(&(xd + k1 * half));
        let k3 = fl(&(xd + k2 * half));
        let k4 = fl(&(xd + k3 * hd));
        let two = D::from_re(2.0);
        let step = (k1 + k2 * two + k3 * two + k4) * (hd / D::from_re(6.0));
        let mut j = SMatrix::<f64, 6, 3>::zeros();
        for i in 0..6 {
            if let Derivative(Some(g)) = &step[i].eps {
                for c in 0..3 {
                    j[(i, c)] = g[c];
                }
            }
        }
        j
    }

    fn predict(&mut self, torque: &Vector2<f64>, h: f64) -> Result<(), ObserverFault> {
        if h == 0.0 {
            return Ok(());
        }
        let x = self.x();
        let tau = generalised(torque) + self.force();
        let pd = || fault("inertia matrix not positive definite at the estimate", &x);
        let (x_next, fx) =
            rk4_with_jacobian(&self.model, &mut self.trig, &x, &tau, h).ok_or_else(pd)?;
        let qx = process_noise(
            &self.model,
            &mut self.trig,
            self.params.force_noise_density,
            &x,
            h,
        )
        .ok_or_else(pd)?;
        let fw = self.step_force_jacobian(&x, &tau, h);
        let mut f = Matrix9::identity();
        f.fixed_view_mut::<6, 6>(0, 0).copy_from(&fx);
        f.fixed_view_mut::<6, 3>(0, 6).copy_from(&fw);
        let mut q = Matrix9::zeros();
        q.fixed_view_mut::<6, 6>(0, 0).copy_from(&qx);
        for i in 6..9 {
            q[(i, i)] = self.bias.force_random_walk.powi(2) * h;
        }
        if self.bias.actuated_only {
            q[(8, 8)] = 0.0;
        }
        let mut p = f * self.p * f.transpose() + q;
        symmetrise(&mut p);
        self.xi.fixed_rows_mut::<6>(0).copy_from(&x_next);
        self.p = p;
        Ok(())
    }

    fn check(&self) -> Result<(), ObserverFault> {
        // With `actuated_only` the third force component is known exactly: variance 0.
        let n = if self.bias.actuated_only { 8 } else { 9 };
        check_filter(&self.xi, &self.p, n, &self.x())
    }
}

impl StateObserver for EkfBiasObserver {
    fn name(&self) -> &'static str {
        "ekf-bias"
    }

    fn uses_velocities(&self) -> bool {
        self.params.velocities
    }

    fn estimate(&self) -> StateVector {
        self.x()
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
        encoder_update(&mut self.xi, &mut self.p, m, &self.noise)?;
        self.check()
    }

    fn impact(&mut self, torque: &Vector2<f64>, dt: f64) -> Result<StateVector, ObserverFault> {
        self.predict(torque, dt)?;
        if self.measured {
            let (z, g) = foot_height_gradient(&self.model, &self.x());
            let mut h = SVector::<f64, 9>::zeros();
            h.fixed_rows_mut::<3>(3).copy_from(&g);
            contact_update(&mut self.xi, &mut self.p, &h, z, self.contact_height_var)
                .map_err(|()| fault(CONTACT_VARIANCE_FAULT, &self.x()))?;
        }
        let x_minus = self.x();
        let (x_plus, jd) = impact_with_jacobian(&self.model, &x_minus)
            .ok_or_else(|| fault("impact map singular at the estimate", &x_minus))?;
        let mut j = Matrix9::identity();
        j.fixed_view_mut::<6, 6>(0, 0).copy_from(&jd);
        let mut p = j * self.p * j.transpose();
        widen_for_late_contact(
            &mut p,
            3,
            self.noise.contact_delay,
            self.params.impact_velocity_std.powi(2),
        );
        symmetrise(&mut p);
        self.xi.fixed_rows_mut::<6>(0).copy_from(&x_plus);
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
        self.xi = SVector::zeros();
        self.xi.fixed_rows_mut::<6>(0).copy_from(x_hat0);
        self.p = self.p0;
        self.trig = TrigCache::new();
        self.measured = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_force_jacobian_is_the_finite_difference_of_the_step() {
        let o = EkfBiasObserver::new(
            BipedModel::paper(),
            EkfParams::default(),
            EkfBiasParams::default(),
            MeasurementNoise::from_sensor(&Default::default(), 50.0, 1e-4),
            (1e-3, 1e4),
            crate::State::from_paper([-1.5, 1.5, 0.0, -2.8798, -2.3562, -0.5236]).to_vector(),
        )
        .unwrap();
        let x = crate::State::from_paper([-1.2, 0.9, 0.3, -2.9, -2.5, -0.45]).to_vector();
        let tau = Vector3::new(12.0, -7.0, 0.5);
        let h = 1e-3;
        let j = o.step_force_jacobian(&x, &tau, h);
        let model = BipedModel::paper();
        let step = |t: &Vector3<f64>| {
            let k1 = model.flow(&x, t);
            let k2 = model.flow(&(x + k1 * (h / 2.0)), t);
            let k3 = model.flow(&(x + k2 * (h / 2.0)), t);
            let k4 = model.flow(&(x + k3 * h), t);
            x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
        };
        for c in 0..3 {
            let e = 1e-4;
            let mut a = tau;
            let mut b = tau;
            a[c] += e;
            b[c] -= e;
            let d = (step(&a) - step(&b)) / (2.0 * e);
            for i in 0..6 {
                assert!(
                    (d[i] - j[(i, c)]).abs() < 1e-9 * (1.0 + d[i].abs()),
                    "dphi[{i}]/dw[{c}]: {} vs {}",
                    j[(i, c)],
                    d[i]
                );
            }
        }
    }

    #[test]
    fn bad_settings_name_the_field() {
        let p = EkfBiasParams {
            force_random_walk: 0.0,
            ..Default::default()
        };
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "invalid observer gain `ekf_bias.force_random_walk` = 0: must be > 0 and finite"
        );
    }
}
