//! `biped observability`: det dΦ/dx along a nominal step for each map (Figs. 2, 9, 10).

use crate::cli::ObservabilityArgs;
use crate::config;
use crate::output::{DETERMINANTS_HEADER, write_csv, write_json};
use anyhow::Result;
use biped_core::analysis::{self, Determinants};
use biped_core::scenario::Scenario;
use serde::Serialize;

/// The determinants along the nominal step and their zero crossings.
#[derive(Debug, Serialize)]
pub struct ObservabilityReport {
    /// Scenario.
    pub scenario: String,
    /// Duration of the nominal step (s).
    pub step_duration: f64,
    /// Zero crossings of each determinant (s after the step's start).
    pub zero_crossings: Crossings,
    /// Smallest and largest value of each determinant.
    pub ranges: Ranges,
    /// The samples (every 1 ms).
    pub samples: Vec<Determinants>,
    /// Fingerprint of what determined the report (`crate::fingerprint`): the scenario, the
    /// warm-up, the version.
    pub fingerprint: String,
}

/// Zero crossings per map.
#[derive(Debug, Serialize)]
pub struct Crossings {
    /// Observer 1's map.
    pub phi: Vec<f64>,
    /// {3,3}.
    pub phi33: Vec<f64>,
    /// {4,2}.
    pub phi42: Vec<f64>,
}

/// Value ranges per map.
#[derive(Debug, Serialize)]
pub struct Ranges {
    /// Observer 1's map.
    pub phi: [f64; 2],
    /// {3,3}.
    pub phi33: [f64; 2],
    /// {4,2}.
    pub phi42: [f64; 2],
}

/// Computes the report for a scenario.
pub fn compute(sc: &Scenario, warmup: usize) -> Result<ObservabilityReport> {
    let (summary, keep) =
        analysis::nominal_step(sc, warmup).map_err(|e| crate::bad_input(e.to_string()))?;
    if !analysis::walked(&summary) || keep.samples.is_empty() {
        // The scenario has no nominal step to evaluate the maps along: an input that cannot be
        // used (exit 2), with the reason.
        return Err(crate::bad_input(format!(
            "scenario `{}`: the true-state loop did not walk the {warmup} warm-up steps ({}), so there is no nominal step",
            sc.name,
            summary.outcome.describe()
        )));
    }
    let dets = analysis::determinants_along(sc, &keep.samples, false)
        .map_err(|e| crate::bad_input(e.to_string()))?;
    let t: Vec<f64> = dets.iter().map(|d| d.t).collect();
    let col = |f: fn(&Determinants) -> f64| dets.iter().map(f).collect::<Vec<_>>();
    let range = |v: &[f64]| {
        [
            v.iter().cloned().fold(f64::INFINITY, f64::min),
            v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        ]
    };
    let (p, p33, p42) = (col(|d| d.phi), col(|d| d.phi33), col(|d| d.phi42));
    let duration = keep.record.as_ref().map(|r| r.duration).unwrap_or(0.0);
    Ok(ObservabilityReport {
        scenario: sc.name.clone(),
        step_duration: duration,
        zero_crossings: Crossings {
            phi: analysis::zero_crossings(&t, &p),
            phi33: analysis::zero_crossings(&t, &p33),
            phi42: analysis::zero_crossings(&t, &p42),
        },
        ranges: Ranges {
            phi: range(&p),
            phi33: range(&p33),
            phi42: range(&p42),
        },
        samples: dets.into_iter().step_by(10).collect(),
        // The nominal step is walked on the true state, whatever the scenario's feedback.
        fingerprint: crate::fingerprint::RunRecord::new(
            "observability",
            config::feedback_name(biped_core::scenario::FeedbackKind::TrueState),
            &serde_json::json!({ "warmup": warmup }),
            sc,
        )?
        .fingerprint(),
    })
}

/// `biped observability`.
pub fn run(a: &ObservabilityArgs) -> Result<()> {
    // Bounded like `simulate --steps`: the gait settles in a few tens of steps.
    if a.warmup == 0 || a.warmup > 10_000 {
        return Err(crate::bad_input(format!(
            "--warmup {}: must be in [1, 10000] steps",
            a.warmup
        )));
    }
    let sc = config::load_three_link(&a.scenario, "observability")?;
    let rep = compute(&sc, a.warmup)?;
    if let Some(dir) = &a.out {
        write_csv(
            &dir.join("determinants.csv"),
            &DETERMINANTS_HEADER,
            rep.samples
                .iter()
                .map(|d| vec![d.t, d.phi, d.phi33, d.phi42]),
        )?;
        write_json(&dir.join("observability.json"), &rep)?;
    }
    if a.json {
        crate::outln!("{}", serde_json::to_string(&rep)?)?;
    } else {
        crate::outln!(
            "nominal step of {} ({:.4} s):",
            rep.scenario,
            rep.step_duration
        )?;
        crate::outln!(
            "  det dPhi/dx   in [{:.4}, {:.4}], zero at {:?} s",
            rep.ranges.phi[0],
            rep.ranges.phi[1],
            rep.zero_crossings.phi
        )?;
        crate::outln!(
            "  det dPhi33/dx in [{:.4}, {:.4}], zero at {:?} s",
            rep.ranges.phi33[0],
            rep.ranges.phi33[1],
            rep.zero_crossings.phi33
        )?;
        crate::outln!(
            "  det dPhi42/dx in [{:.4}, {:.4}], zero at {:?} s",
            rep.ranges.phi42[0],
            rep.ranges.phi42[1],
            rep.zero_crossings.phi42
        )?;
    }
    Ok(())
}
