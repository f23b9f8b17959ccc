//! The analyses: the CLI's commands run in-process, their `--json` document (and the CSV
//! tables they write with `--out`) returned as Python values.

use crate::convert::{csv_to_columns, json_to_py};
use crate::run::UserObserver;
use crate::scenario::Scenario;
use crate::user::{PyObserver, Raised};
use biped::cli::{Command, Progress};
use biped::config::{self, AnyScenario};
use biped_core::analysis::basin::{self as core_basin, BasinScenario, GridShape};
use biped_core::prepared::RobotScenario;
use biped_core::simulate::Feedback;
use pyo3::IntoPyObjectExt;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// Runs a parsed command with the GIL released and its standard output captured; returns the
/// JSON document it printed and the CSV files it wrote into `out` (by file stem).
fn run_command(
    py: Python<'_>,
    command: Command,
    out: Option<&std::path::Path>,
) -> PyResult<(serde_json::Value, Vec<(String, String)>)> {
    let (r, bytes) = py.detach(|| {
        biped::output::capture(|| {
            crate::guarded(|| biped::commands::run(biped::cli::Cli { command }))
        })
    });
    r.map_err(crate::to_py_err)?;
    let text = String::from_utf8_lossy(&bytes);
    let doc: serde_json::Value = serde_json::from_str(text.trim()).map_err(|e| {
        pyo3::exceptions::PyRuntimeError::new_err(format!(
            "internal error: the command's JSON does not parse: {e}"
        ))
    })?;
    let mut tables = Vec::new();
    if let Some(dir) = out {
        let mut names: Vec<std::path::PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| {
                pyo3::exceptions::PyRuntimeError::new_err(format!("{}: {e}", dir.display()))
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "csv"))
            .collect();
        names.sort();
        for p in names {
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let text = std::fs::read_to_string(&p).map_err(|e| {
                pyo3::exceptions::PyRuntimeError::new_err(format!("{}: {e}", p.display()))
            })?;
            tables.push((stem, text));
        }
    }
    Ok((doc, tables))
}

/// The document with each CSV table added under its file's stem (`basin`, `lambda`,
/// `determinants`, `benchmark`, `benchmark-runs`), as a dict of numpy columns.
fn to_result(
    py: Python<'_>,
    doc: &serde_json::Value,
    tables: &[(String, String)],
) -> PyResult<Py<PyAny>> {
    let r = json_to_py(py, doc)?;
    if let Ok(d) = r.bind(py).cast::<PyDict>() {
        for (stem, text) in tables {
            d.set_item(stem, csv_to_columns(py, text)?)?;
        }
    }
    Ok(r)
}

fn temp_dir() -> PyResult<tempfile_dir::Dir> {
    tempfile_dir::Dir::new().map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
}

/// A scratch directory removed when dropped.
mod tempfile_dir {
    /// A directory under the system's temporary directory, removed with its files on drop.
    #[derive(Debug)]
    pub struct Dir(pub std::path::PathBuf);
    impl Dir {
        pub fn new() -> std::io::Result<Self> {
            use std::sync::atomic::{AtomicU64, Ordering};
            static N: AtomicU64 = AtomicU64::new(0);
            let p = std::env::temp_dir().join(format!(
                "biped-observer-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&p)?;
            Ok(Self(p))
        }
    }
    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The model at a state: `D`, `C`, `G`, `B` (numpy arrays), the swing foot and hip positions
/// (m), its height, the energies (J) and the impact map, as `biped inspect --json`.
///
/// `q` and `qdot`: `[δ1, δ2, ψ]` (rad) and `[δ̇1, δ̇2, ψ̇]` (rad/s) for the three-link biped,
/// `[θ_st, θ_sw]` and their rates for the compass gait (`scenario`'s robot; default: the
/// paper's three-link model).
#[pyfunction]
#[pyo3(signature = (q, qdot, scenario=None))]
pub fn inspect(
    py: Python<'_>,
    q: Vec<f64>,
    qdot: Vec<f64>,
    scenario: Option<PyRef<'_, Scenario>>,
) -> PyResult<Py<PyAny>> {
    let join = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let argv = vec![
        "inspect".to_string(),
        format!("--q={}", join(&q)),
        format!("--qdot={}", join(&qdot)),
        "--json".to_string(),
    ];
    let Command::Inspect(mut a) = crate::parse_cli(&argv)? else {
        unreachable!("`inspect` parses as the inspect command")
    };
    a.value = scenario.map(|s| s.inner.clone());
    let (doc, _) = run_command(py, Command::Inspect(a), None)?;
    to_result(py, &doc, &[])
}

/// The determinants of the observability maps along a nominal step (Figs. 2, 9, 10), as
/// `biped observability --json`, with the samples (`determinants`: `t_s` and one column per
/// map, as `determinants.csv`).
#[pyfunction]
#[pyo3(signature = (scenario, warmup=30))]
pub fn observability(
    py: Python<'_>,
    scenario: PyRef<'_, Scenario>,
    warmup: i64,
) -> PyResult<Py<PyAny>> {
    let dir = temp_dir()?;
    let argv = vec![
        "observability".to_string(),
        format!("--warmup={warmup}"),
        format!("--out={}", dir.0.display()),
        "--json".to_string(),
    ];
    let Command::Observability(mut a) = crate::parse_cli(&argv)? else {
        unreachable!("`observability` parses as the observability command")
    };
    a.scenario = scenario.args();
    let (doc, tables) = run_command(py, Command::Observability(a), Some(&dir.0))?;
    to_result(py, &doc, &tables)
}

/// Refuses a Python observer where the analysis takes only registered ones.
fn registered_only(user: &UserObserver, what: &str) -> PyResult<()> {
    if user.is_some() {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "{what}: observer= takes a registered observer's name here (a Python observer goes through simulate and basin)"
        )));
    }
    Ok(())
}

