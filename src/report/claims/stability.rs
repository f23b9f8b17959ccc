//! Claims on the stability of the walk: the cycle against the paper's fixed point, λ, the basin
//! of attraction and the full return map.

use super::{CYCLE_TOL, DOMAIN_TOL, Finding, PAPER_REL_TOL, SLOPE_TOL, opt, outcome_text};
use crate::computed::{Computed, label};
use crate::paper::{self, typeset};
use biped_core::analysis::basin::BasinPoint;
use biped_core::scenario::FeedbackKind;
use biped_core::simulate::LimitCycle;

/// `|θ̇1 - the paper's fixed point|` allowed (rad/s).
fn fixed_point_tol() -> f64 {
    PAPER_REL_TOL * paper::FIXED_POINT.abs()
}

/// The cycle's θ̇1 against the paper's fixed point: observer 1's long walk, or the true-state
/// one if observer 1's settled on no cycle.
pub(super) fn cycle_thetadot1(d: &Computed) -> Finding {
    let fp = paper::FIXED_POINT;
    let tol = fixed_point_tol();
    let claim = "the walking cycle's θ̇1⁻ is the paper's fixed point".to_string();
    let cycle = [&d.cycle_smo, &d.cycle_true]
        .into_iter()
        .find_map(|run| LimitCycle::detect(&run.steps, CYCLE_TOL).map(|c| (run, c)));
    let Some((run, c)) = cycle else {
        return Finding {
            observer: None,
            claim,
            ours: "no cycle detected".into(),
            holds: false,
            criterion: format!("within {:.0} % of {fp} rad/s", PAPER_REL_TOL * 100.0),
            explanation: format!(
                "neither {}'s nor the {} walk settled on a cycle: {}",
                d.cycle_smo.label(),
                FeedbackKind::TrueState.name(),
                outcome_text(&d.cycle_smo)
            ),
        };
    };
    let diff = c.thetadot1_minus - fp;
    let holds = diff.abs() <= tol;
    Finding {
        observer: None,
        claim,
        ours: format!(
            "θ̇1⁻ = {:.5} rad/s on the cycle of {}'s loop ({:+.4} rad/s, {:+.2} % from the paper)",
            c.thetadot1_minus,
            run.label(),
            diff,
            100.0 * diff / fp.abs()
        ),
        holds,
        criterion: format!(
            "within {:.0} % ({tol:.4} rad/s) of {fp} rad/s, a value read off a graph",
            PAPER_REL_TOL * 100.0
        ),
        explanation: if holds {
            format!(
                "Agrees to {:.2} %; to two decimals ours is {:.2} rad/s. The paper's value is read off Fig. 7 and its model differs from ours by the errata (corrected H13 and D_e entries).",
                100.0 * diff.abs() / fp.abs(),
                c.thetadot1_minus
            )
        } else {
            "The cycles differ by more than the graph-reading tolerance; the paper's printed model has errata (docs/paper-errata.md) that change the dynamics.".into()
        },
    }
}

/// λ: fixed point and slope.
pub(super) fn lambda_fixed_point(d: &Computed) -> Finding {
    let l = &d.lambda;
    let fp = typeset(paper::FIXED_POINT);
    let holds = matches!((l.fixed_point, l.slope), (Some(x), Some(s))
        if (x - paper::FIXED_POINT).abs() <= fixed_point_tol() && s.abs() < 1.0);
    Finding {
        observer: None,
        claim: format!(
            "λ has a fixed point near {fp} rad/s and it is asymptotically stable (|dλ/dθ̂̇1| < 1)"
        ),
        ours: format!(
            "fixed point {} rad/s, slope {} (no initial error); with the scenario's errors: fixed point {} rad/s, slope {}",
            opt(l.fixed_point, 5),
            opt(l.slope, 4),
            opt(d.lambda_errors.fixed_point, 5),
            opt(d.lambda_errors.slope, 4)
        ),
        holds,
        criterion: format!(
            "a fixed point bracketed on the {}-point grid, within {:.0} % of {fp} rad/s, with |slope| < 1",
            l.points.len(),
            PAPER_REL_TOL * 100.0,
        ),
        explanation: if holds {
            "The fixed point is the same cycle as the long walks reach; the slope is the rate at which step-to-step deviations shrink.".into()
        } else {
            "no stable fixed point within the tolerance was bracketed on this grid".into()
        },
    }
}

