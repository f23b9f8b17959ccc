//! Issue 12, items 3 and 4: an interrupted sweep leaves the points done so far and `--resume`
//! finishes it with the bytes of an uninterrupted run; every output records a fingerprint of
//! its run, and `merge` and `--resume` refuse results of another run, naming what differs.

use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

const BASIN: [&str; 6] = ["basin", "--grid", "3x3x4", "--max-steps", "10", "--out"];
const POINCARE: [&str; 4] = ["poincare", "--points", "101", "--out"];

fn biped(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("biped").unwrap();
    c.current_dir(dir);
    c
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Rows (points) in a checkpoint: its lines after the header.
fn rows(checkpoint: &Path) -> usize {
    std::fs::read(checkpoint)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count().saturating_sub(1))
        .unwrap_or(0)
}

/// Runs `args` (output in `out`) on one thread and interrupts it with `signal` once its
/// checkpoint holds at least 3 points; returns how many it held.
fn interrupt(dir: &Path, args: &[&str], out: &Path, checkpoint: &str, signal: &str) -> usize {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_biped"))
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", "1")
        .args(args)
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let path = out.join(checkpoint);
    let start = Instant::now();
    while rows(&path) < 3 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "{args:?} ended before it could be interrupted"
        );
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no checkpoint rows"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        child.try_wait().unwrap().is_none(),
        "{args:?} ended before it could be interrupted"
    );
    let killed = std::process::Command::new("kill")
        .args(["-s", signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    // A process started with SIGINT ignored (a background job of a non-interactive shell, as
    // a CI runner may be) keeps it ignored: then SIGKILL, the other way runs are cut short.
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() && start.elapsed() < Duration::from_millis(50) {
        std::thread::sleep(Duration::from_millis(1));
    }
    if child.try_wait().unwrap().is_none() {
        eprintln!("{signal} is ignored here: interrupting with SIGKILL");
        child.kill().unwrap();
    }
    let status = child.wait().unwrap();
    assert!(!status.success(), "{status:?}");
    rows(&path)
}

fn run_ok(dir: &Path, args: &[&str], out: &Path, threads: &str) {
    biped(dir)
        .env("RAYON_NUM_THREADS", threads)
        .args(args)
        .arg(out)
        .assert()
        .success();
}

fn with(base: &[&'static str], extra: &[&'static str]) -> Vec<&'static str> {
    // `--out` is last in `base`: the extra options go before it.
    let (head, out) = base.split_at(base.len() - 1);
    [head, extra, out].concat()
}

fn stderr_of(c: &mut Command) -> String {
    let out = c.assert().code(2).get_output().clone();
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn interrupted_basin_resumes_byte_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let whole = dir.join("whole");
    run_ok(dir, &BASIN, &whole, "2");
    let total = 36;

    // Ctrl-C: the points done so far are on disk, and no result is.
    let cut = dir.join("cut");
    let kept = interrupt(dir, &BASIN, &cut, "basin.partial.jsonl", "INT");
    assert!((3..total).contains(&kept), "{kept} rows kept");
    assert!(!cut.join("basin.csv").exists() && !cut.join("basin.json").exists());
    // A row cut short by the kill (or a crash) is dropped, not read as a point.
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(cut.join("basin.partial.jsonl"))
        .unwrap();
    std::io::Write::write_all(&mut f, b"0badc0de [35,{\"index\":35,\"outc").unwrap();
    drop(f);
    // A fresh run would throw the points away: refused.
    let err = stderr_of(biped(dir).args(BASIN).arg(&cut));
    assert!(err.contains("continue it with --resume"), "{err}");

    // Resumed on another number of threads: the bytes of the uninterrupted run.
    run_ok(dir, &with(&BASIN, &["--resume"]), &cut, "2");
    for f in ["basin.csv", "basin.json"] {
        assert_eq!(read(&whole.join(f)), read(&cut.join(f)), "{f} differs");
    }
    assert!(!cut.join("basin.partial.jsonl").exists());
    // Resuming a finished sweep does nothing and says so.
    run_ok(dir, &with(&BASIN, &["--resume"]), &cut, "2");
    assert_eq!(read(&whole.join("basin.csv")), read(&cut.join("basin.csv")));

    // Per shard: shard 2/3 killed (SIGKILL, as a cluster's scheduler does) and resumed merges
    // with the others into the whole run.
    let shard = |k: &'static str| with(&BASIN, &["--shard", k]);
    let (s1, s2, s3) = (dir.join("s1"), dir.join("s2"), dir.join("s3"));
    run_ok(dir, &shard("1/3"), &s1, "2");
    interrupt(dir, &shard("2/3"), &s2, "basin.partial.jsonl", "KILL");
    run_ok(dir, &shard("3/3"), &s3, "2");
    // The unfinished shard cannot be merged; merge says how to finish it.
    let err = stderr_of(
        biped(dir)
            .args(["merge"])
            .args([&s1, &s2, &s3])
            .arg("--out")
            .arg(dir.join("m")),
    );
    assert!(
        err.contains("an unfinished shard") && err.contains("--resume"),
        "{err}"
    );
    // Resuming it as another shard is refused.
    let err = stderr_of(
        biped(dir)
            .args(with(&BASIN, &["--shard", "1/3", "--resume"]))
            .arg(&s2),
    );
    assert!(
        err.contains("--resume of shard 2/3 with --shard 1/3"),
        "{err}"
    );
    run_ok(dir, &with(&shard("2/3"), &["--resume"]), &s2, "1");
    let merged = dir.join("merged");
    biped(dir)
        .args(["merge"])
        .args([&s3, &s2, &s1])
        .arg("--out")
        .arg(&merged)
        .assert()
        .success();
    for f in ["basin.csv", "basin.json"] {
        assert_eq!(read(&whole.join(f)), read(&merged.join(f)), "{f} differs");
    }
}

