//! The sensor benchmark (issue 13, item 5): every registered estimator on the sensors of a
//! real robot, on a plant that may differ from its model, ranked by one fixed matrix.
//!
//! A *run* is one estimator walking `steps` steps from the paper's section IV.2.1 initial
//! state and estimate, on one sensor grade, one unmodelled hip friction, one model error and
//! one seed (the seed draws the sensor noise and the signs of the model error), under one
//! guard, with the contact switch read at the first sample after each impact. A *cell* is the
//! runs that differ only by the seed. The reference of a run is the true-state loop on the
//! same plant (same friction, model error, seed and guard): the gait the estimator would give
//! if it were exact.
//!
//! Everything here is deterministic: a run's result depends only on its index in the matrix,
//! not on the thread that ran it or the runs before it, so shards and resumed runs give the
//! bytes of a whole one.

use crate::observer::registry::EstimatorSettings;
use crate::robots::angle_diff;
use crate::robots::three_link::StateVector;
use crate::robots::three_link::estimators::{
    OBSERVERS, ObserverSettings, ThreeLinkEstimator as ObserverEntry,
};
use crate::scenario::{FeedbackKind, Scenario, ScenarioError};
use crate::simulate::{
    ContactSensing, Guard, Outcome, Sample, SensorConfig, SimHooks, StepRecord, VelocitySource,
};
use nalgebra::Vector2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The sensors of one robot: encoders (or none: ideal), angle noise, and where the joint
/// velocities come from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SensorGrade {
    /// Short name (a column of the tables).
    pub name: &'static str,
    /// Motor-side encoder counts per revolution (`None`: exact angles).
    pub encoder_counts: Option<u64>,
    /// Standard deviation of the angle noise (rad).
    pub noise_std: f64,
    /// Tachometers (exact velocities) or velocities differentiated from the angles.
    pub velocities: VelocitySource,
}

impl SensorGrade {
    /// The sensor configuration of this grade for `seed`, with the contact switch read at the
    /// first sample after an impact.
    pub fn sensor(&self, seed: u64) -> SensorConfig {
        SensorConfig {
            encoder_counts: self.encoder_counts,
            noise_std: self.noise_std,
            velocities: self.velocities,
            seed,
            contact: ContactSensing::Sampled,
            ..SensorConfig::default()
        }
    }
}

/// The grades: ideal (the paper's exact angles and velocities); motor encoders of
/// 16384, 4096 and 1024 counts per revolution with differentiated velocities; 4096 counts plus
/// 1e-5 rad of angle noise.
pub const GRADES: [SensorGrade; 5] = [
    SensorGrade {
        name: "ideal",
        encoder_counts: None,
        noise_std: 0.0,
        velocities: VelocitySource::Measured,
    },
    SensorGrade {
        name: "enc16384",
        encoder_counts: Some(16384),
        noise_std: 0.0,
        velocities: VelocitySource::Differentiated,
    },
    SensorGrade {
        name: "enc4096",
        encoder_counts: Some(4096),
        noise_std: 0.0,
        velocities: VelocitySource::Differentiated,
    },
    SensorGrade {
        name: "enc1024",
        encoder_counts: Some(1024),
        noise_std: 0.0,
        velocities: VelocitySource::Differentiated,
    },
    SensorGrade {
        name: "enc4096+noise",
        encoder_counts: Some(4096),
        noise_std: 1e-5,
        velocities: VelocitySource::Differentiated,
    },
];

/// The matrix: every combination of its axes, `seeds` seeds each.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Matrix {
    /// Estimators, by registry name.
    pub estimators: Vec<&'static str>,
    /// Sensor grades.
    pub grades: Vec<SensorGrade>,
    /// Unmodelled Coulomb friction in the hips (N·m).
    pub frictions: Vec<f64>,
    /// Relative model errors of the plant.
    pub model_errors: Vec<f64>,
    /// Guards (the matrix runs under the contact guard and reports the angle guard
    /// beside it).
    pub guards: Vec<Guard>,
    /// Seeds `0..seeds` of each cell.
    pub seeds: u64,
    /// Steps walked by each run.
    pub steps: usize,
    /// First step (from 1) of the error statistics.
    pub stats_from: usize,
    /// First step of the cycle statistic.
    pub cycle_from: usize,
}

