//! `Scenario`: a validated scenario of any registered robot.

use biped::config::{self, AnyScenario};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// A scenario: the robot, its model, gait, controller and observer gains, the simulation
/// settings and the initial states, as in a `scenarios/*.toml` file (SI units, angles in rad).
///
/// Build one with `Scenario.builtin(name)` or `Scenario.from_toml(path_or_text)`; it is
/// validated as `biped` validates a file, and immutable: `replace(**overrides)` gives a new one.
#[pyclass(module = "biped_observer._core", frozen)]
#[derive(Clone, Debug)]
pub struct Scenario {
    pub(crate) inner: AnyScenario,
}

impl Scenario {
    fn toml_value(&self) -> PyResult<toml::Value> {
        let v = match &self.inner {
            AnyScenario::ThreeLink(s) => toml::Value::try_from(&**s),
            AnyScenario::CompassGait(s) => toml::Value::try_from(&**s),
            AnyScenario::Rabbit(s) => toml::Value::try_from(&**s),
        };
        v.map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// The scenario as `ScenarioArgs` carry it to a command.
    pub(crate) fn args(&self) -> biped::cli::ScenarioArgs {
        biped::cli::ScenarioArgs {
            scenario: None,
            config: None,
            value: Some(self.inner.clone()),
        }
    }
}

/// A Python value as a TOML one (bool, int, float, str, lists of them).
fn to_toml(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if let Ok(b) = v.cast::<pyo3::types::PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if let Ok(i) = v.extract::<i64>()
        && v.cast::<pyo3::types::PyFloat>().is_err()
    {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(toml::Value::String(s));
    }
    if let Ok(l) = v.try_iter() {
        let items: Vec<toml::Value> = l
            .map(|x| x.and_then(|x| to_toml(key, &x)))
            .collect::<PyResult<_>>()?;
        return Ok(toml::Value::Array(items));
    }
    Err(PyValueError::new_err(format!(
        "replace: `{key}` = {}: must be a number, a string, a bool or a list of them",
        v.repr()?
    )))
}

#[pymethods]
impl Scenario {
    /// A built-in scenario: `paper-smo` (section IV.2.1), `paper-step-by-step` (IV.3.2) or
    /// `compass-gait` (Drake's passive walker). Unknown names raise `ValueError`.
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        let args = biped::cli::ScenarioArgs {
            scenario: Some(name.to_string()),
            config: None,
            value: None,
        };
        let inner = config::load_any(&args).map_err(crate::to_py_err)?;
        Ok(Self { inner })
    }

    /// A scenario from a TOML file (a `str` or `os.PathLike` path) or from TOML text (a `str`
    /// holding a newline or a `=`); unknown keys, wrong types and invalid values raise
    /// `ValueError` with the file's line and column, as `biped --config` reports them.
    #[staticmethod]
    fn from_toml(path_or_text: &Bound<'_, PyAny>) -> PyResult<Self> {
        let text_given = path_or_text
            .extract::<String>()
            .ok()
            .filter(|s| s.contains('\n') || s.contains('='));
        let inner = match text_given {
            Some(text) => config::load_text(&text, "<toml text>"),
            None => {
                let path: std::path::PathBuf = path_or_text.extract()?;
                config::load_any(&biped::cli::ScenarioArgs {
                    scenario: None,
                    config: Some(path),
                    value: None,
                })
            }
        }
        .map_err(crate::to_py_err)?;
        Ok(Self { inner })
    }

