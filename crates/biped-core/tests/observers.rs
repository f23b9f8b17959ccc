//! One harness that every observer passes through: convergence from the paper's initial
//! errors before the first impact, the paper's order T_O <= T_C < T_I, an unbiased gait, the
//! estimate reset through the impact map, and no access to the true orientation.

use biped_core::observer::{Discretization, Singularity};
use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Outcome, Recorder, StepRecord};

struct Case {
    name: &'static str,
    scenario: Scenario,
    kind: FeedbackKind,
}

/// Every registered observer on the scenario its registry entry names: an observer added to
/// the registry goes through this harness with no change here.
fn cases() -> Vec<Case> {
    biped_core::scenario::OBSERVERS
        .iter()
        .map(|e| Case {
            name: e.label,
            scenario: Scenario::builtin(e.scenario)
                .unwrap_or_else(|| panic!("{}: unknown scenario {}", e.name, e.scenario)),
            kind: FeedbackKind::Observer(e),
        })
        .collect()
}

#[test]
fn the_registry_names_each_observer_once_with_its_section_and_scenario() {
    let names = <biped_core::scenario::ObserverSettings as biped_core::observer::registry::EstimatorSettings>::names();
    let mut sorted = names.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), names.len(), "{names:?}");
    for e in biped_core::scenario::OBSERVERS {
        assert!(e.section.starts_with("observer."), "{}", e.name);
        assert!(Scenario::builtin(e.scenario).is_some(), "{}", e.name);
        assert_eq!(FeedbackKind::parse(e.name), Some(FeedbackKind::Observer(e)));
        // The built observer reports its registry name.
        let sc = Scenario::builtin(e.scenario).unwrap();
        let o = sc.observer(FeedbackKind::Observer(e)).unwrap().unwrap();
        assert_eq!(o.name(), e.name);
    }
}

fn run(sc: &Scenario, kind: FeedbackKind, steps: usize) -> (Outcome, Vec<StepRecord<StateVector>>) {
    let mut lp = sc.closed_loop(kind).unwrap();
    let mut rec = Recorder::new(0);
    let s = lp.run(&sc.initial_true().to_vector(), steps, &mut rec);
    (s.outcome, rec.steps)
}

#[test]
fn every_observer_passes_the_paper_checks() {
    for c in cases() {
        let (outcome, steps) = run(&c.scenario, c.kind, 60);
        assert_eq!(outcome, Outcome::Walking, "{}", c.name);
        let first = &steps[0];
        assert!(
            first.psi_error_at_impact.unwrap().abs() < 1e-3,
            "{}: {}",
            c.name,
            first.psi_error_at_impact.unwrap()
        );
        assert!(
            first.dpsi_error_at_impact.unwrap().abs() < 1e-2,
            "{}: {}",
            c.name,
            first.dpsi_error_at_impact.unwrap()
        );
        assert!(first.observer_converged_at.is_some(), "{}", c.name);
        for r in &steps[1..] {
            let t_o = r
                .observer_converged_at
                .unwrap_or_else(|| panic!("{} step {}: T_O undefined", c.name, r.index));
            let t_c = r
                .controller_converged_at
                .unwrap_or_else(|| panic!("{} step {}: T_C undefined", c.name, r.index));
            assert!(
                t_o <= t_c && t_c < r.duration,
                "{} step {}: T_O {t_o} T_C {t_c} T_I {}",
                c.name,
                r.index,
                r.duration
            );
        }
        // The estimate must not bias the gait: compare with the true-state loop.
        let (_, truth) = run(&c.scenario, FeedbackKind::TrueState, 60);
        for (a, b) in steps[9..].iter().zip(&truth[9..]) {
            assert!(
                (a.thetadot1_minus - b.thetadot1_minus).abs() < 3e-3,
                "{} step {}",
                c.name,
                a.index
            );
        }
    }
}