/// θ̇1⁻ within this of the reference cycle over steps `cycle_from..=steps` is "on the cycle"
/// (rad/s): issue 13's first goal.
pub const ON_CYCLE: f64 = 1e-2;

impl Matrix {
    /// The matrix: every registered estimator × the five grades × friction {0, 0.5, 2}
    /// N·m × model error {0, 5 %} × guard {contact, angle} × 8 seeds, 60 steps, statistics over
    /// steps 10-60, the cycle over steps 30-60.
    pub fn full() -> Self {
        Self {
            estimators: OBSERVERS.iter().map(|e| e.name).collect(),
            grades: GRADES.to_vec(),
            frictions: vec![0.0, 0.5, 2.0],
            model_errors: vec![0.0, 0.05],
            guards: vec![Guard::Contact, Guard::Angle],
            seeds: 8,
            steps: 60,
            stats_from: 10,
            cycle_from: 30,
        }
    }

    /// A reduced matrix that runs in seconds: the ideal grade and the three encoders (no
    /// added noise), no friction or 0.5 N·m, no model error or 5 %, the contact guard, 2 seeds,
    /// 20 steps (statistics over steps 5-20, the cycle over 10-20).
    pub fn quick() -> Self {
        Self {
            grades: GRADES[..4].to_vec(),
            frictions: vec![0.0, 0.5],
            guards: vec![Guard::Contact],
            seeds: 2,
            steps: 20,
            stats_from: 5,
            cycle_from: 10,
            ..Self::full()
        }
    }

    /// The number of cells.
    pub fn cells(&self) -> usize {
        self.estimators.len()
            * self.grades.len()
            * self.frictions.len()
            * self.model_errors.len()
            * self.guards.len()
    }

    /// The number of runs.
    pub fn len(&self) -> usize {
        self.cells() * self.seeds as usize
    }

    /// Whether the matrix has no run.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The run at `index`: the seed varies fastest, then the guard, the model error, the
    /// friction, the grade, and the estimator slowest (so a cell's runs are adjacent).
    pub fn run(&self, index: usize) -> RunSpec {
        let mut i = index;
        let mut take = |n: usize| {
            let k = i % n;
            i /= n;
            k
        };
        let seed = take(self.seeds as usize) as u64;
        let guard = self.guards[take(self.guards.len())];
        let model_error = self.model_errors[take(self.model_errors.len())];
        let friction = self.frictions[take(self.frictions.len())];
        let grade = self.grades[take(self.grades.len())];
        let estimator = self.estimators[take(self.estimators.len())];
        RunSpec {
            estimator,
            grade,
            friction,
            model_error,
            guard,
            seed,
        }
    }
}

/// One run of the matrix.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RunSpec {
    /// Estimator (registry name).
    pub estimator: &'static str,
    /// Sensor grade.
    pub grade: SensorGrade,
    /// Unmodelled hip friction (N·m).
    pub friction: f64,
    /// Relative model error of the plant.
    pub model_error: f64,
    /// Guard.
    pub guard: Guard,
    /// Seed.
    pub seed: u64,
}

impl RunSpec {
    /// The scenario of this run: paper-smo's initial state and estimate (section IV.2.1), its
    /// model for the controller and the estimator, the plant, sensors and guard of the run.
    pub fn scenario(&self) -> Scenario {
        let mut sc = Scenario::paper_smo();
        sc.simulation.friction = self.friction;
        sc.simulation.guard = self.guard;
        sc.simulation.sensor = self.grade.sensor(self.seed);
        sc.plant.model_error = self.model_error;
        sc
    }

