//! `biped basin` and `biped merge`: the basin of attraction (Fig. 8 for the three-link biped),
//! for every robot through [`biped_core::analysis::basin::BasinScenario`], shardable across a
//! cluster's job array, checkpointed, resumed and merged back byte for byte.

use crate::checkpoint::{Checkpoint, Header};
use crate::cli::{BasinArgs, MergeArgs};
use crate::config;
use crate::fingerprint::{Provenance, RunRecord};
use crate::output::{check_csv_header, fmt_num, upgrade_csv_header, write_atomic, write_json};
use crate::robots::{CliRobot, Visitor};
use anyhow::{Context, Result, bail};
use biped_core::analysis::basin::{self, BasinPoint, BasinScenario, GridShape, WalkedPoint};
use biped_core::prepared::Prepared;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The checkpoint of a basin sweep in its `--out` directory.
pub const CHECKPOINT: &str = "basin.partial.jsonl";

/// basin.json: the grid, the shard and the counts.
#[derive(Serialize, Deserialize, PartialEq, Debug)]
pub struct BasinSummary<G> {
    /// Scenario name.
    pub scenario: String,
    /// The feedback path (an estimator's name, `true-state`, the passive robot's "none").
    pub observer: String,
    /// The grid (the robot's own axes and ranges).
    pub grid: G,
    /// `[k, n]`.
    pub shard: [usize; 2],
    /// Indices covered `[start, end)`.
    pub range: [usize; 2],
    /// The stance leg's rate before impact on the stable cycle (rad/s); `null` if the
    /// true-state walk settles on no period-one cycle (then no point converges).
    pub cycle_thetadot1: Option<f64>,
    /// Whether that cycle was found.
    #[serde(default)]
    pub cycle_found: bool,
    /// Points evaluated.
    pub points: usize,
    /// Points that reached the cycle.
    pub converged: usize,
    /// Their share.
    pub share: f64,
    /// The fingerprint of `run` (the same for every shard of one sweep).
    pub fingerprint: String,
    /// What determined the result: command, options, feedback, the scenario as run, version.
    pub run: RunRecord,
}

pub(crate) fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let err = || crate::bad_input(format!("--shard `{s}`: expected K/N with 1 <= K <= N"));
    let (k, n) = s.split_once('/').ok_or_else(err)?;
    let (k, n): (usize, usize) = (k.parse().map_err(|_| err())?, n.parse().map_err(|_| err())?);
    if k == 0 || n == 0 || k > n {
        return Err(err());
    }
    Ok((k, n))
}

/// basin.csv's header with the axes' columns `axes`.
fn header_of(axes: &[&str]) -> String {
    format!("index,{},converged,steps,outcome", axes.join(","))
}

/// basin.csv's header for robot `S`, each quantity with its unit (docs/conventions.md, "CSV
/// columns").
fn header<S: BasinScenario>() -> String {
    header_of(S::CSV_AXES)
}

/// The header an earlier version wrote for robot `S`, which `merge` and `--resume` still read
/// (the fingerprints say whether the points are of the same sweep); `None` if it wrote none
/// other.
fn legacy_header<S: BasinScenario>() -> Option<String> {
    S::LEGACY_CSV_AXES.map(header_of)
}

fn csv_bytes<S: BasinScenario>(points: &[BasinPoint]) -> Vec<u8> {
    let mut s = header::<S>();
    s.push('\n');
    for p in points {
        let mut row = vec![p.index.to_string()];
        row.extend(p.coordinates.iter().map(|&v| fmt_num(v)));
        row.extend([
            (p.converged as u8).to_string(),
            p.steps.map(|v| v.to_string()).unwrap_or_default(),
            p.outcome.clone(),
        ]);
        s.push_str(&row.join(","));
        s.push('\n');
    }
    s.into_bytes()
}

