//! The estimator registry: one entry type for every robot. Each robot lists the estimators it
//! runs ([`EstimatorSettings::estimators`] of its scenario's `[observer]` table); the CLI's
//! `--observer` values, the JSON names, the claim ids and the figure labels all come from
//! there. An estimator is its module with an [`EstimatorEntry`] per robot it supports, and one
//! line in each such robot's list; the shared observer harness (`tests/observers.rs`) walks
//! every robot's list.
//!
//! An entry is built from an [`EstimatorContext`]: the nominal robot (the controller's model;
//! the plant may differ), the robot's estimator settings, the sensor, the sample rate and the
//! contact guard's ground tolerance. It never sees a scenario, so the registry depends on the
//! robots and the sensor only.

use super::ObserverPrototype;
use super::common::GainError;
use super::ekf::MeasurementNoise;
use crate::robots::Robot;
use crate::simulate::SensorConfig;

/// What an observer reads from the robot's encoders.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Measures {
    /// Joint angles only.
    JointAngles,
    /// Joint angles and joint velocities.
    JointAnglesAndVelocities,
}

impl Measures {
    /// Words for reports.
    pub fn describe(self) -> &'static str {
        match self {
            Measures::JointAngles => "joint angles",
            Measures::JointAnglesAndVelocities => "joint angles and velocities",
        }
    }
}

/// What an estimator is built from: everything a scenario decides about it, and nothing else.
#[derive(Debug)]
pub struct EstimatorContext<'a, R: Robot, E> {
    /// The nominal robot (the controller's model; the plant may differ).
    pub model: &'a R,
    /// The robot's estimator settings (its scenario's `[observer]` table).
    pub settings: &'a E,
    /// The sensor the measurements come from.
    pub sensor: &'a SensorConfig,
    /// The loop's sample rate (Hz).
    pub sample_rate: f64,
    /// The contact guard's ground tolerance (m), for the impact geometry's variance.
    pub ground_tolerance: f64,
}

impl<R: Robot, E> EstimatorContext<'_, R, E> {
    /// The measurement variances of this sensor through the robot's gears
    /// ([`MeasurementNoise::from_sensor`]).
    pub fn noise(&self) -> MeasurementNoise {
        MeasurementNoise::from_sensor(self.sensor, self.model.gear_ratio(), 1.0 / self.sample_rate)
    }
}

/// Builds a registered estimator from its context and an initial estimate (just before an
/// impact), as a prototype a prepared scenario copies into each loop.
pub type BuildEstimator<R, E> = fn(
    &EstimatorContext<'_, R, E>,
    &<R as Robot>::State,
) -> Result<Box<dyn ObserverPrototype<R>>, GainError>;

/// One registered estimator of robot `R`, whose settings are `E`.
pub struct EstimatorEntry<R: Robot, E: 'static> {
    /// Its name: the CLI's `--observer` value, the scenario's `feedback`, the JSON name. An
    /// estimator that runs on several robots has the same name on each.
    pub name: &'static str,
    /// Prefix of its claim ids in `claims.json` (`observer1_...`).
    pub claim_id: &'static str,
    /// Its label in figures and reports ("observer 1").
    pub label: &'static str,
    /// One line: what it is and where it comes from.
    pub description: &'static str,
    /// What it reads.
    pub measures: Measures,
    /// Its settings' table in a scenario file (`observer.smo`).
    pub section: &'static str,
    /// The built-in scenario it is checked on (by the shared observer harness,
    /// `tests/observers.rs`).
    pub scenario: &'static str,
    /// Its constructor.
    pub build: BuildEstimator<R, E>,
}

impl<R: Robot, E> std::fmt::Debug for EstimatorEntry<R, E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EstimatorEntry")
            .field("name", &self.name)
            .field("measures", &self.measures)
            .finish_non_exhaustive()
    }
}

impl<R: Robot, E> PartialEq for EstimatorEntry<R, E> {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}
impl<R: Robot, E> Eq for EstimatorEntry<R, E> {}

/// A robot's estimator settings (its scenario's `[observer]` table), and through them the
/// robot's list of estimators: the one place that says which estimators a robot runs.
pub trait EstimatorSettings:
    Clone
    + Default
    + PartialEq
    + std::fmt::Debug
    + serde::Serialize
    + serde::de::DeserializeOwned
    + Send
    + Sync
    + 'static
{
    /// The robot the estimators observe.
    type Robot: Robot;
    /// The robot's registry name (`crate::robots::ROBOTS`), for messages.
    const ROBOT: &'static str;
    /// Every estimator of the robot, in the order reports list them.
    fn estimators() -> &'static [&'static EstimatorEntry<Self::Robot, Self>];
    /// Checks every estimator's settings at the loop's sample period `dt` (s), naming the
    /// field.
    fn validate(&self, dt: f64) -> Result<(), GainError>;

    /// The estimator registered as `name`.
    fn find(name: &str) -> Option<&'static EstimatorEntry<Self::Robot, Self>> {
        Self::estimators().iter().copied().find(|e| e.name == name)
    }
    /// The registered names, for messages and `--help`.
    fn names() -> Vec<&'static str> {
        Self::estimators().iter().map(|e| e.name).collect()
    }
}

