//! `biped reproduce --quick`: every expected file is written and well formed, the report shows
//! every figure, every claim that does not hold is explained, and a second run writes the same
//! bytes.

#[path = "support/csv_units.rs"]
mod csv_units;

use assert_cmd::Command;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

const FIGURES: [&str; 24] = [
    "fig01", "fig02", "fig03", "fig04", "fig05", "fig06", "fig07", "fig08", "fig09", "fig10",
    "fig11", "fig12", "fig13", "fig14", "fig15", "fig16", "fig17", "fig18", "fig19", "rabbit01",
    "rabbit02", "rabbit03", "rabbit04", "rabbit05",
];

const OTHER_FILES: [&str; 12] = [
    "fig06_steps.csv",
    "rabbit02_torques.csv",
    "rabbit_animation.svg",
    "walk_animation.svg",
    "walk_animation.csv",
    "walk_frames.svg",
    "walk_frames.png",
    "walk_frames.csv",
    "report.html",
    "REPORT.md",
    "claims.json",
    "summary.json",
];

fn reproduce(dir: &Path) {
    Command::new(env!("CARGO_BIN_EXE_biped"))
        .args(["reproduce", "--quick", "--out"])
        .arg(dir)
        .assert()
        .success();
}

fn expected_files() -> Vec<String> {
    let mut v: Vec<String> = FIGURES
        .iter()
        .flat_map(|f| ["svg", "png", "csv"].map(|e| format!("{f}.{e}")))
        .collect();
    v.extend(OTHER_FILES.iter().map(|s| s.to_string()));
    v
}

/// Every file of a directory with its bytes.
fn contents(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

fn check_outputs(dir: &Path) {
    let files = contents(dir);
    for name in expected_files() {
        let bytes = files
            .get(&name)
            .unwrap_or_else(|| panic!("{name} was not written"));
        assert!(
            bytes.len() > 100,
            "{name} is nearly empty ({} bytes)",
            bytes.len()
        );
        if name.ends_with(".svg") {
            let text = std::str::from_utf8(bytes).unwrap();
            let doc = roxmltree::Document::parse(text)
                .unwrap_or_else(|e| panic!("{name} is not XML: {e}"));
            assert_eq!(doc.root_element().tag_name().name(), "svg", "{name}");
            assert!(text.trim_start().starts_with("<svg"), "{name}");
        }
        if name.ends_with(".png") {
            assert_eq!(
                &bytes[..8],
                b"\x89PNG\r\n\x1a\n",
                "{name}: no PNG signature"
            );
            assert!(bytes.len() > 10_000, "{name}: only {} bytes", bytes.len());
        }
        if name.ends_with(".csv") {
            let text = std::str::from_utf8(bytes).unwrap();
            assert!(text.lines().count() >= 2, "{name}: no data rows");
            // Issue 12, item 11: every column names its unit (tests/csv_units.rs).
            csv_units::check_header(&name, text);
        }
    }
    // No temporary file left behind.
    assert!(
        files.keys().all(|n| !n.contains(".tmp")),
        "temporary files left: {:?}",
        files.keys().collect::<Vec<_>>()
    );

    let html = std::str::from_utf8(&files["report.html"]).unwrap();
    for f in FIGURES {
        assert!(
            html.contains(&format!("id=\"{f}\"")),
            "report.html lacks {f}"
        );
    }
    assert!(html.matches("data:image/png;base64,").count() >= FIGURES.len());
    assert!(html.contains("data:image/svg+xml;base64,"), "no animation");
    assert!(
        !html.contains("src=\"http") && !html.contains("href=\"http"),
        "report.html loads external resources"
    );
    assert!(html.contains("Paper errata"));
    // RABBIT's section (issue 16): its numbers table, the estimate-based walk, the animation.
    assert!(
        html.contains("id=\"rabbit\""),
        "report.html lacks RABBIT's section"
    );
    assert!(html.contains("Without the orientation sensor"));
    let md_rabbit = std::str::from_utf8(&files["REPORT.md"]).unwrap();
    assert!(md_rabbit.contains("| λ's fixed point θ̇⁻* (rad/s) |"));
    let md = std::str::from_utf8(&files["REPORT.md"]).unwrap();
    for f in FIGURES {
        assert!(md.contains(&format!("({f}.png)")), "REPORT.md lacks {f}");
    }

    let claims: Value = serde_json::from_slice(&files["claims.json"]).unwrap();
    let claims = claims.as_array().expect("claims.json is an array");
    assert!(claims.len() >= 15, "only {} claims", claims.len());
    for c in claims {
        for key in ["claim", "paper", "ours", "explanation"] {
            assert!(
                c[key].as_str().is_some_and(|s| !s.is_empty()),
                "claim without {key}: {c}"
            );
        }
        let holds = c["holds"].as_bool().expect("holds is a boolean");
        if !holds {
            assert!(
                c["explanation"].as_str().unwrap().len() > 20,
                "unexplained claim: {c}"
            );
        }
    }
    let summary: Value = serde_json::from_slice(&files["summary.json"]).unwrap();
    assert_eq!(summary["settings"]["quick"], Value::Bool(true));
}

#[test]
fn quick_reproduce_writes_every_figure_and_is_deterministic() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    reproduce(a.path());
    check_outputs(a.path());
    reproduce(b.path());
    let (fa, fb) = (contents(a.path()), contents(b.path()));
    assert_eq!(
        fa.keys().collect::<Vec<_>>(),
        fb.keys().collect::<Vec<_>>(),
        "the two runs wrote different files"
    );
    // CSV and JSON must be; the figures and the report are deterministic too.
    for (name, bytes) in &fa {
        assert!(fb[name] == *bytes, "{name} differs between two runs");
    }
}
