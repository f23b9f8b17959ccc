//! The computed results of `reproduce`: everything the figures, the claims and the report are
//! drawn from, computed once by [`compute`] with the independent pieces in parallel (rayon).
//! Nothing here is typed in: every number comes from a run of `biped-core`. The figures and the
//! report only read a [`Computed`]; neither computes anything of its own.

pub mod rabbit;

use crate::paper;
use anyhow::{Result, anyhow};
use biped_core::analysis::basin::{self, BasinPoint, GridShape};
use biped_core::analysis::poincare::{self, LambdaMap, ReturnMap};
use biped_core::analysis::{self, Determinants};
use biped_core::observer::Discretization;
use biped_core::prepared::RobotScenario;
use biped_core::robots::three_link::StateVector;
use biped_core::robots::three_link::analysis::PaperGrid;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Outcome, Recorder, RunSummary, Sample, SimHooks, StepRecord};
use indicatif::ProgressBar;
use nalgebra::Vector2;
use serde::Serialize;

/// How much to compute.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Settings {
    /// `--quick`: coarser grids.
    pub quick: bool,
    /// Steps of the recorded walks (Figs. 3-5, 11-15).
    pub walk_steps: usize,
    /// Steps of the long walks that look for the limit cycle.
    pub cycle_steps: usize,
    /// Steps walked on the true state before the nominal step (Figs. 2, 9).
    pub nominal_warmup: usize,
    /// Points of λ on the paper's range of `θ̂̇1(T_I⁰)`, [`paper::LAMBDA_ARGUMENT`] (Fig. 7).
    pub lambda_points: usize,
    /// The basin grid (Fig. 8).
    pub basin: PaperGrid,
    /// Sample rates of Fig. 16 (Hz).
    pub rates: [f64; 5],
    /// Keep one sample in this many in the recorded walks (10 = 1 ms at 10 kHz).
    pub record_every: usize,
}

impl Settings {
    /// The full or the quick settings.
    pub fn new(quick: bool) -> Self {
        let mut basin = if quick {
            PaperGrid::paper(2, 2, 4)
        } else {
            PaperGrid::paper(5, 5, 6)
        };
        basin.max_steps = 20;
        basin.tolerance = 1e-2;
        Self {
            quick,
            walk_steps: 12,
            cycle_steps: 60,
            nominal_warmup: 60,
            lambda_points: if quick { 21 } else { 51 },
            basin,
            rates: [1_000.0, 2_000.0, 5_000.0, 10_000.0, 20_000.0],
            record_every: 10,
        }
    }

    /// Number of units of work the progress bar counts.
    pub fn work_units(&self) -> u64 {
        (JOBS + self.basin.len()) as u64
    }
}

/// Number of independent jobs besides the basin's points.
const JOBS: usize = 16;

/// A recorded closed-loop run.
#[derive(Clone, Debug)]
pub struct Run {
    /// Scenario (with the settings of this run applied).
    pub scenario: Scenario,
    /// Feedback path.
    pub kind: FeedbackKind,
    /// How it ended.
    pub summary: RunSummary<StateVector>,
    /// Kept samples.
    pub samples: Vec<Sample<StateVector, Vector2<f64>>>,
    /// Every step.
    pub steps: Vec<StepRecord<StateVector>>,
}

impl Run {
    /// Whether the requested steps were walked.
    pub fn walked(&self) -> bool {
        self.summary.outcome == Outcome::Walking
    }

    /// Its feedback's [`label`].
    pub fn label(&self) -> &'static str {
        label(self.kind)
    }

    /// Its label and scenario, as figure titles name a walk: "observer 1 (paper-smo)".
    pub fn title(&self) -> String {
        format!("{} ({})", self.label(), self.scenario.name)
    }
}

/// How figures and reports name a feedback path: the observer's label from the registry
/// ("observer 1"), or "true-state feedback".
pub fn label(kind: FeedbackKind) -> &'static str {
    kind.observer()
        .map_or("true-state feedback", |entry| entry.label)
}

/// `label` starting a sentence ("Observer 1").
pub fn capitalized(label: &str) -> String {
    let mut chars = label.chars();
    chars
        .next()
        .map(|c| c.to_uppercase().chain(chars).collect())
        .unwrap_or_default()
}

/// The nominal step: true-state loop settled on its cycle.
#[derive(Clone, Debug)]
pub struct Nominal {
    /// Its record.
    pub record: StepRecord<StateVector>,
    /// The determinants along it, at the true state.
    pub dets: Vec<Determinants>,
}

