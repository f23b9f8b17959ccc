//! Output files: written to a temporary name and renamed, so a killed run leaves either the
//! old file or the new one, never half of one; deterministic CSV and JSON; the columns of a
//! recorded trajectory.

use anyhow::{Context, Result};
use biped_core::robots::three_link::StateVector;
use biped_core::simulate::Sample;
use nalgebra::Vector2;
use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically (temporary file in the same directory, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes to `path` atomically what `fill` writes into a buffered temporary file in the same
/// directory, then renames it: the content is produced as it is written, never held whole in
/// memory (a long run's summary.json is tens of megabytes).
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = temporary_for(path)?;
    let written = write_synced(&tmp, fill)
        .with_context(|| format!("cannot write {}", tmp.display()))
        .and_then(|()| {
            std::fs::rename(&tmp, path)
                .with_context(|| format!("cannot rename to {}", path.display()))
        });
    if written.is_err() {
        // Leave no half-written temporary file behind.
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// The temporary name `path` is written under before the rename (`.NAME.tmpPID` beside it),
/// after creating its directory.
pub fn temporary_for(path: &Path) -> Result<PathBuf> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    Ok(dir.join(format!(".{name}.tmp{}", std::process::id())))
}

/// Writes and flushes to disk, so the rename never exposes a file whose data is not there yet.
fn write_synced(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let mut w = BufWriter::new(File::create(path)?);
    fill(&mut w)?;
    w.into_inner().map_err(|e| e.into_error())?.sync_all()
}

/// Writes a value as pretty JSON with a trailing newline, atomically, serializing into the
/// file rather than into memory.
pub fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<()> {
    write_atomic_with(path, |w| {
        serde_json::to_writer_pretty(&mut *w, v)?;
        w.write_all(b"\n")
    })
}

std::thread_local! {
    /// The buffer of [`capture`] on this thread, if it is capturing.
    static CAPTURED: std::cell::RefCell<Option<Vec<u8>>> = const { std::cell::RefCell::new(None) };
}

/// What the commands print: the process's standard output, or on a thread inside [`capture`]
/// its buffer.
#[derive(Debug)]
pub struct Stdout;

impl Write for Stdout {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        let captured = CAPTURED.with_borrow_mut(|c| c.as_mut().map(|buf| buf.extend_from_slice(b)));
        match captured {
            Some(()) => Ok(b.len()),
            None => std::io::stdout().lock().write(b),
        }
    }
    fn write_all(&mut self, b: &[u8]) -> std::io::Result<()> {
        let captured = CAPTURED.with_borrow_mut(|c| c.as_mut().map(|buf| buf.extend_from_slice(b)));
        match captured {
            Some(()) => Ok(()),
            None => std::io::stdout().lock().write_all(b),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match CAPTURED.with_borrow(Option::is_some) {
            true => Ok(()),
            false => std::io::stdout().lock().flush(),
        }
    }
}

/// Runs `f` (a command) with what it prints on this thread kept instead of written to standard
/// output, and returns both: the Python package reads a command's `--json` document this way,
/// so its results are the command line's bytes.
pub fn capture<T>(f: impl FnOnce() -> T) -> (T, Vec<u8>) {
    let outer = CAPTURED.with_borrow_mut(|c| c.replace(Vec::new()));
    let r = f();
    let bytes = CAPTURED
        .with_borrow_mut(|c| std::mem::replace(c, outer))
        .unwrap_or_default();
    (r, bytes)
}

/// Prints a value as one line of compact JSON on standard output, serializing into the stream
/// rather than into a string.
pub fn print_json<T: Serialize>(v: &T) -> Result<()> {
    let stdout_error = |e: std::io::Error| anyhow::anyhow!("cannot write to standard output: {e}");
    let mut out = BufWriter::new(Stdout);
    serde_json::to_writer(&mut out, v).map_err(|e| {
        // A value that fails to serialize (a spooled record that cannot be read back) says why
        // itself; only the stream's own failures are standard output's.
        if e.is_io() {
            stdout_error(e.into())
        } else {
            anyhow::anyhow!("{e}")
        }
    })?;
    writeln!(out)
        .and_then(|()| out.flush())
        .map_err(stdout_error)
}

/// Builds a CSV in memory from a header and rows, then writes it atomically.
pub fn write_csv(
    path: &Path,
    header: &[&str],
    rows: impl IntoIterator<Item = Vec<f64>>,
) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    for r in rows {
        w.write_record(r.iter().map(|v| fmt_num(*v)))?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("csv: {e}"))?;
    write_atomic(path, &bytes)
}

/// Compares the header line of `text`, the CSV read from `path`, with `current`, the header
/// this version writes: `Ok(false)` if it is `current`, `Ok(true)` if it is `legacy`, the header
/// of the same columns in the same order written before the columns named their units. Any
/// other first line is bad input naming the file, the line found and the header expected.
pub fn check_csv_header(path: &Path, text: &str, current: &str, legacy: &str) -> Result<bool> {
    let first = text.lines().next().unwrap_or("");
    if first == current {
        Ok(false)
    } else if first == legacy {
        Ok(true)
    } else {
        Err(crate::bad_input(format!(
            "{}: header `{first}`, expected `{current}` (or `{legacy}`, as written before the columns named their units)",
            path.display()
        )))
    }
}