    /// The scenario as TOML text: what `biped scenario NAME` prints, and what `--config`
    /// (or `Scenario.from_toml`) reads back to the same scenario.
    fn to_toml(&self) -> PyResult<String> {
        match &self.inner {
            AnyScenario::ThreeLink(s) => toml::to_string(&**s),
            AnyScenario::CompassGait(s) => toml::to_string(&**s),
            AnyScenario::Rabbit(s) => toml::to_string(&**s),
        }
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// A copy with the keys given as dotted paths changed, e.g.
    /// `sc.replace(**{"model.m3": 20.0, "gait.psi_d": -0.5})` (the keys of the scenario file,
    /// SI units, angles in rad). The result is validated as a file is: an unknown key, a wrong
    /// type or an invalid value raises `ValueError` naming it.
    #[pyo3(signature = (**overrides))]
    fn replace(&self, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut v = self.toml_value()?;
        let mut keys = Vec::new();
        if let Some(o) = overrides {
            for (k, x) in o.iter() {
                let key: String = k.extract()?;
                let value = to_toml(&key, &x)?;
                let parts: Vec<&str> = key.split('.').collect();
                let (last, path) = parts
                    .split_last()
                    .filter(|(l, _)| !l.is_empty())
                    .ok_or_else(|| {
                        PyValueError::new_err(format!("replace: `{key}`: an empty key"))
                    })?;
                let mut table = v
                    .as_table_mut()
                    .ok_or_else(|| PyValueError::new_err("replace: the scenario is not a table"))?;
                for (i, p) in path.iter().enumerate() {
                    let here = parts[..=i].join(".");
                    table = table
                        .get_mut(*p)
                        .and_then(toml::Value::as_table_mut)
                        .ok_or_else(|| {
                            PyValueError::new_err(format!(
                                "replace: `{key}`: the scenario has no table `{here}`"
                            ))
                        })?;
                }
                table.insert((*last).to_string(), value);
                keys.push(format!("{key}={}", x.repr()?));
            }
        }
        let text = toml::to_string(&v)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        let origin = format!("replace({})", keys.join(", "));
        let inner = config::load_text(&text, &origin).map_err(|e| {
            // The line and column are of the text written from the scenario, not the user's:
            // the key path that follows names the field.
            let msg = e.to_string();
            let rest = msg.strip_prefix(&origin).unwrap_or(&msg);
            let located = rest
                .strip_prefix(':')
                .and_then(|r| r.split_once(':'))
                .filter(|(l, _)| l.chars().all(|c| c.is_ascii_digit()))
                .and_then(|(_, r)| r.split_once(':'))
                .filter(|(c, _)| c.chars().all(|c| c.is_ascii_digit()));
            match (located, e.downcast_ref::<biped::BadInput>()) {
                (Some((_, tail)), Some(_)) => PyValueError::new_err(format!("{origin}:{tail}")),
                _ => crate::to_py_err(e),
            }
        })?;
        Ok(Self { inner })
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        match &self.inner {
            AnyScenario::ThreeLink(s) => s.name.clone(),
            AnyScenario::CompassGait(s) => s.name.clone(),
            AnyScenario::Rabbit(s) => s.name.clone(),
        }
    }

    /// The robot's registry name: `three-link`, `compass-gait` or `rabbit`.
    #[getter]
    fn robot(&self) -> &'static str {
        match &self.inner {
            AnyScenario::ThreeLink(_) => "three-link",
            AnyScenario::CompassGait(_) => "compass-gait",
            AnyScenario::Rabbit(_) => "rabbit",
        }
    }

    /// The scenario as nested dicts (the TOML file's tables).
    fn to_dict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let v = match &self.inner {
            AnyScenario::ThreeLink(s) => serde_json::to_value(&**s),
            AnyScenario::CompassGait(s) => serde_json::to_value(&**s),
            AnyScenario::Rabbit(s) => serde_json::to_value(&**s),
        }
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        crate::convert::json_to_py(py, &v)
    }

    /// The names `Scenario.builtin` accepts.
    #[staticmethod]
    fn builtins(py: Python<'_>) -> PyResult<Py<PyList>> {
        Ok(PyList::new(py, config::builtin_names())?.unbind())
    }

    fn __repr__(&self) -> String {
        format!("Scenario(name={:?}, robot={:?})", self.name(), self.robot())
    }

    fn __eq__(&self, other: &Self) -> PyResult<bool> {
        Ok(self.to_toml()? == other.to_toml()?)
    }
}
