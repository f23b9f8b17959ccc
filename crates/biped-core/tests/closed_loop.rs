//! The true-state closed loop (section III) from both paper initial states: it walks, the
//! outputs converge before every impact, and the gait settles on a period-one cycle.

use biped_core::control::EpsilonScaling;
use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{LimitCycle, Outcome, Recorder};

fn walk(
    sc: &Scenario,
    steps: usize,
) -> (Outcome, Vec<biped_core::simulate::StepRecord<StateVector>>) {
    let mut lp = sc.closed_loop(FeedbackKind::TrueState).unwrap();
    let mut rec = Recorder::new(0);
    let s = lp.run(&sc.initial_true().to_vector(), steps, &mut rec);
    (s.outcome, rec.steps)
}

#[test]
fn true_state_loop_walks_and_converges_from_both_paper_states() {
    for sc in [Scenario::paper_smo(), Scenario::paper_step_by_step()] {
        let (outcome, steps) = walk(&sc, 60);
        assert_eq!(outcome, Outcome::Walking, "{}", sc.name);
        assert_eq!(steps.len(), 60);
        for r in &steps[1..] {
            assert!(
                r.output_norm_at_impact < 1e-3,
                "{} step {}: |v| = {}",
                sc.name,
                r.index,
                r.output_norm_at_impact
            );
            assert!(r.impact_feasible, "{} step {}", sc.name, r.index);
        }
        let cycle = LimitCycle::detect(&steps, 1e-6).expect("period-one cycle by step 60");
        // The paper's Fig. 7 fixed point is "approximately -1.63 rad/s".
        assert!((cycle.thetadot1_minus + 1.63).abs() < 0.02, "{cycle:?}");
    }
}

#[test]
fn both_initial_states_reach_the_same_cycle() {
    let (_, a) = walk(&Scenario::paper_smo(), 60);
    let (_, b) = walk(&Scenario::paper_step_by_step(), 60);
    let (a, b) = (a.last().unwrap(), b.last().unwrap());
    assert!((a.thetadot1_minus - b.thetadot1_minus).abs() < 1e-6);
    assert!((a.duration - b.duration).abs() < 1e-5);
}

#[test]
fn the_other_epsilon_readings_do_not_walk() {
    // The decision of docs/decisions.md: only w = ε² Υ(v, v̇/ε) converges before the impact.
    for scaling in [EpsilonScaling::Literal, EpsilonScaling::RefsSquared] {
        let mut sc = Scenario::paper_smo();
        sc.controller.epsilon_scaling = scaling;
        let (outcome, steps) = walk(&sc, 10);
        assert_ne!(outcome, Outcome::Walking, "{scaling:?} walked");
        assert!(
            steps.iter().all(|r| r.output_norm_at_impact > 1e-3),
            "{scaling:?}"
        );
    }
}

#[test]
fn runs_are_deterministic() {
    let (_, a) = walk(&Scenario::paper_smo(), 5);
    let (_, b) = walk(&Scenario::paper_smo(), 5);
    assert_eq!(a, b);
}

/// A three-link scenario on the gait `(ψ_d, δ2f)` starting from the point `p(θ̇1)` of its
/// zero-dynamics manifold (true state and estimate alike), with `ψ` of the true state off by
/// `e_psi`.
fn on_gait(psi_d: f64, delta2f: f64, thetadot1: f64, e_psi: f64) -> Scenario {
    let mut sc = Scenario::paper_smo();
    sc.gait.psi_d = psi_d;
    sc.gait.delta2f = delta2f;
    let p = biped_core::control::zero_dynamics_point(&sc.gait, thetadot1);
    sc.initial.estimate = p.to_paper();
    let mut t = p;
    t.q[2] += e_psi;
    // Keep the true state on the impact surface: δ2 + ψ = δ2f + ψ_d.
    t.q[1] -= e_psi;
    sc.initial.true_state = t.to_paper();
    sc
}

