//! A user's observer or controller written in Python, called by the Rust loop each sample.
//!
//! The observer sees a [`Measurement`] only (the encoders' joint angles, and their velocities
//! if it asks for them): the Python object is never given the true state, as a Rust
//! `StateObserver` is not (`biped_core::observer::Measurement` is built only by the sensor).

use biped_core::control::{ControlError, ControlOutput, Controller, DecouplingController};
use biped_core::observer::StateObserver;
use biped_core::observer::{Measurement as CoreMeasurement, ObserverDiagnostics, ObserverFault};
use biped_core::robots::three_link::StateVector;
use biped_core::robots::three_link::ThreeLinkBiped;
use nalgebra::Vector2;
use pyo3::prelude::*;
use std::sync::{Arc, Mutex};

/// What the robot's encoders give at one sample: `t` (s), `q` = `[δ1, δ2]` (rad, the joint
/// angles), `qdot` = `[δ̇1, δ̇2]` (rad/s, `None` unless the observer uses velocities). It has no
/// constructor: it is made by the loop's sensor, never from the true state.
#[pyclass(module = "biped_observer._core", frozen)]
#[derive(Debug)]
pub struct Measurement {
    t: f64,
    q: [f64; 2],
    qdot: Option<[f64; 2]>,
}

#[pymethods]
impl Measurement {
    /// Sample time (s).
    #[getter]
    fn t(&self) -> f64 {
        self.t
    }
    /// Measured joint angles `[δ1, δ2]` (rad), float64 array of shape (2,).
    #[getter]
    fn q(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        crate::convert::vector(py, &self.q)
    }
    /// Measured joint velocities `[δ̇1, δ̇2]` (rad/s), shape (2,), or `None` when the observer
    /// does not use velocities.
    #[getter]
    fn qdot(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        self.qdot
            .map(|v| crate::convert::vector(py, &v))
            .transpose()
    }
    fn __repr__(&self) -> String {
        format!(
            "Measurement(t={}, q={:?}, qdot={:?})",
            self.t, self.q, self.qdot
        )
    }
}

/// The first Python exception a user's object raised during a run: the run stops (as an
/// observer fault) and the exception is raised again from `simulate` or `basin`.
pub type Raised = Arc<Mutex<Option<PyErr>>>;

fn keep(raised: &Raised, e: PyErr) -> String {
    let text = e.to_string();
    if let Ok(mut r) = raised.lock()
        && r.is_none()
    {
        *r = Some(e);
    }
    text
}

/// Six floats from a Python value (a sequence or numpy array of shape (6,)).
fn state(py: Python<'_>, v: &Py<PyAny>, what: &str) -> PyResult<StateVector> {
    let x: Vec<f64> = v.extract(py)?;
    if x.len() != 6 {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "{what}: expected 6 numbers [ddelta1, ddelta2, dpsi, delta1, delta2, psi], got {}",
            x.len()
        )));
    }
    Ok(StateVector::from_column_slice(&x))
}

/// A Python object with `update(measurement, torque, dt) -> x_hat`, `impact(torque, dt) ->
/// (x_hat_minus, x_hat_plus)` and `reset(x_hat0)` (optionally `uses_velocities`, default
/// `True`) as a `StateObserver` of the three-link biped.
#[derive(Debug)]
pub struct PyObserver {
    obj: Option<Py<PyAny>>,
    uses_velocities: bool,
    x0: StateVector,
    x: StateVector,
    raised: Raised,
}

impl PyObserver {
    /// Wraps `obj`, starting from the estimate `x0` (just before an impact).
    pub fn new(py: Python<'_>, obj: Py<PyAny>, x0: StateVector, raised: Raised) -> Self {
        let uses_velocities = obj
            .getattr(py, "uses_velocities")
            .and_then(|v| v.extract::<bool>(py))
            .unwrap_or(true);
        Self {
            obj: Some(obj),
            uses_velocities,
            x0,
            x: x0,
            raised,
        }
    }

    /// An observer that faults at its first sample: its factory raised (kept in `raised`).
    pub fn failed(x0: StateVector, raised: Raised) -> Self {
        Self {
            obj: None,
            uses_velocities: true,
            x0,
            x: x0,
            raised,
        }
    }

