//! `simulate` and its `Run`.

use crate::convert::{json_to_py, matrix, records_to_columns, vector};
use crate::scenario::Scenario;
use crate::user::{PyController, PyObserver, Raised};
use biped::cli::Command;
use biped::config::{self, AnyScenario};
use biped_core::State;
use biped_core::control::DecouplingController;
use biped_core::robots::three_link::StateVector;
use biped_core::simulate::{Feedback, LimitCycle, Outcome, Recorder};
use nalgebra::Vector2;
use pyo3::IntoPyObjectExt;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Serialize;

/// The three-link run's JSON document: `biped simulate --json`'s fields, in its order
/// (`src/commands/simulate.rs`), so that `Run.to_json()` is the command line's bytes.
#[derive(Serialize)]
struct ThreeLinkReport<'a> {
    scenario: &'a str,
    feedback: &'a str,
    outcome: &'static str,
    outcome_detail: &'a Outcome,
    steps_completed: usize,
    steps: &'a [biped_core::simulate::StepRecord<StateVector>],
    limit_cycle: Option<LimitCycle>,
    final_state: [f64; 6],
    final_estimate: [f64; 6],
    fingerprint: Option<String>,
}

/// The compass gait's document (`src/robots/compass_gait.rs`, `Report`).
#[derive(Serialize)]
struct CompassReport<'a> {
    scenario: &'a str,
    robot: &'static str,
    feedback: &'static str,
    outcome: &'static str,
    outcome_detail: &'a Outcome,
    steps_completed: usize,
    steps: &'a [biped_core::simulate::StepRecord<biped_core::robots::compass_gait::CompassState>],
    limit_cycle: Option<biped::robots::compass_gait::Cycle>,
    final_state: Vec<f64>,
    fingerprint: String,
}

/// The columns of the three-link biped's `x` and `x_hat` (the state `[q̇; q]`).
const THREE_LINK_STATE: [&str; 6] = [
    "ddelta1_rad_per_s",
    "ddelta2_rad_per_s",
    "dpsi_rad_per_s",
    "delta1_rad",
    "delta2_rad",
    "psi_rad",
];
/// The compass gait's.
const COMPASS_STATE: [&str; 4] = [
    "thetadot_stance_rad_per_s",
    "thetadot_swing_rad_per_s",
    "theta_stance_rad",
    "theta_swing_rad",
];