#[test]
fn regression_an_upright_torso_gait_is_not_refused_for_delta1_below_minus_pi() {
    // ψ_d = -0.1 with the paper's 15° steps puts the stance leg at δ1 = -3.30 < -π on the
    // manifold: an ordinary posture, which the loop used to stop with `left_domain` at
    // t = 0.217 s. Now the run goes on until something physical happens: under this controller
    // the upright-torso gait has no cycle, the stance leg slows at every step and the robot
    // falls back (hip below half a leg), which the outcome names.
    let theta2f = -2.3562 - 0.5236 + std::f64::consts::PI;
    let sc = on_gait(-0.1, theta2f - std::f64::consts::PI + 0.1, -1.8, 0.0);
    assert!(sc.initial.true_state[3] < -std::f64::consts::PI);
    sc.validate().unwrap();
    for kind in [FeedbackKind::TrueState, FeedbackKind::SMO] {
        let mut lp = sc.closed_loop(kind).unwrap();
        let mut rec = Recorder::new(0);
        let s = lp.run(&sc.initial_true().to_vector(), 30, &mut rec);
        assert!(rec.steps.len() >= 4, "{kind:?}: {:?}", s.outcome);
        match &s.outcome {
            Outcome::Walking => {}
            Outcome::Fell { cause: reason, .. } => assert!(
                reason.contains("hip height")
                    || reason.contains("torso")
                    || reason.contains("foot"),
                "{reason}"
            ),
            other => panic!("{kind:?}: not a physical outcome: {other:?}"),
        }
        // The stance leg slows at every step (the gait loses energy at each impact).
        for w in rec.steps.windows(2) {
            assert!(w[1].thetadot1_minus.abs() < w[0].thetadot1_minus.abs());
        }
    }
}

#[test]
fn regression_thirty_degree_steps_with_observer_1_fail_physically() {
    // δ2f = -2.0944 (30° steps) puts δ1 at -π on the manifold; observer 1 used to report
    // `observer_fault: delta2_hat = -3.142` while its estimate equalled the true state.
    let sc = on_gait(-0.5236, -2.0944, -3.5, 0.0);
    let mut lp = sc.closed_loop(FeedbackKind::SMO).unwrap();
    let mut rec = Recorder::new(0);
    let s = lp.run(&sc.initial_true().to_vector(), 10, &mut rec);
    match &s.outcome {
        Outcome::Walking => {}
        Outcome::Fell { cause: reason, .. } => assert!(reason.contains("hip height"), "{reason}"),
        other => panic!("not a physical outcome: {other:?}"),
    }
    for r in &rec.steps {
        assert!(
            r.psi_error_at_impact.unwrap().abs() < 1e-9,
            "the estimate stays exact"
        );
    }
}

#[test]
fn a_state_written_2pi_away_walks_the_same_gait() {
    // The loop has no chart: adding 2π to the initial ψ (true and estimated) changes no step.
    let sc = Scenario::paper_smo();
    let mut shifted = sc.clone();
    shifted.initial.true_state[5] += std::f64::consts::TAU;
    shifted.initial.estimate[5] += std::f64::consts::TAU;
    let walk = |sc: &Scenario| {
        let mut lp = sc.closed_loop(FeedbackKind::SMO).unwrap();
        let mut rec = Recorder::new(0);
        let s = lp.run(&sc.initial_true().to_vector(), 5, &mut rec);
        (s.outcome, rec.steps)
    };
    let (oa, a) = walk(&sc);
    let (ob, b) = walk(&shifted);
    assert_eq!(oa, Outcome::Walking);
    assert_eq!(ob, Outcome::Walking);
    for (x, y) in a.iter().zip(&b) {
        assert!((x.duration - y.duration).abs() < 1e-9);
        assert!((x.thetadot1_minus - y.thetadot1_minus).abs() < 1e-9);
        assert!((x.psi_error_at_impact.unwrap() - y.psi_error_at_impact.unwrap()).abs() < 1e-9);
    }
}