    fn call<T>(
        &self,
        f: impl FnOnce(Python<'_>, &Py<PyAny>) -> PyResult<T>,
    ) -> Result<T, ObserverFault> {
        let Some(obj) = &self.obj else {
            return Err(ObserverFault {
                cause: "the Python observer could not be made".into(),
            });
        };
        Python::attach(|py| {
            f(py, obj).map_err(|e| ObserverFault {
                cause: format!("the Python observer raised {}", keep(&self.raised, e)),
            })
        })
    }
}

impl StateObserver for PyObserver {
    fn name(&self) -> &'static str {
        "python"
    }
    fn uses_velocities(&self) -> bool {
        self.uses_velocities
    }
    fn estimate(&self) -> StateVector {
        self.x
    }
    fn initial_estimate(&self) -> StateVector {
        self.x0
    }
    fn update(
        &mut self,
        m: &CoreMeasurement,
        torque: &Vector2<f64>,
        dt: f64,
    ) -> Result<(), ObserverFault> {
        let meas = Measurement {
            t: m.t(),
            q: [m.q_rel()[0], m.q_rel()[1]],
            qdot: m.qdot_rel().map(|v| [v[0], v[1]]),
        };
        let tau = [torque[0], torque[1]];
        self.x = self.call(|py, o| {
            let tau = crate::convert::vector(py, &tau)?;
            let r = o.call_method1(py, "update", (meas, tau, dt))?;
            state(py, &r, "update() must return the estimate")
        })?;
        Ok(())
    }
    fn impact(&mut self, torque: &Vector2<f64>, dt: f64) -> Result<StateVector, ObserverFault> {
        let tau = [torque[0], torque[1]];
        let (pre, post) = self.call(|py, o| {
            let tau = crate::convert::vector(py, &tau)?;
            let r = o.call_method1(py, "impact", (tau, dt))?;
            let (a, b): (Py<PyAny>, Py<PyAny>) = r.extract(py)?;
            Ok((
                state(py, &a, "impact() must return (x_hat_minus, x_hat_plus)")?,
                state(py, &b, "impact() must return (x_hat_minus, x_hat_plus)")?,
            ))
        })?;
        self.x = post;
        Ok(pre)
    }
    fn diagnostics(&self) -> ObserverDiagnostics {
        // A Python observer reports no diagnostics (its `Run.det` column is 0, as it was).
        ObserverDiagnostics::NONE
    }
    fn reset(&mut self, x_hat0: &StateVector) {
        self.x = *x_hat0;
        let x = *x_hat0;
        // A failure here is kept and raised after the run; the loop goes on from `x_hat0`.
        let _ = self.call(|py, o| {
            let v = crate::convert::vector(py, x.as_slice())?;
            o.call_method1(py, "reset", (v,)).map(drop)
        });
    }
}

/// A Python object with `torque(x_hat) -> [Γ1, Γ2]` (N·m) as the three-link biped's controller.
/// Its outputs `h(x)` (what the loop reports and times, the paper's `T_C`) are the gait's
/// virtual constraints, those of the decoupling controller on the same model and gait.
#[derive(Debug)]
pub struct PyController {
    obj: Py<PyAny>,
    outputs: DecouplingController,
    raised: Raised,
}

impl PyController {
    /// Wraps `obj`, with the gait's outputs from `outputs`.
    pub fn new(obj: Py<PyAny>, outputs: DecouplingController, raised: Raised) -> Self {
        Self {
            obj,
            outputs,
            raised,
        }
    }
}

impl Controller<ThreeLinkBiped> for PyController {
    fn name(&self) -> &'static str {
        "python"
    }
    fn torque(&mut self, x_hat: &StateVector) -> Result<ControlOutput<Vector2<f64>>, ControlError> {
        let x = *x_hat;
        let r = Python::attach(|py| -> PyResult<[f64; 2]> {
            let v = crate::convert::vector(py, x.as_slice())?;
            let t: Vec<f64> = self.obj.call_method1(py, "torque", (v,))?.extract(py)?;
            match t.as_slice() {
                [a, b] => Ok([*a, *b]),
                _ => Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "torque() must return 2 numbers [torque1, torque2] (N.m), got {}",
                    t.len()
                ))),
            }
        });
        let t = match r {
            Ok(t) if t.iter().all(|v| v.is_finite()) => t,
            Ok(t) => {
                keep(
                    &self.raised,
                    pyo3::exceptions::PyValueError::new_err(format!(
                        "torque() returned a non-finite torque {t:?}"
                    )),
                );
                return Err(ControlError::NonFinite);
            }
            Err(e) => {
                keep(&self.raised, e);
                return Err(ControlError::NonFinite);
            }
        };
        let torque = Vector2::new(t[0], t[1]);
        Ok(ControlOutput {
            torque,
            demanded: torque,
            saturated: false,
            v: self.outputs.output(x_hat),
            vdot: Vector2::zeros(),
        })
    }
    fn outputs(&self, x: &StateVector) -> Vector2<f64> {
        Controller::outputs(&self.outputs, x)
    }
    fn zero_dynamics_point(&self, stance_leg_rate: f64) -> Option<StateVector> {
        self.outputs.zero_dynamics_point(stance_leg_rate)
    }
    fn reset(&mut self) {
        let r = Python::attach(|py| -> PyResult<()> {
            if self.obj.bind(py).hasattr("reset")? {
                self.obj.call_method0(py, "reset")?;
            }
            Ok(())
        });
        if let Err(e) = r {
            keep(&self.raised, e);
        }
    }
}
