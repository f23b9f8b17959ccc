//! The paper's three-link biped on the command line.

use super::CliRobot;
use crate::cli::{LoopArgs, SimulateArgs};
use crate::commands::inspect::InspectReport;
use crate::output::{TRAJECTORY_HEADER, print_json, write_json};
use crate::record::Steps;
use anyhow::Result;
use biped_core::State;
use biped_core::prepared::Prepared;
use biped_core::robots::three_link::{BipedModel, Gait, StateVector, ThreeLinkBiped};
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{LimitCycle, RunSummary, Sample};
use nalgebra::Vector2;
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

impl CliRobot for Scenario {
    fn apply(&self, a: &LoopArgs) -> Result<(Self, FeedbackKind)> {
        let mut sc = self.clone();
        let kind = crate::config::apply(&mut sc, a)?;
        Ok((sc, kind))
    }

    /// At `q = [δ1, δ2, ψ]`, on the scenario's model (the gait's guard plays no part).
    fn inspect(&self, q: &str, qdot: &str) -> Result<(InspectReport, &'static str)> {
        use crate::commands::inspect::{parse_n, report};
        let q = parse_n::<3>("q", q, "D1,D2,PSI")?;
        let qd = parse_n::<3>("qdot", qdot, "DD1,DD2,DPSI")?;
        let model =
            BipedModel::new(self.model.clone()).map_err(|e| crate::bad_input(e.to_string()))?;
        let robot = ThreeLinkBiped::new(model, Gait::default());
        Ok((report::<_, 3, 2>(&robot, &q, &qd)?, "three-link biped"))
    }

    fn trajectory_header(_: &Prepared<Self>) -> Vec<String> {
        TRAJECTORY_HEADER.iter().map(|h| h.to_string()).collect()
    }

    fn trajectory_row(_: &ThreeLinkBiped, s: &Sample<StateVector, Vector2<f64>>) -> Vec<f64> {
        crate::output::trajectory_row(s)
    }

    fn simulate_output(
        p: &Prepared<Self>,
        summary: &RunSummary<StateVector>,
        steps: &Steps<StateVector>,
        a: &SimulateArgs,
    ) -> Result<()> {
        let sc = &p.scenario;
        let feedback = p.feedback.name();
        let report = SimulateReport {
            scenario: &sc.name,
            feedback,
            outcome: summary.outcome.name(),
            outcome_detail: &summary.outcome,
            steps_completed: summary.steps_completed,
            steps,
            limit_cycle: LimitCycle::detect(steps.recent(), 1e-6),
            final_state: State::from_vector(&summary.final_state).to_paper(),
            final_estimate: State::from_vector(&summary.final_estimate).to_paper(),
            fingerprint: crate::fingerprint::RunRecord::new(
                "simulate",
                feedback,
                &serde_json::json!({"steps": a.steps, "record_every": a.record_every}),
                sc,
            )?
            .fingerprint(),
        };
        if let Some(dir) = &a.out {
            write_json(&dir.join("summary.json"), &report)?;
        }
        if a.json {
            return print_json(&report);
        }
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
            // The estimation errors where an estimator runs (the true state has none).
            let errors = r
                .orientation_errors()
                .map(|(e, de)| format!("  e_psi = {e:+.1e}  e_dpsi = {de:+.1e}"))
                .unwrap_or_default();
            crate::outln!(
                "step {:3}  T = {:.4} s  thetadot1- = {:+.8} rad/s  |v| = {:.1e}{errors}",
                r.index,
                r.duration,
                r.thetadot1_minus,
                r.output_norm_at_impact,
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
        Ok(())
    }
}