#[test]
fn interrupted_poincare_resumes_byte_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let whole = dir.join("whole");
    run_ok(dir, &POINCARE, &whole, "2");
    let cut = dir.join("cut");
    let kept = interrupt(dir, &POINCARE, &cut, "lambda.partial.jsonl", "KILL");
    assert!((3..101).contains(&kept), "{kept} rows kept");
    assert!(!cut.join("lambda.csv").exists());
    run_ok(dir, &with(&POINCARE, &["--resume"]), &cut, "2");
    for f in ["lambda.csv", "poincare.json"] {
        assert_eq!(read(&whole.join(f)), read(&cut.join(f)), "{f} differs");
    }
    assert!(!cut.join("lambda.partial.jsonl").exists());
}

#[test]
fn resume_refuses_a_different_sweep_naming_what_differs() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let cut = dir.join("cut");
    interrupt(dir, &BASIN, &cut, "basin.partial.jsonl", "KILL");
    let before = read(&cut.join("basin.partial.jsonl"));
    let shown = cut.join("basin.partial.jsonl").display().to_string();
    for (extra, what) in [
        (
            vec!["--friction", "1", "--resume"],
            "`scenario.simulation.friction`: 0.0 vs 1.0",
        ),
        (
            vec!["--observer", "step-by-step", "--resume"],
            "`feedback`: \"smo\" vs \"step-by-step\"",
        ),
    ] {
        let args = with(&BASIN, &extra);
        let err = stderr_of(biped(dir).args(&args).arg(&cut));
        assert!(
            err.starts_with(&format!("error: {shown}: --resume of a different sweep: ")),
            "{err}"
        );
        assert!(err.contains(what), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    let err = stderr_of(
        biped(dir)
            .args(["basin", "--grid", "3x3x4", "--max-steps", "11", "--resume"])
            .arg("--out")
            .arg(&cut),
    );
    assert!(
        err.contains("`options.max_steps`: 10 vs 11 (the checkpoint vs this run)"),
        "{err}"
    );
    // Refusals leave the checkpoint as it was.
    assert_eq!(read(&cut.join("basin.partial.jsonl")), before);
    // --resume needs the directory the checkpoint is in.
    let out = biped(dir)
        .args(["basin", "--resume"])
        .assert()
        .code(2)
        .get_output()
        .clone();
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("--out <DIR>"), "{err}");
}

fn gains_file(dir: &Path, lambda_m2: &str) -> PathBuf {
    let text = String::from_utf8(
        biped(dir)
            .args(["scenario", "paper-smo"])
            .assert()
            .success()
            .get_output()
            .stdout
            .clone(),
    )
    .unwrap();
    let patched = text.replace("lambda_M2 = 50.0", &format!("lambda_M2 = {lambda_m2}"));
    assert_ne!(text, patched);
    let path = dir.join(format!("gains-{lambda_m2}.toml"));
    std::fs::write(&path, patched).unwrap();
    path
}

