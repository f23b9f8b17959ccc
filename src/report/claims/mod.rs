//! The paper's claims checked against this run. [`CLAIMS`] is the registry: each entry cites
//! what the paper says and where, and checks it on the [`Computed`] results. Every number in
//! `ours` is measured in the run, every `holds` decided by the criterion stated with it. The
//! checks are grouped by topic: [`walks`] (each observer's timing and cycle), [`stability`],
//! [`observability`] and [`friction`].

mod friction;
mod observability;
mod stability;
mod walks;

use crate::computed::{Computed, Run};
use biped_core::robots::three_link::estimators::ThreeLinkEstimator as ObserverEntry;
use biped_core::simulate::{LimitCycle, Outcome};
use serde::Serialize;

/// One checked claim, as `claims.json` and the report list it.
#[derive(Clone, Debug, Serialize)]
pub struct Claim {
    /// Short identifier.
    pub id: String,
    /// What is claimed.
    pub claim: String,
    /// What the paper says or shows, and where.
    pub paper: String,
    /// What this run measured.
    pub ours: String,
    /// Whether the claim holds by `criterion`.
    pub holds: bool,
    /// The criterion.
    pub criterion: String,
    /// Why it holds or, when it does not, why not.
    pub explanation: String,
}

/// What a check finds in the run: the claim as this run states it, and the verdict.
#[derive(Debug)]
pub struct Finding {
    /// The observer the claim is about: its claim id names the claim (see [`ClaimEntry::id`]).
    pub observer: Option<&'static ObserverEntry>,
    /// What is claimed.
    pub claim: String,
    /// What this run measured.
    pub ours: String,
    /// Whether the claim holds by `criterion`.
    pub holds: bool,
    /// The criterion.
    pub criterion: String,
    /// Why it holds or, when it does not, why not.
    pub explanation: String,
}

/// One registered claim of the paper.
#[derive(Debug)]
pub struct ClaimEntry {
    /// Identifier in `claims.json`; [`OBSERVER`] in it stands for the claim id of the observer
    /// the finding is about (from the observer registry), so a claim made of each observer has
    /// one entry per observer with the same `id`.
    pub id: &'static str,
    /// Where the paper makes the claim (section, figure), or "not reported".
    pub section: &'static str,
    /// What the paper says there (quoted) or shows.
    pub paper: &'static str,
    /// Checks the claim on this run.
    pub check: fn(&Computed) -> Finding,
}

/// The placeholder of an observer's claim id in [`ClaimEntry::id`].
pub const OBSERVER: &str = "{observer}";

impl ClaimEntry {
    /// Checks the claim on `d`.
    pub fn evaluate(&self, d: &Computed) -> Claim {
        let f = (self.check)(d);
        Claim {
            id: match f.observer {
                Some(o) => self.id.replace(OBSERVER, o.claim_id),
                None => self.id.to_string(),
            },
            claim: f.claim,
            paper: format!("{}: {}", self.section, self.paper),
            ours: f.ours,
            holds: f.holds,
            criterion: f.criterion,
            explanation: f.explanation,
        }
    }
}

/// Tolerance of a period-one cycle: the last two steps' `θ̇1⁻` agree within this (rad/s).
pub const CYCLE_TOL: f64 = 1e-6;
/// Relative tolerance when comparing a number with one the paper reads off a graph.
pub const PAPER_REL_TOL: f64 = 0.01;
/// Tolerance on the ends of λ's domain against the paper's (rad/s).
pub const DOMAIN_TOL: f64 = 0.2;
/// Steps over which the friction case's cycle is judged.
pub const FRICTION_WINDOW: usize = 10;
/// Band of `θ̇1⁻` allowed over them (rad/s).
pub const FRICTION_BAND: f64 = 1e-3;
/// Agreement required between the return map's spectral radius and λ's slope.
pub const SLOPE_TOL: f64 = 1e-3;

const CONVERGES_BEFORE_EACH_IMPACT: &str =
    "\"the estimation error converges towards zero before each impact\" (T_O¹ < T_I¹)";
const FIRST_STEP_TIMING: &str = "T_O^i ≤ T_C^i < T_I^i for the steps of the proof, including the first (step a) of the procedure)";
const TUNED_FOR_TIMING: &str =
    "the observer and controller are tuned so that T_O^i ≤ T_C^i < T_I^i";
const T_O_ZERO_AFTER_FIRST_STEP: &str = "T_O^i ≤ T_C^i; \"it is obvious that T_O^i = 0 for i > 1\"";
const STABLE_CYCLE_SECTIONS: &str =
    "IV.2.2 (observer 1, Figs. 7-8) and IV.3.2 (observer 2, Figs. 13-14)";
