//! Recording a run as it goes, in memory that does not grow with its length: `trajectory.csv`
//! is streamed to a temporary file that is renamed at the end, the step records are spooled (in
//! a small buffer, then in an anonymous temporary file) and read back for the outputs, and a
//! progress bar is drawn on a terminal.
//!
//! The loop's hooks cannot return errors ([`SimHooks`] is called from inside the physics), so
//! each writer keeps the first I/O error, stops writing, and [`RunRecorder::finish`] reports it
//! after the run, naming the path.

use crate::output::{fmt_num, temporary_for};
use anyhow::{Context, Result};
use biped_core::robots::OdeState;
use biped_core::simulate::{Sample, SimHooks, StepRecord};
use indicatif::ProgressBar;
use serde::ser::{Error as _, SerializeSeq};
use serde::{Serialize, Serializer};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The columns of one trajectory row, computed from a sample.
pub type RowFn<'a, S, U> = Box<dyn Fn(&Sample<S, U>) -> Vec<f64> + 'a>;

/// Writes one sample in `every` as a CSV row to a temporary file beside `path`, renamed to
/// `path` by [`Self::finish`]: a killed run never leaves half a trajectory under the final
/// name. The bytes are those of `output::write_csv` (the same `csv` writer settings and
/// [`fmt_num`]), so readers of trajectory.csv see no difference.
pub struct TrajectoryWriter<'a, S: OdeState, U: OdeState> {
    path: PathBuf,
    tmp: PathBuf,
    csv: Option<csv::Writer<File>>,
    row: RowFn<'a, S, U>,
    every: usize,
    seen: usize,
    error: Option<csv::Error>,
    renamed: bool,
}

impl<'a, S: OdeState, U: OdeState> TrajectoryWriter<'a, S, U> {
    /// Creates the temporary file (and the directory) and writes the header; `every >= 1`.
    pub fn create(
        path: &Path,
        header: &[&str],
        every: usize,
        row: RowFn<'a, S, U>,
    ) -> Result<Self> {
        let tmp = temporary_for(path)?;
        let file = File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
        let mut w = Self {
            path: path.to_path_buf(),
            tmp,
            csv: Some(csv::Writer::from_writer(file)),
            row,
            every: every.max(1),
            seen: 0,
            error: None,
            renamed: false,
        };
        if let Some(csv) = &mut w.csv
            && let Err(e) = csv.write_record(header)
        {
            // `w` is dropped on return, which removes the temporary file.
            return Err(w.failure(e));
        }
        Ok(w)
    }

    /// Writes the sample if it is one in `every`; after a failure, nothing more.
    fn sample(&mut self, s: &Sample<S, U>) {
        let keep = self.seen.is_multiple_of(self.every);
        self.seen += 1;
        if !keep || self.error.is_some() {
            return;
        }
        if let Some(csv) = &mut self.csv
            && let Err(e) = csv.write_record((self.row)(s).iter().map(|v| fmt_num(*v)))
        {
            self.error = Some(e);
        }
    }

    fn failure(&self, e: impl std::fmt::Display) -> anyhow::Error {
        anyhow::anyhow!(
            "cannot write {} (through its temporary file {}): {e}",
            self.path.display(),
            self.tmp.display()
        )
    }

    /// Reports the first error of the run, or flushes, syncs and renames the file into place.
    pub fn finish(mut self) -> Result<()> {
        if let Some(e) = self.error.take() {
            return Err(self.failure(e));
        }
        let Some(csv) = self.csv.take() else {
            return Err(self.failure("already finished"));
        };
        // Flushed and synced before the rename, so the final name never shows a file whose
        // data is not on disk yet.
        let synced = csv
            .into_inner()
            .map_err(|e| e.into_error())
            .and_then(|f| f.sync_all());
        if let Err(e) = synced {
            return Err(self.failure(e));
        }
        std::fs::rename(&self.tmp, &self.path)
            .with_context(|| format!("cannot rename to {}", self.path.display()))?;
        self.renamed = true;
        Ok(())
    }
}

