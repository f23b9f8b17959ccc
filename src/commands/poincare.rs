//! `biped poincare` (section IV.2.2): λ of any robot whose controller has zero dynamics, the
//! estimate started on them and the real state off it by the orientation errors
//! ([`LambdaScenario`]); checkpointed and resumed as the basin is.

use crate::checkpoint::{Checkpoint, Header};
use crate::cli::PoincareArgs;
use crate::config;
use crate::fingerprint::{Provenance, RunRecord};
use crate::output::{upgrade_csv_header, write_csv, write_json};
use crate::robots::{CliRobot, Visitor, ZeroDynamicsLambda};
use anyhow::Result;
use biped_core::analysis::poincare::{self, LambdaMap, LambdaPoint, LambdaScenario};
use biped_core::prepared::Prepared;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The checkpoint of a λ sweep in its `--out` directory.
pub const CHECKPOINT: &str = "lambda.partial.jsonl";

fn finite(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(crate::bad_input(format!("--{name} {v}: must be finite")))
    }
}

/// The λ grid and errors of a `poincare` run, after defaults: its analysis options.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct LambdaOptions {
    /// Lowest `θ̂̇1(T_I⁰)` (rad/s).
    pub from: f64,
    /// Highest `θ̂̇1(T_I⁰)` (rad/s).
    pub to: f64,
    /// Grid points.
    pub points: usize,
    /// Error on `ψ` of the real state at `T_I⁰` (rad).
    pub psi_error: f64,
    /// Error on `ψ̇` (rad/s).
    pub dpsi_error: f64,
}

/// Checks the λ options and fills in the scenario's errors.
pub fn options<S: LambdaScenario>(sc: &S, a: &PoincareArgs) -> Result<LambdaOptions> {
    let (from, to) = (finite("from", a.from)?, finite("to", a.to)?);
    if from >= to {
        return Err(crate::bad_input(format!(
            "--from {from} must be below --to {to}"
        )));
    }
    if from >= 0.0 || to >= 0.0 {
        return Err(crate::bad_input(format!(
            "--from {from} --to {to}: the stance leg turns backwards (θ̇1 < 0) when walking forwards; both must be negative"
        )));
    }
    if a.points < 2 || a.points > 100_000 {
        return Err(crate::bad_input(format!(
            "--points {}: must be in [2, 100000]",
            a.points
        )));
    }
    let (ep, ed) = sc.default_orientation_errors();
    Ok(LambdaOptions {
        from,
        to,
        points: a.points,
        psi_error: finite("psi-error", a.psi_error.unwrap_or(ep))?,
        dpsi_error: finite("dpsi-error", a.dpsi_error.unwrap_or(ed))?,
    })
}

/// poincare.json (and `poincare --json`): the λ map with what determined it.
#[derive(Debug, Serialize, Deserialize)]
pub struct PoincareOutput {
    /// The scenario's name.
    #[serde(default)]
    pub scenario: String,
    /// The feedback path the map was computed with.
    #[serde(default)]
    pub feedback: String,
    /// The map.
    #[serde(flatten)]
    pub map: LambdaMap,
    /// λ of the gait's own zero dynamics, where the robot has one to compare with
    /// ([`CliRobot::zero_dynamics_lambda`]: RABBIT's hybrid zero dynamics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_dynamics: Option<ZeroDynamicsLambda>,
    /// `|fixed point - zero dynamics' fixed point|` (rad/s), if both were found.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed_point_difference: Option<f64>,
    /// `|slope - δ²|`, if both were found.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slope_difference: Option<f64>,
    /// The fingerprint of `run`.
    pub fingerprint: String,
    /// What determined the map: command, options, feedback, the scenario as run, version.
    pub run: RunRecord,
}

/// Whether a point survives its checkpoint row exactly: JSON has no NaN or infinity, so a
/// point with one is not saved (it is computed again on resume) rather than read back changed.
fn round_trips(p: &LambdaPoint) -> bool {
    [p.thetadot1, p.lambda]
        .iter()
        .all(|v| v.is_none_or(f64::is_finite))
        && p.thetadot1_initial.is_finite()
}

/// λ on the grid points that `done` lacks, appended to `checkpoint` as they complete, then the
/// map of all of them.
fn sweep<S: CliRobot>(
    p: &Prepared<S>,
    o: &LambdaOptions,
    mut done: BTreeMap<usize, LambdaPoint>,
    checkpoint: Option<&Checkpoint>,
) -> Result<LambdaMap> {
    let todo: Vec<usize> = (0..o.points).filter(|i| !done.contains_key(i)).collect();
    let errors = (o.psi_error, o.dpsi_error);
    let offset = S::orientation_offset(errors);
    let on_point = |i: usize, p: &LambdaPoint| {
        if let Some(c) = checkpoint
            && round_trips(p)
        {
            c.append(i, p);
        }
    };
    let make = || p.closed_loop();
    let started = std::time::Instant::now();
    let new =
        poincare::lambda_points_with(&make, (o.from, o.to, o.points), &offset, &todo, &on_point);
    super::report_rate("poincare", todo.len(), started.elapsed());
    done.extend(todo.into_iter().zip(new));
    let pts = done.into_values().collect();
    Ok(poincare::lambda_map_of_points_with(
        &make,
        pts,
        &offset,
        [errors.0, errors.1],
    ))
}