#[test]
fn merge_refuses_shards_of_different_gains() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let grid = ["basin", "--grid", "2x2x3", "--max-steps", "3"];
    biped(dir)
        .args(grid)
        .args(["--shard", "1/2", "--out", "s1"])
        .assert()
        .success();
    let other = gains_file(dir, "40.0");
    biped(dir)
        .args(grid)
        .arg("--config")
        .arg(&other)
        .args(["--shard", "2/2", "--out", "s2"])
        .assert()
        .success();
    let err = stderr_of(biped(dir).args(["merge", "s1", "s2", "--out", "merged"]));
    assert_eq!(
        err,
        "error: s2: a shard of a different run than s1: `scenario.observer.smo.lambda_M2`: 50.0 vs 40.0 (s1 vs s2)\n"
    );
    assert!(!dir.join("merged").exists());
    // The same gains written in a file are the same run: they merge.
    let same = gains_file(dir, "50.00");
    biped(dir)
        .args(grid)
        .arg("--config")
        .arg(&same)
        .args(["--shard", "2/2", "--out", "s2"])
        .assert()
        .success();
    biped(dir)
        .args(["merge", "s1", "s2", "--out", "merged"])
        .assert()
        .success();
}

fn json(dir: &Path, args: &[&str]) -> Value {
    let out = biped(dir).args(args).arg("--json").assert().success();
    serde_json::from_slice(&out.get_output().stdout).unwrap()
}

#[test]
fn every_output_records_the_fingerprint_of_its_run() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-smo.toml");
    let file = file.to_str().unwrap();
    let commands: [&[&str]; 4] = [
        &["simulate", "--steps", "2"],
        &["poincare", "--points", "3"],
        &["return-map", "--feedback", "true-state"],
        &["basin", "--grid", "1x1x2", "--max-steps", "2"],
    ];
    let mut seen = Vec::new();
    for c in commands {
        let builtin = json(dir, &[c, &["--scenario", "paper-smo"]].concat());
        let fp = builtin["fingerprint"].as_str().unwrap().to_string();
        assert!(fp.starts_with("sha256:") && fp.len() == 71, "{c:?}: {fp}");
        // The scenario as run, not where it came from: the file of the built-in scenario, and
        // the observer named although it is the scenario's, give the same fingerprint.
        let from_file = json(dir, &[c, &["--config", file]].concat());
        assert_eq!(from_file["fingerprint"], fp, "{c:?}");
        // Anything that changes the numbers changes it.
        let rubbed = json(dir, &[c, &["--friction", "0.5"]].concat());
        assert_ne!(rubbed["fingerprint"], fp, "{c:?}");
        if c[0] != "simulate" {
            assert_eq!(builtin["run"]["command"], c[0]);
            assert_eq!(builtin["run"]["version"], env!("CARGO_PKG_VERSION"));
            assert_eq!(rubbed["run"]["scenario"]["simulation"]["friction"], 0.5);
        }
        seen.push(fp);
    }
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), commands.len(), "commands share a fingerprint");
    let with_observer = json(dir, &["simulate", "--steps", "2", "--observer", "smo"]);
    let plain = json(dir, &["simulate", "--steps", "2"]);
    assert_eq!(with_observer["fingerprint"], plain["fingerprint"]);
}

/// The same machinery for every robot: RABBIT's basin (with an estimator, as the three-link
/// sweeps above) killed after three points and resumed gives the bytes of the whole run.
#[test]
fn an_interrupted_rabbit_basin_resumes_byte_identical() {
    const RABBIT: [&str; 10] = [
        "basin",
        "--scenario",
        "rabbit",
        "--observer",
        "smo",
        "--grid",
        "1x1x5",
        "--max-steps",
        "2",
        "--out",
    ];
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let whole = dir.join("whole");
    run_ok(dir, &RABBIT, &whole, "2");
    let cut = dir.join("cut");
    let kept = interrupt(dir, &RABBIT, &cut, "basin.partial.jsonl", "KILL");
    assert!((3..5).contains(&kept), "{kept} rows kept");
    run_ok(dir, &with(&RABBIT, &["--resume"]), &cut, "1");
    for f in ["basin.csv", "basin.json"] {
        assert_eq!(read(&whole.join(f)), read(&cut.join(f)), "{f} differs");
    }
}
