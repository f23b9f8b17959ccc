//! Scenario loading: a built-in name or a TOML file, then command-line overrides, then
//! validation. Every refusal names the field and is a bad-input error (exit code 2).

use crate::bad_input;
use crate::cli::{
    ContactArg, DifferentiatorArg, DiscretizationArg, FeedbackArg, GuardArg, LoopArgs, ObserverArg,
    ScenarioArgs, SingularityArg, VelocitiesArg,
};
use anyhow::Result;
use biped_core::observer::registry::{EstimatorSettings, FeedbackPath};
use biped_core::observer::{Discretization, Singularity};
use biped_core::robots::three_link::State;
use biped_core::scenario::{CompassGaitScenario, FeedbackKind, RabbitScenario, Scenario};
use biped_core::sensing::differentiator::DifferentiatorSpec;
use biped_core::simulate::{ContactSensing, Guard, VelocitySource};
use std::path::Path;

/// Every built-in scenario name, over all robots.
pub fn builtin_names() -> Vec<&'static str> {
    let mut v = Scenario::BUILTIN.to_vec();
    v.push("compass-gait");
    v.push("rabbit");
    v
}

pub use biped_core::scenario::AnyScenario;

/// The refusal of a command RABBIT does not have (the three-link biped's observability maps and
/// sensor benchmark): a bad-input error naming the scenario, the command and what RABBIT has.
pub fn refuse_rabbit(sc: &RabbitScenario, command: &str) -> anyhow::Error {
    bad_input(format!(
        "scenario `{}`: `{command}` is not implemented for rabbit: RABBIT has inspect, scenario, gait, benchmark, and simulate, return-map, poincare and basin on the true state or --observer {}",
        sc.name,
        <biped_core::scenario::RabbitObserverSettings as EstimatorSettings>::names().join(", ")
    ))
}

/// Validates a RABBIT scenario, as a bad-input error that names the scenario, the table, the
/// field, the value and the reason, e.g.
/// ``scenario `x`: [controller] invalid controller parameter `alpha` = 1.5: must lie in (0, 1)``.
pub fn validate_rabbit(sc: &RabbitScenario, origin: &str) -> Result<()> {
    let err =
        |table: &str, e: &dyn std::fmt::Display| bad_input(format!("{origin}: [{table}] {e}"));
    sc.model.validate().map_err(|e| err("model", &e))?;
    sc.controller
        .validate()
        .map_err(|e| err("controller", &e))?;
    sc.simulation
        .sensor
        .validate()
        .map_err(|e| err("simulation.sensor", &e))?;
    sc.simulation
        .validate()
        .map_err(|e| err("simulation", &e))?;
    // The gait's errors name `[gait]` themselves; the initial state's name `[initial]` here.
    sc.validate().map_err(|e| match e {
        biped_core::scenario::ScenarioError::Model(
            m @ biped_core::robots::ModelError::InvalidState { .. },
        ) => err("initial", &m),
        e => bad_input(format!("{origin}: {e}")),
    })
}

/// The robot a scenario file is about: its `robot` key (default `three-link`).
fn robot_of(text: &str, origin: &str) -> Result<String> {
    let table: toml::Table =
        toml::from_str(text).map_err(|e| bad_input(toml_error_line(&e, text, origin)))?;
    match table.get("robot") {
        None => Ok("three-link".into()),
        Some(toml::Value::String(r)) => {
            if biped_core::robots::ROBOTS.iter().any(|e| e.name == r) {
                Ok(r.clone())
            } else {
                Err(bad_input(format!(
                    "{origin}: `robot = \"{r}\"`: unknown robot (registered: {})",
                    biped_core::robots::ROBOTS
                        .iter()
                        .map(|e| e.name)
                        .collect::<Vec<_>>()
                        .join(", ")
                )))
            }
        }
        Some(v) => Err(bad_input(format!(
            "{origin}: `robot = {v}`: must be a string naming a robot"
        ))),
    }
}

