//! The commands that walk RABBIT (issue 16 item 3): `simulate`, `return-map`, `poincare` and
//! `basin`, on the closed loop of its feedback controller
//! ([`biped_core::control::rabbit::RabbitController`]) holding the scenario's gait.
//! `simulate` feeds it the true state or the estimate of one of
//! [`biped_core::scenario::RABBIT_OBSERVERS`] (`--observer NAME`, resolved against that list); the
//! analyses run on the true state and refuse an estimator by name.

use crate::cli::{FeedbackArg, LoopArgs, PoincareArgs};
use crate::fingerprint::{Provenance, RunRecord};
use crate::output::{fmt_num, write_atomic, write_csv, write_json};
use anyhow::Result;
use biped_core::analysis::poincare::{LambdaMap, lambda_map_with};
use biped_core::prepared::{Prepared, RobotScenario};
use biped_core::robots::Robot;
use biped_core::robots::rabbit::RabbitState;
use biped_core::scenario::{RabbitDerived, RabbitFeedback, RabbitScenario};
use serde::Serialize;

/// Applies the loop options to RABBIT's scenario: friction in the four actuated joints, the
/// sensor, the sample rate, the guard and its tolerance as for the three-link biped
/// ([`crate::config::apply_simulation`]); the feedback path, an estimator of
/// [`biped_core::scenario::RABBIT_OBSERVERS`] or the true state, with the sensor's options
/// refused by name when no observer reads them; the three-link observers' own options and a
/// plant's model error are refused.
pub fn apply(sc: &RabbitScenario, a: &LoopArgs) -> Result<(RabbitScenario, RabbitFeedback)> {
    if a.singularity.is_some() || a.discretization.is_some() {
        return Err(crate::bad_input(
            "--singularity, --discretization: options of the three-link observers; RABBIT's are set in the scenario's [observer.*] tables",
        ));
    }
    if a.feedback == Some(FeedbackArg::Estimate) && a.observer.is_none() {
        return Err(crate::bad_input(format!(
            "--feedback estimate: scenario `{}` names no estimator; choose one with --observer ({})",
            sc.name,
            <biped_core::scenario::RabbitObserverSettings as biped_core::observer::registry::EstimatorSettings>::names().join(", ")
        )));
    }
    let mut sc = sc.clone();
    if let Some(f) = a.model_error {
        sc.plant.model_error = f;
    }
    let feedback = crate::config::feedback_of(a, RabbitFeedback::TrueState)?;
    if feedback == RabbitFeedback::TrueState {
        // The seed also draws the plant's model error, which the true state does feel.
        crate::config::refuse_sensor_options(a, sc.plant.model_error != 0.0)?;
    }
    crate::config::apply_simulation(&mut sc.simulation, a)?;
    crate::config::validate_rabbit(&sc, &format!("scenario `{}`", sc.name))?;
    if sc.gait.is_none() {
        return Err(crate::bad_input(format!(
            "scenario `{}`: [gait] is missing: RABBIT's feedback holds a gait's virtual constraints (`biped gait --scenario rabbit` finds one)",
            sc.name
        )));
    }
    Ok((sc, feedback))
}

/// [`apply`] for the analyses (`return-map`, `poincare`, `basin`), which run RABBIT's loop on
/// the true state only: an estimator is refused by name.
fn apply_true_state(
    sc: &RabbitScenario,
    a: &LoopArgs,
    command: &str,
) -> Result<(RabbitScenario, RabbitFeedback)> {
    let (sc, fb) = apply(sc, a)?;
    if let RabbitFeedback::Observer(e) = fb {
        return Err(crate::bad_input(format!(
            "--observer `{}`: `{command}` on rabbit runs the loop on the true state only (RABBIT's estimators run in `simulate`); drop --observer",
            e.name
        )));
    }
    Ok((sc, fb))
}

/// The scenario prepared for a run on `fb` ([`RobotScenario::prepare`]), or the reason it
/// cannot run (bad input).
pub fn prepared(sc: &RabbitScenario, fb: RabbitFeedback) -> Result<Prepared<RabbitScenario>> {
    sc.prepare(fb)
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name)))
}

