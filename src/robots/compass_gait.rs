//! Drake's passive compass gait on the command line: `simulate`, `return-map`, `basin`, `inspect`
//! and `scenario`. It has no controller and no observer: nothing is fed back, and the output
//! says so.

use super::CliRobot;
use crate::cli::{LoopArgs, SimulateArgs};
use crate::commands::inspect::InspectReport;
use crate::fingerprint::{Provenance, RunRecord};
use crate::output::{print_json, write_json};
use crate::record::Steps;
use anyhow::Result;
use biped_core::observer::registry::FeedbackPath;
use biped_core::prepared::{Prepared, RobotScenario};
use biped_core::robots::Robot;
use biped_core::robots::compass_gait::{CompassGait, CompassState};
use biped_core::scenario::CompassGaitScenario;
use biped_core::simulate::{LimitCycle, Outcome, RunSummary, Sample, StepRecord};
use nalgebra::SVector;
use serde::Serialize;

type Torque = SVector<f64, 0>;

/// What the compass gait's runs say about feedback.
pub const FEEDBACK: &str = "none (passive robot: no controller, nothing to feed back)";

/// Refuses the loop options that have no meaning for a passive robot, naming each.
fn refuse_loop_options(a: &LoopArgs) -> Result<()> {
    let mut given = Vec::new();
    let checks: [(&str, bool); 13] = [
        (
            "--observer",
            a.observer.as_ref().is_some_and(|o| o.0.is_some()),
        ),
        ("--velocities", a.velocities.is_some()),
        ("--differentiator", a.differentiator.is_some()),
        ("--contact", a.contact.is_some()),
        ("--singularity", a.singularity.is_some()),
        ("--discretization", a.discretization.is_some()),
        ("--friction", a.friction.is_some_and(|f| f != 0.0)),
        ("--noise", a.noise.is_some()),
        ("--velocity-noise", a.velocity_noise.is_some()),
        ("--encoder-counts", a.encoder_counts.is_some()),
        // The seed draws nothing but a model error's signs here.
        (
            "--seed",
            a.seed.is_some() && a.model_error.is_none_or(|f| f == 0.0),
        ),
        (
            "--feedback estimate",
            a.feedback == Some(crate::cli::FeedbackArg::Estimate),
        ),
        ("", false),
    ];
    for (name, on) in checks {
        if on {
            given.push(name);
        }
    }
    if given.is_empty() {
        Ok(())
    } else {
        Err(crate::bad_input(format!(
            "{}: the compass gait is passive (no actuator, no controller, no observer, no sensor in the loop), so these options have nothing to act on",
            given.join(", ")
        )))
    }
}

/// Applies the loop options to the compass gait's scenario: those it has (`--sample-rate`, the
/// rate at which its samples are taken; `--guard`, `--ground-tolerance`) are applied as for
/// the three-link biped, the others are refused by name.
pub fn apply(sc: &CompassGaitScenario, a: &LoopArgs) -> Result<CompassGaitScenario> {
    refuse_loop_options(a)?;
    let mut sc = sc.clone();
    if let Some(f) = a.model_error {
        sc.plant.model_error = f;
    }
    if let Some(s) = a.seed {
        sc.simulation.sensor.seed = s;
    }
    if let Some(r) = a.sample_rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(crate::bad_input(format!(
                "--sample-rate {r}: must be a finite number > 0 (Hz)"
            )));
        }
        sc.simulation.sample_rate = r;
    }
    // The guard is the robot's own or its foot reaching the slope: both apply to a passive
    // walker.
    if let Some(g) = a.guard {
        sc.simulation.guard = match g {
            crate::cli::GuardArg::Angle => biped_core::simulate::Guard::Angle,
            crate::cli::GuardArg::Contact => biped_core::simulate::Guard::Contact,
        };
    }
    if let Some(t) = a.ground_tolerance {
        if sc.simulation.guard != biped_core::simulate::Guard::Contact {
            return Err(crate::bad_input(format!(
                "--ground-tolerance {t}: only the contact guard has a ground tolerance; add --guard contact"
            )));
        }
        sc.simulation.ground_tolerance = t;
    }
    sc.validate()
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name)))?;
    Ok(sc)
}

/// The provenance of a compass-gait output.
pub fn provenance(
    command: &str,
    options: &impl Serialize,
    sc: &CompassGaitScenario,
) -> Result<Provenance> {
    Ok(Provenance::of(RunRecord::new(
        command, FEEDBACK, options, sc,
    )?))
}

/// The scenario prepared for a run ([`RobotScenario::prepare`]), or the reason it cannot run
/// (bad input).
pub fn prepared(sc: &CompassGaitScenario) -> Result<Prepared<CompassGaitScenario>> {
    sc.prepare(FeedbackPath::TrueState)
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name)))
}

/// The period-one cycle of a walk, with its pre-impact state.
#[derive(Debug, Serialize)]
pub struct Cycle {
    /// Period, step length, speed, `θ̇1⁻`.
    #[serde(flatten)]
    pub cycle: LimitCycle,
    /// The pre-impact state on the cycle, `[θ̇_st, θ̇_sw, θ_st, θ_sw]`.
    pub pre_impact_state: Vec<f64>,
    /// The post-impact state on the cycle.
    pub post_impact_state: Vec<f64>,
}

/// The cycle of the last steps of a walk, if the last two agree within
/// [`biped_core::robots::compass_gait::analysis::CYCLE_TOLERANCE`].
pub fn cycle_of(robot: &CompassGait, steps: &[StepRecord<CompassState>]) -> Option<Cycle> {
    let (cycle, minus, plus) = biped_core::robots::compass_gait::analysis::cycle_of(robot, steps)?;
    Some(Cycle {
        cycle,
        pre_impact_state: minus.as_slice().to_vec(),
        post_impact_state: plus.as_slice().to_vec(),
    })
}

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
        Ok((apply(self, a)?, FeedbackPath::TrueState))
    }

    fn feedback_label(_: FeedbackPath<Self::Estimators>) -> &'static str {
        FEEDBACK
    }

    fn return_map_heading(_: FeedbackPath<Self::Estimators>) -> Option<String> {
        Some(format!("compass gait return map (feedback: {FEEDBACK})"))
    }

    /// At `q = [θ_st, θ_sw]`.
    fn inspect(&self, q: &str, qdot: &str) -> Result<(InspectReport, &'static str)> {
        use crate::commands::inspect::{parse_n, report};
        let q = parse_n::<2>("q", q, "THETA_ST,THETA_SW")?;
        let qd = parse_n::<2>("qdot", qdot, "THETADOT_ST,THETADOT_SW")?;
        let robot = self
            .robot_model()
            .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", self.name)))?;
        Ok((
            report::<_, 2, 0>(&robot, &q, &qd)?,
            "compass gait (passive: B is empty)",
        ))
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
            limit_cycle: cycle_of(&p.model, steps.recent()),
            final_state: summary.final_state.as_slice().to_vec(),
            fingerprint: provenance(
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
        let p = prepared(&sc).unwrap();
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
