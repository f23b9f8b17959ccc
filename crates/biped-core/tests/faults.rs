//! Numerical faults and long runs: reported as outcomes, never a panic or a silent NaN.

use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Outcome, SimHooks, StepRecord};
use nalgebra::Vector2;

#[test]
fn integrator_step_size_collapse_is_an_outcome() {
    let mut sc = Scenario::paper_smo();
    sc.simulation.tolerances.rtol = 1e-300;
    sc.simulation.tolerances.atol = 1e-300;
    sc.simulation.tolerances.h_min = 1e-9;
    let mut lp = sc.closed_loop(FeedbackKind::TrueState).unwrap();
    let s = lp.run(
        &sc.initial_true().to_vector(),
        2,
        &mut biped_core::simulate::NoHooks,
    );
    match s.outcome {
        Outcome::IntegrationFailed { t, ref cause } => {
            assert!(t.is_finite());
            assert!(cause.contains("step size collapse"), "{cause}");
        }
        other => panic!("expected an integration failure, got {other:?}"),
    }
    assert!(s.final_state.iter().all(|v| v.is_finite()));
}

#[test]
fn a_diverging_estimate_is_an_observer_fault_or_a_fall() {
    let mut sc = Scenario::paper_step_by_step();
    sc.initial.estimate[2] = 1e6; // absurd initial ψ̂̇
    let mut lp = sc.closed_loop(FeedbackKind::STEP_BY_STEP).unwrap();
    let s = lp.run(
        &sc.initial_true().to_vector(),
        3,
        &mut biped_core::simulate::NoHooks,
    );
    assert_ne!(s.outcome, Outcome::Walking);
    assert!(s.final_state.iter().all(|v| v.is_finite()), "{:?}", s);
}

#[test]
fn a_diverged_estimate_is_an_observer_fault_judged_physically() {
    // ψ̂̇ = 1e6 rad/s carries ψ̂ about 100 rad away within one sample. Before this check the loop
    // fed such estimates to the controller, whose trigonometry wraps them, and could report
    // "walking" with e_ψ = 130 rad (Prop. 2 with a tiny threshold, docs/results.md). Angles have
    // no chart, so the fault is physical: an angle error modulo 2π above the bound, or the
    // estimated torso past horizontal, never an angle compared with ±π.
    let mut sc = Scenario::paper_smo();
    sc.initial.estimate[2] = 1e6;
    let mut lp = sc.closed_loop(FeedbackKind::SMO).unwrap();
    let s = lp.run(
        &sc.initial_true().to_vector(),
        2,
        &mut biped_core::simulate::NoHooks,
    );
    match s.outcome {
        Outcome::ObserverFault { t, ref cause } => {
            assert!(t < 1e-3, "reported at the first samples, not at t = {t}");
            assert!(cause.contains("estimate diverged"), "{cause}");
        }
        ref other => panic!("expected an observer fault, got {other:?}"),
    }
}

struct Every {
    at: [usize; 2],
    values: Vec<f64>,
    count: usize,
}

impl SimHooks<StateVector, Vector2<f64>> for Every {
    fn step(&mut self, r: &StepRecord<StateVector>) {
        self.count += 1;
        if self.at.contains(&r.index) {
            self.values.push(r.thetadot1_minus);
        }
    }
}

#[test]
fn a_thousand_steps_without_drift_of_the_cycle() {
    // The paper's observer-based gait (observer 1, Prop. 3), keeping no trajectory: memory does
    // not grow with the number of steps (the loop itself allocates nothing per sample, see
    // tests/alloc.rs).
    let sc = Scenario::paper_smo();
    let mut lp = sc.closed_loop(FeedbackKind::SMO).unwrap();
    let mut hooks = Every {
        at: [100, 1000],
        values: vec![],
        count: 0,
    };
    let s = lp.run(&sc.initial_true().to_vector(), 1000, &mut hooks);
    assert_eq!(s.outcome, Outcome::Walking);
    assert_eq!(hooks.count, 1000);
    let (a, b) = (hooks.values[0], hooks.values[1]);
    assert!((a - b).abs() < 1e-6, "step 100: {a}, step 1000: {b}");
}

#[test]
fn regression_a_chattering_friction_law_ends_on_the_work_budget() {
    // A near-discontinuous Coulomb law (regularised below 1e-9 rad/s) with 50 N.m in the hips:
    // the integrator chatters around zero joint speed. The work budget ends the run within a
    // bounded number of evaluations per simulated second, and says why.
    let mut sc = Scenario::paper_smo();
    sc.simulation.friction = 50.0;
    sc.simulation.friction_velocity = 1e-9;
    let mut lp = sc.closed_loop(FeedbackKind::SMO).unwrap();
    let s = lp.run(
        &sc.initial_true().to_vector(),
        3,
        &mut biped_core::simulate::NoHooks,
    );
    match s.outcome {
        Outcome::IntegrationFailed { t, ref cause } => {
            assert!(t < 0.5, "{t}");
            assert!(cause.contains("work budget exceeded"), "{cause}");
        }
        other => panic!("expected the work budget to end the run, got {other:?}"),
    }
    // The regularised law (the default 1e-3 rad/s) integrates the same case without chatter.
    sc.simulation.friction_velocity = 1e-3;
    let mut lp = sc.closed_loop(FeedbackKind::SMO).unwrap();
    let s = lp.run(
        &sc.initial_true().to_vector(),
        3,
        &mut biped_core::simulate::NoHooks,
    );
    assert!(
        !matches!(s.outcome, Outcome::IntegrationFailed { .. }),
        "{:?}",
        s.outcome
    );
}
