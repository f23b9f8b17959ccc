//! `biped benchmark`: every registered estimator on the sensors of a real robot, on a plant
//! that may differ from its model, in one fixed matrix (issue 13, item 5;
//! `biped_core::analysis::benchmark`). Parallel, checkpointed (`--resume`), shardable
//! (`--shard K/N`, joined by `biped merge`), deterministic: the bytes of `benchmark.json`,
//! `benchmark.csv` and `benchmark-runs.csv` do not depend on the threads, the shards or the
//! interruptions. The estimators' cost per sample is timed separately and written apart
//! (`benchmark-cost.json`): it is the only machine-dependent output.

use crate::checkpoint::{Checkpoint, Header};
use crate::cli::{BenchmarkArgs, MergeArgs};
use crate::fingerprint::{Provenance, RunRecord};
use crate::output::{fmt_num, write_atomic, write_json};
use anyhow::{Result, bail};
use biped_core::analysis::benchmark::{self, CellSummary, Matrix, RunResult};
use biped_core::robots::three_link::StateVector;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The checkpoint file in `--out`.
pub const CHECKPOINT: &str = "benchmark.partial.jsonl";

/// One run's result with its index in the matrix.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndexedRun {
    /// Index in the matrix ([`Matrix::run`]).
    pub index: usize,
    /// Its result.
    #[serde(flatten)]
    pub result: RunResult,
}

/// benchmark.json: what was run and what it gave.
#[derive(Debug, Serialize, Deserialize)]
pub struct BenchmarkOutput {
    /// `"full"` or `"quick"`.
    pub matrix: String,
    /// `[k, n]` of `--shard k/n`.
    pub shard: [usize; 2],
    /// The runs covered, `[start, end)`.
    pub range: [usize; 2],
    /// Runs in the whole matrix.
    pub total_runs: usize,
    /// The fingerprint of `run`.
    pub fingerprint: String,
    /// What determined the results (the matrix, the base scenario, the version).
    pub run: RunRecord,
    /// The cells' summaries (only when the whole matrix is here).
    #[serde(default, skip_serializing_if = "Vec::is_empty", skip_deserializing)]
    pub cells: Vec<CellSummary>,
    /// Every run of `range`, in index order.
    pub runs: Vec<IndexedRun>,
}

fn matrix_of(quick: bool) -> Matrix {
    if quick {
        Matrix::quick()
    } else {
        Matrix::full()
    }
}

fn provenance(m: &Matrix, name: &str) -> Result<Provenance> {
    let base = benchmark::Matrix::run(m, 0).scenario();
    Ok(Provenance::of(RunRecord::new(
        "benchmark",
        &format!("{name} matrix of every registered estimator"),
        m,
        &base,
    )?))
}

/// Computes the runs of `todo`, reporting each as it completes.
fn compute(
    m: &Matrix,
    todo: &[usize],
    on_run: &(dyn Fn(&IndexedRun) + Sync),
) -> Result<Vec<IndexedRun>> {
    let done = |index: usize, result: &RunResult| {
        on_run(&IndexedRun {
            index,
            result: result.clone(),
        })
    };
    Ok(benchmark::run_indices(m, todo, &done)
        .map_err(|e| crate::bad_input(format!("benchmark: {e}")))?
        .into_iter()
        .map(|(index, result)| IndexedRun { index, result })
        .collect())
}

fn opt(v: Option<f64>) -> String {
    v.map(fmt_num).unwrap_or_default()
}

const RUNS_HEADER: &str = "index,estimator,grade,friction_N_m,model_error,guard,seed,outcome,steps,rms_e_psi_rad,rms_e_dpsi_rad_per_s,cycle_offset_rad_per_s,reference_thetadot1_rad_per_s\n";

