//! `biped simulate`: the closed loop from a scenario's initial state.

use crate::cli::SimulateArgs;
use crate::config;
use crate::output::{TRAJECTORY_HEADER, print_json, trajectory_row, write_json};
use crate::record::{RunRecorder, Steps, TrajectoryWriter};
use anyhow::Result;
use biped_core::State;
use biped_core::robots::three_link::StateVector;
use biped_core::simulate::LimitCycle;
use serde::Serialize;

/// The JSON document of a run (stable; read by other tools).
#[derive(Debug, Serialize)]
pub struct SimulateReport<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// Feedback path.
    pub feedback: &'a str,
    /// `"walking"`, `"fell"`, ...
    pub outcome: &'static str,
    /// The outcome with its numbers (time, cause).
    pub outcome_detail: &'a biped_core::simulate::Outcome,
    /// Steps completed.
    pub steps_completed: usize,
    /// One record per step (read back from where the run spooled them).
    pub steps: &'a Steps<StateVector>,
    /// The period-one cycle if the last two steps agree within 1e-6 rad/s.
    pub limit_cycle: Option<LimitCycle>,
    /// True state at the end.
    pub final_state: [f64; 6],
    /// Estimate at the end.
    pub final_estimate: [f64; 6],
    /// Fingerprint of what determined the run (`crate::fingerprint`): the scenario as run, the
    /// feedback, the steps and the recording, the version.
    pub fingerprint: String,
}

/// Refuses `--steps` and `--record-every` out of range.
pub fn check_args(a: &SimulateArgs) -> Result<()> {
    if a.steps == 0 {
        return Err(crate::bad_input("--steps 0: must be >= 1"));
    }
    if a.steps > 100_000 {
        return Err(crate::bad_input(format!(
            "--steps {}: at most 100000",
            a.steps
        )));
    }
    if a.record_every == 0 {
        return Err(crate::bad_input("--record-every 0: must be >= 1"));
    }
    Ok(())
}

pub fn run(a: &SimulateArgs) -> Result<()> {
    check_args(a)?;
    let mut sc = match config::load_any(&a.scenario)? {
        config::AnyScenario::ThreeLink(sc) => *sc,
        config::AnyScenario::CompassGait(sc) => return super::compass::simulate(&sc, a),
        config::AnyScenario::Rabbit(sc) => return super::rabbit::simulate(&sc, a),
    };
    let kind = config::apply(&mut sc, &a.run)?;
    // Built before any file is created, so a scenario that cannot run leaves nothing behind.
    let mut lp = sc
        .closed_loop(kind)
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name)))?;
    // The trajectory goes to disk as the run produces it, and the step records are spooled:
    // memory stays flat however long the run (issue 12, item 2).
    let mut rec = RunRecorder::new(a.steps, a.out.as_deref());
    if let Some(dir) = &a.out {
        rec = rec.with_trajectory(TrajectoryWriter::create(
            &dir.join("trajectory.csv"),
            &TRAJECTORY_HEADER,
            a.record_every,
            Box::new(trajectory_row),
        )?);
    }
    let summary = lp.run(&sc.initial_true().to_vector(), a.steps, &mut rec);
    let steps = rec.finish()?;
    let report = SimulateReport {
        scenario: &sc.name,
        feedback: config::feedback_name(kind),
        outcome: summary.outcome.name(),
        outcome_detail: &summary.outcome,
        steps_completed: summary.steps_completed,
        steps: &steps,
        limit_cycle: LimitCycle::detect(steps.recent(), 1e-6),
        final_state: State::from_vector(&summary.final_state).to_paper(),
        final_estimate: State::from_vector(&summary.final_estimate).to_paper(),
        fingerprint: crate::fingerprint::RunRecord::new(
            "simulate",
            config::feedback_name(kind),
            &serde_json::json!({"steps": a.steps, "record_every": a.record_every}),
            &sc,
        )?
        .fingerprint(),
    };
    if let Some(dir) = &a.out {
        write_json(&dir.join("summary.json"), &report)?;
    }
    if a.json {
        print_json(&report)?;
    } else {
        crate::outln!(
            "scenario {} with {} feedback: {} after {} step(s)",
            sc.name,
            report.feedback,
            report.outcome,
            report.steps_completed
        )?;
        if summary.outcome != biped_core::simulate::Outcome::Walking {
            // Why it stopped, with its numbers (the JSON carries the same in `outcome_detail`).
            crate::outln!("  {}", summary.outcome.describe())?;
        }
        for r in steps.iter() {
            let r = r?;
            crate::outln!(
                "step {:3}  T = {:.4} s  thetadot1- = {:+.8} rad/s  |v| = {:.1e}  e_psi = {:+.1e}  e_dpsi = {:+.1e}",
                r.index,
                r.duration,
                r.thetadot1_minus,
                r.output_norm_at_impact,
                r.psi_error_at_impact,
                r.dpsi_error_at_impact
            )?;
        }
        match report.limit_cycle {
            Some(c) => crate::outln!(
                "limit cycle: thetadot1- = {:.8} rad/s, period {:.5} s, step {:.5} m, speed {:.5} m/s",
                c.thetadot1_minus,
                c.period,
                c.step_length,
                c.speed
            )?,
            None => crate::outln!(
                "{}",
                crate::output::no_cycle_message(
                    &summary.outcome,
                    report.steps_completed,
                    "last two steps differ by more than 1e-6 rad/s"
                )
            )?,
        }
    }
    Ok(())
}