const STABLE_CYCLE: &str = "the biped reaches a stable periodic cycle";
const ONE_SINGULAR_POINT: &str =
    "the determinant crosses zero during the swing phase (one singular point per step)";

/// Every claim, in the order of the report.
pub static CLAIMS: &[ClaimEntry] = &[
    ClaimEntry {
        id: "{observer}_converges_before_first_impact",
        section: "IV.2.1",
        paper: CONVERGES_BEFORE_EACH_IMPACT,
        check: |d| walks::converges_before_first_impact(&d.walk_smo),
    },
    ClaimEntry {
        id: "{observer}_converges_before_first_impact",
        section: "IV.3.2",
        paper: CONVERGES_BEFORE_EACH_IMPACT,
        check: |d| walks::converges_before_first_impact(&d.walk_sbs),
    },
    ClaimEntry {
        id: "{observer}_first_step_timing",
        section: "IV.2.2",
        paper: FIRST_STEP_TIMING,
        check: |d| walks::first_step_timing(&d.walk_smo),
    },
    ClaimEntry {
        id: "{observer}_first_step_timing",
        section: "IV.2.2",
        paper: FIRST_STEP_TIMING,
        check: |d| walks::first_step_timing(&d.walk_sbs),
    },
    ClaimEntry {
        id: "{observer}_controller_converges_before_impact",
        section: "IV.2.2",
        paper: TUNED_FOR_TIMING,
        check: |d| walks::controller_before_impact(&d.walk_smo),
    },
    ClaimEntry {
        id: "{observer}_t_o_before_t_c",
        section: "IV.2.2",
        paper: T_O_ZERO_AFTER_FIRST_STEP,
        check: |d| walks::observer_before_controller(&d.walk_smo),
    },
    ClaimEntry {
        id: "{observer}_controller_converges_before_impact",
        section: "IV.2.2",
        paper: TUNED_FOR_TIMING,
        check: |d| walks::controller_before_impact(&d.walk_sbs),
    },
    ClaimEntry {
        id: "{observer}_t_o_before_t_c",
        section: "IV.2.2",
        paper: T_O_ZERO_AFTER_FIRST_STEP,
        check: |d| walks::observer_before_controller(&d.walk_sbs),
    },
    ClaimEntry {
        id: "{observer}_stable_cycle",
        section: STABLE_CYCLE_SECTIONS,
        paper: STABLE_CYCLE,
        check: |d| walks::stable_cycle(&d.cycle_smo),
    },
    ClaimEntry {
        id: "{observer}_stable_cycle",
        section: STABLE_CYCLE_SECTIONS,
        paper: STABLE_CYCLE,
        check: |d| walks::stable_cycle(&d.cycle_sbs),
    },
    ClaimEntry {
        id: "cycle_thetadot1",
        section: "IV.2.2",
        paper: "a fixed point at approximately -1.63 rad/s",
        check: stability::cycle_thetadot1,
    },
    ClaimEntry {
        id: "lambda_fixed_point",
        section: "IV.2.2, Fig. 7",
        paper: "\"a fixed point appears at approximately −1.63 rad/s, and corresponds to an asymptotically stable walking cycle\"",
        check: stability::lambda_fixed_point,
    },
    ClaimEntry {
        id: "lambda_domain",
        section: "IV.2.2",
        paper: "\"λ is undefined for θ̂1(T_I¹) less than −2.4 rad/s and more than −1.1 rad/s\"",
        check: stability::lambda_domain,
    },
    ClaimEntry {
        id: "det_phi_crosses_zero_once",
        section: "Fig. 2",
        paper: ONE_SINGULAR_POINT,
        check: |d| observability::crosses_zero_once(d, "det dΦ/dx", |x| x.phi),
    },
    ClaimEntry {
        id: "det_phi33_crosses_zero_once",
        section: "Fig. 9 (bold)",
        paper: ONE_SINGULAR_POINT,
        check: |d| observability::crosses_zero_once(d, "det dΦ33/dx", |x| x.phi33),
    },
    ClaimEntry {
        id: "det_phi42_nonzero",
        section: "IV.3.1, Fig. 9 (dotted)",
        paper: "{4,2} also loses observability, \"but not in the same conditions\" as {3,3}",
        check: observability::det_phi42_nonzero,
    },
    ClaimEntry {
        id: "{observer}_switches_before_singularity",
        section: "IV.3.1",
        paper: "T_SW is the first time in the step with |det dΦ33(x̂)/dx̂| = D_SW (Fig. 10)",
        check: observability::switches_before_singularity,
    },
    ClaimEntry {
        id: "friction_{observer}_stable",
        section: "IV.3.2, Fig. 15",
        paper: "\"the walking gait converges to a stable cycle, which characterizes the robustness of the observer-based control\"",
        check: friction::stable_cycle,
    },
    ClaimEntry {
        id: "friction_{observer}",
        section: "not reported",
        paper: "the friction test (Fig. 15) is made with observer 2 only; the conclusion speaks of the robustness of the observer-based control in general",
        check: friction::other_observer,
    },
    ClaimEntry {
        id: "basin_contains_star",
        section: "IV.2.2, Fig. 8",
        paper: "every point of the drawn 3-D area converges to the stable cycle; the star marks the scenario's conditions",
        check: stability::basin_contains_star,
    },
    ClaimEntry {
        id: "return_map_stable",
        section: "IV.2.2",
        paper: "stability is proven on the restricted map λ only; the full map is our check of that reduction",
        check: stability::return_map_stable,
    },
    ClaimEntry {
        id: "return_map_equals_lambda_slope",
        section: "IV.2.2",
        paper: "stability is decided on the one-dimensional restriction λ (ref. 26's reduction)",
        check: stability::return_map_equals_lambda_slope,
    },
];