/// The periodic orbit of the gait's hybrid zero dynamics, the reference the loop is compared
/// with.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct OrbitReference {
    /// Step duration (s).
    pub period_s: f64,
    /// Step length (m).
    pub step_length_m: f64,
    /// Mean speed (m/s).
    pub speed_m_per_s: f64,
    /// The virtual stance leg's rate before impact (rad/s).
    pub thetadot_minus_rad_per_s: f64,
    /// The restricted Poincaré map's slope `δ²`.
    pub slope: f64,
}

pub(crate) fn orbit_reference(p: &Prepared<RabbitScenario>) -> OrbitReference {
    let RabbitDerived {
        zero_dynamics: zd,
        orbit,
        ..
    } = &p.derived;
    OrbitReference {
        period_s: orbit.period,
        step_length_m: orbit.step_length,
        speed_m_per_s: orbit.speed,
        thetadot_minus_rad_per_s: p.model.stance_leg_rate(&zd.pre_impact_state(orbit)),
        slope: orbit.slope,
    }
}

pub(crate) fn provenance(
    command: &str,
    fb: RabbitFeedback,
    options: &impl Serialize,
    sc: &RabbitScenario,
) -> Result<Provenance> {
    Ok(Provenance::of(RunRecord::new(
        command,
        fb.name(),
        options,
        sc,
    )?))
}

/// Applies the loop options and prepares the run (every refusal a bad input).
pub fn prepare(sc: &RabbitScenario, a: &LoopArgs) -> Result<Prepared<RabbitScenario>> {
    let (scenario, feedback) = apply(sc, a)?;
    prepared(&scenario, feedback)
}

/// λ of the gait's hybrid zero dynamics, [`biped_core::robots::rabbit::hzd::ZeroDynamics`]:
/// what the closed loop's λ is compared with.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ZeroDynamicsLambda {
    /// The fixed point `θ̇⁻*` (rad/s).
    pub fixed_point: f64,
    /// The slope `δ²` at it.
    pub slope: f64,
}

/// `poincare --json` of RABBIT: the closed loop's λ, the zero dynamics' λ, and how far apart.
#[derive(Serialize)]
struct RabbitPoincare<'a> {
    scenario: &'a str,
    robot: &'static str,
    feedback: &'static str,
    #[serde(flatten)]
    map: &'a LambdaMap,
    zero_dynamics: ZeroDynamicsLambda,
    /// `|fixed point - zero dynamics' fixed point|` (rad/s), if the loop's was found.
    fixed_point_difference: Option<f64>,
    /// `|slope - δ²|`, if the loop's was found.
    slope_difference: Option<f64>,
    fingerprint: String,
    run: RunRecord,
}

/// The λ grid of `poincare`'s options (checked as for the three-link biped).
fn lambda_grid(a: &PoincareArgs) -> Result<(f64, f64, usize)> {
    if a.psi_error.is_some() || a.dpsi_error.is_some() {
        return Err(crate::bad_input(
            "--psi-error, --dpsi-error: errors of an estimate; RABBIT's λ runs the loop on the true state only, from the zero-dynamics manifold",
        ));
    }
    if a.resume {
        return Err(crate::bad_input(
            "--resume: RABBIT's λ sweep is not checkpointed (it takes seconds)",
        ));
    }
    let (from, to) = (a.from, a.to);
    if !(from.is_finite() && to.is_finite()) {
        return Err(crate::bad_input(format!(
            "--from {from} --to {to}: must be finite"
        )));
    }
    if from >= to {
        return Err(crate::bad_input(format!(
            "--from {from} must be below --to {to}"
        )));
    }
    if to >= 0.0 {
        return Err(crate::bad_input(format!(
            "--from {from} --to {to}: the virtual stance leg turns clockwise (thetadot < 0) when walking forwards; both must be negative"
        )));
    }
    if a.points < 2 || a.points > 100_000 {
        return Err(crate::bad_input(format!(
            "--points {}: must be in [2, 100000]",
            a.points
        )));
    }
    Ok((from, to, a.points))
}