/// The scenario named by `--scenario` or `--config`, of any robot, validated.
pub fn load_any(args: &ScenarioArgs) -> Result<AnyScenario> {
    let compass = |sc: CompassGaitScenario, origin: &str| -> Result<AnyScenario> {
        sc.validate()
            .map_err(|e| bad_input(format!("{origin}: {e}")))?;
        Ok(AnyScenario::CompassGait(Box::new(sc)))
    };
    let rabbit = |sc: RabbitScenario, origin: &str| -> Result<AnyScenario> {
        validate_rabbit(&sc, origin)?;
        Ok(AnyScenario::Rabbit(Box::new(sc)))
    };
    if let Some(v) = &args.value {
        return match v {
            AnyScenario::ThreeLink(sc) => {
                validate(sc)?;
                Ok(v.clone())
            }
            AnyScenario::CompassGait(sc) => {
                compass((**sc).clone(), &format!("scenario `{}`", sc.name))
            }
            AnyScenario::Rabbit(sc) => rabbit((**sc).clone(), &format!("scenario `{}`", sc.name)),
        };
    }
    match (&args.scenario, &args.config) {
        (Some(name), None) if name == "compass-gait" => {
            compass(CompassGaitScenario::drake(), "scenario `compass-gait`")
        }
        (Some(name), None) if name == "rabbit" => {
            rabbit(RabbitScenario::rabbit(), "scenario `rabbit`")
        }
        (None, Some(path)) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| bad_input(format!("cannot read {}: {e}", path.display())))?;
            load_text(&text, &path.display().to_string())
        }
        _ => Ok(AnyScenario::ThreeLink(Box::new(load(args)?))),
    }
}

/// A scenario file's text, of any robot, validated; `origin` (the file's name) starts every
/// message.
pub fn load_text(text: &str, origin: &str) -> Result<AnyScenario> {
    let robot = robot_of(text, origin)?;
    if robot == "compass-gait" {
        let sc: CompassGaitScenario =
            toml::from_str(text).map_err(|e| bad_input(toml_error_line(&e, text, origin)))?;
        sc.validate()
            .map_err(|e| bad_input(format!("{origin}: {e}")))?;
        Ok(AnyScenario::CompassGait(Box::new(sc)))
    } else if robot == "rabbit" {
        let sc: RabbitScenario =
            toml::from_str(text).map_err(|e| bad_input(toml_error_line(&e, text, origin)))?;
        validate_rabbit(&sc, origin)?;
        Ok(AnyScenario::Rabbit(Box::new(sc)))
    } else {
        let sc = parse_scenario_toml(text, origin)?;
        validate_from(&sc, origin)?;
        Ok(AnyScenario::ThreeLink(Box::new(sc)))
    }
}

/// A scenario of any robot from its JSON form (the scenario a result's run record keeps), by
/// its `robot` key; `origin` starts every message.
pub fn load_json(v: &serde_json::Value, origin: &str) -> Result<AnyScenario> {
    let bad = |e: serde_json::Error| bad_input(format!("{origin}: {e}"));
    Ok(match v.get("robot").and_then(|r| r.as_str()) {
        Some("compass-gait") => {
            AnyScenario::CompassGait(Box::new(serde_json::from_value(v.clone()).map_err(bad)?))
        }
        Some("rabbit") => {
            AnyScenario::Rabbit(Box::new(serde_json::from_value(v.clone()).map_err(bad)?))
        }
        _ => AnyScenario::ThreeLink(Box::new(serde_json::from_value(v.clone()).map_err(bad)?)),
    })
}

/// The three-link scenario named by `--scenario` or `--config`, for `command`, which only the
/// three-link biped has (it needs a controller or an observer).
pub fn load_three_link(args: &ScenarioArgs, command: &str) -> Result<Scenario> {
    match load_any(args)? {
        AnyScenario::ThreeLink(sc) => Ok(*sc),
        AnyScenario::CompassGait(sc) => Err(bad_input(format!(
            "scenario `{}`: `{command}` needs a robot with a controller and an observer; the compass gait is passive (it has simulate, return-map, basin and inspect)",
            sc.name
        ))),
        AnyScenario::Rabbit(sc) => Err(refuse_rabbit(&sc, command)),
    }
}

/// Parses a scenario file; unknown keys and wrong types are refused with their name.
///
/// The message is one line, `ORIGIN:LINE:COLUMN: in `KEY.PATH`: WHAT`, e.g.
/// ``s.toml:6:1: in `model`: unknown field `mass1`, expected one of `m1`, ...``.
pub fn parse_scenario_toml(text: &str, origin: &str) -> Result<Scenario> {
    toml::from_str(text).map_err(|e| bad_input(toml_error_line(&e, text, origin)))
}

