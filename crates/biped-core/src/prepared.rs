//! A scenario compiled once: [`RobotScenario::prepare`] validates every part of a robot's
//! scenario once and derives everything a run needs (the plant, the model, the controller, the
//! estimator, the initial state and estimate, the robot's own derived data such as RABBIT's
//! zero-dynamics orbit) into a [`Prepared`] value, from which closed loops are built without
//! failing, one per worker thread of a sweep ([`Prepared::closed_loop`]). This is MuJoCo's
//! `mjModel` (compiled from the XML once, read by every `mjData`) and Drake's `Context`; the
//! scenario types stay the serde values a file deserializes into.
//!
//! Every robot's scenario implements [`RobotScenario`]; `scenario::AnyScenario` holds a
//! scenario of any robot (what a file or a built-in name loads into).

use crate::control::ControlError;
use crate::control::{Controller, ControllerPrototype};
use crate::observer::GainError;
use crate::observer::ObserverPrototype;
use crate::observer::registry::{EstimatorContext, EstimatorSettings, FeedbackPath};
use crate::robots::ModelError;
use crate::robots::Robot;
use crate::simulate::{ClosedLoop, Feedback, RunSummary, SimConfig, SimHooks, StartAt};
use thiserror::Error;

/// A robot's scenario: a serde value (a TOML file deserializes into it) that can be prepared
/// for a run.
pub trait RobotScenario:
    Clone
    + std::fmt::Debug
    + PartialEq
    + serde::Serialize
    + serde::de::DeserializeOwned
    + Send
    + Sync
    + 'static
{
    /// The robot.
    type Robot: Robot;
    /// The robot's estimators' settings, and through them its list of estimators.
    type Estimators: EstimatorSettings<Robot = Self::Robot>;
    /// What [`RobotScenario::prepare`] derives beyond what every robot has (RABBIT: its gait's
    /// zero dynamics and their orbit; `()` for the others).
    type Derived: std::fmt::Debug + Send + Sync;
    /// The robot's registry name (`crate::robots::ROBOTS`).
    const ROBOT: &'static str;

    /// The scenario's name.
    fn name(&self) -> &str;
    /// The loop's settings.
    fn simulation(&self) -> &SimConfig;
    /// The loop's settings, for the command line's options.
    fn simulation_mut(&mut self) -> &mut SimConfig;
    /// The feedback path the scenario is about (used when the command line names none).
    fn default_feedback(&self) -> FeedbackPath<Self::Estimators>;
    /// Validates every part once, naming the table, the field, the value and the reason, and
    /// derives everything a run on `feedback` needs.
    fn prepare(
        &self,
        feedback: FeedbackPath<Self::Estimators>,
    ) -> Result<Prepared<Self>, ScenarioError>;
}

/// A scenario prepared for a run on one feedback path: validated once, every derived value
/// kept. Loops built from it cannot fail.
pub struct Prepared<S: RobotScenario> {
    /// The scenario as run (with the command line's options applied).
    pub scenario: S,
    /// The feedback path.
    pub feedback: FeedbackPath<S::Estimators>,
    /// The physical robot (the model, unless the scenario's plant differs).
    pub plant: S::Robot,
    /// The model the controller and the estimator use.
    pub model: S::Robot,
    /// Where the initial state is taken: before an impact (the paper's convention) or inside
    /// a step.
    pub start: StartAt,
    /// The initial true state.
    pub x0: <S::Robot as Robot>::State,
    /// The initial estimate (equal to `x0` on the true state).
    pub x_hat0: <S::Robot as Robot>::State,
    /// The robot's own derived data.
    pub derived: S::Derived,
    controller: Box<dyn ControllerPrototype<S::Robot>>,
    observer: Option<Box<dyn ObserverPrototype<S::Robot>>>,
}

impl<S: RobotScenario> std::fmt::Debug for Prepared<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Prepared")
            .field("scenario", &self.scenario.name())
            .field("feedback", &self.feedback.name())
            .field("plant", &self.plant)
            .field("start", &self.start)
            .field("derived", &self.derived)
            .finish_non_exhaustive()
    }
}

/// The parts of a [`Prepared`] that each robot's [`RobotScenario::prepare`] derives.
#[derive(Debug)]
pub struct Parts<S: RobotScenario> {
    /// See [`Prepared::plant`].
    pub plant: S::Robot,
    /// See [`Prepared::model`].
    pub model: S::Robot,
    /// See [`Prepared::start`].
    pub start: StartAt,
    /// See [`Prepared::x0`].
    pub x0: <S::Robot as Robot>::State,
    /// The initial estimate if an estimator runs (ignored on the true state).
    pub x_hat0: <S::Robot as Robot>::State,
    /// See [`Prepared::derived`].
    pub derived: S::Derived,
}