/// The restricted Poincaré map λ of section IV.2.2 (Fig. 7) on a grid of `θ̂̇1(T_I⁰)` from
/// `from_` to `to` (rad/s), its fixed point and slope, as `biped poincare --json`, with the
/// grid (`lambda`: `thetadot1_initial_rad_per_s`, `thetadot1_rad_per_s`, `lambda`). `psi_error`
/// (rad) and `dpsi_error` (rad/s) are the real state's error at `T_I⁰` (default: the
/// scenario's); `options` the CLI's loop flags.
#[pyfunction]
#[pyo3(signature = (scenario, observer=None, from_=-3.0, to=-0.5, points=51, psi_error=None, dpsi_error=None, **options))]
#[allow(clippy::too_many_arguments)]
pub fn poincare(
    py: Python<'_>,
    scenario: PyRef<'_, Scenario>,
    observer: Option<&Bound<'_, PyAny>>,
    from_: f64,
    to: f64,
    points: i64,
    psi_error: Option<f64>,
    dpsi_error: Option<f64>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Py<PyAny>> {
    let dir = temp_dir()?;
    let mut argv = vec![
        "poincare".to_string(),
        format!("--from={from_:?}"),
        format!("--to={to:?}"),
        format!("--points={points}"),
        format!("--out={}", dir.0.display()),
        "--json".to_string(),
    ];
    if let Some(e) = psi_error {
        argv.push(format!("--psi-error={e:?}"));
    }
    if let Some(e) = dpsi_error {
        argv.push(format!("--dpsi-error={e:?}"));
    }
    argv.extend(crate::flags(options)?);
    registered_only(&UserObserver::from_arg(observer, &mut argv)?, "poincare")?;
    let Command::Poincare(mut a) = crate::parse_cli(&argv)? else {
        unreachable!("`poincare` parses as the poincare command")
    };
    a.scenario = scenario.args();
    let (doc, tables) = run_command(py, Command::Poincare(a), Some(&dir.0))?;
    to_result(py, &doc, &tables)
}

/// The full return map on the impact surface: its fixed point, Jacobian and eigenvalues, as
/// `biped return-map --json`; `options` the CLI's loop flags.
#[pyfunction]
#[pyo3(signature = (scenario, observer=None, **options))]
pub fn return_map(
    py: Python<'_>,
    scenario: PyRef<'_, Scenario>,
    observer: Option<&Bound<'_, PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Py<PyAny>> {
    let mut argv = vec!["return-map".to_string(), "--json".to_string()];
    argv.extend(crate::flags(options)?);
    registered_only(&UserObserver::from_arg(observer, &mut argv)?, "return_map")?;
    let Command::ReturnMap(mut a) = crate::parse_cli(&argv)? else {
        unreachable!("`return-map` parses as the return-map command")
    };
    a.scenario = scenario.args();
    let (doc, _) = run_command(py, Command::ReturnMap(a), None)?;
    to_result(py, &doc, &[])
}

/// A Python callable `progress(done, total)`, called from the sweep's workers.
fn progress_of(progress: Option<&Bound<'_, PyAny>>, raised: &Raised) -> Option<Progress> {
    let f = progress.filter(|p| !p.is_none())?.clone().unbind();
    let raised = raised.clone();
    Some(Progress(std::sync::Arc::new(move |done, total| {
        Python::attach(|py| {
            if let Err(e) = f.call1(py, (done, total))
                && let Ok(mut r) = raised.lock()
                && r.is_none()
            {
                *r = Some(e);
            }
        })
    })))
}

/// The basin of attraction over initial estimation errors (Fig. 8), walked in parallel (one
/// loop per worker thread, as the CLI), as `biped basin --json`, with the points (`basin`:
/// `index`, `psi_rad`, `dpsi_rad_per_s`, `thetadot1_rad_per_s`, `converged`, `steps`,
/// `outcome`, as basin.csv; RABBIT's and the compass gait's name their own axes). `grid` is
/// the robot's (`biped basin --help`; the three-link biped's `"NPSIxNDPSIxNTHETA"`, ψ in
/// [0.8, 1.2] ψ_d, ψ̇ in [-0.1, 0.1] rad/s, θ̂̇1 in [-3, -0.5] rad/s, default 5x5x11; the
/// compass gait's is 2-D, default 20x20); `progress(done,
/// total)` is called as points complete. A Python observer is given as a class (or factory):
/// every worker makes its own.
#[pyfunction]
#[pyo3(signature = (scenario, observer=None, grid=None, max_steps=25, progress=None, **options))]
#[allow(clippy::too_many_arguments)]
pub fn basin(
    py: Python<'_>,
    scenario: PyRef<'_, Scenario>,
    observer: Option<&Bound<'_, PyAny>>,
    grid: Option<&str>,
    max_steps: i64,
    progress: Option<&Bound<'_, PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Py<PyAny>> {
    let dir = temp_dir()?;
    let mut argv = vec!["basin".to_string()];
    argv.extend(grid.map(|g| format!("--grid={g}")));
    argv.extend([
        format!("--max-steps={max_steps}"),
        format!("--out={}", dir.0.display()),
        "--json".to_string(),
    ]);
    argv.extend(crate::flags(options)?);
    let user = UserObserver::from_arg(observer, &mut argv)?;
    let Command::Basin(mut a) = crate::parse_cli(&argv)? else {
        unreachable!("`basin` parses as the basin command")
    };
    a.scenario = scenario.args();
    let raised: Raised = Default::default();
    a.progress = progress_of(progress, &raised);
    if let UserObserver::Instance(_) = user {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "basin: a Python observer is given as its class (or a factory): the sweep's workers each make their own",
        ));
    }
    let r = if user.is_some() {
        user_basin(py, a, &user, &raised)
    } else {
        let (doc, tables) = run_command(py, Command::Basin(a), Some(&dir.0))?;
        to_result(py, &doc, &tables)
    };
    if let Some(e) = raised.lock().ok().and_then(|mut r| r.take()) {
        return Err(e);
    }
    r
}

