//! RABBIT's feedback (issue 16 item 3): the finite-time decoupling controller holding the
//! optimised gait's virtual constraints, its closed loop, the restricted Poincaré map λ from the
//! loop against the hybrid zero dynamics' own, and the full return map's eigenvalues
//! (`docs/decisions.md` §27, numbers in `docs/results.md`).

use biped_core::analysis::poincare::{lambda_map_with, return_map_with};
use biped_core::robots::Robot;
use biped_core::robots::rabbit::{Rabbit, RabbitState};
use biped_core::scenario::{RabbitFeedback, RabbitScenario};
use biped_core::simulate::{ClosedLoop, Outcome, Recorder};

fn scenario() -> RabbitScenario {
    RabbitScenario::rabbit()
}

fn closed_loop(sc: &RabbitScenario) -> ClosedLoop<Rabbit> {
    sc.closed_loop(RabbitFeedback::TrueState).unwrap()
}

/// The gait's orbit on the zero dynamics: `(θ̇⁻*, period, step length, speed, δ²)`.
fn orbit(sc: &RabbitScenario) -> (f64, f64, f64, f64, f64) {
    let (zd, o) = sc.zero_dynamics().unwrap().unwrap();
    let robot = sc.robot_model().unwrap();
    let th = robot.stance_leg_rate(&zd.pre_impact_state(&o));
    (th, o.period, o.step_length, o.speed, o.slope)
}

#[test]
fn on_the_gaits_orbit_the_feedback_is_the_zero_dynamics_feed_forward_torque() {
    // Along the periodic orbit (every phase node, the velocities of the orbit's momentum) the
    // outputs and their rates vanish, so v = 0 and the law's torque must be the torque that
    // holds the constraints, which the gait's cost was computed from.
    let sc = scenario();
    let (zd, o) = sc.zero_dynamics().unwrap().unwrap();
    let ctl = sc.controller().unwrap();
    let vc = zd.constraints();
    let zeta_plus = o.slope * o.zeta_minus;
    let mut largest = 0.0f64;
    for k in 0..=zd.intervals() {
        let x = zd.state_at_node(zeta_plus, k);
        let out = ctl.control(&x).unwrap();
        assert!(out.v.norm() < 1e-12, "node {k}: y = {}", out.v);
        assert!(out.vdot.norm() < 1e-10, "node {k}: ẏ = {}", out.vdot);
        let (_, hold) = vc.hold(&x).unwrap();
        assert!(
            (out.demanded - hold).norm() <= 1e-9 * hold.norm().max(1.0),
            "node {k}: {} vs {hold}",
            out.demanded
        );
        assert!(!out.saturated);
        largest = largest.max(hold.amax());
    }
    // The orbit's torques are those the gait optimisation bounded (150 N·m).
    assert!(largest > 10.0 && largest < 150.0, "{largest}");
}

#[test]
fn the_true_state_loop_from_a_push_converges_to_the_optimised_gait() {
    let sc = scenario();
    let (th, period, step, speed, slope) = orbit(&sc);
    let mut lp = closed_loop(&sc);
    let x0 = sc.initial_state().unwrap().unwrap();
    // The built-in initial state is off the zero-dynamics manifold.
    assert!(lp.controller.outputs(&x0).norm() > 0.05);
    let mut rec = Recorder::new(0);
    let s = lp.run(&x0, 60, &mut rec);
    assert_eq!(s.outcome, Outcome::Walking);
    assert_eq!(rec.steps.len(), 60);
    // The push slows the first step (about 1.0 s against the orbit's 0.63 s).
    assert!(
        rec.steps[0].duration > period + 0.2,
        "{}",
        rec.steps[0].duration
    );
    // The outputs reach zero within every step (T_C), first step included.
    for r in &rec.steps {
        assert!(r.controller_converged_at.is_some(), "step {}", r.index);
        assert!(r.output_norm_at_impact < 1e-5, "step {}", r.index);
        assert!(r.impact_feasible, "step {}", r.index);
        assert!(r.friction_ratio < 0.6 + 1e-3, "step {}", r.index);
    }
    // θ̇⁻ approaches the cycle geometrically at the zero dynamics' rate δ² (the outputs are
    // zero at every impact, so only the zero dynamics remain).
    let rates: Vec<f64> = rec.steps.iter().map(|r| r.thetadot1_minus).collect();
    let last = rates[59];
    for k in 3..12 {
        let ratio = (rates[k + 1] - last) / (rates[k] - last);
        assert!(
            (ratio - slope).abs() < 0.01,
            "step {k}: ratio {ratio} vs δ² {slope}"
        );
    }
    // After 60 steps: the optimised gait, to the 10 kHz sampling's error (docs/results.md).
    let r = &rec.steps[59];
    assert!((rates[58] - rates[59]).abs() < 1e-10);
    assert!((last - th).abs() < 5e-5, "θ̇⁻ {last} vs {th}");
    assert!(
        (r.duration - period).abs() < 1e-4,
        "T {} vs {period}",
        r.duration
    );
    assert!(
        (r.step_length - step).abs() < 2e-5,
        "L {} vs {step}",
        r.step_length
    );
    let v = r.step_length / r.duration;
    assert!((v - speed).abs() < 1e-4, "speed {v} vs {speed}");
}