impl<S: OdeState, U: OdeState> Drop for TrajectoryWriter<'_, S, U> {
    /// A run that failed or was never finished leaves no temporary file behind.
    fn drop(&mut self) {
        drop(self.csv.take());
        if !self.renamed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Encoded step records kept in memory before they go to the spool file: a run of a few hundred
/// steps never touches the disk for them, a longer one holds this much at most.
const SPILL_BYTES: usize = 64 * 1024;

/// Bytes of one spooled record of a robot with state type `S` (the encoding of the record that
/// decoding nothing gives, so the two cannot disagree).
fn record_bytes<S: OdeState>() -> usize {
    let mut v = Vec::new();
    encode(&decode::<S>(&[]), &mut v);
    v.len()
}

/// Appends a record to `out` as little-endian 64-bit words (floats by their bits, so they come
/// back exactly, NaN and infinities included).
fn encode<S: OdeState>(r: &StepRecord<S>, out: &mut Vec<u8>) {
    // Destructured without `..`: a field added to `StepRecord` does not compile here until it
    // is spooled too.
    let StepRecord {
        index,
        t_start,
        t_impact,
        duration,
        thetadot1_minus,
        x_minus,
        x_hat_minus,
        thetadot1_hat_minus,
        output_norm_at_impact,
        max_abs_torque,
        saturated_samples,
        step_length,
        swing_foot_height_at_impact,
        min_swing_foot_height,
        impulse,
        friction_ratio,
        impact_feasible,
        psi_error_at_impact,
        dpsi_error_at_impact,
        observer_converged_at,
        controller_converged_at,
        switched_at,
    } = r;
    let mut w = |v: u64| out.extend_from_slice(&v.to_le_bytes());
    w(*index as u64);
    for v in [*t_start, *t_impact, *duration, *thetadot1_minus] {
        w(v.to_bits());
    }
    for v in x_minus.as_slice().iter().chain(x_hat_minus.as_slice()) {
        w(v.to_bits());
    }
    for v in [*thetadot1_hat_minus, *output_norm_at_impact] {
        w(v.to_bits());
    }
    w(*saturated_samples as u64);
    for v in [
        *step_length,
        *swing_foot_height_at_impact,
        *min_swing_foot_height,
        impulse[0],
        impulse[1],
        *friction_ratio,
    ] {
        w(v.to_bits());
    }
    w(u64::from(*impact_feasible));
    for o in [
        max_abs_torque,
        psi_error_at_impact,
        dpsi_error_at_impact,
        observer_converged_at,
        controller_converged_at,
        switched_at,
    ] {
        w(u64::from(o.is_some()));
        w(o.unwrap_or(0.0).to_bits());
    }
}

/// The record [`encode`] wrote into `bytes` (`record_bytes::<S>()` long).
fn decode<S: OdeState>(bytes: &[u8]) -> StepRecord<S> {
    let mut words = bytes.chunks_exact(8).map(|c| {
        let mut a = [0u8; 8];
        a.copy_from_slice(c);
        u64::from_le_bytes(a)
    });
    let mut word = || words.next().unwrap_or(0);
    let index = word() as usize;
    let [t_start, t_impact, duration, thetadot1_minus] = [(); 4].map(|()| f64::from_bits(word()));
    let mut x_minus = S::zeros();
    let mut x_hat_minus = S::zeros();
    for v in x_minus.as_mut_slice() {
        *v = f64::from_bits(word());
    }
    for v in x_hat_minus.as_mut_slice() {
        *v = f64::from_bits(word());
    }
    let [thetadot1_hat_minus, output_norm_at_impact] = [(); 2].map(|()| f64::from_bits(word()));
    let saturated_samples = word() as usize;
    let [s, sw, msw, i0, i1, fr] = [(); 6].map(|()| f64::from_bits(word()));
    let impact_feasible = word() != 0;
    let [
        max_abs_torque,
        psi_error_at_impact,
        dpsi_error_at_impact,
        observer_converged_at,
        controller_converged_at,
        switched_at,
    ] = [(); 6].map(|()| {
        let some = word() != 0;
        let v = f64::from_bits(word());
        some.then_some(v)
    });
    StepRecord {
        index,
        t_start,
        t_impact,
        duration,
        thetadot1_minus,
        x_minus,
        x_hat_minus,
        thetadot1_hat_minus,
        output_norm_at_impact,
        max_abs_torque,
        saturated_samples,
        step_length: s,
        swing_foot_height_at_impact: sw,
        min_swing_foot_height: msw,
        impulse: [i0, i1],
        friction_ratio: fr,
        impact_feasible,
        psi_error_at_impact,
        dpsi_error_at_impact,
        observer_converged_at,
        controller_converged_at,
        switched_at,
    }
}

/// Keeps every step record of a run without holding them in memory: encoded into a buffer of
/// [`SPILL_BYTES`], which is appended to an anonymous temporary file in `dir` when full (the
/// system removes it however the process ends). The last two records stay at hand for the
/// limit-cycle check.
struct StepSpool<S: OdeState> {
    dir: PathBuf,
    buf: Vec<u8>,
    file: Option<File>,
    count: usize,
    recent: Vec<StepRecord<S>>,
    error: Option<std::io::Error>,
}

impl<S: OdeState> StepSpool<S> {
    fn new(dir: PathBuf) -> Self {
        Self {
            dir,
            buf: Vec::new(),
            file: None,
            count: 0,
            recent: Vec::with_capacity(3),
            error: None,
        }
    }

    fn push(&mut self, r: &StepRecord<S>) {
        self.count += 1;
        self.recent.push(r.clone());
        if self.recent.len() > 2 {
            self.recent.remove(0);
        }
        if self.error.is_some() {
            return;
        }
        encode(r, &mut self.buf);
        if self.buf.len() >= SPILL_BYTES
            && let Err(e) = self.spill()
        {
            self.error = Some(e);
        }
    }

    fn spill(&mut self) -> std::io::Result<()> {
        let file = match &mut self.file {
            Some(f) => f,
            None => self.file.insert(tempfile::tempfile_in(&self.dir)?),
        };
        file.write_all(&self.buf)?;
        self.buf.clear();
        Ok(())
    }

    fn finish(mut self) -> Result<Steps<S>> {
        if self.error.is_none() && self.file.is_some() && !self.buf.is_empty() {
            self.error = self.spill().err();
        }
        if let Some(e) = self.error {
            anyhow::bail!(
                "cannot spool the step records to a temporary file in {}: {e}",
                self.dir.display()
            );
        }
        Ok(Steps {
            dir: self.dir,
            buf: self.buf,
            file: self.file,
            count: self.count,
            recent: self.recent,
        })
    }
}

/// Every step record of a finished run, read back in order from where [`RunRecorder`] spooled
/// them. Serializes as the array of records (the `steps` of summary.json).
pub struct Steps<S: OdeState> {
    dir: PathBuf,
    buf: Vec<u8>,
    file: Option<File>,
    count: usize,
    recent: Vec<StepRecord<S>>,
}

impl<S: OdeState> Steps<S> {
    /// The last two records (fewer if the run walked fewer): what the limit cycle is judged on.
    pub fn recent(&self) -> &[StepRecord<S>] {
        &self.recent
    }

    /// The records in order, each read back from the spool.
    pub fn iter(&self) -> impl Iterator<Item = Result<StepRecord<S>>> + '_ {
        let mut reader = self.reader();
        let mut bytes = vec![0u8; record_bytes::<S>()];
        let mut failed = false;
        (0..self.count).map_while(move |_| {
            if failed {
                return None;
            }
            let r = match &mut reader {
                Ok(rd) => rd.read_exact(&mut bytes).map(|()| decode(&bytes)),
                Err(e) => Err(std::io::Error::new(e.kind(), e.to_string())),
            };
            failed = r.is_err();
            Some(r.with_context(|| {
                format!(
                    "cannot read back the step records spooled in {}",
                    self.dir.display()
                )
            }))
        })
    }

    fn reader(&self) -> std::io::Result<Box<dyn Read + '_>> {
        match &self.file {
            // Everything was appended to the file by `StepSpool::finish`.
            Some(f) => {
                let mut f: &File = f;
                f.seek(SeekFrom::Start(0))?;
                Ok(Box::new(std::io::BufReader::new(f)))
            }
            None => Ok(Box::new(self.buf.as_slice())),
        }
    }
}

