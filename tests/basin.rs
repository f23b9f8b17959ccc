//! `biped basin --shard K/N` + `biped merge` give the bytes of the whole run, and a basin run on
//! one thread gives the bytes of a run on two.

use assert_cmd::Command;
use std::path::Path;

fn basin(dir: &Path, extra: &[&str], threads: &str) {
    let mut c = Command::cargo_bin("biped").unwrap();
    c.env("RAYON_NUM_THREADS", threads)
        .args([
            "basin",
            "--scenario",
            "paper-smo",
            "--grid",
            "2x2x3",
            "--max-steps",
            "4",
            "--out",
        ])
        .arg(dir)
        .args(extra);
    c.assert().success();
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn shards_merge_to_the_whole_run_and_threads_do_not_change_results() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let one = tmp.path().join("one-thread");
    let s1 = tmp.path().join("s1");
    let s2 = tmp.path().join("s2");
    let s3 = tmp.path().join("s3");
    let merged = tmp.path().join("merged");
    basin(&whole, &[], "2");
    basin(&one, &[], "1");
    basin(&s1, &["--shard", "1/3"], "2");
    basin(&s2, &["--shard", "2/3"], "2");
    basin(&s3, &["--shard", "3/3"], "1");
    let mut m = Command::cargo_bin("biped").unwrap();
    m.arg("merge")
        .arg(&s3)
        .arg(&s1)
        .arg(&s2)
        .arg("--out")
        .arg(&merged);
    m.assert().success();
    for f in ["basin.csv", "basin.json"] {
        assert_eq!(
            read(&whole.join(f)),
            read(&merged.join(f)),
            "{f}: merge differs"
        );
        assert_eq!(
            read(&whole.join(f)),
            read(&one.join(f)),
            "{f}: 1 vs 2 threads differ"
        );
    }
    // A missing shard is refused.
    let mut m = Command::cargo_bin("biped").unwrap();
    m.arg("merge")
        .arg(&s1)
        .arg(&s2)
        .arg("--out")
        .arg(tmp.path().join("bad"));
    m.assert().code(2).stderr(
        "error: the shards cover 8 of the grid's 12 points (missing or duplicated shards)\n",
    );
    assert!(!tmp.path().join("bad").exists());
}

/// Every robot's basin shards and merges to the bytes of its whole run (the compass gait's
/// 2-D grid around its cycle; RABBIT's over the torso's offsets, on an estimator).
#[test]
fn every_robots_shards_merge_to_its_whole_run() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, points, args) in [
        (
            "compass",
            12,
            vec![
                "--scenario",
                "compass-gait",
                "--grid",
                "3x4",
                "--max-steps",
                "10",
            ],
        ),
        (
            "rabbit",
            2,
            vec![
                "--scenario",
                "rabbit",
                "--observer",
                "ekf",
                "--grid",
                "1x1x2",
                "--max-steps",
                "2",
            ],
        ),
    ] {
        let run = |out: &Path, extra: &[&str]| {
            Command::cargo_bin("biped")
                .unwrap()
                .arg("basin")
                .args(&args)
                .arg("--out")
                .arg(out)
                .args(extra)
                .assert()
                .success();
        };
        let whole = tmp.path().join(format!("{name}-whole"));
        let s1 = tmp.path().join(format!("{name}-1"));
        let s2 = tmp.path().join(format!("{name}-2"));
        let merged = tmp.path().join(format!("{name}-merged"));
        run(&whole, &[]);
        run(&s1, &["--shard", "1/2"]);
        run(&s2, &["--shard", "2/2"]);
        Command::cargo_bin("biped")
            .unwrap()
            .arg("merge")
            .arg(&s2)
            .arg(&s1)
            .arg("--out")
            .arg(&merged)
            .assert()
            .success();
        for f in ["basin.csv", "basin.json"] {
            assert_eq!(
                read(&whole.join(f)),
                read(&merged.join(f)),
                "{name} {f}: merge differs"
            );
        }
        let doc: serde_json::Value =
            serde_json::from_slice(&read(&whole.join("basin.json"))).unwrap();
        assert_eq!(doc["cycle_found"], true, "{name}: {doc}");
        assert_eq!(doc["points"], points);
    }
}