fn runs_csv(m: &Matrix, runs: &[IndexedRun]) -> Vec<u8> {
    let mut s = String::from(RUNS_HEADER);
    for r in runs {
        let spec = m.run(r.index);
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.index,
            spec.estimator,
            spec.grade.name,
            fmt_num(spec.friction),
            fmt_num(spec.model_error),
            spec.guard.name(),
            spec.seed,
            r.result.outcome,
            r.result.steps,
            opt(r.result.rms_e_psi),
            opt(r.result.rms_e_dpsi),
            opt(r.result.cycle_offset),
            opt(r.result.reference_thetadot1),
        ));
    }
    s.into_bytes()
}

const CELLS_HEADER: &str = "estimator,grade,friction_N_m,model_error,guard,seeds,walks,on_cycle,median_steps,rms_e_psi_rad,rms_e_dpsi_rad_per_s,cycle_offset_rad_per_s\n";

fn cells_csv(cells: &[CellSummary]) -> Vec<u8> {
    let mut s = String::from(CELLS_HEADER);
    for c in cells {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}\n",
            c.estimator,
            c.grade,
            fmt_num(c.friction),
            fmt_num(c.model_error),
            c.guard,
            c.seeds,
            c.walks,
            c.on_cycle,
            fmt_num(c.median_steps),
            opt(c.rms_e_psi),
            opt(c.rms_e_dpsi),
            opt(c.cycle_offset),
        ));
    }
    s.into_bytes()
}

fn write(dir: &Path, m: &Matrix, out: &BenchmarkOutput) -> Result<()> {
    write_atomic(&dir.join("benchmark-runs.csv"), &runs_csv(m, &out.runs))?;
    if !out.cells.is_empty() {
        write_atomic(&dir.join("benchmark.csv"), &cells_csv(&out.cells))?;
    }
    write_json(&dir.join("benchmark.json"), out)
}

/// The table of the cells, one line each.
fn print_cells(cells: &[CellSummary]) -> Result<()> {
    let e = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1e}"));
    crate::outln!(
        "{:<13} {:<14} {:>6} {:>6} {:<8} {:>6} {:>8} {:>7} {:>10} {:>11} {:>10}",
        "estimator",
        "grade",
        "Nm",
        "error",
        "guard",
        "walks",
        "on cycle",
        "steps",
        "rms e_psi",
        "rms e_dpsi",
        "offset"
    )?;
    for c in cells {
        crate::outln!(
            "{:<13} {:<14} {:>6} {:>6} {:<8} {:>3}/{:<2} {:>5}/{:<2} {:>7} {:>10} {:>11} {:>10}",
            c.estimator,
            c.grade,
            c.friction,
            c.model_error,
            c.guard,
            c.walks,
            c.seeds,
            c.on_cycle,
            c.seeds,
            c.median_steps,
            e(c.rms_e_psi),
            e(c.rms_e_dpsi),
            e(c.cycle_offset)
        )?;
    }
    crate::outln!(
        "walks: runs that walked every step; on cycle: theta_dot1- within {} rad/s of the true-state walk on the same plant over the cycle steps; medians over the seeds",
        benchmark::ON_CYCLE
    )?;
    Ok(())
}

/// The estimators' cost per sample on this machine: one ideal-sensor run of each, timed.
#[derive(Serialize)]
struct Cost {
    estimator: &'static str,
    samples: usize,
    us_per_sample: f64,
}

fn cost(m: &Matrix) -> Vec<Cost> {
    use biped_core::simulate::{Sample, SimHooks};
    struct Count(usize);
    impl SimHooks<StateVector, Vector2<f64>> for Count {
        fn sample(&mut self, _s: &Sample<StateVector, Vector2<f64>>) {
            self.0 += 1;
        }
    }
    m.estimators
        .iter()
        .filter_map(|&name| {
            let entry = <biped_core::scenario::ObserverSettings as biped_core::observer::registry::EstimatorSettings>::find(name)?;
            let mut sc = benchmark::Matrix::run(m, 0).scenario();
            sc.simulation.sensor = benchmark::GRADES[0].sensor(0);
            let mut lp = sc
                .closed_loop(biped_core::scenario::FeedbackKind::Observer(entry))
                .ok()?;
            let mut c = Count(0);
            let t0 = std::time::Instant::now();
            lp.run(&sc.initial_true().to_vector(), 5, &mut c);
            let wall = t0.elapsed().as_secs_f64();
            Some(Cost {
                estimator: name,
                samples: c.0,
                us_per_sample: wall / c.0.max(1) as f64 * 1e6,
            })
        })
        .collect()
}

