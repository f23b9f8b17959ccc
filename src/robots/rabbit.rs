//! RABBIT, the five-link biped, on the command line: how the loop options apply to its
//! scenario, its trajectory's columns and its run's report.

use super::CliRobot;
use crate::cli::{LoopArgs, SimulateArgs};
use crate::commands::rabbit::{OrbitReference, orbit_reference};
use crate::output::{print_json, write_json};
use crate::record::Steps;
use anyhow::Result;
use biped_core::prepared::Prepared;
use biped_core::robots::Robot;
use biped_core::robots::rabbit::{Rabbit, RabbitState, STATE_NAMES};
use biped_core::scenario::{RabbitFeedback, RabbitScenario};
use biped_core::simulate::{LimitCycle, Outcome, RunSummary, Sample, StepRecord};
use nalgebra::Vector4;
use serde::Serialize;

/// One step's gait: period, step length, speed.
#[derive(Debug, Clone, Copy, Serialize)]
struct StepGait {
    step: usize,
    period_s: f64,
    step_length_m: f64,
    speed_m_per_s: f64,
}

/// The whole walk's gait.
#[derive(Debug, Clone, Copy, Serialize)]
struct OverallGait {
    steps: usize,
    /// From the first impact to the last (s).
    time_s: f64,
    /// Sum of the step lengths (m).
    distance_m: f64,
    /// Distance over time (m/s).
    mean_speed_m_per_s: f64,
    mean_period_s: f64,
    mean_step_length_m: f64,
}

/// The JSON document of a RABBIT run (`biped simulate --json`; the Python package's
/// `Run.json`), over the step records as the run keeps them (`T`: spooled, or in memory).
#[derive(Debug, Serialize)]
pub struct Report<'a, T: Serialize> {
    scenario: &'a str,
    robot: &'static str,
    feedback: &'static str,
    outcome: &'static str,
    outcome_detail: &'a Outcome,
    steps_completed: usize,
    steps: &'a T,
    /// Per step: period (s), step length (m), speed (m/s).
    gait: Vec<StepGait>,
    /// Over the walk.
    overall: Option<OverallGait>,
    /// The period-one cycle if the last two steps' `θ̇⁻` agree within 1e-6 rad/s.
    limit_cycle: Option<LimitCycle>,
    /// The gait's own orbit on the hybrid zero dynamics.
    zero_dynamics_orbit: OrbitReference,
    initial_state: Vec<f64>,
    final_state: Vec<f64>,
    fingerprint: String,
}

/// Header of RABBIT's `trajectory.csv`, each column with its unit (docs/conventions.md).
pub(crate) fn header() -> Vec<String> {
    let mut h = vec!["t_s".to_string(), "step".to_string()];
    for (i, n) in STATE_NAMES.iter().enumerate() {
        h.push(format!("{n}_{}", if i < 5 { "rad_per_s" } else { "rad" }));
    }
    // The estimate, as the three-link biped's trajectory has it (equal to the state on the
    // true state).
    for (i, n) in STATE_NAMES.iter().enumerate() {
        h.push(format!(
            "{n}_hat_{}",
            if i < 5 { "rad_per_s" } else { "rad" }
        ));
    }
    for n in ["hip1", "hip2", "knee1", "knee2"] {
        h.push(format!("torque_{n}_N_m"));
    }
    for i in 1..=4 {
        h.push(format!("y{i}_rad"));
    }
    h.extend(["swing_foot_height_m", "hip_height_m", "energy_J"].map(String::from));
    h
}

pub(crate) fn row(robot: &Rabbit, s: &Sample<RabbitState, Vector4<f64>>) -> Vec<f64> {
    let pose = robot.pose(&s.x, &mut ());
    let mut r = vec![s.t, s.step as f64];
    r.extend_from_slice(s.x.as_slice());
    r.extend_from_slice(s.x_hat.as_slice());
    r.extend_from_slice(s.torque.as_slice());
    r.extend_from_slice(s.v.as_slice());
    r.extend([
        s.swing_foot_height,
        pose.hip_height,
        Robot::energy(robot, &s.x),
    ]);
    r
}