impl<S: OdeState> std::fmt::Debug for Steps<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Steps")
            .field("count", &self.count)
            .field("on_disk", &self.file.is_some())
            .field("dir", &self.dir)
            .finish()
    }
}

impl<S: OdeState> Serialize for Steps<S> {
    fn serialize<Ser: Serializer>(&self, s: Ser) -> std::result::Result<Ser::Ok, Ser::Error> {
        let mut seq = s.serialize_seq(Some(self.count))?;
        for r in self.iter() {
            seq.serialize_element(&r.map_err(|e| Ser::Error::custom(format!("{e:#}")))?)?;
        }
        seq.end()
    }
}

/// Samples between two updates of the progress bar's simulated time (a step is thousands of
/// samples; formatting the time at each would cost more than the bar is worth).
const PROGRESS_SAMPLES: usize = 1024;

/// Steps walked of the requested number and the simulated time, on standard error when it is a
/// terminal; hidden otherwise (a pipe, a file, the tests), where it costs nothing.
struct Progress {
    bar: ProgressBar,
    samples: usize,
    /// Whether the bar draws, asked once: the loop asks at every sample whether the hooks want
    /// it, and indicatif's `is_hidden` takes a lock (1.6 % of a true-state walk's time).
    visible: bool,
}

impl Progress {
    fn new(steps: usize) -> Self {
        let bar = crate::output::progress_bar(
            steps as u64,
            // Within 80 columns for 100 000 steps and hours of simulated time.
            "simulate {bar:20} {pos}/{len} steps, {msg} s simulated, ETA {eta}",
        );
        bar.set_message("0.0");
        let visible = !bar.is_hidden();
        Self {
            bar,
            samples: 0,
            visible,
        }
    }

