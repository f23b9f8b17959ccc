//! A plant that differs from the model (issue 13, item 3): the controller and the observers
//! keep the nominal model, the physics uses `[plant]`.

use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Plant, Scenario};
use biped_core::simulate::{Outcome, Recorder, StepRecord};

fn walk(sc: &Scenario, steps: usize) -> (Outcome, Vec<StepRecord<StateVector>>) {
    let mut lp = sc.closed_loop(FeedbackKind::TrueState).unwrap();
    let mut rec = Recorder::new(0);
    let s = lp.run(&sc.initial_true().to_vector(), steps, &mut rec);
    (s.outcome, rec.steps)
}

fn with_error(f: f64, seed: u64) -> Scenario {
    let mut sc = Scenario::paper_smo();
    sc.plant.model_error = f;
    sc.simulation.sensor.seed = seed;
    sc
}

#[test]
fn a_nominal_plant_is_the_model_bit_for_bit() {
    let (_, a) = walk(&Scenario::paper_smo(), 5);
    let (_, b) = walk(&with_error(0.0, 3), 5);
    assert_eq!(a, b);
}

#[test]
fn model_error_scales_each_body_by_one_plus_or_minus_f_with_equal_legs() {
    let nominal = Scenario::paper_smo().model;
    let mut seen = std::collections::BTreeSet::new();
    for seed in 0..32 {
        let sc = with_error(0.05, seed);
        let p = sc.plant_params().unwrap();
        let (legs, torso) = Plant::error_signs(seed);
        seen.insert((legs as i8, torso as i8));
        for (plant, model, k) in [
            (p.m1, nominal.m1, legs),
            (p.m2, nominal.m2, legs),
            (p.s1, nominal.s1, legs),
            (p.i2, nominal.i2, legs),
            (p.m3, nominal.m3, torso),
            (p.s3, nominal.s3, torso),
            (p.i3, nominal.i3, torso),
        ] {
            assert!((plant / model - (1.0 + 0.05 * k)).abs() < 1e-15);
        }
        // Lengths, gear ratio and gravity are not part of the model error.
        assert_eq!(
            (p.l1, p.l3, p.gear_ratio, p.g),
            (nominal.l1, nominal.l3, nominal.gear_ratio, nominal.g)
        );
        assert_eq!(Plant::error_signs(seed), (legs, torso), "deterministic");
    }
    assert_eq!(
        seen.len(),
        4,
        "all four sign pairs occur over 32 seeds: {seen:?}"
    );
}

#[test]
fn overrides_apply_after_the_error_and_bad_keys_are_refused() {
    let mut sc = with_error(0.05, 0);
    sc.plant.overrides.insert("m3".into(), 17.0);
    assert_eq!(sc.plant_params().unwrap().m3, 17.0);
    sc.plant.overrides.insert("mass".into(), 1.0);
    let e = sc
        .closed_loop(FeedbackKind::TrueState)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("unknown key `mass`"), "{e}");
    let mut sc = Scenario::paper_smo();
    sc.plant.overrides.insert("m2".into(), 11.0);
    let e = sc
        .closed_loop(FeedbackKind::TrueState)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("must equal m1") && e.contains("in the plant"),
        "{e}"
    );
    let e = with_error(1.0, 0)
        .closed_loop(FeedbackKind::TrueState)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("plant.model_error"), "{e}");
}