/// One line for a TOML error: where (line, column, key path) and what.
fn toml_error_line(e: &toml::de::Error, text: &str, origin: &str) -> String {
    let mut out = origin.to_string();
    if let Some(span) = e.span() {
        let (line, col) = line_column(text, span.start);
        out.push_str(&format!(":{line}:{col}"));
    }
    // Without the input, the error's display is its message followed by `in `a.b`` when it
    // knows the key path (the message alone never names the table of an unknown key).
    let mut bare = e.clone();
    bare.set_input(None);
    let shown = bare.to_string();
    let keys = shown
        .lines()
        .last()
        .and_then(|l| l.strip_prefix("in `"))
        .and_then(|l| l.strip_suffix('`'))
        .filter(|k| !k.is_empty());
    if let Some(k) = keys {
        out.push_str(&format!(": in `{k}`"));
    }
    let msg = e.message().trim().replace('\n', " ");
    out.push_str(": ");
    out.push_str(&msg);
    out
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = text[line_start..offset].chars().count() + 1;
    (line, col)
}

fn load_file(path: &Path) -> Result<Scenario> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad_input(format!("cannot read {}: {e}", path.display())))?;
    parse_scenario_toml(&text, &path.display().to_string())
}

/// The three-link scenario named by `--scenario` or `--config` (default: paper-smo), validated.
fn load(args: &ScenarioArgs) -> Result<Scenario> {
    let (sc, origin) = match (&args.scenario, &args.config) {
        (Some(name), None) => {
            let sc = Scenario::builtin(name).ok_or_else(|| {
                bad_input(format!(
                    "unknown scenario `{name}` (built-in: {}; or give --config FILE.toml)",
                    builtin_names().join(", ")
                ))
            })?;
            (sc, format!("scenario `{name}`"))
        }
        (None, Some(path)) => (load_file(path)?, path.display().to_string()),
        (None, None) => (Scenario::paper_smo(), "scenario `paper-smo`".to_string()),
        (Some(_), Some(_)) => return Err(bad_input("give --scenario or --config, not both")),
    };
    validate_from(&sc, &origin)?;
    Ok(sc)
}

/// Validates a scenario, as a bad-input error that names the scenario, the table, the field,
/// the value and the reason, e.g.
/// ``scenario `x`: [model] invalid parameter `m1` = -1: must be > 0``.
pub fn validate(sc: &Scenario) -> Result<()> {
    validate_from(sc, &format!("scenario `{}`", sc.name))
}

/// Like [`validate`], with the message starting with `origin` (a file name or a scenario).
pub fn validate_from(sc: &Scenario, origin: &str) -> Result<()> {
    let err =
        |table: &str, e: &dyn std::fmt::Display| bad_input(format!("{origin}: [{table}] {e}"));
    // The parts in the order of `Scenario::validate`, each with the table it is written in.
    sc.model.validate().map_err(|e| err("model", &e))?;
    sc.gait.validate().map_err(|e| err("gait", &e))?;
    sc.controller
        .validate()
        .map_err(|e| err("controller", &e))?;
    sc.simulation
        .sensor
        .validate()
        .map_err(|e| err("simulation.sensor", &e))?;
    sc.simulation
        .validate()
        .map_err(|e| err("simulation", &e))?;
    State::from_paper(sc.initial.true_state)
        .validate("initial true")
        .map_err(|e| err("initial", &e))?;
    State::from_paper(sc.initial.estimate)
        .validate("initial estimated")
        .map_err(|e| err("initial", &e))?;
    sc.observer
        .smo
        .validate()
        .map_err(|e| err("observer.smo", &e))?;
    sc.observer
        .step_by_step
        .validate()
        .map_err(|e| err("observer.step_by_step", &e))?;
    // Whatever `Scenario::validate` checks beyond the parts above.
    sc.validate()
        .map_err(|e| bad_input(format!("{origin}: {e}")))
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
    apply_simulation(&mut sc.simulation, a)?;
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
    if let Some(f) = a.model_error {
        sc.plant.model_error = f;
    }
    let kind = feedback_of(a, sc.feedback)?;
    if kind == FeedbackKind::TrueState {
        // The seed also draws the plant's model error, which the true state does feel.
        refuse_sensor_options(a, sc.plant.model_error != 0.0)?;
    }
    // The scenario as run names the feedback it ran with, so that what is recorded of it
    // (outputs' fingerprints) says what was computed.
    sc.feedback = kind;
    validate(sc)?;
    let prepared = biped_core::prepared::RobotScenario::prepare(&*sc, kind)
        .map_err(|e| bad_input(format!("scenario `{}`: {e}", sc.name)))?;
    refuse_unread(a, &prepared)?;
    Ok(kind)
}