    /// The estimator's registry entry.
    pub fn entry(&self) -> Option<&'static ObserverEntry> {
        ObserverSettings::find(self.estimator)
    }
}

/// What one run gave.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// Outcome name (`walking`, `fell`, ...).
    pub outcome: String,
    /// Steps walked.
    pub steps: usize,
    /// RMS of `e_ψ` over the samples of steps `stats_from..` (rad); `None` if the run ended
    /// before them.
    pub rms_e_psi: Option<f64>,
    /// RMS of `e_ψ̇` over the same samples (rad/s).
    pub rms_e_dpsi: Option<f64>,
    /// Largest `|θ̇1⁻ - θ̇1⁻_ref|` over steps `cycle_from..=steps` against the reference walk's
    /// last step (rad/s); `None` if either walk ended before them.
    pub cycle_offset: Option<f64>,
    /// `θ̇1⁻` of the reference (true-state) walk on the same plant at its last step (rad/s);
    /// `None` if the reference itself fell.
    pub reference_thetadot1: Option<f64>,
}

/// Accumulates the error statistics and the step rates of a run.
struct Stats {
    from: usize,
    sum_psi: f64,
    sum_dpsi: f64,
    n: usize,
    rates: Vec<f64>,
}

impl SimHooks<StateVector, Vector2<f64>> for Stats {
    fn sample(&mut self, s: &Sample<StateVector, Vector2<f64>>) {
        if s.step >= self.from {
            let e = angle_diff(s.x[5], s.x_hat[5]);
            let ed = s.x[2] - s.x_hat[2];
            self.sum_psi += e * e;
            self.sum_dpsi += ed * ed;
            self.n += 1;
        }
    }
    fn step(&mut self, r: &StepRecord<StateVector>) {
        self.rates.push(r.thetadot1_minus);
    }
}

fn walk(
    sc: &Scenario,
    kind: FeedbackKind,
    steps: usize,
    from: usize,
) -> Result<(Outcome, Stats), ScenarioError> {
    let mut lp = sc.closed_loop(kind)?;
    let mut stats = Stats {
        from,
        sum_psi: 0.0,
        sum_dpsi: 0.0,
        n: 0,
        rates: Vec::with_capacity(steps),
    };
    let s = lp.run(&sc.initial_true().to_vector(), steps, &mut stats);
    Ok((s.outcome, stats))
}

/// The reference of a run: the true-state walk on the same plant, with the same guard and the
/// same contact switch (its `θ̇1⁻` at each step), or `None` if it did not walk the matrix's
/// steps.
pub fn reference(m: &Matrix, spec: &RunSpec) -> Result<Option<Vec<f64>>, ScenarioError> {
    // The run's own loop fed back the true state: the true state reads no encoder, but the
    // loop keeps the run's contact switch (its sample clock) and the seed (its model error).
    let sc = spec.scenario();
    let (_, st) = walk(&sc, FeedbackKind::TrueState, m.steps, usize::MAX)?;
    Ok((st.rates.len() == m.steps).then_some(st.rates))
}

/// Runs `spec` against its reference rates (from [`reference()`]).
pub fn run(
    m: &Matrix,
    spec: &RunSpec,
    reference: Option<&[f64]>,
) -> Result<RunResult, ScenarioError> {
    let entry = spec.entry().ok_or_else(|| {
        ScenarioError::Robot(format!("no registered estimator `{}`", spec.estimator))
    })?;
    let (outcome, st) = walk(
        &spec.scenario(),
        FeedbackKind::Observer(entry),
        m.steps,
        m.stats_from,
    )?;
    let rms = |sum: f64| (st.n > 0).then(|| (sum / st.n as f64).sqrt());
    let ref_last = reference.and_then(|r| r.last().copied());
    let cycle_offset = match ref_last {
        Some(r) if st.rates.len() == m.steps && m.cycle_from <= m.steps => Some(
            st.rates[m.cycle_from - 1..]
                .iter()
                .map(|x| (x - r).abs())
                .fold(0.0, f64::max),
        ),
        _ => None,
    };
    Ok(RunResult {
        outcome: outcome.name().to_string(),
        steps: st.rates.len(),
        rms_e_psi: rms(st.sum_psi),
        rms_e_dpsi: rms(st.sum_dpsi),
        cycle_offset,
        reference_thetadot1: ref_last,
    })
}

