//! Drake's passive compass gait on the command line.

use super::CliRobot;
use crate::cli::{LoopArgs, SimulateArgs};
use crate::commands::compass::{Cycle, FEEDBACK};
use crate::output::{print_json, write_json};
use crate::record::Steps;
use anyhow::Result;
use biped_core::observer::registry::FeedbackPath;
use biped_core::prepared::Prepared;
use biped_core::robots::Robot;
use biped_core::robots::compass_gait::{CompassGait, CompassState};
use biped_core::scenario::CompassGaitScenario;
use biped_core::simulate::{Outcome, RunSummary, Sample};
use nalgebra::SVector;
use serde::Serialize;

type Torque = SVector<f64, 0>;

/// The JSON document of a compass-gait run (the biped's keys where they apply).
#[derive(Serialize)]
struct Report<'a> {
    scenario: &'a str,
    robot: &'static str,
    feedback: &'static str,
    outcome: &'static str,
    outcome_detail: &'a Outcome,
    steps_completed: usize,
    steps: &'a Steps<CompassState>,
    /// The period-one cycle if the last two steps' stance rates agree within 1e-9 rad/s; its
    /// `step_length` is along the slope and `speed` is step length over period.
    limit_cycle: Option<Cycle>,
    final_state: Vec<f64>,
    fingerprint: String,
}

/// Header of the compass gait's `trajectory.csv`, each column with its unit after the quantity
/// (docs/conventions.md, "CSV columns").
const TRAJECTORY_HEADER: [&str; 9] = [
    "t_s",
    "step",
    "thetadot_stance_rad_per_s",
    "thetadot_swing_rad_per_s",
    "theta_stance_rad",
    "theta_swing_rad",
    "swing_foot_height_m",
    "hip_height_m",
    "energy_J",
];

fn row(robot: &CompassGait, s: &Sample<CompassState, Torque>) -> Vec<f64> {
    let pose = robot.pose(&s.x, &mut Default::default());
    let mut r = vec![s.t, s.step as f64];
    r.extend_from_slice(s.x.as_slice());
    r.extend([
        s.swing_foot_height,
        pose.hip_height,
        Robot::energy(robot, &s.x),
    ]);
    r
}

impl CliRobot for CompassGaitScenario {
    /// Drake's walk settles in fewer steps than it takes the three-link loop; 60 steps bring it
    /// to rounding from Drake's initial condition.
    const RETURN_MAP_WARMUP: usize = 60;

    fn apply(&self, a: &LoopArgs) -> Result<(Self, FeedbackPath<Self::Estimators>)> {
        Ok((
            crate::commands::compass::apply(self, a)?,
            FeedbackPath::TrueState,
        ))
    }

    fn feedback_label(_: FeedbackPath<Self::Estimators>) -> &'static str {
        FEEDBACK
    }

    fn return_map_heading(_: FeedbackPath<Self::Estimators>) -> Option<String> {
        Some(format!("compass gait return map (feedback: {FEEDBACK})"))
    }

    fn trajectory_header(_: &Prepared<Self>) -> Vec<String> {
        TRAJECTORY_HEADER.iter().map(|h| h.to_string()).collect()
    }

    fn trajectory_row(robot: &CompassGait, s: &Sample<CompassState, Torque>) -> Vec<f64> {
        row(robot, s)
    }

    fn simulate_output(
        p: &Prepared<Self>,
        summary: &RunSummary<CompassState>,
        steps: &Steps<CompassState>,
        a: &SimulateArgs,
    ) -> Result<()> {
        let sc = &p.scenario;
        let report = Report {
            scenario: &sc.name,
            robot: "compass-gait",
            feedback: FEEDBACK,
            outcome: summary.outcome.name(),
            outcome_detail: &summary.outcome,
            steps_completed: summary.steps_completed,
            steps,
            limit_cycle: crate::commands::compass::cycle_of(&p.model, steps.recent()),
            final_state: summary.final_state.as_slice().to_vec(),
            fingerprint: crate::commands::compass::provenance(
                "simulate",
                &serde_json::json!({"steps": a.steps, "record_every": a.record_every}),
                sc,
            )?
            .fingerprint,
        };
        if let Some(dir) = &a.out {
            write_json(&dir.join("summary.json"), &report)?;
        }
        if a.json {
            print_json(&report)?;
            return Ok(());
        }
        crate::outln!(
            "scenario {} (compass gait; feedback: {FEEDBACK}): {} after {} step(s)",
            sc.name,
            report.outcome,
            report.steps_completed
        )?;
        if summary.outcome != Outcome::Walking {
            crate::outln!("  {}", summary.outcome.describe())?;
        }
        for r in steps.iter() {
            let r = r?;
            crate::outln!(
                "step {:3}  T = {:.9} s  thetadot_stance- = {:+.9} rad/s  step length {:.9} m  impulse [t, n] = [{:+.4}, {:+.4}] N.s",
                r.index,
                r.duration,
                r.thetadot1_minus,
                r.step_length,
                r.impulse[0],
                r.impulse[1]
            )?;
        }
        match &report.limit_cycle {
            Some(c) => {
                crate::outln!(
                    "limit cycle: period {:.12} s, step length along the slope {:.12} m, speed {:.12} m/s",
                    c.cycle.period,
                    c.cycle.step_length,
                    c.cycle.speed
                )?;
                crate::outln!("  pre-impact state  {:?}", c.pre_impact_state)?;
                crate::outln!("  post-impact state {:?}", c.post_impact_state)?;
            }
            None => crate::outln!(
                "{}",
                crate::output::no_cycle_message(
                    &summary.outcome,
                    summary.steps_completed,
                    "last two steps' stance rates differ by more than 1e-9 rad/s"
                )
            )?,
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_streamed_compass_trajectory_is_the_kept_one_byte_for_byte() {
        let sc = CompassGaitScenario::drake();
        let p = crate::commands::compass::prepared(&sc).unwrap();
        let robot = p.model.clone();
        // 300 steps: more step records than the spool keeps in memory.
        crate::record::assert_streamed_equals_kept(
            &[3, 10],
            &TRAJECTORY_HEADER,
            &|s| row(&robot, s),
            &mut |hooks| p.run(300, hooks).steps_completed,
        );
    }
}