/// Renames the columns of the CSV at `path` if it has the `legacy` header (see
/// [`check_csv_header`]): the header line becomes `current` and the rows are kept byte for byte,
/// which is what this version writes for the same result. Nothing changes if the header is
/// already `current`; any other header is refused.
pub fn upgrade_csv_header(path: &Path, current: &str, legacy: &str) -> Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    if check_csv_header(path, &text, current, legacy)? {
        let rows = &text[legacy.len()..];
        write_atomic(path, format!("{current}{rows}").as_bytes())?;
        eprintln!(
            "note: {}: the header of an earlier version renamed to `{current}` (the rows are unchanged)",
            path.display()
        );
    }
    Ok(())
}

/// Deterministic number formatting: shortest round-trip representation, `NaN` never written
/// silently (it becomes an empty field).
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        String::new()
    } else if v != 0.0 && (v.abs() < 1e-4 || v.abs() >= 1e15) {
        // Shortest round-trip form in scientific notation for tiny and huge values.
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Header of `trajectory.csv` (`biped simulate --out`), whose columns the reproduce figures
/// of whole walks reuse. Each column names its unit after the quantity (`_s`, `_rad`,
/// `_rad_per_s`, `_N_m`, `_m`; docs/conventions.md, "CSV columns"); `step` is a count and
/// `det`, the determinant of the observability map the observer uses (s⁻³ or s⁻⁴ depending on
/// the map, 0 with true-state feedback), has no single unit and is dimensionless by convention.
pub const TRAJECTORY_HEADER: [&str; 22] = [
    "t_s",
    "step",
    "ddelta1_rad_per_s",
    "ddelta2_rad_per_s",
    "dpsi_rad_per_s",
    "delta1_rad",
    "delta2_rad",
    "psi_rad",
    "ddelta1_hat_rad_per_s",
    "ddelta2_hat_rad_per_s",
    "dpsi_hat_rad_per_s",
    "delta1_hat_rad",
    "delta2_hat_rad",
    "psi_hat_rad",
    "torque1_N_m",
    "torque2_N_m",
    "v1_rad",
    "v2_rad",
    "det",
    "swing_foot_height_m",
    "psi_error_rad",
    "dpsi_error_rad_per_s",
];

/// Header of `determinants.csv` (`biped observability --out`) and of the reproduce figures'
/// determinant CSVs (Figs. 2, 9, 10). A Jacobian determinant's unit is the product of its map's
/// row units over the product of the state's, `(rad/s)³ rad³`: every map is four state
/// components plus two computed rows, `δ̈1, δ̈2` (rad/s²) in Φ and Φ33, which gives `s⁻³`, and
/// `δ̈1, δ1⁽³⁾` (rad/s², rad/s³) in Φ42, which gives `s⁻⁴` (docs/conventions.md).
pub const DETERMINANTS_HEADER: [&str; 4] = [
    "t_s",
    "det_phi_per_s3",
    "det_phi33_per_s3",
    "det_phi42_per_s4",
];

/// One row of trajectory.csv.
pub fn trajectory_row(s: &Sample<StateVector, Vector2<f64>>) -> Vec<f64> {
    let mut r = vec![s.t, s.step as f64];
    r.extend_from_slice(s.x.as_slice());
    r.extend_from_slice(s.x_hat.as_slice());
    r.extend_from_slice(s.torque.as_slice());
    r.extend_from_slice(s.v.as_slice());
    r.push(s.diagnostics.det_or_zero());
    r.push(s.swing_foot_height);
    // Angles are 2π-periodic: the error is their difference taken into [-π, π).
    r.push(biped_core::robots::angle_diff(s.x[5], s.x_hat[5]));
    r.push(s.x[2] - s.x_hat[2]);
    r
}

/// Why a run reports no period-one cycle: too few steps to compare, a run that did not walk
/// to its end (a fall has no cycle, whatever its last two steps), or two last steps that
/// differ (`differ` says by how much).
pub fn no_cycle_message(
    outcome: &biped_core::simulate::Outcome,
    steps: usize,
    differ: &str,
) -> String {
    if *outcome != biped_core::simulate::Outcome::Walking {
        format!(
            "no limit cycle: the run ended ({}) after {steps} step(s)",
            outcome.name()
        )
    } else if steps < 2 {
        format!("no limit cycle can be read off {steps} step(s): two are needed")
    } else {
        format!("no period-one cycle detected ({differ})")
    }
}

/// A progress bar of `len` units in the style `template`, drawn on standard error (where
/// indicatif draws) when that is a terminal, hidden otherwise (a pipe, a file, the tests),
/// where it costs nothing.
pub fn progress_bar(len: u64, template: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(len)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// Header of lambda.csv, each quantity with its unit (docs/conventions.md, "CSV columns").
pub const LAMBDA_HEADER: [&str; 3] = [
    "thetadot1_initial_rad_per_s",
    "thetadot1_rad_per_s",
    "lambda_rad_per_s",
];
