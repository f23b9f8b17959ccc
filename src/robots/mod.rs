//! What the command line knows of each robot, behind one trait ([`CliRobot`]): how the loop
//! options apply to its scenario, how its outputs name the feedback, and the few words and
//! numbers its outputs differ by. The commands are generic over it; [`visit`] is the one
//! place that tells the robots apart.

pub mod compass_gait;
pub mod rabbit;
mod three_link;

use crate::cli::{LoopArgs, SimulateArgs};
use crate::commands::inspect::InspectReport;
use crate::record::Steps;
use anyhow::Result;
use biped_core::analysis::basin::BasinScenario;
use biped_core::analysis::poincare::LambdaScenario;
use biped_core::observer::registry::FeedbackPath;
use biped_core::prepared::{Prepared, RobotScenario};
use biped_core::robots::Robot;
use biped_core::scenario::AnyScenario;
use biped_core::simulate::{RunSummary, Sample};

/// The state of robot `S`.
pub type StateOf<S> = <<S as RobotScenario>::Robot as Robot>::State;
/// The torques (and measured joints) of robot `S`.
pub type TorqueOf<S> = <<S as RobotScenario>::Robot as Robot>::Torque;

/// λ of a gait's hybrid zero dynamics: what the closed loop's λ is compared with.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct ZeroDynamicsLambda {
    /// The fixed point `θ̇⁻*` (rad/s).
    pub fixed_point: f64,
    /// The slope `δ²` at it.
    pub slope: f64,
}

/// A robot as the command line runs it.
pub trait CliRobot: BasinScenario + LambdaScenario {
    /// Steps walked on the true state from the scenario's initial state before a return map
    /// starts from the last pre-impact state.
    const RETURN_MAP_WARMUP: usize = biped_core::analysis::poincare::RETURN_MAP_WARMUP;

    /// The scenario as run with the loop options `a` applied, and the feedback path they
    /// select; an option the robot's run does not read is refused by name (bad input).
    fn apply(&self, a: &LoopArgs) -> Result<(Self, FeedbackPath<Self::Estimators>)>;

    /// The feedback path as outputs name it.
    fn feedback_label(feedback: FeedbackPath<Self::Estimators>) -> &'static str {
        feedback.name()
    }

    /// λ of the gait's own zero dynamics, which `poincare` reports beside the closed loop's
    /// (RABBIT's hybrid zero dynamics); `None` where the robot has no such reference.
    fn zero_dynamics_lambda(_p: &Prepared<Self>) -> Option<ZeroDynamicsLambda> {
        None
    }

    /// `inspect`: the model's report at the configuration `q` and rates `qdot` (as `--q` and
    /// `--qdot` give them, the robot's own coordinates), and the report's title.
    fn inspect(&self, q: &str, qdot: &str) -> Result<(InspectReport, &'static str)>;

    /// The line `return-map` prints before the map, if any.
    fn return_map_heading(_feedback: FeedbackPath<Self::Estimators>) -> Option<String> {
        None
    }

    /// The columns of `simulate --out`'s `trajectory.csv`, each with its unit.
    fn trajectory_header(p: &Prepared<Self>) -> Vec<String>;

    /// One row of `trajectory.csv` (`robot` is the model, for the pose and the energy).
    fn trajectory_row(robot: &Self::Robot, s: &Sample<StateOf<Self>, TorqueOf<Self>>) -> Vec<f64>;

    /// The output of a finished `simulate` run: `summary.json` in `--out`, and the JSON
    /// document or the text on stdout.
    fn simulate_output(
        p: &Prepared<Self>,
        summary: &RunSummary<StateOf<Self>>,
        steps: &Steps<StateOf<Self>>,
        a: &SimulateArgs,
    ) -> Result<()>;
}

/// The scenario as run with the loop options `a` applied, prepared for its feedback path
/// ([`RobotScenario::prepare`]); a loop option that the prepared run does not read is refused by
/// name ([`crate::config::refuse_unread`]). Every refusal is a bad input.
pub fn prepare<S: CliRobot>(sc: &S, a: &LoopArgs) -> Result<Prepared<S>> {
    let (sc, feedback) = sc.apply(a)?;
    let p = sc
        .prepare(feedback)
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name())))?;
    crate::config::refuse_unread(a, &p)?;
    crate::config::refuse_unread_keys(&p)?;
    Ok(p)
}

/// A command generic over the robot: [`visit`] calls it with the scenario's own type.
pub trait Visitor {
    /// What the command returns.
    type Output;
    /// Runs on a scenario of robot `S`.
    fn visit<S: CliRobot>(self, sc: S) -> Self::Output;
}

/// Calls `v` with the scenario as its robot's own type: the one `match` over robots.
pub fn visit<V: Visitor>(sc: AnyScenario, v: V) -> V::Output {
    match sc {
        AnyScenario::ThreeLink(sc) => v.visit(*sc),
        AnyScenario::CompassGait(sc) => v.visit(*sc),
        AnyScenario::Rabbit(sc) => v.visit(*sc),
    }
}