/// A robot without estimators (the passive compass gait: nothing is fed back). Its scenario
/// has no `[observer]` table; an estimator named for it is refused by name.
#[derive(Debug)]
pub struct NoEstimators<R>(std::marker::PhantomData<fn() -> R>);

impl<R> Clone for NoEstimators<R> {
    fn clone(&self) -> Self {
        Self(std::marker::PhantomData)
    }
}
impl<R> Default for NoEstimators<R> {
    fn default() -> Self {
        Self(std::marker::PhantomData)
    }
}
impl<R> PartialEq for NoEstimators<R> {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl<R> serde::Serialize for NoEstimators<R> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_unit()
    }
}

impl<'de, R> serde::Deserialize<'de> for NoEstimators<R> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        <() as serde::Deserialize>::deserialize(d)?;
        Ok(Self::default())
    }
}

/// Which feedback path a robot's controller reads: the true state, or one of the robot's
/// estimators (written as its registry name in scenario files: `feedback = "smo"`).
#[derive(Debug)]
pub enum FeedbackPath<E: EstimatorSettings> {
    /// The true state (reference).
    TrueState,
    /// A registered estimator's estimate.
    Observer(&'static EstimatorEntry<E::Robot, E>),
}

impl<E: EstimatorSettings> Clone for FeedbackPath<E> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<E: EstimatorSettings> Copy for FeedbackPath<E> {}
impl<E: EstimatorSettings> PartialEq for FeedbackPath<E> {
    fn eq(&self, other: &Self) -> bool {
        self.name() == other.name()
    }
}
impl<E: EstimatorSettings> Eq for FeedbackPath<E> {}

impl<E: EstimatorSettings> FeedbackPath<E> {
    /// `"true-state"` or the estimator's registry name.
    pub fn name(&self) -> &'static str {
        match self {
            FeedbackPath::TrueState => "true-state",
            FeedbackPath::Observer(e) => e.name,
        }
    }

    /// The feedback path named `name` (`"true-state"` or one of the robot's estimators).
    pub fn parse(name: &str) -> Option<Self> {
        if name == "true-state" {
            return Some(FeedbackPath::TrueState);
        }
        E::find(name).map(FeedbackPath::Observer)
    }

    /// The estimator, if any.
    pub fn observer(&self) -> Option<&'static EstimatorEntry<E::Robot, E>> {
        match self {
            FeedbackPath::TrueState => None,
            FeedbackPath::Observer(e) => Some(e),
        }
    }

    /// Every feedback path: the true state, then the robot's estimators.
    pub fn all() -> Vec<Self> {
        std::iter::once(FeedbackPath::TrueState)
            .chain(E::estimators().iter().map(|e| FeedbackPath::Observer(e)))
            .collect()
    }

    /// Builds the estimator of this path (`None` for the true state) from its context and the
    /// initial estimate `x0` (just before an impact).
    pub fn build(
        &self,
        cx: &EstimatorContext<'_, E::Robot, E>,
        x0: &<E::Robot as Robot>::State,
    ) -> Result<Option<Box<dyn ObserverPrototype<E::Robot>>>, GainError> {
        self.observer().map(|e| (e.build)(cx, x0)).transpose()
    }
}

/// Why a name is not one of a robot's estimators: `what` (`--observer `kalman``) is not an
/// estimator of `E`'s robot, with the robot's list.
pub fn unknown_estimator<E: EstimatorSettings>(what: &str) -> String {
    let names = E::names();
    if names.is_empty() {
        format!(
            "{what}: {} has no estimator (nothing is fed back); drop it",
            E::ROBOT
        )
    } else {
        format!(
            "{what}: not an estimator of {} (those are {}; or none for true-state feedback)",
            E::ROBOT,
            names.join(", ")
        )
    }
}

impl<E: EstimatorSettings> serde::Serialize for FeedbackPath<E> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de, E: EstimatorSettings> serde::Deserialize<'de> for FeedbackPath<E> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = <String as serde::Deserialize>::deserialize(d)?;
        FeedbackPath::parse(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "unknown feedback `{name}`: expected `true-state` or one of the observers {}",
                E::names().join(", ")
            ))
        })
    }
}
