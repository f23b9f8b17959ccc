//! RABBIT's estimators: its scenario's `[observer]` table ([`RabbitObserverSettings`]) and its
//! list ([`RABBIT_OBSERVERS`]): what `--observer NAME` resolves to on `--scenario rabbit`. An
//! estimator that generalises a three-link one has its registry name. RABBIT's EKF is the
//! general filter ([`RabbitEkf`]); what it needs of RABBIT is its impact map and its swing
//! foot over any scalar ([`EkfModel`]).

use super::{Rabbit, RabbitState};
use crate::Scalar;
use crate::observer::GainError;
use crate::observer::ekf::{Ekf, EkfModel, EkfParams};
use crate::observer::registry::{EstimatorEntry, EstimatorSettings, Measures};
use crate::robots::rabbit::high_gain::{RabbitHighGain, RabbitHighGainParams};
use crate::robots::rabbit::smo::{RabbitSmo, RabbitSmoParams};
use serde::{Deserialize, Serialize};

/// RABBIT's EKF: the filter of every robot on its ten states, every piece the general default
/// (dual numbers through the RK4 step and the impact map, `D⁻¹` by Cholesky, the angles and
/// the rates as two sequential updates).
pub type RabbitEkf = Ekf<Rabbit, 5, 4, 10>;

/// RABBIT's model over any scalar, for the EKF's exact Jacobians; the rest of the filter is
/// the general default.
impl EkfModel<5, 4, 10> for Rabbit {
    type EkfCache = ();

    fn impact_map<T: Scalar>(&self, x_minus: &RabbitState<T>) -> Option<RabbitState<T>> {
        self.model().impact(x_minus).map(|r| r.x_plus)
    }

    /// From the kinematics (no list of the centres of mass: nothing allocated per contact).
    fn swing_foot_height<T: Scalar>(&self, q: &nalgebra::SVector<T, 5>) -> T {
        self.model().kinematics(q).swing_foot[1]
    }
}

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

impl EstimatorSettings for RabbitObserverSettings {
    type Robot = Rabbit;
    const ROBOT: &'static str = "rabbit";

    fn estimators() -> &'static [&'static EstimatorEntry<Rabbit, Self>] {
        RABBIT_OBSERVERS
    }

    fn validate(&self, _dt: f64) -> Result<(), GainError> {
        RabbitObserverSettings::validate(self)
    }
}

/// Observer 1 on RABBIT.
pub static SMO: EstimatorEntry<Rabbit, RabbitObserverSettings> = EstimatorEntry {
    name: crate::observer::twisting::NAME,
    claim_id: "observer1",
    label: "observer 1",
    description: "the paper's twisting observer (section IV.2) on four joints: the stance \
                  hip's and stance knee's accelerations as the map's rows, first-order terms on \
                  the rest",
    measures: Measures::JointAnglesAndVelocities,
    scenario: "rabbit",
    section: "observer.smo",
    build: |cx, x0| {
        Ok(Box::new(RabbitSmo::new(
            cx.model.clone(),
            cx.settings.smo,
            *x0,
        )?))
    },
};

/// The high-gain observer on RABBIT, from the angles only.
pub static HIGH_GAIN: EstimatorEntry<Rabbit, RabbitObserverSettings> = EstimatorEntry {
    name: crate::observer::high_gain::NAME,
    claim_id: "high_gain",
    label: "high-gain observer",
    description: "the Gauthier-Hammouri-Othman high-gain observer from the joint angles only, \
                  indices {3, 3, 2, 2} (the stance hip and knee of index 3)",
    measures: Measures::JointAngles,
    scenario: "rabbit",
    section: "observer.high_gain",
    build: |cx, x0| {
        Ok(Box::new(RabbitHighGain::new(
            cx.model.clone(),
            cx.settings.high_gain,
            *x0,
            1.0 / cx.sample_rate,
        )?))
    },
};

/// The EKF on RABBIT.
pub static EKF: EstimatorEntry<Rabbit, RabbitObserverSettings> = EstimatorEntry {
    name: crate::observer::ekf::NAME,
    claim_id: "ekf",
    label: "EKF",
    description: "extended Kalman filter on RABBIT's hybrid model (exact Jacobians of the RK4 \
                  step and of the impact map), the four joint angles as measurements, \
                  covariances from the sensor model",
    measures: Measures::JointAngles,
    scenario: "rabbit",
    section: "observer.ekf",
    build: |cx, x0| {
        Ok(Box::new(RabbitEkf::new(
            cx.model.clone(),
            cx.settings.ekf,
            cx.noise(),
            *x0,
        )?))
    },
};

/// The EKF with the double-support geometry at each sensed contact.
pub static EKF_GEOMETRY: EstimatorEntry<Rabbit, RabbitObserverSettings> = EstimatorEntry {
    name: crate::observer::ekf::NAME_GEOMETRY,
    claim_id: "ekf_geometry",
    label: "EKF + impact geometry",
    description: "the EKF with the swing foot's height zero at each sensed contact as a \
                  pseudo-measurement; needs flat ground",
    measures: Measures::JointAngles,
    scenario: "rabbit",
    section: "observer.ekf",
    build: |cx, x0| {
        Ok(Box::new(
            RabbitEkf::new(cx.model.clone(), cx.settings.ekf, cx.noise(), *x0)?
                .with_contact_geometry(cx.ground_tolerance, cx.sample_rate),
        ))
    },
};

/// Every RABBIT estimator, in the order reports list them.
pub static RABBIT_OBSERVERS: &[&EstimatorEntry<Rabbit, RabbitObserverSettings>] =
    &[&SMO, &HIGH_GAIN, &EKF, &EKF_GEOMETRY];