/// The loop options every robot's closed loop has, applied to its settings: joint friction, the
/// sensor (noise, encoders, seed, velocities and their differentiator, contact sensing), the
/// sample rate, the guard and its ground tolerance.
pub fn apply_simulation(sim: &mut biped_core::simulate::SimConfig, a: &LoopArgs) -> Result<()> {
    if let Some(f) = a.friction {
        sim.friction = finite_nonneg("friction", f)?;
    }
    if let Some(n) = a.noise {
        sim.sensor.noise_std = finite_nonneg("noise", n)?;
    }
    if let Some(n) = a.velocity_noise {
        sim.sensor.velocity_noise_std = finite_nonneg("velocity-noise", n)?;
    }
    if let Some(c) = a.encoder_counts {
        if c == 0 {
            return Err(bad_input("--encoder-counts 0: must be >= 1"));
        }
        sim.sensor.encoder_counts = Some(c);
    }
    if let Some(s) = a.seed {
        sim.sensor.seed = s;
    }
    if let Some(r) = a.sample_rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(bad_input(format!(
                "--sample-rate {r}: must be a finite number > 0 (Hz)"
            )));
        }
        sim.sample_rate = r;
    }
    if let Some(v) = a.velocities {
        sim.sensor.velocities = match v {
            VelocitiesArg::Measured => VelocitySource::Measured,
            VelocitiesArg::Differentiated => VelocitySource::Differentiated,
        };
    }
    if let Some(d) = a.differentiator {
        if sim.sensor.velocities != VelocitySource::Differentiated {
            return Err(bad_input(
                "--differentiator: the velocities are measured (tachometers), so no differentiator runs; add --velocities differentiated",
            ));
        }
        sim.sensor.differentiator = match d {
            DifferentiatorArg::Levant => DifferentiatorSpec::Levant(Default::default()),
            DifferentiatorArg::FilteredDifference => {
                DifferentiatorSpec::FilteredDifference(Default::default())
            }
        };
    }
    if let Some(c) = a.contact {
        sim.sensor.contact = match c {
            ContactArg::Exact => ContactSensing::Exact,
            ContactArg::Sampled => ContactSensing::Sampled,
        };
    }
    if let Some(g) = a.guard {
        sim.guard = match g {
            GuardArg::Angle => Guard::Angle,
            GuardArg::Contact => Guard::Contact,
        };
    }
    if let Some(t) = a.ground_tolerance {
        if sim.guard != Guard::Contact {
            return Err(bad_input(format!(
                "--ground-tolerance {t}: only the contact guard has a ground tolerance; add --guard contact"
            )));
        }
        sim.ground_tolerance = t;
    }
    Ok(())
}

/// The feedback path `--feedback` and `--observer` ask for on the robot whose estimators'
/// settings are `E` (`default` when neither does); `--observer` names one of that robot's
/// estimators.
pub fn feedback_of<E: EstimatorSettings>(
    a: &LoopArgs,
    default: FeedbackPath<E>,
) -> Result<FeedbackPath<E>> {
    Ok(match (a.feedback, &a.observer) {
        (Some(FeedbackArg::TrueState), Some(ObserverArg(Some(_)))) => {
            return Err(bad_input(
                "--feedback true-state and --observer contradict each other (true-state feedback uses no observer)",
            ));
        }
        (Some(FeedbackArg::Estimate), Some(ObserverArg(None))) => {
            return Err(bad_input(
                "--feedback estimate and --observer none contradict each other (no observer, no estimate to feed back)",
            ));
        }
        (Some(FeedbackArg::TrueState), _) => FeedbackPath::TrueState,
        (_, Some(o)) => o.feedback::<E>()?,
        (_, None) => default,
    })
}

/// With true-state feedback no observer reads the sensor: the options that shape the
/// measurements or the observer would be accepted and change nothing, so each is refused by
/// name (`--seed` is kept when `seed_matters`, as when it draws a plant's model error).
pub fn refuse_sensor_options(a: &LoopArgs, seed_matters: bool) -> Result<()> {
    let ignored: Vec<&str> = [
        ("--noise", a.noise.is_some()),
        ("--velocity-noise", a.velocity_noise.is_some()),
        ("--encoder-counts", a.encoder_counts.is_some()),
        ("--seed", a.seed.is_some() && !seed_matters),
        ("--velocities", a.velocities.is_some()),
        ("--differentiator", a.differentiator.is_some()),
        ("--contact", a.contact.is_some()),
        ("--singularity", a.singularity.is_some()),
        ("--discretization", a.discretization.is_some()),
    ]
    .into_iter()
    .filter_map(|(name, given)| given.then_some(name))
    .collect();
    if !ignored.is_empty() {
        return Err(bad_input(format!(
            "{}: no effect with true-state feedback (no observer reads the sensor); choose an observer with --observer",
            ignored.join(", ")
        )));
    }
    Ok(())
}

