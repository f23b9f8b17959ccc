//! Claims on the robustness test: Coulomb friction in the hips (Fig. 15).

use super::{CYCLE_TOL, FRICTION_BAND, FRICTION_WINDOW, Finding, cycle_text, minmax, outcome_text};
use crate::computed::{Computed, Run, capitalized};
use biped_core::simulate::LimitCycle;

/// `(e_ψ, e_ψ̇)` at the end of the run (true minus estimated, the angle modulo 2π).
fn run_end_errors(run: &Run) -> (f64, f64) {
    let (x, e) = (&run.summary.final_state, &run.summary.final_estimate);
    (biped_core::robots::angle_diff(x[5], e[5]), x[2] - e[2])
}

/// Fig. 15: observer 2's loop with the paper's friction.
pub(super) fn stable_cycle(d: &Computed) -> Finding {
    let run = &d.cycle_sbs_friction;
    let (_, text) = cycle_text(run);
    let last: Vec<f64> = run
        .steps
        .iter()
        .rev()
        .take(FRICTION_WINDOW)
        .map(|r| r.thetadot1_minus)
        .collect();
    let (lo, hi) = minmax(&last);
    let spread = hi - lo;
    let holds = run.walked() && last.len() == FRICTION_WINDOW && spread < FRICTION_BAND;
    let w = &d.walk_sbs_friction;
    let e = w.steps.last();
    let smooth = LimitCycle::detect(&run.steps, CYCLE_TOL).is_some();
    Finding {
        observer: run.kind.observer(),
        claim: format!(
            "with {} N·m of Coulomb friction in the hips, {}'s loop still reaches a stable cycle",
            w.scenario.simulation.friction,
            run.label()
        ),
        ours: format!(
            "{text}; θ̇1⁻ over the last {FRICTION_WINDOW} steps within [{lo:.5}, {hi:.5}] rad/s (spread {spread:.1e}); estimation error at the impacts e_ψ = {:.2e} rad, e_ψ̇ = {:.2e} rad/s (T_O never reached)",
            e.map(|r| r.orientation_errors_or_zero().0)
                .unwrap_or(f64::NAN),
            e.map(|r| r.orientation_errors_or_zero().1)
                .unwrap_or(f64::NAN)
        ),
        holds,
        criterion: format!(
            "the walk does not fall and θ̇1⁻ stays within a band of {FRICTION_BAND:.0e} rad/s over its last {FRICTION_WINDOW} steps (the sign of the friction and the sampling leave a small step-to-step jitter, so the {CYCLE_TOL:.0e} rad/s test of the smooth case is too strict here)"
        ),
        explanation: if holds {
            format!(
                "The gait settles on a cycle, up to a bounded jitter of {spread:.1e} rad/s{}; it is a different cycle (θ̇1⁻ ≈ {hi:.3} rad/s instead of the frictionless one) and the estimate carries a steady bias: the friction torque is not in the observer's model, so the estimation error no longer converges to zero. The paper does not report the estimation error with friction.",
                if smooth {
                    ""
                } else {
                    " (not a period-one cycle to 1e-6 rad/s)"
                }
            )
        } else {
            format!("θ̇1⁻ does not settle within the band: {}", outcome_text(run))
        },
    }
}

/// Observer 1's loop with the friction the paper tests observer 2 with.
pub(super) fn other_observer(d: &Computed) -> Finding {
    let run = &d.walk_smo_friction;
    let name = run.label();
    let holds = run.walked();
    let r = run.steps.first();
    Finding {
        observer: run.kind.observer(),
        claim: format!(
            "{name}'s loop (not tested with friction in the paper) also walks with {} N·m of Coulomb friction",
            run.scenario.simulation.friction
        ),
        ours: match r {
            Some(r) => format!(
                "{}; at the first impact e_ψ = {:.2e} rad, e_ψ̇ = {:.2e} rad/s",
                outcome_text(run),
                r.orientation_errors_or_zero().0,
                r.orientation_errors_or_zero().1
            ),
            None => format!(
                "{}, before the first impact; there e_ψ = {:.2e} rad, e_ψ̇ = {:.2e} rad/s",
                outcome_text(run),
                run_end_errors(run).0,
                run_end_errors(run).1
            ),
        },
        holds,
        criterion: format!("the {}-step walk does not fall", d.settings.walk_steps),
        explanation: if holds {
            format!(
                "{} tolerates the unmodelled friction here.",
                capitalized(name)
            )
        } else {
            let (when, e_dpsi) = match r {
                Some(r) => (
                    "at the first impact",
                    r.orientation_errors_or_zero().1.abs(),
                ),
                None => (
                    "when it falls, during the first step",
                    run_end_errors(run).1.abs(),
                ),
            };
            let other = &d.walk_sbs_friction;
            let other_error = match other.steps.first() {
                Some(r) => format!("{:.2} rad/s", r.orientation_errors_or_zero().1.abs()),
                None => "no impact".into(),
            };
            format!(
                "In our model {name} does not tolerate it: the friction torque ({} N·m on each hip) is not in the observer's model, the estimate of ψ̇ is off by {e_dpsi:.2} rad/s {when} ({} with the same friction, at its first impact: {other_error}), the controller acts on that estimate and the robot falls ({}). The paper does not test this case.",
                run.scenario.simulation.friction,
                other.label(),
                outcome_text(run)
            )
        },
    }
}