/// One run of the closed loop: the recorded samples as numpy arrays, the step records, the
/// outcome.
///
/// Arrays (float64; `n` samples, one in `record_every` of the loop's samples):
/// `t` (n,) s; `step` (n,) int64, the step of each sample, from 1; `x` and `x_hat` (n, 6) the
/// true and estimated state `[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]` (rad/s, rad; the compass gait's is
/// (n, 4), `[θ̇_st, θ̇_sw, θ_st, θ_sw]`); `torque` (n, 2) N·m; `outputs` (n, 2) the controller's
/// outputs `h(x)`, rad (n, 0 for the passive compass gait); `foot_height` (n,) m, the swing
/// foot above the ground; `det` (n,) the observer's observability determinant. `columns` names
/// every column with its unit, as `trajectory.csv` does.
#[pyclass(module = "biped_observer._core", frozen)]
#[derive(Debug)]
pub struct Run {
    /// Sample times (s), shape (n,).
    #[pyo3(get)]
    t: Py<PyAny>,
    /// The step each sample belongs to (from 1), int64, shape (n,).
    #[pyo3(get)]
    step: Py<PyAny>,
    /// True state, shape (n, 6) (`columns["x"]`).
    #[pyo3(get)]
    x: Py<PyAny>,
    /// Estimated state, shape (n, 6), equal to `x` with true-state feedback.
    #[pyo3(get)]
    x_hat: Py<PyAny>,
    /// Applied torques (N·m), shape (n, 2).
    #[pyo3(get)]
    torque: Py<PyAny>,
    /// The controller's outputs `h(x)` (rad), shape (n, 2).
    #[pyo3(get)]
    outputs: Py<PyAny>,
    /// Swing foot height above the ground (m), shape (n,).
    #[pyo3(get)]
    foot_height: Py<PyAny>,
    /// Observability determinant of the observer (0 without one), shape (n,).
    #[pyo3(get)]
    det: Py<PyAny>,
    /// One entry per step record field (`index`, `t_impact`, `duration`, `thetadot1_minus`,
    /// ...; a vector field `x_minus` as `x_minus_0` .. `x_minus_5`), each a numpy array with
    /// one element per step: `pandas.DataFrame(run.steps)` is the step table.
    #[pyo3(get)]
    steps: Py<PyAny>,
    /// `"walking"`, `"fell"`, `"observer-fault"`, ...
    #[pyo3(get)]
    outcome: String,
    /// The outcome with its numbers (time, cause), as the JSON's `outcome_detail`.
    #[pyo3(get)]
    outcome_detail: Py<PyAny>,
    /// The period-one cycle (`thetadot1_minus`, `period`, `step_length`, `speed`, ...) if the
    /// last two steps agree (1e-6 rad/s; 1e-9 for the compass gait), else `None`.
    #[pyo3(get)]
    limit_cycle: Py<PyAny>,
    /// The SHA-256 fingerprint of what determined the run, the one `biped simulate --json`
    /// prints for the same run; `None` when a Python observer or controller ran (its code is
    /// not part of any record).
    #[pyo3(get)]
    fingerprint: Option<String>,
    /// Steps completed.
    #[pyo3(get)]
    steps_completed: usize,
    /// Feedback path: `true-state`, an observer's name, `python`, or the compass gait's `none`.
    #[pyo3(get)]
    feedback: String,
    /// Column names (with units) of each array.
    #[pyo3(get)]
    columns: Py<PyAny>,
    json: String,
}

#[pymethods]
impl Run {
    /// The run's JSON document: the bytes of `biped simulate --json` for the same run (without
    /// the trailing newline).
    fn to_json(&self) -> String {
        self.json.clone()
    }

    /// The JSON document as Python values (`json.loads(run.to_json())`).
    #[getter]
    fn report(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let json = py.import("json")?;
        json.call_method1("loads", (self.json.as_str(),))?
            .into_py_any(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "Run(outcome={:?}, steps_completed={}, feedback={:?})",
            self.outcome, self.steps_completed, self.feedback
        )
    }
}

fn columns(py: Python<'_>, state: &[&str], actuated: usize, hat: bool) -> PyResult<Py<PyAny>> {
    let d = PyDict::new(py);
    d.set_item("t", ["t_s"])?;
    d.set_item("step", ["step"])?;
    d.set_item("x", state.to_vec())?;
    let hat_names: Vec<String> = state
        .iter()
        .map(|c| {
            let (q, unit) = c.split_once("_rad").unwrap_or((c, ""));
            format!("{q}_hat_rad{unit}")
        })
        .collect();
    if hat {
        d.set_item("x_hat", hat_names)?;
    } else {
        d.set_item("x_hat", state.to_vec())?;
    }
    let torque: Vec<String> = (1..=actuated).map(|i| format!("torque{i}_N_m")).collect();
    let outputs: Vec<String> = (1..=actuated).map(|i| format!("v{i}_rad")).collect();
    d.set_item("torque", torque)?;
    d.set_item("outputs", outputs)?;
    d.set_item("foot_height", ["swing_foot_height_m"])?;
    d.set_item("det", ["det"])?;
    d.into_py_any(py)
}

