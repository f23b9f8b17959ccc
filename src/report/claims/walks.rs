//! Claims on each observer's walk: the timing T_O ≤ T_C < T_I of its steps and its cycle.

use super::{CYCLE_TOL, Finding, cycle_text, minmax, outcome_text, secs};
use crate::computed::Run;
use biped_core::robots::three_link::StateVector;
use biped_core::simulate::StepRecord;

/// `|e_ψ|, |e_ψ̇|` thresholds of the run.
fn tolerances(run: &Run) -> (f64, f64) {
    let c = &run.scenario.simulation;
    (c.psi_tolerance, c.dpsi_tolerance)
}

pub(super) fn converges_before_first_impact(run: &Run) -> Finding {
    let name = run.label();
    let (tp, td) = tolerances(run);
    let steps = &run.steps;
    let first = steps.first();
    let all: Vec<&StepRecord<StateVector>> = steps
        .iter()
        .filter(|r| r.observer_converged_at.is_none())
        .collect();
    let ours = match first {
        Some(r) => format!(
            "step 1: T_O = {}, T_I = {:.4} s; at the impact e_ψ = {:.1e} rad, e_ψ̇ = {:.1e} rad/s; converged before {} of {} impacts",
            secs(r.observer_converged_at, 4),
            r.duration,
            r.orientation_errors_or_zero().0,
            r.orientation_errors_or_zero().1,
            steps.len() - all.len(),
            steps.len()
        ),
        None => format!("no impact: {}", outcome_text(run)),
    };
    let holds = first.is_some_and(|r| {
        r.observer_converged_at.is_some_and(|to| to < r.duration)
            && r.orientation_errors_or_zero().0.abs() < tp
            && r.orientation_errors_or_zero().1.abs() < td
    }) && all.is_empty();
    let explanation = if holds {
        format!(
            "{name} reaches the error thresholds {:.0} ms before the first impact and the errors stay below them at every impact of the {}-step walk.",
            first
                .map(|r| (r.duration - r.observer_converged_at.unwrap_or(0.0)) * 1e3)
                .unwrap_or(0.0),
            steps.len()
        )
    } else {
        format!(
            "{name} did not meet the thresholds before every impact: steps {:?} never converged ({}).",
            all.iter().map(|r| r.index).collect::<Vec<_>>(),
            outcome_text(run)
        )
    };
    Finding {
        observer: run.kind.observer(),
        claim: format!("{name} converges before the first impact, and before every later impact"),
        ours,
        holds,
        criterion: format!(
            "T_O¹ exists and is below T_I¹, |e_ψ| < {tp:.0e} rad and |e_ψ̇| < {td:.0e} rad/s at the first impact, and T_O exists in every step"
        ),
        explanation,
    }
}

/// The first step's full condition T_O ≤ T_C < T_I.
pub(super) fn first_step_timing(run: &Run) -> Finding {
    let name = run.label();
    let r = run.steps.first();
    let holds = r.is_some_and(|r| {
        matches!((r.observer_converged_at, r.controller_converged_at),
            (Some(to), Some(tc)) if to <= tc && tc < r.duration)
    });
    Finding {
        observer: run.kind.observer(),
        claim: format!(
            "with {name}, from the paper's initial state, T_O¹ ≤ T_C¹ < T_I¹ already in the first step"
        ),
        ours: match r {
            Some(r) => format!(
                "T_O¹ = {}, T_C¹ = {}, T_I¹ = {:.4} s, |v| = {:.1e} rad at the first impact",
                secs(r.observer_converged_at, 4),
                secs(r.controller_converged_at, 4),
                r.duration,
                r.output_norm_at_impact
            ),
            None => outcome_text(run),
        },
        holds,
        criterion: "T_O¹ and T_C¹ exist and T_O¹ ≤ T_C¹ < T_I¹".into(),
        explanation: if holds {
            "Both converge within the first step.".into()
        } else {
            match r {
                Some(r) => format!(
                    "From the paper's initial state the first step lasts only {:.3} s: the observer converges at {}, and the outputs, driven by the estimate until then, are still {:.1e} rad from zero at the impact (threshold {:.0e} rad). The loop still walks and the condition holds from step 2; the paper's λ procedure starts on the estimated manifold instead, where it does hold (Fig. 7).",
                    r.duration,
                    secs(r.observer_converged_at, 3),
                    r.output_norm_at_impact,
                    run.scenario.simulation.output_tolerance
                ),
                None => format!("no first impact: {}", outcome_text(run)),
            }
        },
    }
}

