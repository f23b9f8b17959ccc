//! `biped return-map`: the full return map on the impact surface of any robot's loop (fixed
//! point by Newton iteration, Jacobian eigenvalues with a step study), on the true state or an
//! estimate.

use crate::cli::ReturnMapArgs;
use crate::fingerprint::{Provenance, RunRecord};
use crate::robots::{CliRobot, Visitor};
use anyhow::Result;
use biped_core::analysis::poincare::{self, return_map_of};
use serde::Serialize;

/// The JSON document of `return-map` (stable; read by other tools).
#[derive(Debug, Serialize)]
pub struct ReturnMapOutput<'a> {
    /// The scenario's name.
    pub scenario: &'a str,
    /// The feedback path.
    pub feedback: &'static str,
    /// The map.
    #[serde(flatten)]
    pub map: &'a poincare::ReturnMap,
    /// The fingerprint of `run`.
    pub fingerprint: String,
    /// What determined the map.
    pub run: RunRecord,
}

/// `biped return-map` on the scenario of `a`.
pub fn run(a: &ReturnMapArgs) -> Result<()> {
    crate::robots::visit(crate::config::load_any(&a.scenario)?, Command(a))
}

struct Command<'a>(&'a ReturnMapArgs);

impl Visitor for Command<'_> {
    type Output = Result<()>;

    fn visit<S: CliRobot>(self, sc: S) -> Result<()> {
        let a = self.0;
        let p = crate::robots::prepare(&sc, &a.run)?;
        let (sc, feedback) = (&p.scenario, p.feedback);
        let r = return_map_of(sc, feedback, S::RETURN_MAP_WARMUP)
            .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name())))?;
        let label = S::feedback_label(feedback);
        if a.json {
            let prov = Provenance::of(RunRecord::new(
                "return-map",
                label,
                &serde_json::json!({}),
                sc,
            )?);
            let out = ReturnMapOutput {
                scenario: sc.name(),
                feedback: label,
                map: &r,
                fingerprint: prov.fingerprint,
                run: prov.run,
            };
            crate::outln!("{}", serde_json::to_string(&out)?)?;
            return Ok(());
        }
        if let Some(h) = S::return_map_heading(feedback) {
            crate::outln!("{h}")?;
        }
        print(&r)
    }
}

/// Prints a return map: fixed point, eigenvalues, step study.
pub fn print(r: &poincare::ReturnMap) -> Result<()> {
    if r.converged {
        crate::outln!(
            "fixed point {:?} (Newton: {} iterations, residual {:.1e})",
            r.fixed_point,
            r.iterations,
            r.residual
        )?;
        crate::outln!("spectral radius {:.6}; eigenvalues:", r.spectral_radius)?;
        for e in &r.eigenvalues {
            crate::outln!(
                "  {:+.6} {:+.6}i  (|.| = {:.6})",
                e.re,
                e.im,
                e.re.hypot(e.im)
            )?;
        }
        crate::outln!("step study [h, radius]: {:?}", r.step_study)?;
    } else {
        // No numbers dressed as a result: the reasons are the warnings below.
        crate::outln!("no fixed point of the return map was found")?;
    }
    for w in &r.warnings {
        crate::outln!("warning: {w}")?;
    }
    Ok(())
}