/// The samples as a `Run`'s arrays, and the rest of the run.
#[allow(clippy::too_many_arguments)]
fn make_run<S: biped_core::robots::OdeState, U: biped_core::robots::OdeState>(
    py: Python<'_>,
    rec: &Recorder<S, U>,
    state_names: &[&str],
    actuated: usize,
    json: String,
    feedback: String,
    steps_json: &serde_json::Value,
    outcome: &Outcome,
    limit_cycle: &serde_json::Value,
    fingerprint: Option<String>,
    steps_completed: usize,
) -> PyResult<Run> {
    let s = &rec.samples;
    let t: Vec<f64> = s.iter().map(|s| s.t).collect();
    let step: Vec<i64> = s.iter().map(|s| s.step as i64).collect();
    let x: Vec<&[f64]> = s.iter().map(|s| s.x.as_slice()).collect();
    let xh: Vec<&[f64]> = s.iter().map(|s| s.x_hat.as_slice()).collect();
    let tau: Vec<&[f64]> = s.iter().map(|s| s.torque.as_slice()).collect();
    let v: Vec<&[f64]> = s.iter().map(|s| s.v.as_slice()).collect();
    let foot: Vec<f64> = s.iter().map(|s| s.swing_foot_height).collect();
    let det: Vec<f64> = s.iter().map(|s| s.diagnostics.det_or_zero()).collect();
    let steps = steps_json.as_array().map(Vec::as_slice).unwrap_or(&[]);
    Ok(Run {
        t: vector(py, &t)?,
        step: numpy::IntoPyArray::into_pyarray(step, py).into_py_any(py)?,
        x: matrix(py, &x, state_names.len())?,
        x_hat: matrix(py, &xh, state_names.len())?,
        torque: matrix(py, &tau, actuated)?,
        outputs: matrix(py, &v, actuated)?,
        foot_height: vector(py, &foot)?,
        det: vector(py, &det)?,
        steps: records_to_columns(py, steps)?,
        outcome: outcome.name().to_string(),
        outcome_detail: json_to_py(
            py,
            &serde_json::to_value(outcome)
                .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?,
        )?,
        limit_cycle: json_to_py(py, limit_cycle)?,
        fingerprint,
        steps_completed,
        feedback,
        columns: columns(py, state_names, actuated, actuated > 0)?,
        json,
    })
}

/// What a three-link run leaves for the arrays.
struct ThreeLinkDone {
    rec: Recorder<StateVector, Vector2<f64>>,
    json: String,
    steps: serde_json::Value,
    limit_cycle: serde_json::Value,
    outcome: Outcome,
    feedback: String,
    fingerprint: Option<String>,
    steps_completed: usize,
}

/// A Python object given as `observer=`/`controller=`, or the CLI's names.
pub(crate) enum UserObserver {
    /// None given, or a registered name passed on as `--observer`.
    None,
    /// An object with `update`/`impact`/`reset`, used as it is.
    Instance(Py<PyAny>),
    /// A class or zero-argument callable that makes one (for sweeps: one per loop).
    Factory(Py<PyAny>),
}

impl UserObserver {
    /// Sorts the `observer=` argument: a string goes to `flags` as `--observer`.
    pub(crate) fn from_arg(
        observer: Option<&Bound<'_, PyAny>>,
        flags: &mut Vec<String>,
    ) -> PyResult<Self> {
        let Some(o) = observer.filter(|o| !o.is_none()) else {
            return Ok(Self::None);
        };
        if let Ok(s) = o.extract::<String>() {
            flags.push(format!("--observer={s}"));
            return Ok(Self::None);
        }
        let is_type = o.is_instance_of::<pyo3::types::PyType>();
        if !is_type && o.hasattr("update")? {
            return Ok(Self::Instance(o.clone().unbind()));
        }
        if o.is_callable() {
            return Ok(Self::Factory(o.clone().unbind()));
        }
        Err(pyo3::exceptions::PyValueError::new_err(format!(
            "observer={}: expected a registered observer's name, an object with reset/update/impact, or a class making one",
            o.repr()?
        )))
    }

    /// One observer object (a factory is called).
    pub(crate) fn instance(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        match self {
            Self::None => Ok(None),
            Self::Instance(o) => Ok(Some(o.clone_ref(py))),
            Self::Factory(f) => Ok(Some(f.call0(py)?)),
        }
    }

    pub(crate) fn is_some(&self) -> bool {
        !matches!(self, Self::None)
    }
}