#[test]
fn a_push_backwards_beyond_the_gaits_energy_is_a_fall_reported_as_a_value() {
    // The torso turned 0.5 rad/s backwards: the zero dynamics' energy does not carry the
    // robot over mid-stance, it rolls back, and the loop reports the fall physically.
    let mut sc = scenario();
    sc.initial.offset = [0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0];
    let mut lp = closed_loop(&sc);
    let s = lp.run(
        &sc.initial_state().unwrap().unwrap(),
        10,
        &mut Recorder::new(0),
    );
    match s.outcome {
        Outcome::Fell { t, cause } => {
            assert!(t > 0.1 && t < 3.0, "{t}");
            assert!(!cause.is_empty());
        }
        o => panic!("{o:?}"),
    }
    assert_eq!(s.steps_completed, 0);
}

#[test]
fn lambda_of_the_closed_loop_is_the_zero_dynamics_lambda_to_the_sampling_error() {
    let sc = scenario();
    let (th, _, _, _, slope) = orbit(&sc);
    let (zd, _) = sc.zero_dynamics().unwrap().unwrap();
    // The zero dynamics' own λ has the gait's fixed point.
    let l = zd.lambda(th).unwrap();
    assert!((l - th).abs() < 1e-12, "{l} vs {th}");
    let fixed = |rate: f64| {
        let mut sc = scenario();
        sc.simulation.sample_rate = rate;
        let make = || closed_loop(&sc);
        lambda_map_with(&make, -1.6, -1.2, 3, &RabbitState::zeros(), [0.0, 0.0])
    };
    let m10 = fixed(1e4);
    let (x10, s10) = (m10.fixed_point.unwrap(), m10.slope.unwrap());
    assert!(m10.stable == Some(true));
    // 10 kHz (the scenario's): 1.8e-5 rad/s and 2e-4 apart (docs/results.md).
    assert!((x10 - th).abs() < 5e-5, "{x10} vs {th}");
    assert!((s10 - slope).abs() < 2e-3, "{s10} vs {slope}");
    // The difference is the zero-order hold's: half the sample period, about half of it.
    let x20 = fixed(2e4).fixed_point.unwrap();
    let (d10, d20) = ((x10 - th).abs(), (x20 - th).abs());
    assert!(
        d20 < 0.6 * d10 && d20 > 0.3 * d10,
        "{d10} at 10 kHz, {d20} at 20 kHz"
    );
    // Away from the fixed point too: λ of the loop against the zero dynamics' at its argument.
    for p in m10.points.iter() {
        let (Some(x), Some(lam)) = (p.thetadot1, p.lambda) else {
            panic!("λ undefined near the cycle: {:?}", p.reason);
        };
        let z = zd.lambda(x).unwrap();
        assert!((lam - z).abs() < 1e-4, "λ({x}) = {lam} vs {z}");
    }
}

#[test]
fn the_full_return_map_is_exponentially_stable_with_the_zero_dynamics_eigenvalue() {
    let sc = scenario();
    let (_, _, _, _, slope) = orbit(&sc);
    let mut lp = closed_loop(&sc);
    let mut rec = Recorder::new(0);
    lp.run(&sc.initial_state().unwrap().unwrap(), 40, &mut rec);
    let make = || closed_loop(&sc);
    let r = return_map_with(&make, &rec.steps.last().unwrap().x_minus);
    assert!(r.converged, "{:?}", r.warnings);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.dimension, 9);
    // One eigenvalue is the zero dynamics' δ²; the finite-time feedback zeroes the others
    // (the outputs reach the manifold before the impact whatever the start nearby).
    let moduli: Vec<f64> = r.eigenvalues.iter().map(|c| c.re.hypot(c.im)).collect();
    assert!((moduli[0] - slope).abs() < 1e-3, "{moduli:?} vs δ² {slope}");
    assert!(moduli[1..].iter().all(|&m| m < 1e-3), "{moduli:?}");
    assert!(r.spectral_radius < 1.0);
}