/// `biped benchmark`: the sensor benchmark's matrix of the scenario's robot, its outputs.
pub fn run(a: &BenchmarkArgs) -> Result<()> {
    let mut scenario = a.scenario.clone();
    if let Some(r) = &a.robot {
        // The robot is the scenario's, as in every other command; `--robot` names the built-in
        // scenario of its robot.
        let name = match r.as_str() {
            "three-link" => "paper-smo",
            "rabbit" => "rabbit",
            r => {
                return Err(crate::bad_input(format!(
                    "--robot {r}: the benchmark has the robots three-link and rabbit (give the scenario instead: --scenario paper-smo or --scenario rabbit)"
                )));
            }
        };
        eprintln!(
            "note: --robot {r} is --scenario {name} (the benchmark's robot is its scenario's)"
        );
        scenario.scenario = Some(name.to_string());
    }
    if scenario.scenario.is_none() && scenario.config.is_none() && scenario.value.is_none() {
        scenario.scenario = Some("paper-smo".into());
    }
    match crate::config::load_any(&scenario)? {
        biped_core::scenario::AnyScenario::ThreeLink(sc) => {
            // The three-link matrix is defined on section IV.2.1's scenario (its gains, its
            // initial state, its cells' plants): another scenario would not be read.
            if *sc != biped_core::scenario::Scenario::paper_smo() {
                return Err(crate::bad_input(format!(
                    "scenario `{}`: the three-link benchmark's matrix is defined on paper-smo (section IV.2.1's gains and initial state); run it with --scenario paper-smo",
                    sc.name
                )));
            }
        }
        biped_core::scenario::AnyScenario::Rabbit(sc) => return rabbit_benchmark(&sc, a),
        biped_core::scenario::AnyScenario::CompassGait(sc) => {
            return Err(crate::bad_input(format!(
                "scenario `{}`: the compass gait is passive: it has no estimator to rank",
                sc.name
            )));
        }
    }
    let m = matrix_of(a.quick);
    let name = if a.quick { "quick" } else { "full" };
    let shard = match &a.shard {
        Some(s) => super::basin::parse_shard(s)?,
        None => (1, 1),
    };
    if a.resume && a.out.is_none() {
        return Err(crate::bad_input(
            "--resume: needs --out (the directory holding the checkpoint)",
        ));
    }
    let n = m.len();
    let range = n * (shard.0 - 1) / shard.1..n * shard.0 / shard.1;
    let prov = provenance(&m, name)?;
    let header = Header::new("benchmark", [shard.0, shard.1], range.clone(), &prov);
    let (checkpoint, done): (Option<Checkpoint>, BTreeMap<usize, IndexedRun>) = match &a.out {
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
            let (c, done) = Checkpoint::open(&dir.join(CHECKPOINT), &header, a.resume)?;
            (Some(c), done)
        }
        None => (None, BTreeMap::new()),
    };
    let todo: Vec<usize> = range.clone().filter(|i| !done.contains_key(i)).collect();
    let bar = crate::output::progress_bar(
        range.len() as u64,
        "benchmark {bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}",
    );
    bar.set_position(done.len() as u64);
    let on_run = |r: &IndexedRun| {
        if let Some(c) = &checkpoint {
            c.append(r.index, r);
        }
        bar.inc(1);
    };
    let computed = compute(&m, &todo, &on_run)?;
    bar.finish_and_clear();
    let mut all = done;
    for r in computed {
        all.insert(r.index, r);
    }
    let runs: Vec<IndexedRun> = all.into_values().collect();
    let whole = range == (0..n);
    let cells = if whole {
        let results: Vec<RunResult> = runs.iter().map(|r| r.result.clone()).collect();
        benchmark::summarise(&m, &results)
    } else {
        Vec::new()
    };
    let out = BenchmarkOutput {
        matrix: name.into(),
        shard: [shard.0, shard.1],
        range: [range.start, range.end],
        total_runs: n,
        fingerprint: prov.fingerprint,
        run: prov.run,
        cells,
        runs,
    };
    let costs = cost(&m);
    if let Some(dir) = &a.out {
        write(dir, &m, &out)?;
        write_json(&dir.join("benchmark-cost.json"), &costs)?;
        if let Some(c) = checkpoint {
            c.finish()?;
        }
    }
    if a.json {
        crate::outln!("{}", serde_json::to_string(&out)?)?;
        return Ok(());
    }
    crate::outln!(
        "benchmark ({name} matrix), shard {}/{}: runs [{}, {}) of {n}",
        shard.0,
        shard.1,
        range.start,
        range.end
    )?;
    if whole {
        print_cells(&out.cells)?;
    } else {
        crate::outln!("(a shard: join the shards with `biped merge` for the cells' table)")?;
    }
    for c in &costs {
        crate::outln!(
            "cost: {} {:.3} us per sample with the controller and the plant (one ideal run, this machine)",
            c.estimator,
            c.us_per_sample
        )?;
    }
    Ok(())
}