/// `biped poincare` on RABBIT: λ from the closed loop (start on the zero-dynamics manifold at
/// phase 1 with the virtual stance leg turning at the grid's `θ̇`, walk two steps, each with
/// the outputs converged before the impact), its fixed point and slope, beside the zero
/// dynamics' own.
pub fn poincare(sc: &RabbitScenario, a: &PoincareArgs) -> Result<()> {
    const COMMAND: &str = "poincare";
    let (sc, fb) = apply_true_state(sc, &a.run, COMMAND)?;
    let (from, to, points) = lambda_grid(a)?;
    let p = prepared(&sc, fb)?;
    let reference = orbit_reference(&p);
    let zero_dynamics = ZeroDynamicsLambda {
        fixed_point: reference.thetadot_minus_rad_per_s,
        slope: reference.slope,
    };
    let make = || p.closed_loop();
    let started = std::time::Instant::now();
    let map = lambda_map_with(&make, from, to, points, &RabbitState::zeros(), [0.0, 0.0]);
    super::report_rate("poincare", points, started.elapsed());
    let prov = provenance(
        "poincare",
        fb,
        &serde_json::json!({"from": from, "to": to, "points": points}),
        &sc,
    )?;
    let out = RabbitPoincare {
        scenario: &sc.name,
        robot: "rabbit",
        feedback: fb.name(),
        map: &map,
        zero_dynamics,
        fixed_point_difference: map
            .fixed_point
            .map(|x| (x - zero_dynamics.fixed_point).abs()),
        slope_difference: map.slope.map(|s| (s - zero_dynamics.slope).abs()),
        fingerprint: prov.fingerprint.clone(),
        run: prov.run.clone(),
    };
    if let Some(dir) = &a.out {
        write_csv(
            &dir.join("lambda.csv"),
            &crate::output::LAMBDA_HEADER,
            map.points.iter().map(|p| {
                vec![
                    p.thetadot1_initial,
                    p.thetadot1.unwrap_or(f64::NAN),
                    p.lambda.unwrap_or(f64::NAN),
                ]
            }),
        )?;
        write_json(&dir.join("poincare.json"), &out)?;
    }
    if a.json {
        crate::outln!("{}", serde_json::to_string(&out)?)?;
        return Ok(());
    }
    let defined = map.points.iter().filter(|p| p.lambda.is_some()).count();
    crate::outln!(
        "RABBIT lambda (closed loop, {} feedback) defined at {defined} of {} points; domain of thetadot-(T_I^1): {:?} rad/s",
        fb.name(),
        map.points.len(),
        map.domain
    )?;
    match (map.fixed_point, map.slope) {
        (Some(x), Some(s)) => crate::outln!(
            "fixed point {x:.8} rad/s, slope {s:.6}: {}",
            if s.abs() < 1.0 { "stable" } else { "unstable" }
        )?,
        _ => crate::outln!("no fixed point bracketed on the grid")?,
    }
    crate::outln!(
        "zero dynamics: fixed point {:.8} rad/s, slope delta^2 = {:.6}",
        zero_dynamics.fixed_point,
        zero_dynamics.slope
    )?;
    Ok(())
}

/// `biped benchmark --scenario rabbit` (or a RABBIT scenario file): the sensor matrix of
/// [`biped_core::observer::rabbit::benchmark`] on that scenario (`--quick`: one seed on
/// the nominal plant, 20 steps), as a table, JSON, or `rabbit-benchmark.csv` and `.json` in
/// `--out`. Not sharded or checkpointed (minutes, not hours).
pub fn benchmark(sc: &RabbitScenario, a: &crate::cli::BenchmarkArgs) -> Result<()> {
    use biped_core::observer::rabbit::benchmark::{RabbitMatrix, run_matrix};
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
    let prov = provenance(
        "benchmark",
        RabbitFeedback::TrueState,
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