/// One run of the sample-rate study (Fig. 16).
#[derive(Clone, Debug, Serialize)]
pub struct RatePoint {
    /// The observer (its registry name in JSON).
    pub observer: FeedbackKind,
    /// `explicit` or `implicit`.
    pub discretization: &'static str,
    /// Sample rate (Hz).
    pub rate: f64,
    /// Outcome name.
    pub outcome: &'static str,
    /// Steps completed (of 5).
    pub steps_completed: usize,
    /// `max |ψ - ψ̂|` over the samples of steps 3 to 5 (rad), `None` without such samples.
    pub residual_psi: Option<f64>,
    /// `max |ψ̇ - ψ̂̇|` over the same samples (rad/s).
    pub residual_dpsi: Option<f64>,
}

/// The basin of attraction.
#[derive(Clone, Debug)]
pub struct Basin {
    /// Grid.
    pub grid: PaperGrid,
    /// `θ̇1*` of the cycle.
    pub cycle: f64,
    /// Points in grid order.
    pub points: Vec<BasinPoint>,
    /// The scenario's own point: `(e_ψ, e_ψ̇, θ̂̇1(T_I⁰))`.
    pub star: (f64, f64, f64),
}

/// Everything computed by one `reproduce`.
#[derive(Debug)]
pub struct Computed {
    /// The settings used.
    pub settings: Settings,
    /// Section IV.2.1's scenario.
    pub smo: Scenario,
    /// Section IV.3.2's scenario.
    pub sbs: Scenario,
    /// Observer 1 from IV.2.1 (Figs. 3-6).
    pub walk_smo: Run,
    /// Observer 2 from IV.3.2 (Figs. 10-14, the animation).
    pub walk_sbs: Run,
    /// Observer 2 with the paper's Coulomb friction in the hips (Fig. 15).
    pub walk_sbs_friction: Run,
    /// Observer 1 with the same friction (reported, not in the paper).
    pub walk_smo_friction: Run,
    /// Long walks that look for the cycle: observer 1, observer 2, observer 2 with friction,
    /// true state (no samples).
    pub cycle_smo: Run,
    /// See `cycle_smo`.
    pub cycle_sbs: Run,
    /// See `cycle_smo`.
    pub cycle_sbs_friction: Run,
    /// See `cycle_smo`.
    pub cycle_true: Run,
    /// The nominal step.
    pub nominal: Nominal,
    /// Determinants along the estimate of the first step of `walk_sbs` (Fig. 10).
    pub estimate_dets: Vec<Determinants>,
    /// λ with no estimation error on ψ, ψ̇ (Fig. 7).
    pub lambda: LambdaMap,
    /// λ with the scenario's initial errors (Fig. 7, second series).
    pub lambda_errors: LambdaMap,
    /// The basin (Fig. 8).
    pub basin: Basin,
    /// Sample-rate study (Fig. 16).
    pub rates: Vec<RatePoint>,
    /// Return map, true-state feedback (fig17).
    pub return_true: ReturnMap,
    /// Return map, observer 1 (fig17).
    pub return_smo: ReturnMap,
    /// The sensor benchmark (fig18, fig19): the full matrix, or the quick one with `--quick`.
    pub benchmark: Benchmark,
}

/// The sensor benchmark's matrix and its cells.
#[derive(Debug)]
pub struct Benchmark {
    /// The matrix run.
    pub matrix: biped_core::analysis::benchmark::Matrix,
    /// Its cells, in the matrix's order.
    pub cells: Vec<biped_core::analysis::benchmark::CellSummary>,
}

fn compute_benchmark(quick: bool) -> Result<Benchmark> {
    use biped_core::analysis::benchmark::{Matrix, run_indices, summarise};
    let matrix = if quick {
        Matrix::quick()
    } else {
        Matrix::full()
    };
    let all: Vec<usize> = (0..matrix.len()).collect();
    let results: Vec<_> = run_indices(&matrix, &all, &|_, _| {})?
        .into_iter()
        .map(|(_, r)| r)
        .collect();
    let cells = summarise(&matrix, &results);
    Ok(Benchmark { matrix, cells })
}

fn run(sc: &Scenario, kind: FeedbackKind, steps: usize, every: usize) -> Result<Run> {
    let mut lp = sc
        .closed_loop(kind)
        .map_err(|e| anyhow!("scenario `{}`: {e}", sc.name))?;
    let mut rec = Recorder::new(every);
    let summary = lp.run(&sc.initial_true().to_vector(), steps, &mut rec);
    Ok(Run {
        scenario: sc.clone(),
        kind,
        summary,
        samples: rec.samples,
        steps: rec.steps,
    })
}