fn parse_csv<S: BasinScenario>(path: &Path) -> Result<Vec<BasinPoint>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let current = header::<S>();
    match legacy_header::<S>() {
        Some(legacy) => {
            check_csv_header(path, &text, &current, &legacy)?;
        }
        None => {
            let first = text.lines().next().unwrap_or("");
            if first != current {
                return Err(crate::bad_input(format!(
                    "{}: header `{first}`, expected `{current}`",
                    path.display()
                )));
            }
        }
    }
    let axes = S::CSV_AXES.len();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let bad = || crate::bad_input(format!("{}: malformed row `{l}`", path.display()));
            if f.len() != axes + 4 {
                return Err(bad());
            }
            let number = |s: &str| s.parse::<f64>().map_err(|_| bad());
            Ok(BasinPoint {
                index: f[0].parse().map_err(|_| bad())?,
                coordinates: f[1..=axes]
                    .iter()
                    .map(|s| number(s))
                    .collect::<Result<_>>()?,
                converged: f[axes + 1] == "1",
                steps: if f[axes + 2].is_empty() {
                    None
                } else {
                    Some(f[axes + 2].parse().map_err(|_| bad())?)
                },
                outcome: f[axes + 3].to_string(),
            })
        })
        .collect()
}

fn summary<G>(
    prov: &Provenance,
    scenario: &str,
    observer: &str,
    (grid, shard, range): (G, [usize; 2], [usize; 2]),
    cycle: f64,
    pts: &[BasinPoint],
) -> BasinSummary<G> {
    let converged = pts.iter().filter(|p| p.converged).count();
    BasinSummary {
        scenario: scenario.to_string(),
        observer: observer.to_string(),
        grid,
        shard,
        range,
        cycle_thetadot1: cycle.is_finite().then_some(cycle),
        cycle_found: cycle.is_finite(),
        points: pts.len(),
        converged,
        share: if pts.is_empty() {
            0.0
        } else {
            converged as f64 / pts.len() as f64
        },
        fingerprint: prov.fingerprint.clone(),
        run: prov.run.clone(),
    }
}

fn write<S: BasinScenario>(
    dir: &Path,
    s: &BasinSummary<S::Grid>,
    pts: &[BasinPoint],
) -> Result<()> {
    write_atomic(&dir.join("basin.csv"), &csv_bytes::<S>(pts))?;
    write_json(&dir.join("basin.json"), s)
}

/// The provenance of a basin sweep: the grid (with its steps and tolerance) is its only
/// analysis option; the shard is left out so the shards of one sweep share it.
fn provenance<S: CliRobot>(p: &Prepared<S>, grid: &S::Grid) -> Result<Provenance> {
    Ok(Provenance::of(RunRecord::new(
        "basin",
        S::feedback_label(p.feedback),
        grid,
        &p.scenario,
    )?))
}

/// Runs the indices `range` of a basin grid that `done` lacks, appending each point to
/// `checkpoint` as it completes, and returns the cycle's `θ̇1*` and every point of `range` in
/// index order.
fn sweep<S: CliRobot>(
    p: &Prepared<S>,
    grid: &S::Grid,
    range: std::ops::Range<usize>,
    mut done: BTreeMap<usize, WalkedPoint>,
    checkpoint: Option<&Checkpoint>,
    progress: Option<&crate::cli::Progress>,
) -> Result<(f64, Vec<BasinPoint>)> {
    let todo: Vec<usize> = range.clone().filter(|i| !done.contains_key(i)).collect();
    let bar = crate::output::progress_bar(
        range.len() as u64,
        "basin {bar:40} {pos}/{len} points, {elapsed} elapsed, ETA {eta}",
    );
    bar.set_position(done.len() as u64);
    let total = range.len();
    let done_count = std::sync::atomic::AtomicUsize::new(done.len());
    let on_point = |w: &WalkedPoint| {
        if let Some(c) = checkpoint {
            c.append(w.index, w);
        }
        bar.inc(1);
        if let Some(p) = progress {
            let n = done_count.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            (p.0)(n, total);
        }
    };
    // The cycle is only needed to judge the points: find it while they walk (it is not
    // checkpointed: one deterministic walk, found again on resume).
    let started = std::time::Instant::now();
    let (cycle, walked) = rayon::join(
        || p.scenario.basin_cycle(),
        || basin::walk_grid(p, grid, &todo, &on_point),
    );
    bar.finish_and_clear();
    super::report_rate("basin", todo.len(), started.elapsed());
    let bad = |e| crate::bad_input(format!("scenario `{}`: {e}", p.scenario.name()));
    let cycle = cycle.map_err(bad)?.unwrap_or(f64::NAN);
    for w in walked.map_err(bad)? {
        done.insert(w.index, w);
    }
    let pts = done
        .values()
        .map(|w| basin::judge(&p.scenario, grid, cycle, w))
        .collect();
    Ok((cycle, pts))
}

