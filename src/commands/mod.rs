//! One module per subcommand.

pub mod basin;
mod bench;
pub mod benchmark;
pub mod gait;
pub mod inspect;
pub mod observability;
pub mod poincare;
mod reproduce;
pub mod return_map;
mod simulate;

pub use simulate::check_args as check_simulate_args;

use crate::cli::{Cli, Command};
use anyhow::Result;
use std::path::Path;

/// The output directory a command writes to, if any.
fn out_dir(c: &Command) -> Option<&Path> {
    match c {
        Command::Simulate(a) => a.out.as_deref(),
        Command::Observability(a) => a.out.as_deref(),
        Command::Poincare(a) => a.out.as_deref(),
        Command::Basin(a) => a.out.as_deref(),
        Command::Merge(a) => Some(&a.out),
        Command::Reproduce(a) => Some(&a.out),
        Command::Benchmark(a) => a.out.as_deref(),
        Command::Inspect(_)
        | Command::ReturnMap(_)
        | Command::Bench(_)
        | Command::Scenario(_)
        | Command::Gait(_) => None,
    }
}

/// Refuses an output directory that cannot be one before anything runs, so a long sweep does
/// not end in "File exists" with its work lost: `--out` naming an existing file, or a path
/// under a file.
fn check_out_dir(dir: &Path) -> Result<()> {
    let not_dir = |p: &Path| {
        crate::bad_input(format!(
            "--out {}: {} exists and is not a directory",
            dir.display(),
            p.display()
        ))
    };
    // The first existing ancestor must be a directory (`out/file.txt/sub` fails on the file).
    for p in dir.ancestors().filter(|p| !p.as_os_str().is_empty()) {
        match std::fs::metadata(p) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) => return Err(not_dir(p)),
            Err(_) => continue,
        }
    }
    Ok(())
}

/// Most points a sweep's grid may have: beyond this a run takes days on a workstation and
/// its result no longer fits comfortably in memory.
pub const MAX_GRID_POINTS: usize = 10_000_000;

/// Prints how fast a sweep went to stderr (`<what>: N points in T s, R points/s on K
/// threads`): a measurement of this machine, so never part of the sweep's output files or its
/// stdout, which stay the same bytes on any machine and thread count.
pub(crate) fn report_rate(what: &str, points: usize, elapsed: std::time::Duration) {
    if points == 0 {
        return;
    }
    let s = elapsed.as_secs_f64();
    eprintln!(
        "{what}: {points} points in {s:.2} s, {:.1} points/s on {} threads",
        points as f64 / s.max(1e-9),
        rayon::current_num_threads()
    );
}

/// Parses `--grid` as `N1xN2x..` with one size per axis of `axes` (e.g. `["NPSI", "NDPSI",
/// "NTHETA"]`), each >= 1, their product at most [`MAX_GRID_POINTS`], computed without
/// overflow (a product that wraps around would otherwise pass as a small grid).
pub fn parse_grid(s: &str, axes: &[&str], example: &str) -> Result<Vec<usize>> {
    let shape = axes.join("x");
    let parts: Vec<&str> = s.split('x').collect();
    let sizes: Option<Vec<usize>> = (parts.len() == axes.len())
        .then(|| parts.iter().map(|p| p.parse::<usize>().ok()).collect())
        .flatten();
    let Some(n) = sizes.filter(|n| !n.contains(&0)) else {
        return Err(crate::bad_input(format!(
            "--grid `{s}`: expected a {}-axis grid {shape}, e.g. {example}, each >= 1",
            axes.len()
        )));
    };
    match n.iter().try_fold(1usize, |acc, &k| acc.checked_mul(k)) {
        Some(total) if total <= MAX_GRID_POINTS => Ok(n),
        total => Err(crate::bad_input(format!(
            "--grid `{s}`: {} points, at most {MAX_GRID_POINTS}",
            total.map_or_else(|| "more than 2^64".to_string(), |t| t.to_string())
        ))),
    }
}

/// Reads the JSON `name` of the shard in `dir` for `merge`. A shard that holds only its
/// checkpoint `partial` (it was interrupted) is told how to finish: `biped COMMAND ... --resume`.
pub(crate) fn read_shard<T: serde::de::DeserializeOwned>(
    dir: &Path,
    name: &str,
    partial: &str,
    command: &str,
) -> Result<T> {
    let path = dir.join(name);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        match crate::checkpoint::count_points(&dir.join(partial)) {
            Some(n) => crate::bad_input(format!(
                "{}: an unfinished shard ({n} points in its checkpoint {partial}, no {name}): finish it with `biped {command} ... --resume --out {}`",
                dir.display(),
                dir.display()
            )),
            None => crate::bad_input(format!("{}: cannot read {name}: {e}", dir.display())),
        }
    })?;
    serde_json::from_str(&text).map_err(|e| crate::bad_input(format!("{}: {e}", path.display())))
}

/// Dispatches a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    if let Some(dir) = out_dir(&cli.command) {
        check_out_dir(dir)?;
    }
    match cli.command {
        Command::Simulate(a) => simulate::run(&a),
        Command::Inspect(a) => inspect::run(&a),
        Command::Gait(a) => gait::run(&a),
        Command::Observability(a) => observability::run(&a),
        Command::Poincare(a) => poincare::run(&a),
        Command::ReturnMap(a) => return_map::run(&a),
        Command::Basin(a) => basin::run(&a),
        Command::Merge(a) => {
            if a.dirs.first().is_some_and(|d| benchmark::is_benchmark(d)) {
                benchmark::merge(&a)
            } else {
                basin::merge(&a)
            }
        }
        Command::Benchmark(a) => benchmark::run(&a),
        Command::Bench(a) => bench::run(&a),
        Command::Reproduce(a) => reproduce::run(&a),
        Command::Scenario(a) => {
            if a.name == "compass-gait" {
                let sc = biped_core::scenario::CompassGaitScenario::drake();
                crate::out!("{}", toml::to_string(&sc)?)?;
                return Ok(());
            }
            if a.name == "rabbit" {
                let sc = biped_core::scenario::RabbitScenario::rabbit();
                crate::out!("{}", toml::to_string(&sc)?)?;
                return Ok(());
            }
            let sc = biped_core::scenario::Scenario::builtin(&a.name).ok_or_else(|| {
                crate::bad_input(format!(
                    "unknown scenario `{}` (built-in: {})",
                    a.name,
                    crate::config::builtin_names().join(", ")
                ))
            })?;
            crate::out!("{}", toml::to_string(&sc)?)?;
            Ok(())
        }
    }
}