/// The plant of a run (what its reference depends on): friction, model error, guard, seed.
fn plant_key(s: &RunSpec) -> (u64, u64, &'static str, u64) {
    (
        s.friction.to_bits(),
        s.model_error.to_bits(),
        s.guard.name(),
        s.seed,
    )
}

/// Runs the matrix's runs `indices` in parallel, each against its reference (computed once per
/// plant, also in parallel), calling `done(index, result)` as each completes; the results come
/// in the order of `indices` and do not depend on the threads.
pub fn run_indices(
    m: &Matrix,
    indices: &[usize],
    done: &(dyn Fn(usize, &RunResult) + Sync),
) -> Result<Vec<(usize, RunResult)>, ScenarioError> {
    let mut plants = BTreeMap::new();
    for &i in indices {
        let s = m.run(i);
        plants.entry(plant_key(&s)).or_insert(i);
    }
    let refs: BTreeMap<_, Option<Vec<f64>>> = plants
        .into_par_iter()
        .map(|(k, i)| Ok((k, reference(m, &m.run(i))?)))
        .collect::<Result<_, ScenarioError>>()?;
    indices
        .par_iter()
        .map(|&i| {
            let s = m.run(i);
            let r = refs.get(&plant_key(&s)).and_then(|r| r.as_deref());
            let result = run(m, &s, r)?;
            done(i, &result);
            Ok((i, result))
        })
        .collect()
}

/// A cell's summary over its seeds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CellSummary {
    /// Estimator.
    pub estimator: &'static str,
    /// Sensor grade name.
    pub grade: &'static str,
    /// Unmodelled friction (N·m).
    pub friction: f64,
    /// Model error.
    pub model_error: f64,
    /// Guard name.
    pub guard: &'static str,
    /// Seeds run.
    pub seeds: usize,
    /// Runs that walked every step.
    pub walks: usize,
    /// Runs on the reference cycle to [`ON_CYCLE`] over the cycle steps.
    pub on_cycle: usize,
    /// Median of the steps walked.
    pub median_steps: f64,
    /// Median over the seeds of the RMS `e_ψ` (rad), over the runs that reached the statistics.
    pub rms_e_psi: Option<f64>,
    /// Median RMS `e_ψ̇` (rad/s).
    pub rms_e_dpsi: Option<f64>,
    /// Median cycle offset (rad/s), over the runs that walked every step.
    pub cycle_offset: Option<f64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Summarises each cell from the results of all runs, in run order.
pub fn summarise(m: &Matrix, results: &[RunResult]) -> Vec<CellSummary> {
    let k = m.seeds as usize;
    results
        .chunks(k)
        .enumerate()
        .map(|(c, runs)| {
            let spec = m.run(c * k);
            CellSummary {
                estimator: spec.estimator,
                grade: spec.grade.name,
                friction: spec.friction,
                model_error: spec.model_error,
                guard: spec.guard.name(),
                seeds: runs.len(),
                walks: runs.iter().filter(|r| r.steps == m.steps).count(),
                on_cycle: runs
                    .iter()
                    .filter(|r| r.cycle_offset.is_some_and(|o| o < ON_CYCLE))
                    .count(),
                median_steps: median(runs.iter().map(|r| r.steps as f64).collect()).unwrap_or(0.0),
                rms_e_psi: median(runs.iter().filter_map(|r| r.rms_e_psi).collect()),
                rms_e_dpsi: median(runs.iter().filter_map(|r| r.rms_e_dpsi).collect()),
                cycle_offset: median(runs.iter().filter_map(|r| r.cycle_offset).collect()),
            }
        })
        .collect()
}