/// `--resume` in a directory without a checkpoint: `Some(summary)` if its `basin.json` is
/// already this sweep's complete result, `None` if there is nothing there (the sweep starts
/// from the beginning); a result of another sweep is refused, naming what differs.
fn already_complete<S: BasinScenario>(
    dir: &Path,
    started: &Header,
) -> Result<Option<BasinSummary<S::Grid>>> {
    let path = dir.join("basin.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let s: BasinSummary<serde_json::Value> = serde_json::from_str(&text)
        .map_err(|e| crate::bad_input(format!("{}: {e}", path.display())))?;
    if s.fingerprint != started.fingerprint {
        return Err(crate::bad_input(format!(
            "{}: --resume of a different sweep: {}",
            path.display(),
            s.run
                .describe_differences(&started.run, "the result there", "this run")
        )));
    }
    if s.shard != started.shard {
        return Err(crate::bad_input(format!(
            "{}: --resume of shard {}/{} with --shard {}/{}",
            path.display(),
            s.shard[0],
            s.shard[1],
            started.shard[0],
            started.shard[1]
        )));
    }
    let csv = dir.join("basin.csv");
    if !csv.exists() {
        return Ok(None);
    }
    // A result of an earlier version with the same fingerprint: the same points, named as
    // this version names them.
    if let Some(legacy) = legacy_header::<S>() {
        upgrade_csv_header(&csv, &header::<S>(), &legacy)?;
    }
    let s: BasinSummary<S::Grid> = serde_json::from_str(&text)
        .map_err(|e| crate::bad_input(format!("{}: {e}", path.display())))?;
    Ok(Some(s))
}

/// `biped basin`: the sweep of any robot's scenario, its outputs.
pub fn run(a: &BasinArgs) -> Result<()> {
    crate::robots::visit(config::load_any(&a.scenario)?, Sweep(a))
}

struct Sweep<'a>(&'a BasinArgs);

impl Visitor for Sweep<'_> {
    type Output = Result<()>;
    fn visit<S: CliRobot>(self, sc: S) -> Result<()> {
        run_on(&sc, self.0)
    }
}

fn run_on<S: CliRobot>(sc: &S, a: &BasinArgs) -> Result<()> {
    let p = crate::robots::prepare(sc, &a.run)?;
    let dims = super::parse_grid(
        a.grid.as_deref().unwrap_or(S::DEFAULT_GRID),
        S::GRID_AXES,
        S::DEFAULT_GRID,
    )?;
    let shard = match &a.shard {
        Some(s) => parse_shard(s)?,
        None => (1, 1),
    };
    if a.max_steps == 0 || a.max_steps > 10_000 {
        return Err(crate::bad_input(format!(
            "--max-steps {}: must be in [1, 10000]",
            a.max_steps
        )));
    }
    let grid = p
        .scenario
        .basin_grid(&dims, a.max_steps)
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", p.scenario.name())))?;
    let prov = provenance(&p, &grid)?;
    let range = grid.shard(shard.0, shard.1);
    let header = Header::new("basin", [shard.0, shard.1], range.clone(), &prov);
    let (checkpoint, done) = match &a.out {
        Some(dir) => {
            let path = dir.join(CHECKPOINT);
            if a.resume
                && !path.exists()
                && let Some(s) = already_complete::<S>(dir, &header)?
            {
                eprintln!(
                    "note: {}: the sweep is already complete; nothing to resume",
                    dir.display()
                );
                return report(a, &s);
            }
            let (c, done) = Checkpoint::open(&path, &header, a.resume)?;
            (Some(c), done)
        }
        None => (None, BTreeMap::new()),
    };
    let (cycle, pts) = sweep(
        &p,
        &grid,
        range.clone(),
        done,
        checkpoint.as_ref(),
        a.progress.as_ref(),
    )?;
    let s = summary(
        &prov,
        p.scenario.name(),
        S::feedback_label(p.feedback),
        (grid, [shard.0, shard.1], [range.start, range.end]),
        cycle,
        &pts,
    );
    if let (Some(dir), Some(c)) = (&a.out, checkpoint) {
        write::<S>(dir, &s, &pts)?;
        c.finish()?;
    }
    report(a, &s)
}

