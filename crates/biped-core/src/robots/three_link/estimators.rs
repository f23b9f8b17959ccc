//! The three-link biped's estimators: its scenario's `[observer]` table
//! ([`ObserverSettings`]) and its list ([`OBSERVERS`]), each entry building one estimator of
//! [`crate::observer`] from an [`EstimatorContext`].

use super::ThreeLinkBiped;
use crate::observer::registry::{EstimatorContext, EstimatorEntry, EstimatorSettings, Measures};
use crate::observer::step_by_step::StepByStepParams;
use crate::observer::{
    EkfObserver, EkfParams, GainError, HighGainObserver, HighGainParams, StepByStepObserver,
    TwistingObserver, TwistingParams, ekf, high_gain, step_by_step, twisting,
};
use serde::{Deserialize, Serialize};

/// The three-link biped's estimators' settings, one table each (a scenario's `[observer]`
/// section). Any key may be omitted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ObserverSettings {
    /// Observer 1 (twisting, joint angles and velocities).
    pub smo: TwistingParams,
    /// Observer 2 (step-by-step, joint angles only).
    pub step_by_step: StepByStepParams,
    /// The high-gain observer (joint angles only, issue 13 item 4c).
    pub high_gain: HighGainParams,
    /// The extended Kalman filter (joint angles only by default).
    pub ekf: EkfParams,
}

impl EstimatorSettings for ObserverSettings {
    type Robot = ThreeLinkBiped;
    const ROBOT: &'static str = "three-link";

    fn estimators() -> &'static [&'static EstimatorEntry<ThreeLinkBiped, Self>] {
        OBSERVERS
    }

    fn validate(&self, dt: f64) -> Result<(), GainError> {
        self.smo.validate()?;
        self.step_by_step.validate()?;
        self.high_gain.validate_at(dt)?;
        self.ekf.validate()
    }
}

/// A three-link estimator's registry entry.
pub type ThreeLinkEstimator = EstimatorEntry<ThreeLinkBiped, ObserverSettings>;

/// A three-link estimator's context.
type Context<'a> = EstimatorContext<'a, ThreeLinkBiped, ObserverSettings>;

/// Observer 1 (section IV.2).
pub static SMO: EstimatorEntry<ThreeLinkBiped, ObserverSettings> = EstimatorEntry {
    name: twisting::NAME,
    claim_id: "observer1",
    label: "observer 1",
    description: "second-order sliding-mode (twisting) observer, section IV.2, eqs. (16)-(27)",
    measures: Measures::JointAnglesAndVelocities,
    scenario: "paper-smo",
    section: "observer.smo",
    build: |cx, x0| smo(cx, x0, false),
};

/// Observer 1 with its twisting gains adapted to the noise ([`crate::observer::AdaptiveGains`]):
/// the paper's gains through the transient, shrinking once the velocity errors are within the
/// sensor's accuracy band (issue 13, item 4d).
pub static SMO_ADAPTIVE: EstimatorEntry<ThreeLinkBiped, ObserverSettings> = EstimatorEntry {
    name: twisting::NAME_ADAPTIVE,
    claim_id: "observer1_adaptive",
    label: "observer 1, adaptive gains",
    description: "observer 1 with the twisting gains adapted to the measurement noise \
                  (Plestan, Shtessel, Bregeault & Poznyak 2010): the paper's gains in the \
                  transient, smaller once the velocity error is within the sensor's accuracy",
    measures: Measures::JointAnglesAndVelocities,
    scenario: "paper-smo",
    section: "observer.smo",
    build: |cx, x0| smo(cx, x0, true),
};

fn smo(
    cx: &Context<'_>,
    x0: &super::StateVector,
    adaptive: bool,
) -> Result<Box<dyn crate::observer::ObserverPrototype<ThreeLinkBiped>>, GainError> {
    Ok(Box::new(TwistingObserver::configured(
        cx.model.model().clone(),
        cx.settings.smo,
        &cx.noise(),
        *x0,
        adaptive,
    )?))
}