/// Refuses the loop options that write what the prepared run `p` does not read, one rule for
/// every robot and estimator, derived from `p`: the velocity options (`--velocities`,
/// `--velocity-noise`, `--differentiator`) when the estimator reads the joint angles only,
/// and the options of one estimator's table (`--singularity` sets `[observer.smo]`,
/// `--discretization` `[observer.smo]` and `[observer.step_by_step]`) when the run's estimator
/// reads another table. (With true-state feedback [`refuse_sensor_options`] has already refused
/// every sensor and observer option.)
pub fn refuse_unread<S: biped_core::prepared::RobotScenario>(
    a: &LoopArgs,
    p: &biped_core::prepared::Prepared<S>,
) -> Result<()> {
    let Some(section) = p.reads_section() else {
        return Ok(());
    };
    let who = format!("--observer {}", p.feedback.name());
    let mut unread: Vec<String> = Vec::new();
    if !p.reads_velocities() {
        for (name, given) in [
            ("--velocities", a.velocities.is_some()),
            ("--velocity-noise", a.velocity_noise.is_some()),
            ("--differentiator", a.differentiator.is_some()),
        ] {
            if given {
                unread.push(format!(
                    "{name}: no effect with {who} (it reads the joint angles only)"
                ));
            }
        }
    }
    for (name, given, tables) in [
        (
            "--singularity",
            a.singularity.is_some(),
            &["observer.smo"][..],
        ),
        (
            "--discretization",
            a.discretization.is_some(),
            &["observer.smo", "observer.step_by_step"][..],
        ),
    ] {
        if given && !tables.contains(&section) {
            unread.push(format!(
                "{name}: no effect with {who} (it sets [{}], which {} does not read)",
                tables.join("], ["),
                p.feedback.name()
            ));
        }
    }
    if unread.is_empty() {
        Ok(())
    } else {
        Err(bad_input(unread.join("; ")))
    }
}

/// A scenario key that no run of the scenario's robot reads is refused by name (item 4 of
/// issue 22, the rule for keys): the sensor's keys on a robot without estimators (nothing
/// reads a measurement; its `seed` still draws a model error's signs) and the joint friction on
/// a robot without actuators (there is no joint torque to oppose). Derived from the prepared
/// run, its robot's list of estimators and its torque's dimension, not from a list per robot.
/// A key that another run of the same robot reads (an `[observer.*]` table the chosen
/// estimator does not use, the sensor on the true state) stays: a scenario describes the runs
/// its robot can make.
pub fn refuse_unread_keys<S: biped_core::prepared::RobotScenario>(
    p: &biped_core::prepared::Prepared<S>,
) -> Result<()> {
    use biped_core::observer::registry::EstimatorSettings;
    use biped_core::robots::{OdeState, Robot};
    let sim = p.scenario.simulation();
    let default = biped_core::simulate::SimConfig::default();
    let mut unread: Vec<String> = Vec::new();
    let mut why: Vec<&str> = Vec::new();
    if S::Estimators::names().is_empty() {
        let given = serde_json::to_value(sim.sensor)?;
        let nominal = serde_json::to_value(biped_core::simulate::SensorConfig::default())?;
        if let (Some(given), Some(nominal)) = (given.as_object(), nominal.as_object()) {
            for (k, v) in given {
                if k != "seed" && nominal.get(k) != Some(v) {
                    unread.push(format!("[simulation.sensor] {k} = {v}"));
                }
            }
        }
        if !unread.is_empty() {
            why.push("it has no estimator, so nothing reads the sensor");
        }
    }
    let torques = <<S::Robot as Robot>::Torque as OdeState>::zeros();
    if torques.as_slice().is_empty() {
        let n = unread.len();
        if sim.friction != default.friction {
            unread.push(format!("[simulation] friction = {}", sim.friction));
        }
        if sim.friction_velocity != default.friction_velocity {
            unread.push(format!(
                "[simulation] friction_velocity = {}",
                sim.friction_velocity
            ));
        }
        if unread.len() > n {
            why.push("it has no actuator, so no joint friction opposes one");
        }
    }
    if unread.is_empty() {
        Ok(())
    } else {
        Err(bad_input(format!(
            "scenario `{}`: {}: no run of the {} robot reads {} ({}); remove {}",
            p.scenario.name(),
            unread.join(", "),
            S::ROBOT,
            if unread.len() == 1 { "it" } else { "them" },
            why.join("; "),
            if unread.len() == 1 { "it" } else { "them" },
        )))
    }
}

/// Name of a feedback path as written on the command line.
pub fn feedback_name(k: FeedbackKind) -> &'static str {
    k.name()
}