/// `--resume` in a directory without a checkpoint: its result if `poincare.json` is already
/// this sweep's, `None` if there is none; another sweep's is refused, naming what differs.
fn already_complete(dir: &Path, header: &Header) -> Result<Option<PoincareOutput>> {
    let path = dir.join("poincare.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let out: PoincareOutput = serde_json::from_str(&text)
        .map_err(|e| crate::bad_input(format!("{}: {e}", path.display())))?;
    if out.fingerprint != header.fingerprint {
        return Err(crate::bad_input(format!(
            "{}: --resume of a different sweep: {}",
            path.display(),
            out.run
                .describe_differences(&header.run, "the result there", "this run")
        )));
    }
    let csv = dir.join("lambda.csv");
    if !csv.exists() {
        return Ok(None);
    }
    // A result of an earlier version with the same fingerprint: the same points, named as
    // this version names them.
    upgrade_csv_header(&csv, &crate::output::LAMBDA_HEADER.join(","), LEGACY_HEADER)?;
    Ok(Some(out))
}

/// The header of the same columns before they named their units, still read by `--resume`.
const LEGACY_HEADER: &str = "thetadot1_initial,thetadot1,lambda";

/// `biped poincare`.
pub fn run(a: &PoincareArgs) -> Result<()> {
    crate::robots::visit(config::load_any(&a.scenario)?, Lambda(a))
}

struct Lambda<'a>(&'a PoincareArgs);

impl Visitor for Lambda<'_> {
    type Output = Result<()>;
    fn visit<S: CliRobot>(self, sc: S) -> Result<()> {
        run_on(&sc, self.0)
    }
}

fn run_on<S: CliRobot>(sc: &S, a: &PoincareArgs) -> Result<()> {
    let p = crate::robots::prepare(sc, &a.run)?;
    // λ starts on the controller's zero dynamics (eq. 30): a controller without them is
    // refused before the sweep, not reported as a grid of undefined points.
    let controller = p.controller();
    if controller.zero_dynamics_point(a.from).is_none() {
        return Err(crate::bad_input(format!(
            "scenario `{}`: `poincare` starts on the controller's zero-dynamics manifold (eq. 30), and the controller `{}` defines none (`return-map` and `basin` need none)",
            p.scenario.name(),
            controller.name(),
        )));
    }
    let o = options(&p.scenario, a)?;
    let feedback = S::feedback_label(p.feedback);
    let prov = Provenance::of(RunRecord::new("poincare", feedback, &o, &p.scenario)?);
    let header = Header::new("poincare", [1, 1], 0..o.points, &prov);
    let (checkpoint, done) = match &a.out {
        Some(dir) => {
            let path = dir.join(CHECKPOINT);
            if a.resume
                && !path.exists()
                && let Some(out) = already_complete(dir, &header)?
            {
                eprintln!(
                    "note: {}: the sweep is already complete; nothing to resume",
                    dir.display()
                );
                return report(a, &out);
            }
            let (c, done) = Checkpoint::open(&path, &header, a.resume)?;
            (Some(c), done)
        }
        None => (None, BTreeMap::new()),
    };
    let m = sweep(&p, &o, done, checkpoint.as_ref())?;
    let zero_dynamics = S::zero_dynamics_lambda(&p);
    let out = PoincareOutput {
        scenario: p.scenario.name().to_string(),
        feedback: feedback.to_string(),
        fixed_point_difference: zero_dynamics
            .zip(m.fixed_point)
            .map(|(z, x)| (x - z.fixed_point).abs()),
        slope_difference: zero_dynamics.zip(m.slope).map(|(z, s)| (s - z.slope).abs()),
        zero_dynamics,
        map: m,
        fingerprint: prov.fingerprint,
        run: prov.run,
    };
    if let (Some(dir), Some(c)) = (&a.out, checkpoint) {
        write_csv(
            &dir.join("lambda.csv"),
            &crate::output::LAMBDA_HEADER,
            out.map.points.iter().map(|p| {
                vec![
                    p.thetadot1_initial,
                    p.thetadot1.unwrap_or(f64::NAN),
                    p.lambda.unwrap_or(f64::NAN),
                ]
            }),
        )?;
        write_json(&dir.join("poincare.json"), &out)?;
        c.finish()?;
    }
    report(a, &out)
}

/// Prints a λ map, as JSON or as text.
fn report(a: &PoincareArgs, out: &PoincareOutput) -> Result<()> {
    let m = &out.map;
    if a.json {
        crate::outln!("{}", serde_json::to_string(out)?)?;
    } else {
        let defined = m.points.iter().filter(|p| p.lambda.is_some()).count();
        crate::outln!(
            "lambda defined at {defined} of {} points; domain of thetadot1(T_I^1): {:?} rad/s",
            m.points.len(),
            m.domain
        )?;
        match (m.fixed_point, m.slope) {
            (Some(x), Some(s)) => crate::outln!(
                "fixed point {x:.6} rad/s, slope {s:.4}: {}",
                if s.abs() < 1.0 { "stable" } else { "unstable" }
            )?,
            _ => crate::outln!("no fixed point bracketed on the grid")?,
        }
        if let Some(z) = out.zero_dynamics {
            crate::outln!(
                "zero dynamics: fixed point {:.8} rad/s, slope delta^2 = {:.6}",
                z.fixed_point,
                z.slope
            )?;
        }
        for p in &m.points {
            match (&p.thetadot1, &p.lambda, &p.reason) {
                (Some(x), Some(l), _) => crate::outln!(
                    "  {:+.4} -> x = {x:+.6}, lambda = {l:+.6}",
                    p.thetadot1_initial
                )?,
                (_, _, Some(r)) => {
                    crate::outln!("  {:+.4} -> undefined: {r}", p.thetadot1_initial)?
                }
                _ => {}
            }
        }
    }
    Ok(())
}