/// Observer 2 (section IV.3).
pub static STEP_BY_STEP: EstimatorEntry<ThreeLinkBiped, ObserverSettings> = EstimatorEntry {
    name: step_by_step::NAME,
    claim_id: "observer2",
    label: "observer 2",
    description: "step-by-step sliding-mode observer from the joint angles only, section IV.3, eqs. (31)-(46)",
    measures: Measures::JointAngles,
    scenario: "paper-step-by-step",
    section: "observer.step_by_step",
    build: |cx, x0| {
        Ok(Box::new(StepByStepObserver::new(
            cx.model.model().clone(),
            cx.settings.step_by_step,
            *x0,
        )?))
    },
};

/// The high-gain observer (issue 13, item 4c).
pub static HIGH_GAIN: EstimatorEntry<ThreeLinkBiped, ObserverSettings> = EstimatorEntry {
    name: high_gain::NAME,
    claim_id: "high_gain",
    label: "high-gain observer",
    description: "high-gain observer on the observability map Phi33 from the joint angles only \
                  (Gauthier, Hammouri & Othman 1992; Grizzle, Choi, Hammouri & Morris 2007)",
    measures: Measures::JointAngles,
    scenario: "paper-smo",
    section: "observer.high_gain",
    build: |cx, x0| {
        cx.settings.high_gain.validate_at(1.0 / cx.sample_rate)?;
        Ok(Box::new(HighGainObserver::new(
            cx.model.model().clone(),
            cx.settings.high_gain,
            *x0,
        )?))
    },
};

/// The extended Kalman filter (issue 13, item 4b).
pub static EKF: EstimatorEntry<ThreeLinkBiped, ObserverSettings> = EstimatorEntry {
    name: ekf::NAME,
    claim_id: "ekf",
    label: "EKF",
    description: "extended Kalman filter on the hybrid model (exact Jacobians of the RK4 step \
                  and of the impact map), joint angles as measurements, covariances from the \
                  sensor model",
    measures: Measures::JointAngles,
    scenario: "paper-smo",
    section: "observer.ekf",
    build: |cx, x0| {
        Ok(Box::new(EkfObserver::new(
            cx.model.clone(),
            cx.settings.ekf,
            cx.noise(),
            *x0,
        )?))
    },
};

/// The EKF with the impact geometry as a pseudo-measurement (issue 13, item 4a): at each sensed
/// contact, before its impact map, "both feet are on the ground" is a measurement of the state,
/// `0 = z_foot(δ1, δ2, ψ)` (the swing foot's height, a function of the angles alone), with the
/// variance of the foot's height at a sensed contact ([`crate::observer::Ekf::with_contact_geometry`]).
/// It needs flat ground and the contact guard: under the paper's angle guard the foot is not
/// at the ground at the impact unless the legs are exactly mirrored (the scuffing the paper
/// ignores), and the pseudo-measurement would pull the estimate by that error.
pub static EKF_GEOMETRY: EstimatorEntry<ThreeLinkBiped, ObserverSettings> = EstimatorEntry {
    name: ekf::NAME_GEOMETRY,
    claim_id: "ekf_geometry",
    label: "EKF + impact geometry",
    description: "the EKF with the double-support geometry (swing foot height zero at the \
                  sensed contact) as a pseudo-measurement at each impact; needs flat ground",
    measures: Measures::JointAngles,
    scenario: "paper-smo",
    section: "observer.ekf",
    build: |cx, x0| {
        Ok(Box::new(
            EkfObserver::new(cx.model.clone(), cx.settings.ekf, cx.noise(), *x0)?
                .with_contact_geometry(cx.ground_tolerance, cx.sample_rate),
        ))
    },
};

/// Every estimator of the three-link biped, in the order reports list them.
pub static OBSERVERS: &[&EstimatorEntry<ThreeLinkBiped, ObserverSettings>] = &[
    &SMO,
    &SMO_ADAPTIVE,
    &STEP_BY_STEP,
    &HIGH_GAIN,
    &EKF,
    &EKF_GEOMETRY,
];