/// Whether `dir` holds a benchmark shard (for `biped merge`).
pub fn is_benchmark(dir: &Path) -> bool {
    dir.join("benchmark.json").exists() || dir.join(CHECKPOINT).exists()
}

/// `biped merge` of benchmark shards.
pub fn merge(a: &MergeArgs) -> Result<()> {
    let mut first: Option<(BenchmarkOutput, &Path)> = None;
    let mut all: BTreeMap<usize, IndexedRun> = BTreeMap::new();
    for d in &a.dirs {
        let path = d.join("benchmark.json");
        let s: BenchmarkOutput = super::read_shard(d, "benchmark.json", CHECKPOINT, "benchmark")?;
        if let Some((f, fdir)) = &first {
            crate::fingerprint::same_run(
                &crate::fingerprint::ShardId {
                    dir: fdir,
                    fingerprint: &f.fingerprint,
                    run: &f.run,
                    shard: f.shard,
                },
                &crate::fingerprint::ShardId {
                    dir: d,
                    fingerprint: &s.fingerprint,
                    run: &s.run,
                    shard: s.shard,
                },
            )?;
        }
        let [start, end] = s.range;
        if s.runs.len() != end - start || s.runs.iter().any(|r| !(start..end).contains(&r.index)) {
            return Err(crate::bad_input(format!(
                "{}: does not hold the runs [{start}, {end}) it says it covers",
                path.display()
            )));
        }
        for r in &s.runs {
            if all.insert(r.index, r.clone()).is_some() {
                return Err(crate::bad_input(format!(
                    "{}: run {} is in two shards (a shard given twice?)",
                    d.display(),
                    r.index
                )));
            }
        }
        first.get_or_insert((s, d.as_path()));
    }
    let Some((f, _)) = first else {
        bail!("no shard given")
    };
    let m = matrix_of(f.matrix == "quick");
    let n = m.len();
    if all.len() != n {
        return Err(crate::bad_input(format!(
            "the shards cover {} of the benchmark's {n} runs (missing shards)",
            all.len()
        )));
    }
    let runs: Vec<IndexedRun> = all.into_values().collect();
    let results: Vec<RunResult> = runs.iter().map(|r| r.result.clone()).collect();
    let out = BenchmarkOutput {
        matrix: f.matrix.clone(),
        shard: [1, 1],
        range: [0, n],
        total_runs: n,
        fingerprint: f.fingerprint.clone(),
        run: f.run.clone(),
        cells: benchmark::summarise(&m, &results),
        runs,
    };
    write(&a.out, &m, &out)?;
    crate::outln!("merged {} benchmark shards: {n} runs", a.dirs.len())?;
    print_cells(&out.cells)
}

