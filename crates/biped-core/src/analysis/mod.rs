//! Analyses built on the closed loop: the nominal step and the observability determinants along
//! it (Figs. 2, 9, 10), Poincaré maps, fixed points and basins of attraction (section IV.2.2).

pub mod basin;
pub mod benchmark;
pub mod poincare;

use crate::observer::observability::{self, ObservabilityMap};
use crate::observer::registry::FeedbackPath;
use crate::prepared::RobotScenario;
use crate::robots::Robot;
use crate::robots::three_link::StateVector;
use crate::scenario::{FeedbackKind, Scenario, ScenarioError};
use crate::simulate::{ClosedLoop, Outcome, RunSummary, Sample, SimHooks, StepRecord};
use nalgebra::Vector2;
use serde::Serialize;

/// Builds the closed loop an analysis runs (any robot, controller and observer, a user's own
/// included). Sweeps call it once per worker thread and reuse the loop through
/// [`ClosedLoop::run_from`]; every call must give the same loop.
pub type MakeLoop<'a, R> = dyn Fn() -> ClosedLoop<R> + Sync + 'a;

/// A [`MakeLoop`] for a scenario and feedback path: the scenario is prepared once
/// ([`RobotScenario::prepare`], which is where it can fail), and every loop is a copy of the
/// prepared one.
pub fn loop_maker<S: RobotScenario>(
    sc: &S,
    kind: FeedbackPath<S::Estimators>,
) -> Result<impl Fn() -> ClosedLoop<S::Robot> + Sync + use<S>, ScenarioError> {
    let prepared = sc.prepare(kind)?;
    Ok(move || prepared.closed_loop())
}

/// The stance leg's rate before impact on the period-one cycle the loop settles on when walked
/// `steps` steps from `x0_minus` (`None` if it does not settle to 1e-8 rad/s).
pub fn cycle_rate<R: Robot>(
    lp: &mut ClosedLoop<R>,
    x0_minus: &R::State,
    steps: usize,
) -> Option<f64> {
    let mut rec = crate::simulate::Recorder::<R::State, R::Torque>::new(0);
    lp.run(x0_minus, steps, &mut rec);
    crate::simulate::LimitCycle::detect(&rec.steps, 1e-8).map(|c| c.thetadot1_minus)
}

/// Keeps the samples of one chosen step only.
#[derive(Debug)]
pub struct StepSamples {
    /// The step to keep (from 1).
    pub step: usize,
    /// Its samples.
    pub samples: Vec<Sample<StateVector, Vector2<f64>>>,
    /// Its record, once the step ended.
    pub record: Option<StepRecord<StateVector>>,
}

impl SimHooks<StateVector, Vector2<f64>> for StepSamples {
    fn sample(&mut self, s: &Sample<StateVector, Vector2<f64>>) {
        if s.step == self.step {
            self.samples.push(*s);
        }
    }
    fn step(&mut self, r: &StepRecord<StateVector>) {
        if r.index == self.step {
            self.record = Some(r.clone());
        }
    }
}

/// The nominal step: the true-state closed loop walked `warmup` steps from the scenario's
/// initial state (enough to settle on the limit cycle), keeping the samples of the last one.
pub fn nominal_step(
    scenario: &Scenario,
    warmup: usize,
) -> Result<(RunSummary<StateVector>, StepSamples), ScenarioError> {
    let mut lp = scenario.closed_loop(FeedbackKind::TrueState)?;
    let mut keep = StepSamples {
        step: warmup,
        samples: Vec::new(),
        record: None,
    };
    let s = lp.run(&scenario.initial_true().to_vector(), warmup, &mut keep);
    Ok((s, keep))
}

/// Determinants of the three observability maps at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Determinants {
    /// Time since the step's start (s).
    pub t: f64,
    /// `det dΦ/dx` (observer 1, indices {2,2,1,1}).
    pub phi: f64,
    /// `det dΦ33/dx`.
    pub phi33: f64,
    /// `det dΦ42/dx`.
    pub phi42: f64,
}

/// The determinants along recorded samples, evaluated at the true state (`x_hat = false`) or
/// at the estimate.
pub fn determinants_along(
    scenario: &Scenario,
    samples: &[Sample<StateVector, Vector2<f64>>],
    at_estimate: bool,
) -> Result<Vec<Determinants>, ScenarioError> {
    let model = scenario.biped()?;
    let t0 = samples.first().map(|s| s.t).unwrap_or(0.0);
    Ok(samples
        .iter()
        .map(|s| {
            let x = if at_estimate { s.x_hat } else { s.x };
            let d = |m| observability::evaluate(&model, m, &x).det();
            Determinants {
                t: s.t - t0,
                phi: d(ObservabilityMap::Phi2211),
                phi33: d(ObservabilityMap::Phi33),
                phi42: d(ObservabilityMap::Phi42),
            }
        })
        .collect())
}

/// Times at which a sampled signal changes sign, by linear interpolation.
pub fn zero_crossings(t: &[f64], v: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 1..t.len().min(v.len()) {
        let (a, b) = (v[i - 1], v[i]);
        if a == 0.0 {
            out.push(t[i - 1]);
        } else if a * b < 0.0 {
            out.push(t[i - 1] + (t[i] - t[i - 1]) * a / (a - b));
        }
    }
    out
}

/// Whether a run walked (the outcome is [`Outcome::Walking`]).
pub fn walked(s: &RunSummary<StateVector>) -> bool {
    matches!(s.outcome, Outcome::Walking)
}