fn nominal(sc: &Scenario, warmup: usize) -> Result<Nominal> {
    let (summary, keep) = analysis::nominal_step(sc, warmup)?;
    let record = keep
        .record
        .clone()
        .filter(|_| analysis::walked(&summary))
        .ok_or_else(|| {
            anyhow!(
                "the true-state loop did not walk {warmup} steps: {:?}",
                summary.outcome
            )
        })?;
    let dets = analysis::determinants_along(sc, &keep.samples, false)?;
    Ok(Nominal { record, dets })
}

/// Keeps the largest estimation errors over a range of steps.
struct Residual {
    steps: std::ops::RangeInclusive<usize>,
    psi: Option<f64>,
    dpsi: Option<f64>,
}

impl SimHooks<StateVector, Vector2<f64>> for Residual {
    fn sample(&mut self, s: &Sample<StateVector, Vector2<f64>>) {
        if self.steps.contains(&s.step) {
            let ep = (s.x[5] - s.x_hat[5]).abs();
            let ed = (s.x[2] - s.x_hat[2]).abs();
            self.psi = Some(self.psi.map_or(ep, |m| m.max(ep)));
            self.dpsi = Some(self.dpsi.map_or(ed, |m| m.max(ed)));
        }
    }
}

fn rate_point(
    base: &Scenario,
    kind: FeedbackKind,
    disc: Discretization,
    rate: f64,
) -> Result<RatePoint> {
    let mut sc = base.clone();
    sc.simulation.sample_rate = rate;
    sc.observer.smo.discretization = disc;
    sc.observer.step_by_step.discretization = disc;
    let mut lp = sc.closed_loop(kind)?;
    let mut hooks = Residual {
        steps: 3..=5,
        psi: None,
        dpsi: None,
    };
    let s = lp.run(&sc.initial_true().to_vector(), 5, &mut hooks);
    Ok(RatePoint {
        observer: kind,
        discretization: match disc {
            Discretization::Explicit => "explicit",
            Discretization::Implicit => "implicit",
        },
        rate,
        outcome: s.outcome.name(),
        steps_completed: s.steps_completed,
        residual_psi: hooks.psi,
        residual_dpsi: hooks.dpsi,
    })
}

fn rate_study(smo: &Scenario, sbs: &Scenario, rates: &[f64]) -> Result<Vec<RatePoint>> {
    use rayon::prelude::*;
    let mut cases = Vec::new();
    // Each paper scenario with its own observer.
    for sc in [smo, sbs] {
        for disc in [Discretization::Explicit, Discretization::Implicit] {
            for &r in rates {
                cases.push((sc, sc.feedback, disc, r));
            }
        }
    }
    cases
        .par_iter()
        .map(|&(sc, kind, disc, r)| rate_point(sc, kind, disc, r))
        .collect()
}

fn compute_basin(sc: &Scenario, grid: &PaperGrid, bar: &ProgressBar) -> Result<Basin> {
    let p = sc.prepare(sc.feedback)?;
    let (cycle, points) = basin::basin(&p, grid, 0..grid.len(), &|| bar.inc(1))?;
    let (ep, ed) = poincare::scenario_errors(sc);
    let e = sc.initial.estimate;
    Ok(Basin {
        grid: *grid,
        cycle,
        points,
        star: (ep, ed, e[0] + e[2]),
    })
}

/// Runs one job and counts it on the progress bar.
fn job<T>(bar: &ProgressBar, slot: &mut Option<Result<T>>, f: impl FnOnce() -> Result<T>) {
    *slot = Some(f());
    bar.inc(1);
}

fn take<T>(slot: Option<Result<T>>, what: &str) -> Result<T> {
    slot.ok_or_else(|| anyhow!("{what}: not computed"))?
        .map_err(|e| e.context(what.to_string()))
}

