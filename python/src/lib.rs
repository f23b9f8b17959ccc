//! `biped_observer._core`: the native module of the Python package `biped_observer`
//! (issue 15). The pure-Python layer (`python/biped_observer/__init__.py`) re-exports it.
//!
//! Every entry point takes its options as the command line's flags (`friction=2.0` is
//! `--friction=2`), parses them with the CLI's own parser and checks them with the CLI's own
//! code (`biped::config`), so a bad value raises `ValueError` with the message `biped` prints.
//! The analyses run the CLI's command in-process with `--json` (and `--out` into a temporary
//! directory where the command writes CSV), so their numbers and fingerprints are the command
//! line's, byte for byte. The GIL is released while Rust computes; a panic is caught at the
//! boundary and raised as `RuntimeError` (`guarded`).

mod analyses;
mod convert;
mod run;
mod scenario;
mod user;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// The CLI's errors as Python's: bad input (the CLI's exit code 2) is `ValueError`, anything
/// else `RuntimeError`, each with the CLI's message.
pub(crate) fn to_py_err(e: anyhow::Error) -> PyErr {
    match e.downcast_ref::<biped::BadInput>() {
        Some(b) => PyValueError::new_err(b.to_string()),
        None => PyRuntimeError::new_err(format!("{e:#}")),
    }
}

/// Runs `f` with a panic turned into an error: no panic unwinds into the interpreter (pyo3
/// would raise its `PanicException`, a `BaseException` that `except Exception` does not catch).
pub(crate) fn guarded<T>(f: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let what = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "no message".into());
            Err(anyhow::anyhow!("internal error (a panic in biped): {what}"))
        }
    }
}

/// The command line `biped ARGS..`, parsed by the CLI's parser; a parse error is the CLI's
/// message as `ValueError`.
pub(crate) fn parse_cli(args: &[String]) -> PyResult<biped::cli::Command> {
    use clap::Parser;
    let argv = std::iter::once("biped".to_string()).chain(args.iter().cloned());
    match biped::cli::Cli::try_parse_from(argv) {
        Ok(c) => Ok(c.command),
        Err(e) => {
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("invalid arguments");
            Err(PyValueError::new_err(
                first.strip_prefix("error: ").unwrap_or(first).to_string(),
            ))
        }
    }
}

/// The options of a call as command-line flags: `name=value` becomes `--name=value` (with `_`
/// as `-`), `None` is left out, `True` is the bare flag, `False` is left out.
pub(crate) fn flags(options: Option<&Bound<'_, pyo3::types::PyDict>>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    let Some(options) = options else {
        return Ok(out);
    };
    for (k, v) in options.iter() {
        let name: String = k.extract()?;
        let flag = format!("--{}", name.trim_end_matches('_').replace('_', "-"));
        if v.is_none() {
            continue;
        }
        if let Ok(b) = v.cast::<pyo3::types::PyBool>() {
            if b.is_true() {
                out.push(flag);
            }
            continue;
        }
        out.push(format!("{flag}={}", v.str()?.to_cow()?));
    }
    Ok(out)
}

/// The native module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<run::Run>()?;
    m.add_class::<user::Measurement>()?;
    m.add_function(wrap_pyfunction!(run::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::inspect, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::observability, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::poincare, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::return_map, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::basin, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::benchmark, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::observers, m)?)?;
    m.add_function(wrap_pyfunction!(analyses::builtin_scenarios, m)?)?;
    Ok(())
}