#[test]
fn the_controller_keeps_the_nominal_model_so_decoupling_is_no_longer_exact() {
    // The finite-time decoupling controller cancels the model's dynamics: on its own model the
    // outputs are at rounding level at every impact of the cycle; on a plant 5 % off they are
    // not, and the gait settles on another cycle.
    let (_, exact) = walk(&Scenario::paper_smo(), 40);
    let mut plant_as_model = Scenario::paper_smo();
    plant_as_model.model = with_error(0.05, 0).plant_params().unwrap();
    let (o, matched) = walk(&plant_as_model, 40);
    assert_eq!(o, Outcome::Walking);
    let (o, mismatched) = walk(&with_error(0.05, 0), 40);
    assert_eq!(
        o,
        Outcome::Walking,
        "the true-state loop still walks with 5 % error"
    );
    let v = |s: &[StepRecord<StateVector>]| s[39].output_norm_at_impact;
    assert!(
        v(&exact) < 1e-5 && v(&matched) < 1e-5,
        "{} {}",
        v(&exact),
        v(&matched)
    );
    assert!(v(&mismatched) > 1e-4, "|v| = {}", v(&mismatched));
    let td = |s: &[StepRecord<StateVector>]| s[39].thetadot1_minus;
    assert!(
        (td(&mismatched) - td(&matched)).abs() > 1e-3,
        "{} vs {}",
        td(&mismatched),
        td(&matched)
    );
}

/// `[plant]` is every robot's (issue 22): on RABBIT the legs' (thighs' and shins') and the
/// torso's masses, inertias and centres of mass scale by `1 ± F`, with the signs of the same
/// seed as on the three-link robot; the controller and the estimators keep the model; the
/// sensor benchmark's plant of the same signs is the same plant.
#[test]
fn rabbit_and_the_compass_gait_have_a_plant_too() {
    use biped_core::prepared::RobotScenario;
    use biped_core::robots::Robot;
    use biped_core::scenario::{CompassGaitScenario, RabbitFeedback, RabbitScenario};
    let f = 0.05;
    for seed in 0..4 {
        let mut sc = RabbitScenario::rabbit();
        sc.plant.model_error = f;
        sc.simulation.sensor.seed = seed;
        let p = sc.prepare(RabbitFeedback::TrueState).unwrap();
        let (legs, torso) = Plant::error_signs(seed);
        let (nominal, plant) = (p.model.model().params(), p.plant.model().params());
        assert_eq!(plant.torso_mass, nominal.torso_mass * (1.0 + torso * f));
        assert_eq!(
            plant.torso_inertia,
            nominal.torso_inertia * (1.0 + torso * f)
        );
        assert_eq!(plant.thigh_com, nominal.thigh_com * (1.0 + legs * f));
        assert_eq!(plant.shin_mass, nominal.shin_mass * (1.0 + legs * f));
        assert_eq!(plant.shin_length, nominal.shin_length);
        assert_eq!(plant.gear_ratio, nominal.gear_ratio);
        // The benchmark's plant for the seed whose signs are these.
        let k = match (legs > 0.0, torso > 0.0) {
            (true, true) => 0,
            (true, false) => 1,
            (false, true) => 2,
            (false, false) => 3,
        };
        let bench = biped_core::robots::rabbit::benchmark::plant(nominal, f, k).unwrap();
        assert_eq!(bench.model().params(), plant, "seed {seed}");
        // The feedback walks the plant it does not know (5 % is within its reach).
        let mut rec = Recorder::new(0);
        let s = p.run(6, &mut rec);
        assert_eq!(s.outcome, Outcome::Walking, "seed {seed}");
        let mut nominal_sc = sc.clone();
        nominal_sc.plant = Plant::default();
        let nominal_walk = nominal_sc.prepare(RabbitFeedback::TrueState).unwrap();
        let mut rec0 = Recorder::new(0);
        nominal_walk.run(6, &mut rec0);
        assert_ne!(rec.steps[5].duration, rec0.steps[5].duration, "seed {seed}");
    }
    let mut sc = CompassGaitScenario::drake();
    sc.plant.model_error = f;
    let p = sc
        .prepare(biped_core::observer::registry::FeedbackPath::TrueState)
        .unwrap();
    let (legs, torso) = Plant::error_signs(sc.simulation.sensor.seed);
    let plant = p.plant.params();
    assert_eq!(plant.mass_leg, p.model.params().mass_leg * (1.0 + legs * f));
    assert_eq!(
        plant.mass_hip,
        p.model.params().mass_hip * (1.0 + torso * f)
    );
    assert_eq!(plant.length_leg, p.model.params().length_leg);
    let _ = Robot::name(&p.plant);
}