/// The report of a finished run, `records` its step records in order.
pub fn report<'a, T: Serialize>(
    p: &'a Prepared<RabbitScenario>,
    summary: &'a biped_core::simulate::RunSummary<RabbitState>,
    steps: &'a T,
    records: impl Iterator<Item = Result<StepRecord<RabbitState>>>,
    recent: &[StepRecord<RabbitState>],
    (n_steps, record_every): (usize, usize),
) -> Result<Report<'a, T>> {
    let sc = &p.scenario;
    let mut gait = Vec::with_capacity(summary.steps_completed);
    for r in records {
        let r = r?;
        gait.push(StepGait {
            step: r.index,
            period_s: r.duration,
            step_length_m: r.step_length,
            speed_m_per_s: r.step_length / r.duration,
        });
    }
    let overall = (!gait.is_empty()).then(|| {
        let time: f64 = gait.iter().map(|g| g.period_s).sum();
        let distance: f64 = gait.iter().map(|g| g.step_length_m).sum();
        let n = gait.len() as f64;
        OverallGait {
            steps: gait.len(),
            time_s: time,
            distance_m: distance,
            mean_speed_m_per_s: distance / time,
            mean_period_s: time / n,
            mean_step_length_m: distance / n,
        }
    });
    Ok(Report {
        scenario: &sc.name,
        robot: "rabbit",
        feedback: p.feedback.name(),
        outcome: summary.outcome.name(),
        outcome_detail: &summary.outcome,
        steps_completed: summary.steps_completed,
        steps,
        gait,
        overall,
        limit_cycle: LimitCycle::detect(recent, 1e-6),
        zero_dynamics_orbit: orbit_reference(p),
        initial_state: p.x0.as_slice().to_vec(),
        final_state: summary.final_state.as_slice().to_vec(),
        fingerprint: crate::commands::rabbit::provenance(
            "simulate",
            p.feedback,
            &serde_json::json!({"steps": n_steps, "record_every": record_every}),
            sc,
        )?
        .fingerprint,
    })
}

impl CliRobot for RabbitScenario {
    fn apply(&self, a: &LoopArgs) -> Result<(Self, RabbitFeedback)> {
        crate::commands::rabbit::apply(self, a)
    }

    fn return_map_heading(feedback: RabbitFeedback) -> Option<String> {
        Some(format!(
            "RABBIT return map (feedback: {}; coordinates [ddelta1, ddelta2, dkappa1, dkappa2, dpsi, delta1, delta2, kappa1, psi] before impact)",
            feedback.name()
        ))
    }

    fn trajectory_header(_: &Prepared<Self>) -> Vec<String> {
        header()
    }

    fn trajectory_row(robot: &Rabbit, s: &Sample<RabbitState, Vector4<f64>>) -> Vec<f64> {
        row(robot, s)
    }

    fn simulate_output(
        p: &Prepared<Self>,
        summary: &RunSummary<RabbitState>,
        steps: &Steps<RabbitState>,
        a: &SimulateArgs,
    ) -> Result<()> {
        let report = report(
            p,
            summary,
            steps,
            steps.iter(),
            steps.recent(),
            (a.steps, a.record_every),
        )?;
        let (sc, reference) = (&p.scenario, report.zero_dynamics_orbit);
        if let Some(dir) = &a.out {
            write_json(&dir.join("summary.json"), &report)?;
        }
        if a.json {
            return print_json(&report);
        }
        crate::outln!(
            "scenario {} (RABBIT) with {} feedback: {} after {} step(s)",
            sc.name,
            report.feedback,
            report.outcome,
            report.steps_completed
        )?;
        if summary.outcome != Outcome::Walking {
            crate::outln!("  {}", summary.outcome.describe())?;
        }
        for r in steps.iter() {
            let r = r?;
            crate::outln!(
                "step {:3}  T = {:.6} s  step length {:.6} m  speed {:.6} m/s  thetadot- = {:+.8} rad/s  |y| = {:.1e} rad  max |torque| {:.1} N.m",
                r.index,
                r.duration,
                r.step_length,
                r.step_length / r.duration,
                r.thetadot1_minus,
                r.output_norm_at_impact,
                r.max_abs_torque
            )?;
        }
        if let Some(o) = &report.overall {
            crate::outln!(
                "overall: {} steps, {:.6} m in {:.6} s: mean speed {:.6} m/s, mean period {:.6} s, mean step length {:.6} m",
                o.steps,
                o.distance_m,
                o.time_s,
                o.mean_speed_m_per_s,
                o.mean_period_s,
                o.mean_step_length_m
            )?;
        }
        match report.limit_cycle {
            Some(c) => crate::outln!(
                "limit cycle: thetadot- = {:.8} rad/s, period {:.6} s, step length {:.6} m, speed {:.6} m/s",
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
        crate::outln!(
            "the gait's zero-dynamics orbit: period {:.6} s, step length {:.6} m, speed {:.6} m/s, thetadot- = {:.8} rad/s",
            reference.period_s,
            reference.step_length_m,
            reference.speed_m_per_s,
            reference.thetadot_minus_rad_per_s
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use biped_core::prepared::RobotScenario;

    #[test]
    fn the_streamed_rabbit_trajectory_is_the_kept_one_byte_for_byte() {
        let sc = RabbitScenario::rabbit();
        let p = sc.prepare(RabbitFeedback::TrueState).unwrap();
        let robot = p.model.clone();
        let mut lp = p.closed_loop();
        let x0 = p.x0;
        let header = header();
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        crate::record::assert_streamed_equals_kept(
            &[50],
            &header,
            &|s| row(&robot, s),
            &mut |hooks| lp.run(&x0, 3, hooks).steps_completed,
        );
    }
}