#[test]
fn the_estimate_never_sees_the_true_orientation() {
    // The only way into an observer is a `Measurement`, built by the `Sensor` (a compile-fail
    // doctest in `observer` shows it cannot be built by hand). Two plant states that differ
    // only in ψ and ψ̇ give the same measurement, so every observer gives the same estimate.
    use biped_core::simulate::{Sensor, SensorConfig};
    for c in cases() {
        let x = biped_core::State::from_paper(c.scenario.initial.true_state).to_vector();
        let mut y = x;
        y[2] += 0.3;
        y[5] -= 0.1;
        let mut sensor = Sensor::new(SensorConfig::default(), 50.0);
        let robot = c.scenario.robot().unwrap();
        let mut obs_a = c.scenario.observer(c.kind).unwrap().unwrap();
        let mut obs_b = c.scenario.observer(c.kind).unwrap().unwrap();
        let torque = nalgebra::Vector2::new(10.0, -5.0);
        for k in 0..50 {
            let t = k as f64 * 1e-4;
            let ma = sensor.measure(t, &robot, &x, obs_a.uses_velocities());
            let mb = sensor.measure(t, &robot, &y, obs_b.uses_velocities());
            assert_eq!(ma, mb);
            obs_a.update(&ma, &torque, 1e-4).unwrap();
            obs_b.update(&mb, &torque, 1e-4).unwrap();
        }
        assert_eq!(obs_a.estimate(), obs_b.estimate(), "{}", c.name);
    }
}

#[test]
fn estimate_goes_through_the_impact_map() {
    use biped_core::BipedModel;
    for c in cases() {
        let mut obs = c.scenario.observer(c.kind).unwrap().unwrap();
        let before = obs.estimate();
        obs.impact(&nalgebra::Vector2::zeros(), 0.0).unwrap();
        let expected = BipedModel::paper().impact(&before).unwrap().x_plus;
        assert_eq!(obs.estimate(), expected, "{}", c.name);
    }
}

#[test]
fn proposition_2_is_reported() {
    let mut sc = Scenario::paper_smo();
    sc.observer.smo.singularity = Singularity::Prop2 { threshold: 0.5 };
    let (outcome, steps) = run(&sc, FeedbackKind::SMO, 20);
    // Whatever the outcome, it is a value with its steps; with this threshold it walks.
    assert_eq!(outcome, Outcome::Walking);
    assert!(steps[0].psi_error_at_impact.unwrap().abs() < 1e-3);
}

#[test]
fn observer_2_walks_with_coulomb_friction() {
    let mut sc = Scenario::paper_step_by_step();
    sc.simulation.friction = 2.0;
    let (outcome, steps) = run(&sc, FeedbackKind::STEP_BY_STEP, 60);
    assert_eq!(outcome, Outcome::Walking);
    // The friction is an unknown input the observer attributes to ψ: the estimate keeps a bias
    // (about -2.1e-2 rad on ψ, -5.6e-2 rad/s on ψ̇, docs/results.md) but the gait stays
    // periodic.
    let last = steps.last().unwrap();
    assert!(
        last.psi_error_at_impact.unwrap().abs() < 5e-2,
        "bias {}",
        last.psi_error_at_impact.unwrap()
    );
    // Periodic up to the jitter of the friction's sign switching.
    for r in &steps[50..] {
        assert!(
            (r.thetadot1_minus - last.thetadot1_minus).abs() < 1e-3,
            "step {}",
            r.index
        );
    }
}

#[test]
fn implicit_discretization_removes_numerical_chattering() {
    let mut sc = Scenario::paper_smo();
    let mut errs = Vec::new();
    for d in [Discretization::Explicit, Discretization::Implicit] {
        sc.observer.smo.discretization = d;
        let (_, steps) = run(&sc, FeedbackKind::SMO, 6);
        let worst = steps[2..]
            .iter()
            .map(|r| r.psi_error_at_impact.unwrap().abs())
            .fold(0.0, f64::max);
        errs.push(worst);
    }
    assert!(errs[0] > 1e-5, "explicit chatter {}", errs[0]);
    assert!(errs[1] < 1e-6, "implicit residual {}", errs[1]);
}

/// Regression: a second `run` on the same loop used to start the observer from the first run's
/// final estimate and apply the impact map to it again (it left the domain at t = 0.17 s).
#[test]
fn regression_a_closed_loop_runs_twice_with_the_same_result() {
    for c in cases() {
        let mut lp = c.scenario.closed_loop(c.kind).unwrap();
        let mut first = Recorder::new(0);
        let mut second = Recorder::new(0);
        let a = lp.run(&c.scenario.initial_true().to_vector(), 2, &mut first);
        let b = lp.run(&c.scenario.initial_true().to_vector(), 2, &mut second);
        assert_eq!(a, b, "{}", c.name);
        assert_eq!(first.steps, second.steps, "{}", c.name);
    }
}
