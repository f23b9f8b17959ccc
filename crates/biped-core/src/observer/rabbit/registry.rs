//! RABBIT's estimators by name, as [`crate::observer::registry`] lists the three-link robot's:
//! what `--observer NAME` resolves to on `--scenario rabbit`. Each entry names the three-link
//! estimator it generalises (the same registry name), so a report can say which of those
//! support RABBIT ([`supports_rabbit`]).
//!
//! An entry is built from a [`RabbitEstimatorContext`]: the nominal robot, the estimators'
//! settings ([`RabbitObserverSettings`], a scenario's `[observer]` section for RABBIT), the
//! sensor and the loop's sample rate and ground tolerance (the run's `[simulation]` settings).

use super::ekf::RabbitEkf;
use super::high_gain::{RabbitHighGain, RabbitHighGainParams};
use super::smo::{RabbitSmo, RabbitSmoParams};
use crate::observer::ekf::{EkfParams, MeasurementNoise};
use crate::observer::registry::Measures;
use crate::observer::{GainError, StateObserver};
use crate::robots::rabbit::{Rabbit, RabbitState};
use crate::simulate::SensorConfig;
use serde::{Deserialize, Serialize};

/// The settings of RABBIT's estimators, one table each (a RABBIT scenario's `[observer]`
/// section: `[observer.smo]`, `[observer.high_gain]`, `[observer.ekf]`). Any key may be
/// omitted.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RabbitObserverSettings {
    /// Observer 1's gains.
    pub smo: RabbitSmoParams,
    /// The high-gain observer's settings.
    pub high_gain: RabbitHighGainParams,
    /// The EKF's settings (the three-link filter's keys, the same meaning).
    pub ekf: EkfParams,
}

impl RabbitObserverSettings {
    /// Checks every estimator's settings, naming the field.
    pub fn validate(&self) -> Result<(), GainError> {
        self.smo.validate()?;
        self.high_gain.validate()?;
        self.ekf.validate()
    }
}

/// What a RABBIT estimator is built from.
#[derive(Clone, Copy, Debug)]
pub struct RabbitEstimatorContext<'a> {
    /// The nominal robot (the controller's model; the plant may differ).
    pub robot: &'a Rabbit,
    /// The estimators' settings.
    pub settings: &'a RabbitObserverSettings,
    /// The sensor the measurements come from (the EKF's covariances follow from it).
    pub sensor: &'a SensorConfig,
    /// The loop's sample rate (Hz).
    pub sample_rate: f64,
    /// The contact guard's ground tolerance (m), for the impact geometry's variance.
    pub ground_tolerance: f64,
}

impl RabbitEstimatorContext<'_> {
    /// The measurement variances of this sensor on RABBIT's gears.
    pub fn noise(&self) -> MeasurementNoise {
        MeasurementNoise::from_sensor(
            self.sensor,
            self.robot.model().params().gear_ratio,
            1.0 / self.sample_rate,
        )
    }
}

/// Builds a RABBIT estimator from its context and an initial estimate (just before an impact).
pub type BuildRabbitObserver =
    fn(&RabbitEstimatorContext, &RabbitState) -> Result<Box<dyn StateObserver<Rabbit>>, GainError>;

/// One registered RABBIT estimator.
#[derive(Clone, Copy)]
pub struct RabbitObserverEntry {
    /// Its name: the same as the three-link estimator it generalises (`--observer NAME`).
    pub name: &'static str,
    /// Its label in reports.
    pub label: &'static str,
    /// One line: what it is.
    pub description: &'static str,
    /// What it reads.
    pub measures: Measures,
    /// Its settings' table in [`RabbitObserverSettings`].
    pub section: &'static str,
    /// Its constructor.
    pub build: BuildRabbitObserver,
}

impl std::fmt::Debug for RabbitObserverEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RabbitObserverEntry")
            .field("name", &self.name)
            .field("measures", &self.measures)
            .finish_non_exhaustive()
    }
}

/// Observer 1 on RABBIT.
pub static SMO: RabbitObserverEntry = RabbitObserverEntry {
    name: "smo",
    label: "observer 1",
    description: "the paper's twisting observer (section IV.2) on four joints: the two hips' \
                  accelerations as the map's rows, first-order terms on the rest",
    measures: Measures::JointAnglesAndVelocities,
    section: "observer.smo",
    build: |cx, x0| {
        Ok(Box::new(RabbitSmo::new(
            cx.robot.clone(),
            cx.settings.smo,
            *x0,
        )?))
    },
};

/// The high-gain observer on RABBIT, from the angles only.
pub static HIGH_GAIN: RabbitObserverEntry = RabbitObserverEntry {
    name: "high-gain",
    label: "high-gain observer",
    description: "the Gauthier-Hammouri-Othman high-gain observer from the joint angles only, \
                  indices {3, 3, 2, 2} (the stance hip and knee of index 3)",
    measures: Measures::JointAngles,
    section: "observer.high_gain",
    build: |cx, x0| {
        Ok(Box::new(RabbitHighGain::new(
            cx.robot.clone(),
            cx.settings.high_gain,
            *x0,
            1.0 / cx.sample_rate,
        )?))
    },
};

/// The EKF on RABBIT.
pub static EKF: RabbitObserverEntry = RabbitObserverEntry {
    name: "ekf",
    label: "EKF",
    description: "extended Kalman filter on RABBIT's hybrid model (exact Jacobians of the RK4 \
                  step and of the impact map), the four joint angles as measurements, \
                  covariances from the sensor model",
    measures: Measures::JointAngles,
    section: "observer.ekf",
    build: |cx, x0| {
        Ok(Box::new(RabbitEkf::new(
            cx.robot.clone(),
            cx.settings.ekf,
            cx.noise(),
            *x0,
        )?))
    },
};

/// The EKF with the double-support geometry at each sensed contact.
pub static EKF_GEOMETRY: RabbitObserverEntry = RabbitObserverEntry {
    name: "ekf-geometry",
    label: "EKF + impact geometry",
    description: "the EKF with the swing foot's height zero at each sensed contact as a \
                  pseudo-measurement; needs flat ground",
    measures: Measures::JointAngles,
    section: "observer.ekf",
    build: |cx, x0| {
        Ok(Box::new(
            RabbitEkf::new(cx.robot.clone(), cx.settings.ekf, cx.noise(), *x0)?
                .with_contact_geometry(cx.ground_tolerance, cx.sample_rate),
        ))
    },
};

/// Every RABBIT estimator, in the order reports list them.
pub static RABBIT_OBSERVERS: &[&RabbitObserverEntry] = &[&SMO, &HIGH_GAIN, &EKF, &EKF_GEOMETRY];

/// The RABBIT estimator registered as `name`.
pub fn find(name: &str) -> Option<&'static RabbitObserverEntry> {
    RABBIT_OBSERVERS.iter().copied().find(|e| e.name == name)
}

/// The registered names, for error messages.
pub fn names() -> Vec<&'static str> {
    RABBIT_OBSERVERS.iter().map(|e| e.name).collect()
}

/// Whether the three-link estimator registered as `name` (`observer::registry::OBSERVERS`)
/// has a RABBIT version.
pub fn supports_rabbit(name: &str) -> bool {
    find(name).is_some()
}
