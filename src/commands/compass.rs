//! The commands that the passive compass gait has: `simulate`, `return-map`, `basin`, `inspect`
//! and `scenario`. It has no controller and no observer: nothing is fed back, and the output
//! says so.

use crate::cli::LoopArgs;
use crate::fingerprint::{Provenance, RunRecord};
use anyhow::Result;
use biped_core::observer::registry::FeedbackPath;
use biped_core::prepared::{Prepared, RobotScenario};
use biped_core::robots::compass_gait::{CompassGait, CompassState};
use biped_core::scenario::CompassGaitScenario;
use biped_core::simulate::{LimitCycle, StepRecord};
use serde::Serialize;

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
/// [`biped_core::robots::compass_gait::basin::CYCLE_TOLERANCE`].
pub fn cycle_of(robot: &CompassGait, steps: &[StepRecord<CompassState>]) -> Option<Cycle> {
    let (cycle, minus, plus) = biped_core::robots::compass_gait::basin::cycle_of(robot, steps)?;
    Some(Cycle {
        cycle,
        pre_impact_state: minus.as_slice().to_vec(),
        post_impact_state: plus.as_slice().to_vec(),
    })
}