/// Refuses true-state feedback with a Python observer, and makes `config::apply` treat the run
/// as one with an observer (so the sensor options are accepted): the message is the CLI's for
/// `--feedback true-state --observer NAME`.
pub(crate) fn observer_flags(
    user: bool,
    sc: &biped_core::scenario::Scenario,
    a: &mut biped::cli::LoopArgs,
) -> anyhow::Result<()> {
    if !user {
        return Ok(());
    }
    if a.feedback == Some(biped::cli::FeedbackArg::TrueState) {
        return Err(biped::bad_input(
            "--feedback true-state and --observer contradict each other (true-state feedback uses no observer)",
        ));
    }
    if a.observer.is_none() && sc.feedback == biped_core::scenario::FeedbackKind::TrueState {
        a.observer = Some(biped::cli::ObserverArg(Some(
            biped_core::scenario::OBSERVERS[0].name.to_string(),
        )));
    }
    Ok(())
}

/// Runs the closed loop of `scenario` for `steps` steps and returns a `Run`.
///
/// `observer`: a registered observer's name (`"smo"`, `"step-by-step"`, `"high-gain"`,
/// `"ekf"`, or `"none"` for true-state feedback), or a Python observer (an object, or a class
/// making one, with `reset(x_hat0)`, `update(measurement, torque, dt) -> x_hat` and
/// `impact(torque, dt) -> (x_hat_minus, x_hat_plus)`); `controller`: a Python object with
/// `torque(x_hat) -> [Γ1, Γ2]` in place of the decoupling controller. `options` are the CLI's
/// loop flags (`feedback="true-state"`, `friction=2.0` N·m, `noise=1e-4` rad,
/// `encoder_counts=4096`, `seed=3`, `velocities="differentiated"`, `differentiator="levant"`,
/// `contact="sampled"`, `guard="contact"`, `ground_tolerance=1e-3` m, `model_error=0.05`,
/// `sample_rate=1000.0` Hz, `singularity`, `discretization`, `velocity_noise`), checked as
/// `biped simulate` checks them: a bad one raises `ValueError` with the CLI's message.
#[pyfunction]
#[pyo3(signature = (scenario, observer=None, controller=None, steps=10, record_every=10, **options))]
pub fn simulate(
    py: Python<'_>,
    scenario: PyRef<'_, Scenario>,
    observer: Option<&Bound<'_, PyAny>>,
    controller: Option<&Bound<'_, PyAny>>,
    steps: i64,
    record_every: i64,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Run> {
    let mut argv = vec![
        "simulate".to_string(),
        format!("--steps={steps}"),
        format!("--record-every={record_every}"),
    ];
    argv.extend(crate::flags(options)?);
    let user = UserObserver::from_arg(observer, &mut argv)?;
    let Command::Simulate(mut a) = crate::parse_cli(&argv)? else {
        unreachable!("`simulate` parses as the simulate command")
    };
    biped::commands::check_simulate_args(&a).map_err(crate::to_py_err)?;
    // As parsed (and checked) by the CLI: a negative count is its parse error.
    let (steps, record_every) = (a.steps, a.record_every);
    a.scenario = scenario.args();
    let inner = config::load_any(&a.scenario).map_err(crate::to_py_err)?;
    match inner {
        AnyScenario::CompassGait(sc) => {
            if user.is_some() || controller.is_some_and(|c| !c.is_none()) {
                return Err(pyo3::exceptions::PyValueError::new_err(
                    "the compass gait is passive (no controller, no observer): observer= and controller= have nothing to act on",
                ));
            }
            compass_run(py, &sc, &a)
        }
        AnyScenario::Rabbit(sc) => {
            if user.is_some() || controller.is_some_and(|c| !c.is_none()) {
                return Err(pyo3::exceptions::PyValueError::new_err(
                    "RABBIT's loop runs its own feedback controller and takes its estimators by name (observer=\"ekf\", \"ekf-geometry\", \"high-gain\" or \"smo\"): observer and controller objects are not taken for it",
                ));
            }
            rabbit_run(py, &sc, &a)
        }
        AnyScenario::ThreeLink(mut sc) => {
            let raised: Raised = Default::default();
            let obs = user.instance(py)?;
            let ctl = controller
                .filter(|c| !c.is_none())
                .map(|c| c.clone().unbind());
            let user_code = obs.is_some() || ctl.is_some();
            let prepared = crate::guarded(|| {
                observer_flags(obs.is_some(), &sc, &mut a.run)?;
                let kind = config::apply(&mut sc, &a.run)?;
                let mut lp = sc
                    .closed_loop(kind)
                    .map_err(|e| biped::bad_input(format!("scenario `{}`: {e}", sc.name)))?;
                let outputs = DecouplingController::for_robot(&sc.robot()?, sc.controller)?;
                Ok((
                    kind,
                    std::mem::replace(&mut lp.feedback, Feedback::TrueState),
                    lp,
                    outputs,
                ))
            })
            .map_err(crate::to_py_err)?;
            let (kind, feedback, mut lp, outputs) = prepared;
            lp.feedback = match obs {
                Some(o) => Feedback::Observer(Box::new(PyObserver::new(
                    py,
                    o,
                    sc.initial_estimate().to_vector(),
                    raised.clone(),
                ))),
                None => feedback,
            };
            if let Some(c) = ctl {
                lp.controller = Box::new(PyController::new(c, outputs, raised.clone()));
            }
            let feedback_name = if user_code {
                "python".to_string()
            } else {
                config::feedback_name(kind).to_string()
            };
            let x0 = sc.initial_true().to_vector();
            let done = py
                .detach(|| {
                    crate::guarded(|| {
                        let mut rec = Recorder::new(record_every);
                        let summary = lp.run(&x0, steps, &mut rec);
                        let fingerprint = if user_code {
                            None
                        } else {
                            Some(
                                biped::fingerprint::RunRecord::new(
                                    "simulate",
                                    config::feedback_name(kind),
                                    &serde_json::json!({"steps": steps, "record_every": record_every}),
                                    &*sc,
                                )?
                                .fingerprint(),
                            )
                        };
                        let limit_cycle = LimitCycle::detect(&rec.steps, 1e-6);
                        let report = ThreeLinkReport {
                            scenario: &sc.name,
                            feedback: &feedback_name,
                            outcome: summary.outcome.name(),
                            outcome_detail: &summary.outcome,
                            steps_completed: summary.steps_completed,
                            steps: &rec.steps,
                            limit_cycle,
                            final_state: State::from_vector(&summary.final_state).to_paper(),
                            final_estimate: State::from_vector(&summary.final_estimate).to_paper(),
                            fingerprint: fingerprint.clone(),
                        };
                        let json = serde_json::to_string(&report)?;
                        Ok(ThreeLinkDone {
                            steps: serde_json::to_value(&rec.steps)?,
                            limit_cycle: serde_json::to_value(limit_cycle)?,
                            json,
                            outcome: summary.outcome.clone(),
                            feedback: feedback_name.clone(),
                            fingerprint,
                            steps_completed: summary.steps_completed,
                            rec,
                        })
                    })
                })
                .map_err(crate::to_py_err)?;
            if let Some(e) = raised.lock().ok().and_then(|mut r| r.take()) {
                return Err(e);
            }
            make_run(
                py,
                &done.rec,
                &THREE_LINK_STATE,
                2,
                done.json,
                done.feedback,
                &done.steps,
                &done.outcome,
                &done.limit_cycle,
                done.fingerprint,
                done.steps_completed,
            )
        }
    }
}

/// The compass gait's run, as `biped simulate` on it.
/// The columns of RABBIT's `x` and `x_hat` (the state `[q̇; q]`).
const RABBIT_STATE: [&str; 10] = [
    "ddelta1_rad_per_s",
    "ddelta2_rad_per_s",
    "dkappa1_rad_per_s",
    "dkappa2_rad_per_s",
    "dpsi_rad_per_s",
    "delta1_rad",
    "delta2_rad",
    "kappa1_rad",
    "kappa2_rad",
    "psi_rad",
];

/// `simulate` on RABBIT: the CLI's loop and report (`biped::robots::rabbit`), the samples
/// kept in memory for the arrays.
fn rabbit_run(
    py: Python<'_>,
    sc: &biped_core::scenario::RabbitScenario,
    a: &biped::cli::SimulateArgs,
) -> PyResult<Run> {
    use biped::robots::rabbit;
    let (steps, record_every) = (a.steps, a.record_every);
    let done = py
        .detach(|| {
            crate::guarded(|| {
                let p = rabbit::prepare(sc, &a.run)?;
                let mut rec = Recorder::new(record_every);
                let summary = p.run(steps, &mut rec);
                let recent = &rec.steps[rec.steps.len().saturating_sub(3)..];
                let report = biped::robots::rabbit::report(
                    &p,
                    &summary,
                    &rec.steps,
                    rec.steps.iter().cloned().map(Ok),
                    recent,
                    (steps, record_every),
                )?;
                let json = serde_json::to_string(&report)?;
                let doc = serde_json::to_value(&report)?;
                let fingerprint = doc["fingerprint"].as_str().unwrap_or_default().to_string();
                Ok((
                    json,
                    serde_json::to_value(&rec.steps)?,
                    doc["limit_cycle"].clone(),
                    summary.outcome.clone(),
                    fingerprint,
                    summary.steps_completed,
                    p.feedback.name().to_string(),
                    rec,
                ))
            })
        })
        .map_err(crate::to_py_err)?;
    let (json, steps_json, limit_cycle, outcome, fingerprint, completed, feedback, rec) = done;
    make_run(
        py,
        &rec,
        &RABBIT_STATE,
        4,
        json,
        feedback,
        &steps_json,
        &outcome,
        &limit_cycle,
        Some(fingerprint),
        completed,
    )
}

fn compass_run(
    py: Python<'_>,
    sc: &biped_core::scenario::CompassGaitScenario,
    a: &biped::cli::SimulateArgs,
) -> PyResult<Run> {
    use biped::robots::compass_gait as compass;
    let (steps, record_every) = (a.steps, a.record_every);
    let done = py
        .detach(|| {
            crate::guarded(|| {
                let sc = compass::apply(sc, &a.run)?;
                let p = compass::prepared(&sc)?;
                let robot = p.model.clone();
                let mut rec = Recorder::new(record_every);
                let summary = p.run(steps, &mut rec);
                let fingerprint = compass::provenance(
                    "simulate",
                    &serde_json::json!({"steps": steps, "record_every": record_every}),
                    &sc,
                )?
                .fingerprint;
                let recent = &rec.steps[rec.steps.len().saturating_sub(3)..];
                let report = CompassReport {
                    scenario: &sc.name,
                    robot: "compass-gait",
                    feedback: compass::FEEDBACK,
                    outcome: summary.outcome.name(),
                    outcome_detail: &summary.outcome,
                    steps_completed: summary.steps_completed,
                    steps: &rec.steps,
                    limit_cycle: compass::cycle_of(&robot, recent),
                    final_state: summary.final_state.as_slice().to_vec(),
                    fingerprint: fingerprint.clone(),
                };
                let json = serde_json::to_string(&report)?;
                let limit_cycle = serde_json::to_value(&report.limit_cycle)?;
                Ok((
                    json,
                    serde_json::to_value(&rec.steps)?,
                    limit_cycle,
                    summary.outcome.clone(),
                    fingerprint,
                    summary.steps_completed,
                    rec,
                ))
            })
        })
        .map_err(crate::to_py_err)?;
    let (json, steps_json, limit_cycle, outcome, fingerprint, completed, rec) = done;
    make_run(
        py,
        &rec,
        &COMPASS_STATE,
        0,
        json,
        biped::robots::compass_gait::FEEDBACK.to_string(),
        &steps_json,
        &outcome,
        &limit_cycle,
        Some(fingerprint),
        completed,
    )
}
