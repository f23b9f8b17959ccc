//! The sensor benchmark on RABBIT (issue 16 item 4; issue 13's matrix reduced to RABBIT): every
//! RABBIT estimator × sensor grades × unmodelled joint friction × model error × seeds, walked
//! from the gait's fixed point with section IV.2.1's error on the estimate (0.105 rad on `ψ`,
//! 0.05 rad/s on `ψ̇`) under the contact guard, the controller of [`crate::control::rabbit`]
//! fed by the estimate. The seed draws the sensor's noise and the model error's signs: seed `k`
//! scales the plant's legs by `1 + s_l F` and its torso by `1 + s_t F` with `(s_l, s_t)` =
//! (+, +), (+, -), (-, +), (-, -) for `k mod 4` = 0..3 (masses, inertias, centres of mass;
//! lengths unchanged). Each run is judged against the same plant's true-state loop.

use crate::observer::registry::{EstimatorContext, EstimatorEntry};
use crate::robots::rabbit::estimators::{RABBIT_OBSERVERS, RabbitObserverSettings};
use crate::robots::rabbit::hzd::VirtualConstraints;
use crate::robots::rabbit::{Rabbit, RabbitModel, RabbitParams, RabbitState};
use crate::scenario::{RabbitScenario, ScenarioError};
use crate::simulate::{
    ClosedLoop, Feedback, Guard, Outcome, Recorder, SensorConfig, SimConfig, VelocitySource,
};
use rayon::prelude::*;
use serde::Serialize;

/// What the matrix runs.
#[derive(Clone, Debug, Serialize)]
pub struct RabbitMatrix {
    /// Sensor grades, by name.
    pub grades: Vec<(&'static str, SensorConfig)>,
    /// Coulomb friction on the four joints (N·m).
    pub frictions: Vec<f64>,
    /// Relative model error `F`.
    pub model_errors: Vec<f64>,
    /// Seeds per cell.
    pub seeds: u64,
    /// Steps per run.
    pub steps: usize,
    /// The estimate's error is measured from this step on (RMS of `e_ψ` at the impacts).
    pub settle_step: usize,
    /// `θ̇⁻` is compared with the true-state cycle from this step on.
    pub cycle_step: usize,
    /// Loop rate (Hz).
    pub sample_rate: f64,
}

/// Issue 13's sensor grades, with no tachometer on the encoders (velocities by Levant's
/// differentiator).
pub fn grades() -> Vec<(&'static str, SensorConfig)> {
    let enc = |c: u64, noise: f64| SensorConfig {
        encoder_counts: Some(c),
        noise_std: noise,
        velocities: VelocitySource::Differentiated,
        ..Default::default()
    };
    vec![
        ("ideal", SensorConfig::default()),
        ("16384 counts", enc(16384, 0.0)),
        ("4096 counts", enc(4096, 0.0)),
        ("1024 counts", enc(1024, 0.0)),
        ("4096 + 1e-5 rad", enc(4096, 1e-5)),
    ]
}

impl RabbitMatrix {
    /// The full matrix: 5 grades × {0, 0.5 N·m} × {0, 5 %} × 4 seeds, 60 steps at 1 kHz.
    pub fn full() -> Self {
        Self {
            grades: grades(),
            frictions: vec![0.0, 0.5],
            model_errors: vec![0.0, 0.05],
            seeds: 4,
            steps: 60,
            settle_step: 10,
            cycle_step: 30,
            sample_rate: 1000.0,
        }
    }

    /// One seed on the nominal plant, `steps` steps: the heat map of `reproduce`.
    pub fn nominal(steps: usize) -> Self {
        Self {
            frictions: vec![0.0],
            model_errors: vec![0.0],
            seeds: 1,
            steps,
            settle_step: 3.min(steps),
            cycle_step: (steps / 2).max(1),
            ..Self::full()
        }
    }

