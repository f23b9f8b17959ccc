//! RABBIT, the five-link biped, on the command line: how the loop options apply to its
//! scenario, its trajectory's columns, its run's report and its zero dynamics' λ.

use super::CliRobot;
use crate::cli::FeedbackArg;
use crate::cli::{LoopArgs, SimulateArgs};
use crate::commands::inspect::InspectReport;
use crate::fingerprint::{Provenance, RunRecord};
use crate::output::{print_json, write_json};
use crate::record::Steps;
use anyhow::Result;
use biped_core::prepared::{Prepared, RobotScenario};
use biped_core::robots::Robot;
use biped_core::robots::rabbit::{Rabbit, RabbitState, STATE_NAMES};
use biped_core::scenario::{RabbitDerived, RabbitFeedback, RabbitScenario};
use biped_core::simulate::{LimitCycle, Outcome, RunSummary, Sample, StepRecord};
use nalgebra::Vector4;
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
        fingerprint: provenance(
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
        apply(self, a)
    }

    /// The hybrid zero dynamics' fixed point `θ̇⁻*` and slope `δ²` of the gait's orbit.
    fn zero_dynamics_lambda(p: &Prepared<Self>) -> Option<super::ZeroDynamicsLambda> {
        let r = orbit_reference(p);
        Some(super::ZeroDynamicsLambda {
            fixed_point: r.thetadot_minus_rad_per_s,
            slope: r.slope,
        })
    }

    fn return_map_heading(feedback: RabbitFeedback) -> Option<String> {
        Some(format!(
            "RABBIT return map (feedback: {}; coordinates [ddelta1, ddelta2, dkappa1, dkappa2, dpsi, delta1, delta2, kappa1, psi] before impact)",
            feedback.name()
        ))
    }

    /// At `q = [δ1, δ2, κ1, κ2, ψ]`.
    fn inspect(&self, q: &str, qdot: &str) -> Result<(InspectReport, &'static str)> {
        use crate::commands::inspect::{parse_n, report};
        let q = parse_n::<5>("q", q, "D1,D2,K1,K2,PSI")?;
        let qd = parse_n::<5>("qdot", qdot, "DD1,DD2,DK1,DK2,DPSI")?;
        let robot = self
            .robot_model()
            .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", self.name)))?;
        Ok((report::<_, 5, 4>(&robot, &q, &qd)?, "RABBIT"))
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
                // RABBIT is actuated: every step has a largest torque.
                r.max_abs_torque.unwrap_or(0.0)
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