/// λ's domain.
pub(super) fn lambda_domain(d: &Computed) -> Finding {
    let l = &d.lambda;
    let [lo, hi] = paper::LAMBDA_DOMAIN;
    let dom = l.domain;
    let holds =
        dom.is_some_and(|[a, b]| (a - lo).abs() <= DOMAIN_TOL && (b - hi).abs() <= DOMAIN_TOL);
    let fmt = |d: Option<[f64; 2]>| {
        d.map(|[a, b]| format!("[{a:.3}, {b:.3}]"))
            .unwrap_or_else(|| "empty".into())
    };
    let defined = l.points.iter().filter(|p| p.lambda.is_some()).count();
    let [start, end] = paper::LAMBDA_ARGUMENT;
    Finding {
        observer: None,
        claim: format!(
            "λ is defined for θ̂̇1(T_I¹) between {} and {} rad/s",
            typeset(lo),
            typeset(hi)
        ),
        ours: format!(
            "defined at {defined} of {} grid points; domain {} rad/s with no initial error, {} rad/s with the scenario's errors",
            l.points.len(),
            fmt(dom),
            fmt(d.lambda_errors.domain)
        ),
        holds,
        criterion: format!(
            "with no initial error on ψ, ψ̇, both ends of the domain within {DOMAIN_TOL} rad/s of the paper's"
        ),
        explanation: if holds {
            format!(
                "The ends agree within {DOMAIN_TOL} rad/s; they are limited by the grid spacing ({:.3} rad/s in θ̂̇1(T_I⁰)) and by the torque saturation ({} N·m) that keeps the outputs from converging before the impact at the extremes. With the scenario's initial errors the domain is narrower.",
                (end - start) / (l.points.len().max(2) - 1) as f64,
                d.smo.model.torque_limit
            )
        } else {
            "The domain's ends differ from the paper's by more than the tolerance; λ is undefined where T_O ≤ T_C < T_I fails, which depends on the saturation and on the gains (and on the grid's resolution in --quick).".into()
        },
    }
}