impl<S: RobotScenario> Prepared<S> {
    /// Assembles a prepared scenario from its derived parts, the controller, and the
    /// estimator of `feedback` built on the model from the scenario's settings `settings`
    /// (the one place an estimator is built from a scenario).
    pub fn assemble(
        scenario: S,
        feedback: FeedbackPath<S::Estimators>,
        settings: &S::Estimators,
        parts: Parts<S>,
        controller: Box<dyn ControllerPrototype<S::Robot>>,
    ) -> Result<Self, ScenarioError> {
        let sim = *scenario.simulation();
        let cx = EstimatorContext {
            model: &parts.model,
            settings,
            sensor: &sim.sensor,
            sample_rate: sim.sample_rate,
            ground_tolerance: sim.ground_tolerance,
        };
        let observer = feedback.build(&cx, &parts.x_hat0)?;
        let x_hat0 = if observer.is_some() {
            parts.x_hat0
        } else {
            parts.x0
        };
        Ok(Self {
            scenario,
            feedback,
            plant: parts.plant,
            model: parts.model,
            start: parts.start,
            x0: parts.x0,
            x_hat0,
            derived: parts.derived,
            controller,
            observer,
        })
    }

    /// A closed loop: the plant, a copy of the controller and of the estimator (in the state
    /// they were built in), the scenario's loop settings.
    pub fn closed_loop(&self) -> ClosedLoop<S::Robot> {
        ClosedLoop {
            robot: self.plant.clone(),
            controller: self.controller.clone_controller(),
            feedback: match &self.observer {
                None => Feedback::TrueState,
                Some(o) => Feedback::Observer(o.clone_observer()),
            },
            config: *self.scenario.simulation(),
        }
    }

    /// The controller (as built: no sample seen).
    pub fn controller(&self) -> &dyn Controller<S::Robot> {
        &*self.controller
    }

    /// The estimator (as built), if the run feeds one back.
    pub fn observer(&self) -> Option<&dyn crate::observer::StateObserver<S::Robot>> {
        self.observer
            .as_deref()
            .map(|o| o as &dyn crate::observer::StateObserver<S::Robot>)
    }

    /// Whether the run reads the joint velocities the sensor gives (measured or
    /// differentiated): only an estimator that uses them does.
    pub fn reads_velocities(&self) -> bool {
        self.observer().is_some_and(|o| o.uses_velocities())
    }

    /// The scenario table of the estimator's settings the run reads (`observer.smo`), if any.
    pub fn reads_section(&self) -> Option<&'static str> {
        self.feedback.observer().map(|e| e.section)
    }

    /// Walks `steps` steps from the scenario's initial state and estimate on a new loop.
    pub fn run(
        &self,
        steps: usize,
        hooks: &mut dyn SimHooks<<S::Robot as Robot>::State, <S::Robot as Robot>::Torque>,
    ) -> RunSummary<<S::Robot as Robot>::State> {
        self.closed_loop()
            .run_at(self.start, &self.x0, &self.x_hat0, steps, hooks)
    }
}

/// Why a scenario is refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    /// Model, gait or simulation settings.
    #[error("{0}")]
    Model(#[from] ModelError),
    /// Controller gains.
    #[error("{0}")]
    Control(#[from] ControlError),
    /// Observer gains.
    #[error("{0}")]
    Gain(#[from] GainError),
    /// A three-link scenario naming another robot.
    #[error("`robot = \"{0}\"`: a three-link scenario must have `robot = \"three-link\"`")]
    Robot(String),
    /// Compass-gait parameters.
    #[error("{0}")]
    Compass(#[from] crate::robots::compass_gait::CompassGaitError),
    /// RABBIT's virtual constraints.
    #[error("[gait] {0}")]
    Hzd(#[from] crate::robots::rabbit::hzd::HzdError),
    /// An analysis that starts on the controller's zero-dynamics manifold (eq. 30), with a
    /// controller that defines none.
    #[error(
        "the controller `{controller}` defines no zero dynamics: this analysis starts on its zero-dynamics manifold (eq. 30)"
    )]
    NoZeroDynamics {
        /// The controller's name.
        controller: &'static str,
    },
    /// An analysis centred on the scenario's cycle, whose walk settles on none.
    #[error(
        "the walk from the scenario's initial state settles on no period-one cycle in {steps} steps: this analysis is centred on the cycle"
    )]
    NoCycle {
        /// The steps walked.
        steps: usize,
    },
    /// A RABBIT scenario without `[gait]` asked to walk.
    #[error(
        "[gait] is missing: RABBIT's feedback holds a gait's virtual constraints (`biped gait --scenario rabbit` finds one)"
    )]
    NoRabbitGait,
    /// A scenario of one robot's type naming another robot.
    #[error("`robot = \"{found}\"`: a {expected} scenario must have `robot = \"{expected}\"`")]
    WrongRobot {
        /// The robot the scenario's type describes.
        expected: &'static str,
        /// The robot the file names.
        found: String,
    },
}