/// `biped benchmark --scenario rabbit` (or a RABBIT scenario file): the sensor matrix of
/// [`biped_core::robots::rabbit::benchmark`] on that scenario (`--quick`: one seed on
/// the nominal plant, 20 steps), as a table, JSON, or `rabbit-benchmark.csv` and `.json` in
/// `--out`. Not sharded or checkpointed (minutes, not hours).
fn rabbit_benchmark(
    sc: &biped_core::scenario::RabbitScenario,
    a: &crate::cli::BenchmarkArgs,
) -> Result<()> {
    use biped_core::robots::rabbit::benchmark::{RabbitMatrix, run_matrix};
    if a.shard.is_some() || a.resume {
        return Err(crate::bad_input(
            "--shard, --resume: RABBIT's benchmark is not sharded or checkpointed (it takes minutes); drop them",
        ));
    }
    let m = if a.quick {
        RabbitMatrix::nominal(20)
    } else {
        RabbitMatrix::full()
    };
    let started = std::time::Instant::now();
    let cells = run_matrix(sc, &m).map_err(|e| anyhow::anyhow!("RABBIT's benchmark: {e}"))?;
    super::report_rate("benchmark", m.runs(), started.elapsed());
    let prov = crate::robots::rabbit::provenance(
        "benchmark",
        biped_core::scenario::RabbitFeedback::TrueState,
        &serde_json::json!({"robot": "rabbit", "quick": a.quick}),
        sc,
    )?;
    let out = serde_json::json!({
        "robot": "rabbit",
        "matrix": &m,
        "cells": &cells,
        "fingerprint": prov.fingerprint,
        "run": prov.run,
    });
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record([
            "estimator",
            "grade",
            "friction_N_m",
            "model_error",
            "walks",
            "seeds",
            "median_steps",
            "rms_psi_error_rad",
            "max_cycle_offset_rad_per_s",
            "outcome",
        ])?;
        for c in &cells {
            w.write_record([
                c.estimator.to_string(),
                c.grade.to_string(),
                fmt_num(c.friction),
                fmt_num(c.model_error),
                c.walks.to_string(),
                c.seeds.to_string(),
                fmt_num(c.median_steps),
                c.rms_psi_error.map(fmt_num).unwrap_or_default(),
                c.max_cycle_offset.map(fmt_num).unwrap_or_default(),
                c.first_failure.clone().unwrap_or_default(),
            ])?;
        }
        write_atomic(&dir.join("rabbit-benchmark.csv"), &w.into_inner()?)?;
        write_json(&dir.join("rabbit-benchmark.json"), &out)?;
    }
    if a.json {
        crate::outln!("{}", serde_json::to_string(&out)?)?;
        return Ok(());
    }
    crate::outln!(
        "RABBIT's estimators: {} runs ({} seeds, {} steps at {} Hz, contact guard, from IV.2.1's error)",
        m.runs(),
        m.seeds,
        m.steps,
        m.sample_rate
    )?;
    crate::outln!(
        "{:<13} {:<16} {:>8} {:>6} {:>6} {:>7} {:>10} {:>10}",
        "estimator",
        "sensor",
        "friction",
        "error",
        "walks",
        "median",
        "rms e_psi",
        "offset"
    )?;
    for c in &cells {
        let e = |v: Option<f64>| v.map(|v| format!("{v:.1e}")).unwrap_or_else(|| "-".into());
        crate::outln!(
            "{:<13} {:<16} {:>8} {:>5}% {:>4}/{} {:>7} {:>10} {:>10}",
            c.estimator,
            c.grade,
            c.friction,
            c.model_error * 100.0,
            c.walks,
            c.seeds,
            c.median_steps,
            e(c.rms_psi_error),
            e(c.max_cycle_offset)
        )?;
    }
    Ok(())
}