    /// Runs in all.
    pub fn runs(&self) -> usize {
        RABBIT_OBSERVERS.len()
            * self.grades.len()
            * self.frictions.len()
            * self.model_errors.len()
            * self.seeds as usize
    }
}

/// The plant of seed `seed` with relative model error `error` (see the module's doc).
pub fn plant(nominal: &RabbitParams, error: f64, seed: u64) -> Result<Rabbit, ScenarioError> {
    let (sl, st) = match seed % 4 {
        0 => (1.0, 1.0),
        1 => (1.0, -1.0),
        2 => (-1.0, 1.0),
        _ => (-1.0, -1.0),
    };
    let (fl, ft) = (1.0 + sl * error, 1.0 + st * error);
    let mut p = nominal.clone();
    // The scaling of a scenario's `[plant] model_error` (`Plant::params`), with this matrix's
    // own signs: the four seeds cover the four sign pairs.
    crate::scenario::ModelErrorParams::scale_model(&mut p, fl, ft);
    Ok(Rabbit::new(RabbitModel::new(p)?))
}

/// One run's result.
#[derive(Clone, Debug)]
pub struct RabbitRun {
    /// Walked every step.
    pub walked: bool,
    /// Steps completed.
    pub steps: usize,
    /// `ψ - ψ̂` before each impact from the settle step on (rad).
    pub e_psi: Vec<f64>,
    /// `θ̇⁻` of each step from the cycle step on (rad/s).
    pub rates: Vec<f64>,
    /// How it ended.
    pub outcome: String,
}

/// What one run needs besides its cell.
struct Setup {
    nominal: Rabbit,
    constraints: VirtualConstraints,
    x0: RabbitState,
    x_hat0: RabbitState,
}

#[allow(clippy::too_many_arguments)]
fn run_one(
    sc: &RabbitScenario,
    s: &Setup,
    m: &RabbitMatrix,
    estimator: Option<&EstimatorEntry<Rabbit, RabbitObserverSettings>>,
    sensor: SensorConfig,
    friction: f64,
    error: f64,
    seed: u64,
) -> Result<RabbitRun, ScenarioError> {
    let sensor = SensorConfig { seed, ..sensor };
    let plant = plant(s.nominal.model().params(), error, seed)?;
    let feedback = match estimator {
        None => Feedback::TrueState,
        Some(e) => {
            let cx = EstimatorContext {
                model: &s.nominal,
                settings: &sc.observer,
                sensor: &sensor,
                sample_rate: m.sample_rate,
                ground_tolerance: 1e-3,
            };
            Feedback::Observer((e.build)(&cx, &s.x_hat0)?)
        }
    };
    let controller = crate::control::rabbit::RabbitController::new(
        s.nominal.model().clone(),
        s.constraints.clone(),
        sc.controller,
    )?;
    let mut lp = ClosedLoop {
        robot: plant,
        controller: Box::new(controller),
        feedback,
        config: SimConfig {
            sample_rate: m.sample_rate,
            sensor,
            friction,
            guard: Guard::Contact,
            ..Default::default()
        },
    };
    let mut rec = Recorder::new(usize::MAX);
    let r = lp.run_from(&s.x0, &s.x_hat0, m.steps, &mut rec);
    Ok(RabbitRun {
        walked: r.outcome == Outcome::Walking && r.steps_completed == m.steps,
        steps: r.steps_completed,
        e_psi: rec
            .steps
            .iter()
            .filter(|s| s.index >= m.settle_step)
            // The true-state reference has no estimate: its error is nil by construction.
            .map(|s| s.psi_error_at_impact.unwrap_or(0.0))
            .collect(),
        rates: rec
            .steps
            .iter()
            .filter(|s| s.index >= m.cycle_step)
            .map(|s| s.thetadot1_minus)
            .collect(),
        outcome: r.outcome.describe(),
    })
}

/// One cell: an estimator on a sensor grade, a friction and a model error, over the seeds.
#[derive(Clone, Debug, Serialize)]
pub struct RabbitCell {
    /// The estimator's registry name.
    pub estimator: &'static str,
    /// The sensor grade's name.
    pub grade: &'static str,
    /// Joint friction (N·m).
    pub friction: f64,
    /// Relative model error.
    pub model_error: f64,
    /// Seeds that walked every step.
    pub walks: usize,
    /// Seeds run.
    pub seeds: u64,
    /// Median of the steps completed.
    pub median_steps: f64,
    /// RMS of `e_ψ` at the impacts from the settle step on, over the seeds that walked (rad).
    pub rms_psi_error: Option<f64>,
    /// Largest `|θ̇⁻ - θ̇⁻*|` from the cycle step on, over the seeds that walked, against the
    /// same plant's true-state loop (rad/s).
    pub max_cycle_offset: Option<f64>,
    /// The first seed that did not walk, and how it ended.
    pub first_failure: Option<String>,
}

/// Runs the matrix on the scenario's model, gait, controller and estimator gains (in parallel;
/// the cells come back in a fixed order: estimator, grade, friction, model error).
pub fn run_matrix(sc: &RabbitScenario, m: &RabbitMatrix) -> Result<Vec<RabbitCell>, ScenarioError> {
    let nominal = sc.robot_model()?;
    let constraints = sc
        .virtual_constraints()?
        .ok_or(ScenarioError::NoRabbitGait)?;
    let x0 = sc.fixed_point()?.ok_or(ScenarioError::NoRabbitGait)?;
    let setup = Setup {
        x_hat0: sc.initial_estimate(&x0),
        nominal,
        constraints,
        x0,
    };
    // The same plant's true-state cycle: the mean θ̇⁻ from the cycle step on.
    let plants: Vec<(f64, f64, u64)> = m
        .frictions
        .iter()
        .flat_map(|&f| m.model_errors.iter().map(move |&e| (f, e)))
        .flat_map(|(f, e)| (0..m.seeds).map(move |s| (f, e, s)))
        .collect();
    let cycles: Vec<f64> = plants
        .par_iter()
        .map(|&(f, e, s)| {
            let r = run_one(sc, &setup, m, None, SensorConfig::default(), f, e, s)?;
            Ok(r.rates.iter().sum::<f64>() / r.rates.len().max(1) as f64)
        })
        .collect::<Result<_, ScenarioError>>()?;
    let cycle = |f: f64, e: f64, s: u64| {
        plants
            .iter()
            .position(|p| p.0 == f && p.1 == e && p.2 == s)
            .map(|i| cycles[i])
            .unwrap_or(f64::NAN)
    };
    let mut cells = Vec::new();
    for e in RABBIT_OBSERVERS {
        for &(g, sensor) in &m.grades {
            for &f in &m.frictions {
                for &err in &m.model_errors {
                    cells.push((*e, g, sensor, f, err));
                }
            }
        }
    }
    cells
        .par_iter()
        .map(|&(e, g, sensor, friction, error)| {
            let runs: Vec<(RabbitRun, u64)> = (0..m.seeds)
                .map(|seed| {
                    run_one(sc, &setup, m, Some(e), sensor, friction, error, seed)
                        .map(|r| (r, seed))
                })
                .collect::<Result<_, _>>()?;
            let mut steps: Vec<usize> = runs.iter().map(|(r, _)| r.steps).collect();
            steps.sort_unstable();
            let n = steps.len();
            let median_steps = (steps[(n - 1) / 2] + steps[n / 2]) as f64 / 2.0;
            let walked: Vec<&(RabbitRun, u64)> = runs.iter().filter(|(r, _)| r.walked).collect();
            let e_psi: Vec<f64> = walked.iter().flat_map(|(r, _)| r.e_psi.clone()).collect();
            let rms_psi_error = (!e_psi.is_empty())
                .then(|| (e_psi.iter().map(|v| v * v).sum::<f64>() / e_psi.len() as f64).sqrt());
            let max_cycle_offset = (!walked.is_empty()).then(|| {
                walked
                    .iter()
                    .flat_map(|(r, s)| {
                        let c = cycle(friction, error, *s);
                        r.rates.iter().map(move |v| (v - c).abs())
                    })
                    .fold(0.0f64, f64::max)
            });
            Ok(RabbitCell {
                estimator: e.name,
                grade: g,
                friction,
                model_error: error,
                walks: walked.len(),
                seeds: m.seeds,
                median_steps,
                rms_psi_error,
                max_cycle_offset,
                first_failure: runs
                    .iter()
                    .find(|(r, _)| !r.walked)
                    .map(|(r, s)| format!("seed {s}: {}", r.outcome)),
            })
        })
        .collect()
}