/// The basin contains the scenario's point.
pub(super) fn basin_contains_star(d: &Computed) -> Finding {
    let b = &d.basin;
    let g = &b.grid;
    let psi_d = d.smo.gait.psi_d;
    // Distances in units of each axis's range.
    let span = |r: [f64; 2]| (r[1] - r[0]).abs().max(1e-12);
    let ps = span([g.psi_ratio[0] * psi_d, g.psi_ratio[1] * psi_d]);
    let nearest = b.points.iter().min_by(|p, q| {
        let dist = |p: &BasinPoint| {
            ((p.coordinates[0] - psi_d - b.star.0) / ps).powi(2)
                + ((p.coordinates[1] - b.star.1) / span(g.dpsi)).powi(2)
                + ((p.coordinates[2] - b.star.2) / span(g.theta)).powi(2)
        };
        dist(p).total_cmp(&dist(q))
    });
    let conv = b.points.iter().filter(|p| p.converged).count();
    let holds = nearest.is_some_and(|p| p.converged);
    let failed: Vec<&BasinPoint> = b.points.iter().filter(|p| !p.converged).collect();
    let mut outcomes: Vec<(String, usize)> = Vec::new();
    for p in &failed {
        match outcomes.iter_mut().find(|o| o.0 == p.outcome) {
            Some(o) => o.1 += 1,
            None => outcomes.push((p.outcome.clone(), 1)),
        }
    }
    let slowest_ok = b
        .points
        .iter()
        .filter(|p| p.converged)
        .map(|p| p.coordinates[2])
        .fold(f64::NEG_INFINITY, f64::max);
    let fail_text = if failed.is_empty() {
        "every grid point converges".to_string()
    } else {
        format!(
            "the {} points that do not converge have θ̂̇1(T_I⁰) in [{:.3}, {:.3}] rad/s (outcomes: {}; \"walking\" means it walked but had not reached the cycle's tolerance)",
            failed.len(),
            failed
                .iter()
                .map(|p| p.coordinates[2])
                .fold(f64::INFINITY, f64::min),
            failed
                .iter()
                .map(|p| p.coordinates[2])
                .fold(f64::NEG_INFINITY, f64::max),
            outcomes
                .iter()
                .map(|(o, n)| format!("{o} {n}"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    Finding {
        observer: None,
        claim: "the scenario's initial errors (the star of Fig. 8) lie in the basin of attraction of the cycle".into(),
        ours: match nearest {
            Some(p) => format!(
                "star (e_ψ, e_ψ̇, θ̂̇1(T_I⁰)) = ({:.4}, {:.3}, {:.3}); nearest grid point ({:.4}, {:.3}, {:.3}) {} ({}); {conv} of {} grid points converge",
                b.star.0,
                b.star.1,
                b.star.2,
                p.coordinates[0] - psi_d,
                p.coordinates[1],
                p.coordinates[2],
                if p.converged {
                    "converges"
                } else {
                    "does not converge"
                },
                p.outcome,
                b.points.len()
            ),
            None => "empty grid".into(),
        },
        holds,
        criterion: format!(
            "the grid point nearest the star reaches the cycle (|θ̇1⁻ − θ̇1*| < {:.0e} rad/s) within {} steps",
            g.tolerance, g.max_steps
        ),
        explanation: format!(
            "{} No grid point with θ̂̇1(T_I⁰) above {slowest_ok:.3} rad/s (a slow initial stance leg) converges; {fail_text}.",
            if holds {
                "The star's neighbourhood is in the basin."
            } else {
                "The grid point nearest the star does not reach the cycle within the steps walked."
            }
        ),
    }
}

pub(super) fn return_map_stable(d: &Computed) -> Finding {
    let (rt, rs) = (&d.return_true, &d.return_smo);
    let holds = rt.spectral_radius < 1.0 && rs.spectral_radius < 1.0;
    Finding {
        observer: None,
        claim: "the full return map on the impact surface is contracting at its fixed point (spectral radius < 1)".into(),
        ours: format!(
            "spectral radius {:.5} with {} ({} dimensions), {:.5} with {} ({} dimensions); Newton residual {:.1e}, {:.1e}",
            rt.spectral_radius,
            label(FeedbackKind::TrueState),
            rt.dimension,
            rs.spectral_radius,
            label(d.smo.feedback),
            rs.dimension,
            rt.residual,
            rs.residual
        ),
        holds,
        criterion: "both spectral radii below 1".into(),
        explanation: if holds {
            "All other eigenvalues are (numerically) zero: the finite-time controller and observer collapse every direction but the one along the zero dynamics within a step.".into()
        } else {
            "an eigenvalue lies on or outside the unit circle".into()
        },
    }
}

pub(super) fn return_map_equals_lambda_slope(d: &Computed) -> Finding {
    let (rt, rs) = (&d.return_true, &d.return_smo);
    let slope = d.lambda.slope;
    let holds = slope.is_some_and(|s| (s - rs.spectral_radius).abs() < SLOPE_TOL);
    Finding {
        observer: None,
        claim: "the return map's spectral radius equals the slope of λ at its fixed point (the restricted map carries the stability)".into(),
        ours: format!(
            "spectral radius {:.5} ({}), {:.5} (true state); slope of λ {}",
            rs.spectral_radius,
            label(d.smo.feedback),
            rt.spectral_radius,
            opt(slope, 5)
        ),
        holds,
        criterion: format!("|spectral radius − slope| < {SLOPE_TOL:.0e}"),
        explanation: if holds {
            "The dominant eigenvalue is the restricted map's slope, as the reduction to the zero-dynamics manifold predicts.".into()
        } else {
            "the two estimates differ by more than the finite-difference tolerance".into()
        },
    }
}
