//! Issue 12, item 9: the loop options are shared by every command that runs the loop and mean
//! the same thing in each: applied the same way, refused with the same message, the same
//! default feedback (the scenario's).

use assert_cmd::Command;
use serde_json::Value;
use std::path::Path;

/// Each command that runs the loop, with options that keep it to a fraction of a second.
const COMMANDS: [&[&str]; 4] = [
    &["simulate", "--steps", "1"],
    &["poincare", "--points", "2"],
    &["return-map", "--feedback", "true-state"],
    &["basin", "--grid", "1x1x1", "--max-steps", "1"],
];

fn biped(dir: &Path) -> Command {
    let mut c = Command::cargo_bin("biped").unwrap();
    c.current_dir(dir);
    c
}

fn json(dir: &Path, args: &[&str]) -> Value {
    let out = biped(dir).args(args).arg("--json").assert().success();
    serde_json::from_slice(&out.get_output().stdout).unwrap()
}

fn refusal(dir: &Path, args: &[&str]) -> String {
    let out = biped(dir).args(args).assert().code(2).get_output().clone();
    assert!(out.stdout.is_empty(), "{args:?}");
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn loop_options_mean_the_same_in_every_command() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // Applied: each command runs the scenario with the option's value in it.
    for c in COMMANDS {
        let v = json(
            dir,
            &[c, &["--friction", "0.5", "--sample-rate", "5000"]].concat(),
        );
        assert!(v["fingerprint"].is_string(), "{c:?}");
        if c[0] != "simulate" {
            let sim = &v["run"]["scenario"]["simulation"];
            assert_eq!(sim["friction"], 0.5, "{c:?}");
            assert_eq!(sim["sample_rate"], 5000.0, "{c:?}");
        }
    }
    // Refused: the same message from every command.
    for (bad, message) in [
        (
            &["--friction=-1"][..],
            "error: --friction -1: must be a finite number >= 0\n",
        ),
        (
            &["--sample-rate", "0"][..],
            "error: --sample-rate 0: must be a finite number > 0 (Hz)\n",
        ),
        (
            &["--noise", "0.01"][..],
            "error: --noise: no effect with true-state feedback (no observer reads the sensor); choose an observer with --observer\n",
        ),
        (
            &["--observer", "smo"][..],
            "error: --feedback true-state and --observer contradict each other (true-state feedback uses no observer)\n",
        ),
    ] {
        for c in COMMANDS {
            // Every command with true-state feedback, so that the last two are refusals.
            let mut args: Vec<&str> = c.to_vec();
            if !args.contains(&"--feedback") {
                args.extend(["--feedback", "true-state"]);
            }
            args.extend(bad);
            assert_eq!(refusal(dir, &args), message, "{args:?}");
        }
    }
    // The default feedback is the scenario's in every command (return-map used to default to
    // the true state, where `--noise` would have been refused).
    for scenario in ["paper-smo", "paper-step-by-step"] {
        let observer = scenario.strip_prefix("paper-").unwrap();
        for c in [
            &["poincare", "--points", "2"][..],
            &["basin", "--grid", "1x1x1", "--max-steps", "1"],
            &["simulate", "--steps", "1"],
        ] {
            let v = json(
                dir,
                &[c, &["--scenario", scenario, "--noise", "0.001"]].concat(),
            );
            let fed = if c[0] == "simulate" {
                &v["feedback"]
            } else {
                &v["run"]["feedback"]
            };
            assert_eq!(fed, observer, "{c:?} on {scenario}");
        }
    }
    let v = json(dir, &["return-map", "--noise", "0.001"]);
    assert_eq!(v["run"]["feedback"], "smo");
    assert_eq!(
        v["run"]["scenario"]["simulation"]["sensor"]["noise_std"],
        0.001
    );
    // The passive compass gait refuses what it has nothing for, in every command.
    for c in ["simulate", "return-map", "basin"] {
        let err = refusal(dir, &[c, "--scenario", "compass-gait", "--friction", "2"]);
        assert!(
            err.starts_with("error: --friction: the compass gait is passive"),
            "{c}: {err}"
        );
    }
}

/// A scenario key that no run of its robot reads is refused by name, in every command that
/// runs the loop (issue 22, item 4): the passive compass gait reads no sensor. A key another
/// run of the robot reads (the sensor of a three-link scenario run on the true state) stays.
#[test]
fn scenario_keys_no_run_of_the_robot_reads_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let out = biped(dir)
        .args(["scenario", "compass-gait"])
        .assert()
        .success();
    let text = String::from_utf8(out.get_output().stdout.clone()).unwrap();
    assert!(text.contains("\nnoise_std = 0.0\n"), "{text}");
    std::fs::write(
        dir.join("cg.toml"),
        text.replace("\nnoise_std = 0.0\n", "\nnoise_std = 0.01\n"),
    )
    .unwrap();
    for args in [
        &["simulate", "--steps", "1"][..],
        &["return-map"],
        &["basin", "--grid", "1x1", "--max-steps", "1"],
    ] {
        let err = refusal(dir, &[args, &["--config", "cg.toml"]].concat());
        assert!(
            err.contains("[simulation.sensor] noise_std = 0.01")
                && err.contains("no run of the compass-gait robot reads it"),
            "{args:?}: {err}"
        );
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    // The three-link robot's estimators read the sensor: its keys stay on the true state.
    json(
        dir,
        &[
            "simulate",
            "--scenario",
            "paper-smo",
            "--feedback",
            "true-state",
            "--steps",
            "1",
        ],
    );
}