/// Prints a basin summary, as JSON or as a sentence.
fn report<G: Serialize>(a: &BasinArgs, s: &BasinSummary<G>) -> Result<()> {
    if a.json {
        crate::outln!("{}", serde_json::to_string(s)?)?;
    } else {
        let cycle = match s.cycle_thetadot1 {
            Some(c) => format!("cycle thetadot1- = {c:.6} rad/s"),
            None => "no period-one cycle: the true-state walk from the scenario's initial state does not settle, so no point can reach one".into(),
        };
        crate::outln!(
            "basin of {} ({} feedback), shard {}/{}: {} of {} points reach the cycle (share {:.3}); {cycle}",
            s.scenario,
            s.observer,
            s.shard[0],
            s.shard[1],
            s.converged,
            s.points,
            s.share,
        )?;
    }
    Ok(())
}

/// `biped merge` of basin shards, of any robot (the robot is the one the shards' scenario
/// names).
pub fn merge(a: &MergeArgs) -> Result<()> {
    let Some(first) = a.dirs.first() else {
        bail!("no shard given")
    };
    let s: BasinSummary<serde_json::Value> =
        super::read_shard(first, "basin.json", CHECKPOINT, "basin")?;
    let sc = config::load_json(
        &s.run.scenario,
        &format!("{}: the scenario", first.join("basin.json").display()),
    )?;
    crate::robots::visit(sc, Merge(a))
}

struct Merge<'a>(&'a MergeArgs);

impl Visitor for Merge<'_> {
    type Output = Result<()>;
    fn visit<S: CliRobot>(self, _: S) -> Result<()> {
        merge_as::<S>(self.0)
    }
}

fn merge_as<S: CliRobot>(a: &MergeArgs) -> Result<()> {
    let mut first: Option<(BasinSummary<S::Grid>, &Path)> = None;
    let mut all: Vec<BasinPoint> = Vec::new();
    for d in &a.dirs {
        let s: BasinSummary<S::Grid> = super::read_shard(d, "basin.json", CHECKPOINT, "basin")?;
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
        let pts = parse_csv::<S>(&d.join("basin.csv"))?;
        let [start, end] = s.range;
        if pts.len() != end - start || pts.iter().any(|p| !(start..end).contains(&p.index)) {
            return Err(crate::bad_input(format!(
                "{}: basin.csv does not hold the {} points [{start}, {end}) its basin.json covers",
                d.display(),
                end - start
            )));
        }
        all.extend(pts);
        first.get_or_insert((s, d.as_path()));
    }
    let Some((f, _)) = first else {
        bail!("no shard given")
    };
    all.sort_by_key(|p| p.index);
    let n = f.grid.len();
    if all.len() != n || all.iter().enumerate().any(|(i, p)| p.index != i) {
        return Err(crate::bad_input(format!(
            "the shards cover {} of the grid's {n} points (missing or duplicated shards)",
            all.len()
        )));
    }
    let prov = Provenance {
        fingerprint: f.fingerprint.clone(),
        run: f.run.clone(),
    };
    let s = summary(
        &prov,
        &f.scenario,
        &f.observer,
        (f.grid, [1, 1], [0, n]),
        f.cycle_thetadot1.unwrap_or(f64::NAN),
        &all,
    );
    write::<S>(&a.out, &s, &all)?;
    crate::outln!(
        "merged {} shards: {} of {} points reach the cycle (share {:.3})",
        a.dirs.len(),
        s.converged,
        s.points,
        s.share
    )?;
    Ok(())
}
