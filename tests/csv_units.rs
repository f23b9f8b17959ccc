//! Issue 12, item 11: CSV headers carry units. Every CSV a command writes names the unit of each
//! column after the quantity (`t_s`, `psi_rad`, `torque1_N_m`; docs/conventions.md), and
//! `merge` and `--resume` still read the headers written before, with the same columns.
//! The figure CSVs of `biped reproduce` are checked in tests/reproduce.rs.

#[path = "support/csv_units.rs"]
mod csv_units;

use assert_cmd::Command;
use std::path::Path;

fn biped(dir: &Path, args: &[&str]) {
    Command::cargo_bin("biped")
        .unwrap()
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", "2")
        .args(args)
        .assert()
        .success();
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Replaces the header line of the CSV at `p` by `header`, the rows unchanged.
fn set_header(p: &Path, header: &str) {
    let text = read(p);
    let rows = &text[text.find('\n').unwrap()..];
    std::fs::write(p, format!("{header}{rows}")).unwrap();
}

const BASIN: [&str; 8] = [
    "basin",
    "--scenario",
    "paper-smo",
    "--grid",
    "2x2x3",
    "--max-steps",
    "4",
    "--out",
];

#[test]
fn every_csv_header_names_its_units() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let runs: [&[&str]; 9] = [
        &[
            "simulate",
            "--scenario",
            "paper-smo",
            "--steps",
            "2",
            "--out",
            "sim",
        ],
        &[
            "simulate",
            "--scenario",
            "compass-gait",
            "--steps",
            "2",
            "--out",
            "compass",
        ],
        &[
            "basin",
            "--scenario",
            "paper-smo",
            "--grid",
            "2x2x2",
            "--max-steps",
            "3",
            "--out",
            "basin",
        ],
        &[
            "basin",
            "--scenario",
            "compass-gait",
            "--grid",
            "2x2",
            "--max-steps",
            "3",
            "--out",
            "compass-basin",
        ],
        &["poincare", "--points", "3", "--out", "poincare"],
        &["observability", "--out", "observability"],
        &[
            "simulate",
            "--scenario",
            "rabbit",
            "--steps",
            "1",
            "--out",
            "rabbit",
        ],
        &[
            "basin",
            "--scenario",
            "rabbit",
            "--grid",
            "1x1x2",
            "--max-steps",
            "2",
            "--out",
            "rabbit-basin",
        ],
        &[
            "poincare",
            "--scenario",
            "rabbit",
            "--from",
            "-1.6",
            "--to",
            "-1.2",
            "--points",
            "2",
            "--out",
            "rabbit-poincare",
        ],
    ];
    let mut checked = Vec::new();
    for args in runs {
        biped(dir, args);
        let out = dir.join(args.last().unwrap());
        for e in std::fs::read_dir(&out).unwrap() {
            let path = e.unwrap().path();
            if path.extension().is_some_and(|x| x == "csv") {
                let name = path.strip_prefix(dir).unwrap().display().to_string();
                let text = read(&path);
                assert!(text.lines().count() >= 2, "{name}: no data rows");
                csv_units::check_header(&name, &text);
                checked.push((name, text.lines().next().unwrap().to_string()));
            }
        }
    }
    checked.sort();
    let names: Vec<&str> = checked.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "basin/basin.csv",
            "compass-basin/basin.csv",
            "compass/trajectory.csv",
            "observability/determinants.csv",
            "poincare/lambda.csv",
            "rabbit-basin/basin.csv",
            "rabbit-poincare/lambda.csv",
            "rabbit/trajectory.csv",
            "sim/trajectory.csv",
        ]
    );
    // The units worked out by hand (docs/conventions.md): the determinants' from their maps.
    let header = |n: &str| checked.iter().find(|(m, _)| m == n).unwrap().1.clone();
    assert_eq!(
        header("observability/determinants.csv"),
        "t_s,det_phi_per_s3,det_phi33_per_s3,det_phi42_per_s4"
    );
    assert_eq!(
        header("sim/trajectory.csv"),
        "t_s,step,ddelta1_rad_per_s,ddelta2_rad_per_s,dpsi_rad_per_s,delta1_rad,delta2_rad,psi_rad,\
         ddelta1_hat_rad_per_s,ddelta2_hat_rad_per_s,dpsi_hat_rad_per_s,delta1_hat_rad,\
         delta2_hat_rad,psi_hat_rad,torque1_N_m,torque2_N_m,v1_rad,v2_rad,det,swing_foot_height_m,\
         psi_error_rad,dpsi_error_rad_per_s"
    );
}

const LEGACY_BASIN: &str = "index,psi,dpsi,thetadot1,converged,steps,outcome";

#[test]
fn merge_and_resume_read_the_headers_written_before_units() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let with = |extra: &[&str], out: &str| {
        let mut v: Vec<String> = BASIN.iter().map(|s| s.to_string()).collect();
        v.push(out.into());
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let run = |args: Vec<String>| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        biped(dir, &a);
    };
    run(with(&[], "whole"));
    run(with(&["--shard", "1/2"], "s1"));
    run(with(&["--shard", "2/2"], "s2"));
    let whole = read(&dir.join("whole/basin.csv"));

    // A shard of an earlier version (same fingerprint, the header without units) merges.
    set_header(&dir.join("s1/basin.csv"), LEGACY_BASIN);
    biped(dir, &["merge", "s1", "s2", "--out", "merged"]);
    assert_eq!(read(&dir.join("merged/basin.csv")), whole);

    // `--resume` on a finished directory of an earlier version renames its columns.
    set_header(&dir.join("whole/basin.csv"), LEGACY_BASIN);
    run(with(&["--resume"], "whole"));
    assert_eq!(read(&dir.join("whole/basin.csv")), whole);

    // Any other header is refused, naming the file and what was expected.
    set_header(&dir.join("s2/basin.csv"), "index,psi,dpsi");
    let out = Command::cargo_bin("biped")
        .unwrap()
        .current_dir(dir)
        .args(["merge", "s1", "s2", "--out", "bad"])
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&out.get_output().stderr).into_owned();
    assert!(
        err.contains("s2/basin.csv: header `index,psi,dpsi`, expected `index,psi_rad,dpsi_rad_per_s,thetadot1_rad_per_s,converged,steps,outcome`"),
        "{err}"
    );
    assert!(!dir.join("bad").exists());

    // The same for poincare's lambda.csv.
    biped(dir, &["poincare", "--points", "3", "--out", "p"]);
    let lambda = read(&dir.join("p/lambda.csv"));
    set_header(
        &dir.join("p/lambda.csv"),
        "thetadot1_initial,thetadot1,lambda",
    );
    biped(
        dir,
        &["poincare", "--points", "3", "--out", "p", "--resume"],
    );
    assert_eq!(read(&dir.join("p/lambda.csv")), lambda);
}
