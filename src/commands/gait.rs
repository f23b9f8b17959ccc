//! `biped gait`: RABBIT's periodic gait by optimisation over impact-invariant virtual
//! constraints (issue 16 item 2; `docs/decisions.md` §25). It prints the scenario with the gait
//! found (the built-in `scenarios/rabbit.toml` is this command's output at 0.7 m/s), or with
//! `--json` a report of the gait.

use crate::cli::GaitArgs;
use crate::config::{self, AnyScenario};
use anyhow::Result;
use biped_core::robots::rabbit::RabbitModel;
use biped_core::robots::rabbit::gait::{initial_coefficients, optimise};
use biped_core::scenario::RabbitGait;
use serde::Serialize;

/// The `--json` report.
#[derive(Serialize)]
struct GaitReport<'a> {
    scenario: &'a str,
    /// Mean speed (m/s).
    speed: f64,
    /// Step duration (s).
    period: f64,
    /// Step length (m).
    step_length: f64,
    /// The restricted Poincaré map's slope `δ²` on the zero dynamics.
    slope: f64,
    /// `∫ ΓᵀΓ dt / step length` (N²·m·s).
    cost: f64,
    /// Largest joint torque (N·m).
    max_torque: f64,
    /// Impulse at impact `[tangential, normal]` (N·s).
    impulse: [f64; 2],
    /// `|F_t / F_n|` at impact.
    friction_ratio: f64,
    /// Old stance foot's velocity after impact (m/s).
    liftoff_velocity: [f64; 2],
    /// Lowest swing-foot height at the interior phase nodes (m).
    min_clearance: f64,
    /// Every constraint's scaled value (>= 0 satisfied).
    constraints: Vec<(&'static str, f64)>,
    /// Solver evaluations and status.
    evaluations: usize,
    status: &'a str,
    /// The gait as the scenario stores it.
    gait: &'a RabbitGait,
}

/// `biped gait`: reruns RABBIT's gait optimisation and prints the scenario with the gait, or
/// its report with `--json`.
pub fn run(a: &GaitArgs) -> Result<()> {
    let sc = match config::load_any(&a.scenario)? {
        AnyScenario::Rabbit(sc) => *sc,
        AnyScenario::ThreeLink(sc) => {
            return Err(crate::bad_input(format!(
                "scenario `{}`: `gait` finds a hybrid-zero-dynamics gait for RABBIT (--scenario rabbit); the three-link biped's gait is its controller's set points",
                sc.name
            )));
        }
        AnyScenario::CompassGait(sc) => {
            return Err(crate::bad_input(format!(
                "scenario `{}`: `gait` finds a hybrid-zero-dynamics gait for RABBIT (--scenario rabbit); the compass gait is passive",
                sc.name
            )));
        }
    };
    let mut spec = sc.gait.as_ref().map(|g| g.spec()).unwrap_or_default();
    if let Some(v) = a.speed {
        if !(v.is_finite() && (0.5..=1.0).contains(&v)) {
            return Err(crate::bad_input(format!(
                "--speed {v}: must be within 0.5-1.0 m/s (RABBIT walked at about 0.7 m/s and reached about 1 m/s)"
            )));
        }
        spec.speed = v;
    }
    let model = RabbitModel::new(sc.model.clone())
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name)))?;
    let g = optimise(&model, &spec, &initial_coefficients())
        .map_err(|e| anyhow::anyhow!("scenario `{}`: {e}", sc.name))?;
    let stored = RabbitGait::of(&g, &spec);
    if a.json {
        let rep = GaitReport {
            scenario: &sc.name,
            speed: g.orbit.speed,
            period: g.orbit.period,
            step_length: g.orbit.step_length,
            slope: g.orbit.slope,
            cost: g.step.cost,
            max_torque: g.step.max_torque,
            impulse: [g.step.impact.impulse[0], g.step.impact.impulse[1]],
            friction_ratio: g.step.impact.friction_ratio(),
            liftoff_velocity: [
                g.step.impact.liftoff_velocity[0],
                g.step.impact.liftoff_velocity[1],
            ],
            min_clearance: g.step.min_clearance(),
            constraints: g.constraint_values.clone(),
            evaluations: g.evaluations,
            status: &g.status,
            gait: &stored,
        };
        crate::outln!("{}", serde_json::to_string_pretty(&rep)?)?;
        return Ok(());
    }
    let mut out = sc.clone();
    out.gait = Some(stored);
    crate::out!("{}", toml::to_string(&out)?)?;
    Ok(())
}