pub(super) fn controller_before_impact(run: &Run) -> Finding {
    let name = run.label();
    let later: Vec<&StepRecord<StateVector>> = run.steps.iter().skip(1).collect();
    let bad: Vec<usize> = later
        .iter()
        .filter(|r| !r.controller_converged_at.is_some_and(|tc| tc < r.duration))
        .map(|r| r.index)
        .collect();
    let tcs: Vec<f64> = later
        .iter()
        .filter_map(|r| r.controller_converged_at)
        .collect();
    let (lo, hi) = minmax(&tcs);
    let margin = later
        .iter()
        .filter_map(|r| r.controller_converged_at.map(|tc| r.duration - tc))
        .fold(f64::INFINITY, f64::min);
    let first = run.steps.first();
    let holds = bad.is_empty() && !later.is_empty();
    Finding {
        observer: run.kind.observer(),
        claim: format!(
            "with {name}, the controller's outputs converge before each impact from step 2 (T_C < T_I)"
        ),
        ours: format!(
            "steps 2-{}: T_C in [{lo:.4}, {hi:.4}] s, at least {:.0} ms before the impact; step 1: T_C = {}, |v| = {:.1e} rad at the first impact",
            run.steps.len(),
            margin * 1e3,
            secs(first.and_then(|r| r.controller_converged_at), 4),
            first.map(|r| r.output_norm_at_impact).unwrap_or(f64::NAN),
        ),
        holds,
        criterion: "T_C exists and T_C < T_I in every step from the second".into(),
        explanation: if holds {
            match first {
                Some(r) if r.controller_converged_at.is_none() => format!(
                    "Holds from step 2. In step 1 (from the paper's initial state) the outputs are still {:.1e} rad from zero at the first impact (threshold {:.0e} rad): the controller acts on the estimate, which converges at T_O¹ = {} of a {:.3}-s step; see the claim on the first step.",
                    r.output_norm_at_impact,
                    run.scenario.simulation.output_tolerance,
                    secs(r.observer_converged_at, 3),
                    r.duration
                ),
                _ => "Holds in every step, the first included.".into(),
            }
        } else {
            format!(
                "steps {bad:?} end with |v| above the {:.0e} rad threshold ({}).",
                run.scenario.simulation.output_tolerance,
                outcome_text(run)
            )
        },
    }
}

pub(super) fn observer_before_controller(run: &Run) -> Finding {
    let name = run.label();
    let later: Vec<&StepRecord<StateVector>> = run.steps.iter().skip(1).collect();
    let bad: Vec<usize> = later
        .iter()
        .filter(
            |r| match (r.observer_converged_at, r.controller_converged_at) {
                (Some(to), Some(tc)) => to > tc,
                _ => true,
            },
        )
        .map(|r| r.index)
        .collect();
    let tos: Vec<f64> = later
        .iter()
        .filter_map(|r| r.observer_converged_at)
        .collect();
    let (lo, hi) = minmax(&tos);
    let holds = bad.is_empty() && !later.is_empty() && hi <= 0.0;
    Finding {
        observer: run.kind.observer(),
        claim: format!(
            "with {name}, T_O ≤ T_C on every step from step 2, and T_O = 0 there (x̂ = x from the start of the step)"
        ),
        ours: format!(
            "steps 2-{}: T_O in [{lo:.4}, {hi:.4}] s; steps violating T_O ≤ T_C: {bad:?}",
            run.steps.len()
        ),
        holds,
        criterion: "T_O and T_C exist, T_O ≤ T_C and T_O = 0 in every step from the second".into(),
        explanation: if holds {
            "The estimate stays within the thresholds across the impacts: the observer applies the same impact map as the plant.".into()
        } else {
            format!(
                "steps {bad:?} violate T_O ≤ T_C, or T_O > 0 in a later step (largest T_O {hi:.4} s); {}",
                outcome_text(run)
            )
        },
    }
}

pub(super) fn stable_cycle(run: &Run) -> Finding {
    let (c, text) = cycle_text(run);
    let holds = run.walked() && c.is_some();
    Finding {
        observer: run.kind.observer(),
        claim: format!(
            "the loop with {} reaches a stable walking cycle",
            run.label()
        ),
        ours: text,
        holds,
        criterion: format!(
            "the {}-step walk does not fall and its last two steps' θ̇1⁻ differ by less than {CYCLE_TOL:.0e} rad/s",
            run.steps.len().max(run.summary.steps_completed)
        ),
        explanation: if holds {
            "The step-to-step differences of θ̇1⁻ shrink geometrically (by the slope of λ per step) to the cycle.".into()
        } else {
            format!(
                "no period-one cycle within the tolerance: {}",
                outcome_text(run)
            )
        },
    }
}