/// The basin sweep with a Python observer: the CLI's grid, starting points, cycle and
/// judgement (`biped_core::analysis::basin`), the loops' observer from the factory. It has no
/// fingerprint (the observer's code is in no record).
fn user_basin(
    py: Python<'_>,
    a: biped::cli::BasinArgs,
    user: &UserObserver,
    raised: &Raised,
) -> PyResult<Py<PyAny>> {
    let UserObserver::Factory(factory) = user else {
        unreachable!("an instance was refused, none goes to the CLI")
    };
    let mut sc = match config::load_any(&a.scenario).map_err(crate::to_py_err)? {
        AnyScenario::ThreeLink(sc) => *sc,
        AnyScenario::CompassGait(_) => {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "the compass gait is passive (no observer): observer= has nothing to act on",
            ));
        }
        AnyScenario::Rabbit(sc) => {
            return Err(crate::to_py_err(config::refuse_rabbit(&sc, "basin")));
        }
    };
    let prepared = crate::guarded(|| {
        let mut run = a.run.clone();
        crate::run::observer_flags(true, &sc, &mut run)?;
        let kind = config::apply(&mut sc, &run)?;
        let n = biped::commands::parse_grid(
            a.grid
                .as_deref()
                .unwrap_or(biped_core::scenario::Scenario::DEFAULT_GRID),
            biped_core::scenario::Scenario::GRID_AXES,
            biped_core::scenario::Scenario::DEFAULT_GRID,
        )?;
        if a.shard.is_some() {
            return Err(biped::bad_input(
                "--shard: a sweep with a Python observer runs in one process",
            ));
        }
        if a.max_steps == 0 || a.max_steps > 10_000 {
            return Err(biped::bad_input(format!(
                "--max-steps {}: must be in [1, 10000]",
                a.max_steps
            )));
        }
        let bad = |e| biped::bad_input(format!("scenario `{}`: {e}", sc.name));
        let p = sc.prepare(kind).map_err(bad)?;
        let grid = sc.basin_grid(&n, a.max_steps).map_err(bad)?;
        Ok((p, grid))
    })
    .map_err(crate::to_py_err)?;
    let (prepared, grid) = prepared;
    let factory = factory.clone_ref(py);
    let progress = a.progress.clone();
    let total = grid.len();
    let count = std::sync::atomic::AtomicUsize::new(0);
    let (cycle, walked) = py
        .detach(|| {
            crate::guarded(|| {
                let x0 = sc.initial_estimate().to_vector();
                let make = || {
                    let mut lp = prepared.closed_loop();
                    let obs = Python::attach(|py| match factory.call0(py) {
                        Ok(o) => PyObserver::new(py, o, x0, raised.clone()),
                        Err(e) => {
                            if let Ok(mut r) = raised.lock()
                                && r.is_none()
                            {
                                *r = Some(e);
                            }
                            PyObserver::failed(x0, raised.clone())
                        }
                    });
                    lp.feedback = Feedback::Observer(Box::new(obs));
                    lp
                };
                let indices: Vec<usize> = (0..grid.len()).collect();
                // The CLI's starting points (the controller's zero dynamics, eq. 30) and cycle.
                let (cycle, walked) = rayon::join(
                    || sc.basin_cycle(),
                    || {
                        core_basin::walk_grid_with(&prepared, &make, &grid, &indices, &|_| {
                            if let Some(p) = &progress {
                                let n =
                                    count.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                                (p.0)(n, total);
                            }
                        })
                    },
                );
                let bad = |e| biped::bad_input(format!("scenario `{}`: {e}", sc.name));
                Ok((
                    cycle.map_err(bad)?.unwrap_or(f64::NAN),
                    walked.map_err(bad)?,
                ))
            })
        })
        .map_err(crate::to_py_err)?;
    let pts: Vec<core_basin::BasinPoint> = walked
        .iter()
        .map(|w| core_basin::judge(&sc, &grid, cycle, w))
        .collect();
    let converged = pts.iter().filter(|p| p.converged).count();
    let doc = serde_json::json!({
        "scenario": sc.name,
        "observer": "python",
        "grid": grid,
        "cycle_thetadot1": cycle.is_finite().then_some(cycle),
        "cycle_found": cycle.is_finite(),
        "points": pts.len(),
        "converged": converged,
        "share": converged as f64 / pts.len().max(1) as f64,
        "fingerprint": null,
    });
    let r = json_to_py(py, &doc)?;
    // The columns of basin.csv, as the CLI's sweep gives them.
    let records: Vec<serde_json::Value> = pts
        .iter()
        .map(|p| {
            let mut r = serde_json::Map::new();
            r.insert("index".into(), p.index.into());
            for (name, v) in biped_core::scenario::Scenario::CSV_AXES
                .iter()
                .zip(&p.coordinates)
            {
                r.insert((*name).into(), (*v).into());
            }
            r.insert("converged".into(), p.converged.into());
            r.insert("steps".into(), p.steps.into());
            r.insert("outcome".into(), p.outcome.clone().into());
            serde_json::Value::Object(r)
        })
        .collect();
    let cols = crate::convert::records_to_columns(py, &records)?;
    r.bind(py).cast::<PyDict>()?.set_item("basin", cols)?;
    Ok(r)
}

