//! Scenario loading: a built-in name or a TOML file, then command-line overrides, then
//! validation. Every refusal names the field and is a bad-input error (exit code 2).

use crate::bad_input;
use crate::cli::{
    DiscretizationArg, FeedbackArg, LoopArgs, ObserverArg, ScenarioArgs, SingularityArg,
};
use anyhow::Result;
use biped_core::observer::{Discretization, Singularity};
use biped_core::scenario::{FeedbackKind, Scenario};
use std::path::Path;

/// Parses a scenario file; unknown keys and wrong types are refused with their name.
pub fn parse_scenario_toml(text: &str, origin: &str) -> Result<Scenario> {
    let sc: Scenario = toml::from_str(text).map_err(|e| {
        bad_input(format!(
            "{origin}: {}",
            e.to_string().trim_end().replace('\n', " ")
        ))
    })?;
    Ok(sc)
}

fn load_file(path: &Path) -> Result<Scenario> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad_input(format!("cannot read {}: {e}", path.display())))?;
    parse_scenario_toml(&text, &path.display().to_string())
}

/// The scenario named by `--scenario` or `--config` (default: paper-smo), validated.
pub fn load(args: &ScenarioArgs) -> Result<Scenario> {
    let sc = match (&args.scenario, &args.config) {
        (Some(name), None) => Scenario::builtin(name).ok_or_else(|| {
            bad_input(format!(
                "unknown scenario `{name}` (built-in: {}; or give --config FILE.toml)",
                Scenario::BUILTIN.join(", ")
            ))
        })?,
        (None, Some(path)) => load_file(path)?,
        (None, None) => Scenario::paper_smo(),
        (Some(_), Some(_)) => return Err(bad_input("give --scenario or --config, not both")),
    };
    validate(&sc)?;
    Ok(sc)
}

/// Validates a scenario, as a bad-input error.
pub fn validate(sc: &Scenario) -> Result<()> {
    sc.validate()
        .map_err(|e| bad_input(format!("scenario `{}`: {e}", sc.name)))
}

fn finite_nonneg(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(bad_input(format!(
            "--{name} {v}: must be a finite number >= 0"
        )))
    }
}

/// Applies the loop options to the scenario and picks the feedback path.
pub fn apply(sc: &mut Scenario, a: &LoopArgs) -> Result<FeedbackKind> {
    if let Some(f) = a.friction {
        sc.simulation.friction = finite_nonneg("friction", f)?;
    }
    if let Some(n) = a.noise {
        sc.simulation.sensor.noise_std = finite_nonneg("noise", n)?;
    }
    if let Some(n) = a.velocity_noise {
        sc.simulation.sensor.velocity_noise_std = finite_nonneg("velocity-noise", n)?;
    }
    if let Some(c) = a.encoder_counts {
        if c == 0 {
            return Err(bad_input("--encoder-counts 0: must be >= 1"));
        }
        sc.simulation.sensor.encoder_counts = Some(c);
    }
    if let Some(s) = a.seed {
        sc.simulation.sensor.seed = s;
    }
    if let Some(r) = a.sample_rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(bad_input(format!(
                "--sample-rate {r}: must be a finite number > 0 (Hz)"
            )));
        }
        sc.simulation.sample_rate = r;
    }
    if let Some(s) = a.singularity {
        sc.observer.smo.singularity = match s {
            SingularityArg::Prop2 => Singularity::Prop2 { threshold: 0.5 },
            SingularityArg::Prop3 => match sc.observer.smo.singularity {
                p @ Singularity::Prop3 { .. } => p,
                _ => Singularity::Prop3 { d_min: 5.0 },
            },
        };
    }
    if let Some(d) = a.discretization {
        let d = match d {
            DiscretizationArg::Explicit => Discretization::Explicit,
            DiscretizationArg::Implicit => Discretization::Implicit,
        };
        sc.observer.smo.discretization = d;
        sc.observer.step_by_step.discretization = d;
    }
    let kind = match (a.feedback, a.observer) {
        (Some(FeedbackArg::TrueState), Some(o)) if o != ObserverArg::None => {
            return Err(bad_input(
                "--feedback true-state and --observer contradict each other (true-state feedback uses no observer)",
            ));
        }
        (Some(FeedbackArg::TrueState), _) | (_, Some(ObserverArg::None)) => FeedbackKind::TrueState,
        (_, Some(ObserverArg::Smo)) => FeedbackKind::Smo,
        (_, Some(ObserverArg::StepByStep)) => FeedbackKind::StepByStep,
        (_, None) => sc.feedback,
    };
    validate(sc)?;
    Ok(kind)
}

/// Name of a feedback path as written on the command line.
pub fn feedback_name(k: FeedbackKind) -> &'static str {
    match k {
        FeedbackKind::TrueState => "true-state",
        FeedbackKind::Smo => "smo",
        FeedbackKind::StepByStep => "step-by-step",
    }
}
