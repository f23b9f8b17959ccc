//! What determines an output, and its fingerprint: every output records the run that made it
//! (the command, its analysis options, the feedback path, the full scenario as run after every
//! command-line option was applied, the version), and a SHA-256 hash of that record, so that
//! `merge` and `--resume` can refuse to join results of different runs and name what differs.
//!
//! The record is built from values, never from the command line's text, the paths, the time or
//! the number of threads: two runs that compute the same thing have the same fingerprint
//! (`--scenario paper-smo` and `--config scenarios/paper-smo.toml` included), and the shards of
//! one sweep share it (the shard is not part of it).

use anyhow::Result;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::{Digest, Sha256};

/// Everything that determines an output (docs/decisions.md, section "Fingerprints").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The command (`basin`, `poincare`, ...).
    pub command: String,
    /// The version of `biped` that computed it.
    pub version: String,
    /// The feedback path (`true-state`, an observer's name, or the compass gait's "none").
    pub feedback: String,
    /// The command's analysis options after defaults (grid, steps, ranges; not `--shard`,
    /// `--out`, `--json` or `--resume`, which do not change the numbers).
    pub options: Value,
    /// The scenario as run, with every command-line override applied.
    pub scenario: Value,
}

impl RunRecord {
    /// The record of `command` run with `options` on `scenario`, fed back by `feedback`.
    pub fn new(
        command: &str,
        feedback: &str,
        options: &impl Serialize,
        scenario: &impl Serialize,
    ) -> Result<Self> {
        Ok(Self {
            command: command.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            feedback: feedback.to_string(),
            options: serde_json::to_value(options)?,
            scenario: serde_json::to_value(scenario)?,
        })
    }

    /// `sha256:` and the hex SHA-256 of the record's canonical JSON (keys sorted at every
    /// level, no spaces, numbers in their shortest round-trip form).
    pub fn fingerprint(&self) -> String {
        let mut canonical = String::new();
        let record = serde_json::json!({
            "command": self.command,
            "version": self.version,
            "feedback": self.feedback,
            "options": self.options,
            "scenario": self.scenario,
        });
        write_canonical(&record, &mut canonical);
        let digest = Sha256::digest(canonical.as_bytes());
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        format!("sha256:{hex}")
    }

    /// What differs between two records, one entry per key path with both values
    /// (`` `scenario.observer.smo.k1`: 40 vs 50 ``), in key order.
    pub fn differences(&self, other: &Self) -> Vec<String> {
        let mut out = Vec::new();
        let (a, b) = (
            serde_json::to_value(self).unwrap_or(Value::Null),
            serde_json::to_value(other).unwrap_or(Value::Null),
        );
        diff("", &a, &b, &mut out);
        out
    }

    /// One line naming what differs, `what_a` and `what_b` saying whose values come first and
    /// second (e.g. "the checkpoint" and "this run"): at most four key paths and the count of
    /// the others.
    pub fn describe_differences(&self, other: &Self, what_a: &str, what_b: &str) -> String {
        let d = self.differences(other);
        if d.is_empty() {
            // Equal records with different stored fingerprints: a file was edited by hand.
            return format!(
                "their fingerprints differ although the recorded runs agree ({what_a} or {what_b} was edited)"
            );
        }
        let shown: Vec<&str> = d.iter().take(4).map(String::as_str).collect();
        let more = if d.len() > 4 {
            format!(" and {} more", d.len() - 4)
        } else {
            String::new()
        };
        format!("{} ({what_a} vs {what_b}){more}", shown.join("; "))
    }
}

/// The recorded run and its fingerprint, as every JSON output carries them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// [`RunRecord::fingerprint`] of `run`.
    pub fingerprint: String,
    /// What determined the output.
    pub run: RunRecord,
}

impl Provenance {
    /// The provenance of `run`.
    pub fn of(run: RunRecord) -> Self {
        Self {
            fingerprint: run.fingerprint(),
            run,
        }
    }
}

fn write_canonical(v: &Value, out: &mut String) {
    match v {
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&Value::String(k.clone()).to_string());
                out.push(':');
                write_canonical(&m[k], out);
            }
            out.push('}');
        }
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_canonical(x, out);
            }
            out.push(']');
        }
        leaf => out.push_str(&leaf.to_string()),
    }
}

fn diff(path: &str, a: &Value, b: &Value, out: &mut Vec<String>) {
    let join = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match (a, b) {
        (Value::Object(ma), Value::Object(mb)) => {
            let mut keys: Vec<&String> = ma.keys().chain(mb.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let none = Value::Null;
                diff(
                    &join(k),
                    ma.get(k).unwrap_or(&none),
                    mb.get(k).unwrap_or(&none),
                    out,
                );
            }
        }
        (Value::Array(xa), Value::Array(xb)) if xa.len() == xb.len() => {
            for (i, (x, y)) in xa.iter().zip(xb).enumerate() {
                diff(&format!("{path}[{i}]"), x, y, out);
            }
        }
        _ if a != b => out.push(format!("`{path}`: {a} vs {b}")),
        _ => {}
    }
}

/// One shard as `merge` reads it: where it is, its fingerprint and record, and `[k, n]`.
#[derive(Debug)]
pub struct ShardId<'a> {
    /// Its directory.
    pub dir: &'a std::path::Path,
    /// Its fingerprint.
    pub fingerprint: &'a str,
    /// What the fingerprint is of.
    pub run: &'a RunRecord,
    /// `[k, n]` of `--shard k/n`.
    pub shard: [usize; 2],
}

/// Refuses to merge shard `b` with shard `a` unless they are shards of one run split the same
/// way (bad input, exit 2, naming what differs).
pub fn same_run(a: &ShardId, b: &ShardId) -> anyhow::Result<()> {
    if a.fingerprint != b.fingerprint {
        return Err(crate::bad_input(format!(
            "{}: a shard of a different run than {}: {}",
            b.dir.display(),
            a.dir.display(),
            a.run.describe_differences(
                b.run,
                &a.dir.display().to_string(),
                &b.dir.display().to_string()
            )
        )));
    }
    if a.shard[1] != b.shard[1] {
        return Err(crate::bad_input(format!(
            "{}: shard {}/{} of a run split into {} shards, {} is shard {}/{}",
            b.dir.display(),
            b.shard[0],
            b.shard[1],
            b.shard[1],
            a.dir.display(),
            a.shard[0],
            a.shard[1]
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(k1: f64) -> RunRecord {
        RunRecord::new(
            "basin",
            "smo",
            &serde_json::json!({"grid": [2, 2]}),
            &serde_json::json!({"observer": {"smo": {"k1": k1, "k2": 1}}, "name": "x"}),
        )
        .unwrap()
    }

    #[test]
    fn the_fingerprint_is_stable_and_names_every_difference() {
        assert_eq!(record(40.0).fingerprint(), record(40.0).fingerprint());
        assert_ne!(record(40.0).fingerprint(), record(50.0).fingerprint());
        assert!(record(40.0).fingerprint().starts_with("sha256:"));
        assert_eq!(
            record(40.0).differences(&record(50.0)),
            vec!["`scenario.observer.smo.k1`: 40.0 vs 50.0".to_string()]
        );
        // A record read back from its JSON has the same fingerprint (numbers round-trip).
        let text = serde_json::to_string(&record(0.1 + 0.2)).unwrap();
        let back: RunRecord = serde_json::from_str(&text).unwrap();
        assert_eq!(back.fingerprint(), record(0.1 + 0.2).fingerprint());
    }
}