    fn sample(&mut self, t: f64) {
        self.samples += 1;
        if self.samples.is_multiple_of(PROGRESS_SAMPLES) {
            self.bar.set_message(format!("{t:.1}"));
        }
    }

    fn step(&mut self, t: f64) {
        self.bar.inc(1);
        self.bar.set_message(format!("{t:.1}"));
    }
}

/// The hooks of `biped simulate`: the trajectory written as it goes (when there is an output
/// directory), every step record spooled, the progress bar. Its memory does not depend on the
/// length of the run.
pub struct RunRecorder<'a, S: OdeState, U: OdeState> {
    trajectory: Option<TrajectoryWriter<'a, S, U>>,
    steps: StepSpool<S>,
    progress: Progress,
}

impl<'a, S: OdeState, U: OdeState> RunRecorder<'a, S, U> {
    /// For a run of `steps` steps; `out` is where long runs spool their step records (the
    /// output directory, so the data stays on the disk the user chose; the system's temporary
    /// directory without one).
    pub fn new(steps: usize, out: Option<&Path>) -> Self {
        let dir = out.map_or_else(std::env::temp_dir, Path::to_path_buf);
        Self {
            trajectory: None,
            steps: StepSpool::new(dir),
            progress: Progress::new(steps),
        }
    }

    /// Also streams the trajectory to `w`.
    pub fn with_trajectory(mut self, w: TrajectoryWriter<'a, S, U>) -> Self {
        self.trajectory = Some(w);
        self
    }

    /// Ends the progress bar, puts trajectory.csv in place and gives the step records; the
    /// first I/O error of the run, if any, naming its path.
    pub fn finish(self) -> Result<Steps<S>> {
        self.progress.bar.finish_and_clear();
        if let Some(t) = self.trajectory {
            t.finish()?;
        }
        self.steps.finish()
    }
}

impl<S: OdeState, U: OdeState> SimHooks<S, U> for RunRecorder<'_, S, U> {
    fn wants_samples(&self) -> bool {
        self.trajectory.is_some() || self.progress.visible
    }
    fn sample(&mut self, s: &Sample<S, U>) {
        if let Some(t) = &mut self.trajectory {
            t.sample(s);
        }
        self.progress.sample(s.t);
    }
    fn step(&mut self, r: &StepRecord<S>) {
        self.steps.push(r);
        self.progress.step(r.t_impact);
    }
}

/// Runs `run` twice, once into the in-memory `Recorder` written by `output::write_csv` (how
/// trajectory.csv was written before it was streamed) and once into a [`RunRecorder`], and
/// checks that the two files are the same bytes, for each decimation of `everies`.
#[cfg(test)]
pub(crate) fn assert_streamed_equals_kept<S: OdeState, U: OdeState>(
    everies: &[usize],
    header: &[&str],
    row: &dyn Fn(&Sample<S, U>) -> Vec<f64>,
    run: &mut dyn FnMut(&mut dyn SimHooks<S, U>) -> usize,
) {
    let dir = tempfile::tempdir().unwrap();
    for &every in everies {
        let kept = dir.path().join(format!("kept{every}.csv"));
        let streamed = dir.path().join(format!("streamed{every}.csv"));
        let mut rec = biped_core::simulate::Recorder::<S, U>::new(every);
        let done = run(&mut rec);
        crate::output::write_csv(&kept, header, rec.samples.iter().map(row)).unwrap();
        let mut stream = RunRecorder::new(done, Some(dir.path())).with_trajectory(
            TrajectoryWriter::create(&streamed, header, every, Box::new(row)).unwrap(),
        );
        assert_eq!(run(&mut stream), done, "the two runs walked as far");
        let steps = stream.finish().unwrap();
        let (a, b) = (
            std::fs::read(&kept).unwrap(),
            std::fs::read(&streamed).unwrap(),
        );
        assert!(
            a.len() > 1000,
            "a run of a few rows only ({} bytes)",
            a.len()
        );
        assert!(
            a == b,
            "--record-every {every}: the streamed trajectory differs from the kept one"
        );
        // The step records read back are the kept ones.
        let back: Vec<_> = steps.iter().map(|r| r.unwrap()).collect();
        assert_eq!(back, rec.steps);
    }
    // Nothing left behind but the files written.
    let mut names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names.len(), 2 * everies.len(), "{names:?}");
}