/// The sensor benchmark (`biped benchmark --scenario S --json`) of the scenario's robot's
/// estimators: on the three-link biped (paper-smo) every registered estimator on every sensor
/// grade, friction, model error and guard, 8 seeds each; on RABBIT its own matrix
/// (`quick=True`: the reduced matrix, in seconds), with its tables (the three-link biped's
/// `benchmark`: the cells, `benchmark-runs`: every run; RABBIT's `rabbit-benchmark`).
#[pyfunction]
#[pyo3(signature = (scenario, quick=false))]
pub fn benchmark(
    py: Python<'_>,
    scenario: PyRef<'_, Scenario>,
    quick: bool,
) -> PyResult<Py<PyAny>> {
    let dir = temp_dir()?;
    let mut argv = vec![
        "benchmark".to_string(),
        format!("--out={}", dir.0.display()),
        "--json".to_string(),
    ];
    if quick {
        argv.push("--quick".into());
    }
    let Command::Benchmark(mut a) = crate::parse_cli(&argv)? else {
        unreachable!("`benchmark` parses as the benchmark command")
    };
    a.scenario = scenario.args();
    let (doc, tables) = run_command(py, Command::Benchmark(a), Some(&dir.0))?;
    to_result(py, &doc, &tables)
}

/// The registered observers: `name`, `label`, `description`, what each measures.
#[pyfunction]
pub fn observers(py: Python<'_>) -> PyResult<Py<PyAny>> {
    let l = PyList::empty(py);
    for e in biped_core::scenario::OBSERVERS {
        let d = PyDict::new(py);
        d.set_item("name", e.name)?;
        d.set_item("label", e.label)?;
        d.set_item("description", e.description)?;
        d.set_item("measures", e.measures.describe())?;
        l.append(d)?;
    }
    l.into_py_any(py)
}

/// The built-in scenarios' names.
#[pyfunction]
pub fn builtin_scenarios(py: Python<'_>) -> PyResult<Py<PyAny>> {
    PyList::new(py, config::builtin_names())?.into_py_any(py)
}