/// Every claim, checked on `d`.
pub fn claims(d: &Computed) -> Vec<Claim> {
    CLAIMS.iter().map(|c| c.evaluate(d)).collect()
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|v| format!("{v:.digits$}"))
        .unwrap_or_else(|| "none".into())
}

/// A time in seconds, or "never".
fn secs(v: Option<f64>, digits: usize) -> String {
    v.map(|v| format!("{v:.digits$} s"))
        .unwrap_or_else(|| "never".into())
}

fn outcome_text(run: &Run) -> String {
    match &run.summary.outcome {
        Outcome::Walking => format!("walked {} steps", run.summary.steps_completed),
        Outcome::Fell { t, cause } => format!(
            "fell at t = {t:.3} s after {} step(s) ({cause})",
            run.summary.steps_completed
        ),
        o => format!("{} after {} step(s)", o.name(), run.summary.steps_completed),
    }
}

fn minmax(v: &[f64]) -> (f64, f64) {
    (
        v.iter().copied().fold(f64::INFINITY, f64::min),
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    )
}

fn cycle_text(run: &Run) -> (Option<LimitCycle>, String) {
    let c = LimitCycle::detect(&run.steps, CYCLE_TOL);
    let n = run.steps.len();
    let diff = if n >= 2 {
        (run.steps[n - 1].thetadot1_minus - run.steps[n - 2].thetadot1_minus).abs()
    } else {
        f64::NAN
    };
    let text = match (&c, run.steps.last()) {
        (Some(c), _) => format!(
            "after {n} steps θ̇1⁻ = {:.5} rad/s (last two steps differ by {diff:.1e}), period {:.4} s, step {:.4} m, {:.3} m/s",
            c.thetadot1_minus, c.period, c.step_length, c.speed
        ),
        (None, Some(l)) => format!(
            "{}; last θ̇1⁻ = {:.5} rad/s, last two steps differ by {diff:.1e} rad/s",
            outcome_text(run),
            l.thetadot1_minus
        ),
        (None, None) => outcome_text(run),
    };
    (c, text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::{self, typeset};

    fn paper_text(id: &str) -> &'static str {
        CLAIMS
            .iter()
            .find(|c| c.id == id)
            .map(|c| c.paper)
            .unwrap_or_default()
    }

    /// The registry quotes the paper's words, numbers included: they must be the numbers the
    /// claims are checked against.
    #[test]
    fn quotes_cite_the_reference_numbers() {
        let fp = paper::FIXED_POINT;
        assert!(paper_text("cycle_thetadot1").contains(&format!("{fp} rad/s")));
        assert!(paper_text("lambda_fixed_point").contains(&format!("{} rad/s", typeset(fp))));
        let [lo, hi] = paper::LAMBDA_DOMAIN;
        let domain = format!(
            "less than {} rad/s and more than {} rad/s",
            typeset(lo),
            typeset(hi)
        );
        assert!(paper_text("lambda_domain").contains(&domain));
    }

    /// A claim made of one observer is named by it; two entries may share an id only then.
    #[test]
    fn ids_are_unique_up_to_the_observer() {
        for (i, a) in CLAIMS.iter().enumerate() {
            for b in &CLAIMS[i + 1..] {
                assert!(a.id != b.id || a.id.contains(OBSERVER), "{} twice", a.id);
            }
        }
    }
}