/// Computes everything, independent pieces in parallel.
pub fn compute(settings: Settings, bar: &ProgressBar) -> Result<Computed> {
    let smo = Scenario::paper_smo();
    let sbs = Scenario::paper_step_by_step();
    let mut smo_friction = smo.clone();
    smo_friction.simulation.friction = paper::HIP_FRICTION;
    let mut sbs_friction = sbs.clone();
    sbs_friction.simulation.friction = paper::HIP_FRICTION;
    let st = settings;
    let (walk, every, long) = (st.walk_steps, st.record_every, st.cycle_steps);

    let mut basin = None;
    let mut lambda = None;
    let mut lambda_errors = None;
    let mut return_true = None;
    let mut return_smo = None;
    let mut rates = None;
    let mut walk_smo = None;
    let mut walk_sbs = None;
    let mut walk_sbs_friction = None;
    let mut walk_smo_friction = None;
    let mut cycle_smo = None;
    let mut cycle_sbs = None;
    let mut cycle_sbs_friction = None;
    let mut cycle_true = None;
    let mut nominal_step = None;
    let mut bench = None;
    rayon::scope(|s| {
        let (smo, sbs) = (&smo, &sbs);
        let (smo_f, sbs_f) = (&smo_friction, &sbs_friction);
        // The longest job first.
        s.spawn(|_| {
            job(bar, &mut basin, || compute_basin(smo, &st.basin, bar));
        });
        s.spawn(|_| {
            job(bar, &mut lambda, || {
                Ok(poincare::lambda_map(
                    smo,
                    smo.feedback,
                    paper::LAMBDA_ARGUMENT[0],
                    paper::LAMBDA_ARGUMENT[1],
                    st.lambda_points,
                    (0.0, 0.0),
                )?)
            })
        });
        s.spawn(|_| {
            job(bar, &mut lambda_errors, || {
                Ok(poincare::lambda_map(
                    smo,
                    smo.feedback,
                    paper::LAMBDA_ARGUMENT[0],
                    paper::LAMBDA_ARGUMENT[1],
                    st.lambda_points,
                    poincare::scenario_errors(smo),
                )?)
            })
        });
        s.spawn(|_| {
            job(bar, &mut return_smo, || {
                Ok(poincare::return_map(smo, smo.feedback)?)
            })
        });
        s.spawn(|_| {
            job(bar, &mut return_true, || {
                Ok(poincare::return_map(smo, FeedbackKind::TrueState)?)
            })
        });
        s.spawn(|_| job(bar, &mut rates, || rate_study(smo, sbs, &st.rates)));
        s.spawn(|_| job(bar, &mut walk_smo, || run(smo, smo.feedback, walk, every)));
        s.spawn(|_| job(bar, &mut walk_sbs, || run(sbs, sbs.feedback, walk, every)));
        s.spawn(|_| {
            job(bar, &mut walk_sbs_friction, || {
                run(sbs_f, sbs_f.feedback, walk, every)
            })
        });
        s.spawn(|_| {
            job(bar, &mut walk_smo_friction, || {
                run(smo_f, smo_f.feedback, walk, every)
            })
        });
        s.spawn(|_| job(bar, &mut cycle_smo, || run(smo, smo.feedback, long, 0)));
        s.spawn(|_| job(bar, &mut cycle_sbs, || run(sbs, sbs.feedback, long, 0)));
        s.spawn(|_| {
            job(bar, &mut cycle_sbs_friction, || {
                run(sbs_f, sbs_f.feedback, long, 0)
            })
        });
        s.spawn(|_| {
            job(bar, &mut cycle_true, || {
                run(smo, FeedbackKind::TrueState, long, 0)
            })
        });
        s.spawn(|_| job(bar, &mut nominal_step, || nominal(smo, st.nominal_warmup)));
        s.spawn(|_| job(bar, &mut bench, || compute_benchmark(st.quick)));
    });
    let walk_sbs = take(walk_sbs, "observer-2 walk")?;
    let first: Vec<Sample<StateVector, Vector2<f64>>> = walk_sbs
        .samples
        .iter()
        .filter(|s| s.step == 1)
        .copied()
        .collect();
    let estimate_dets = analysis::determinants_along(&sbs, &first, true)?;
    Ok(Computed {
        settings,
        walk_smo: take(walk_smo, "observer-1 walk")?,
        walk_sbs,
        walk_sbs_friction: take(walk_sbs_friction, "observer-2 walk with friction")?,
        walk_smo_friction: take(walk_smo_friction, "observer-1 walk with friction")?,
        cycle_smo: take(cycle_smo, "observer-1 long walk")?,
        cycle_sbs: take(cycle_sbs, "observer-2 long walk")?,
        cycle_sbs_friction: take(cycle_sbs_friction, "observer-2 long walk with friction")?,
        cycle_true: take(cycle_true, "true-state long walk")?,
        nominal: take(nominal_step, "nominal step")?,
        estimate_dets,
        lambda: take(lambda, "lambda map")?,
        lambda_errors: take(lambda_errors, "lambda map with the scenario's errors")?,
        basin: take(basin, "basin")?,
        rates: take(rates, "sample-rate study")?,
        return_true: take(return_true, "return map (true state)")?,
        return_smo: take(return_smo, "return map (observer 1)")?,
        benchmark: take(bench, "sensor benchmark")?,
        smo,
        sbs,
    })
}