#[cfg(test)]
mod tests {
    use super::*;
    use biped_core::robots::three_link::StateVector;
    use biped_core::scenario::{FeedbackKind, Scenario};

    #[test]
    fn the_streamed_trajectory_is_the_kept_one_byte_for_byte() {
        let sc = Scenario::paper_smo();
        for kind in [FeedbackKind::TrueState, FeedbackKind::SMO] {
            let mut lp = sc.closed_loop(kind).unwrap();
            let x0 = sc.initial_true().to_vector();
            assert_streamed_equals_kept(
                &[1, 7, 10],
                &crate::output::TRAJECTORY_HEADER,
                &crate::output::trajectory_row,
                &mut |hooks| lp.run(&x0, 3, hooks).steps_completed,
            );
        }
    }

    fn record(i: usize) -> StepRecord<StateVector> {
        let k = i as f64;
        StepRecord {
            index: i,
            t_start: 0.4 * k,
            t_impact: 0.4 * k + 0.4,
            duration: 0.4,
            thetadot1_minus: -1.6 - 1e-17 * k,
            x_minus: StateVector::from_fn(|j, _| k + j as f64 / 7.0),
            x_hat_minus: StateVector::from_fn(|j, _| -k * j as f64),
            thetadot1_hat_minus: f64::NAN,
            output_norm_at_impact: f64::INFINITY,
            max_abs_torque: Some(1e300),
            saturated_samples: i * 3,
            step_length: 0.41,
            swing_foot_height_at_impact: -0.0,
            min_swing_foot_height: -1e-9,
            impulse: [k, -k],
            friction_ratio: f64::NEG_INFINITY,
            impact_feasible: i.is_multiple_of(2),
            psi_error_at_impact: Some(1e-300),
            dpsi_error_at_impact: i.is_multiple_of(2).then_some(5e-324),
            observer_converged_at: i.is_multiple_of(3).then_some(0.1 * k),
            controller_converged_at: Some(0.0),
            switched_at: None,
        }
    }

    /// Compares bit for bit (NaN included), which `PartialEq` does not.
    fn same(a: &StepRecord<StateVector>, b: &StepRecord<StateVector>) -> bool {
        format!("{a:?}") == format!("{b:?}")
    }

    #[test]
    fn a_record_is_its_fixed_size() {
        let mut v = Vec::new();
        encode(&record(3), &mut v);
        assert_eq!(v.len(), record_bytes::<StateVector>());
        // 15 scalars, six optional values as a flag and a value each, two 6-vectors.
        assert_eq!(v.len(), 8 * (15 + 2 * 6 + 12));
    }

    #[test]
    fn step_records_come_back_exactly_from_memory_and_from_the_spool_file() {
        let dir = tempfile::tempdir().unwrap();
        for n in [0, 1, 2, 5, 2000] {
            let mut spool = StepSpool::new(dir.path().to_path_buf());
            for i in 1..=n {
                spool.push(&record(i));
            }
            assert_eq!(
                spool.file.is_some(),
                n == 2000,
                "spilled to disk at {n} records"
            );
            let steps = spool.finish().unwrap();
            let back: Vec<_> = steps.iter().map(|r| r.unwrap()).collect();
            assert_eq!(back.len(), n);
            assert!(
                back.iter()
                    .enumerate()
                    .all(|(i, r)| same(r, &record(i + 1)))
            );
            // A second pass (summary.json, then standard output) reads the same records.
            assert_eq!(steps.iter().count(), n);
            let recent: Vec<_> = (n.saturating_sub(1).max(1)..=n).map(record).collect();
            assert_eq!(steps.recent().len(), recent.len());
            assert!(steps.recent().iter().zip(&recent).all(|(a, b)| same(a, b)));
        }
    }

    #[test]
    fn spooled_steps_serialize_as_the_records_would() {
        let records: Vec<_> = (1..=700).map(record).collect();
        let dir = tempfile::tempdir().unwrap();
        let mut spool = StepSpool::new(dir.path().to_path_buf());
        for r in &records {
            spool.push(r);
        }
        let steps = spool.finish().unwrap();
        assert_eq!(
            serde_json::to_string_pretty(&steps).unwrap(),
            serde_json::to_string_pretty(&records).unwrap()
        );
        let none: Vec<StepRecord<StateVector>> = Vec::new();
        let empty = StepSpool::<StateVector>::new(std::env::temp_dir())
            .finish()
            .unwrap();
        assert_eq!(
            serde_json::to_string_pretty(&empty).unwrap(),
            serde_json::to_string_pretty(&none).unwrap()
        );
    }
}
