//! Issue 13, goal 2's stretch: can an EKF that estimates the unmodelled generalised forces,
//! anchored by the impact geometry at each sensed contact (`observer::EkfBiasObserver`), remove
//! the ψ bias a nominal-model estimator gets from a plant that differs from its model?
//!
//! Cells (8 seeds, 60 steps, the benchmark's scenario: paper-smo's IV.2.1 initial error,
//! sampled contact switch): the nominal plant on ideal sensors under both guards, and the
//! issue's second goal (4096-count encoders plus 1e-5 rad of noise, 5 % model error, 0.5 N·m of
//! hip friction) under the contact guard; for `ekf-geometry` (registered) and the bias filter
//! with the force on all three equations or on the two actuated joints only, each at its
//! defaults (`EkfBiasParams::default()`, physical magnitudes, not tuned) and at a slow
//! variant (initial force std 0.1 N·m, random walk 0.2 N·m/√s: the force learnt over steps
//! rather than in the first one).
//!
//! `cargo run --release -p biped-core --example bias_ekf`
use biped_core::analysis::benchmark::GRADES;
use biped_core::observer::ekf::MeasurementNoise;
use biped_core::observer::{EkfBiasObserver, EkfBiasParams, StateObserver};
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Feedback, Guard, Recorder};
use rayon::prelude::*;

const SEEDS: u64 = 8;
const STEPS: usize = 60;

#[derive(Clone, Copy)]
enum Estimator {
    EkfGeometry,
    Bias(EkfBiasParams, &'static str),
}

fn observer(sc: &Scenario, e: Estimator) -> Box<dyn StateObserver> {
    let x0 = sc.initial_estimate().to_vector();
    match e {
        Estimator::EkfGeometry => sc
            .observer_from(
                biped_core::scenario::FeedbackKind::parse("ekf-geometry").expect("registered"),
                &x0,
            )
            .expect("valid")
            .expect("an estimator"),
        Estimator::Bias(p, _) => Box::new(
            EkfBiasObserver::new(
                sc.biped().expect("valid model"),
                sc.observer.ekf,
                p,
                MeasurementNoise::from_sensor(
                    &sc.simulation.sensor,
                    sc.model.gear_ratio,
                    1.0 / sc.simulation.sample_rate,
                ),
                (sc.simulation.ground_tolerance, sc.simulation.sample_rate),
                x0,
            )
            .expect("valid settings"),
        ),
    }
}

fn main() {
    let slow = EkfBiasParams {
        initial_force_std: 0.1,
        force_random_walk: 0.2,
        ..Default::default()
    };
    let estimators = [
        Estimator::EkfGeometry,
        Estimator::Bias(EkfBiasParams::default(), "ekf-bias, 3 forces"),
        Estimator::Bias(
            EkfBiasParams {
                actuated_only: true,
                ..Default::default()
            },
            "ekf-bias, 2 joint torques",
        ),
        Estimator::Bias(slow, "ekf-bias, 3 forces, slow"),
        Estimator::Bias(
            EkfBiasParams {
                actuated_only: true,
                ..slow
            },
            "ekf-bias, 2 joint torques, slow",
        ),
    ];
    // (label, grade, friction, model error, guard)
    let cells = [
        ("nominal, ideal, angle guard", 0, 0.0, 0.0, Guard::Angle),
        ("nominal, ideal, contact guard", 0, 0.0, 0.0, Guard::Contact),
        (
            "goal 2: enc4096+noise, 0.5 N·m, 5 %",
            4,
            0.5,
            0.05,
            Guard::Contact,
        ),
    ];
    let jobs: Vec<_> = estimators
        .iter()
        .flat_map(|&e| cells.iter().map(move |&c| (e, c)))
        .collect();
    println!(
        "| estimator | cell | walks (of {SEEDS}) | median steps | median psi error at the last impact (rad) | median offset of thetadot1- at the last step from the true-state walk (rad/s) |"
    );
    println!("|---|---|---|---|---|---|");
    let rows: Vec<String> = jobs
        .par_iter()
        .map(|&(e, (label, grade, friction, model_error, guard))| {
            let mut steps = Vec::new();
            let mut psi = Vec::new();
            let mut offsets = Vec::new();
            for seed in 0..SEEDS {
                let mut sc = Scenario::paper_smo();
                sc.simulation.friction = friction;
                sc.simulation.guard = guard;
                sc.simulation.sensor = GRADES[grade].sensor(seed);
                sc.plant.model_error = model_error;
                let mut reference = sc.closed_loop(FeedbackKind::TrueState).expect("valid");
                let mut ref_rec = Recorder::new(0);
                reference.run(&sc.initial_true().to_vector(), STEPS, &mut ref_rec);
                let mut lp = sc.closed_loop(FeedbackKind::TrueState).expect("valid");
                lp.feedback = Feedback::Observer(observer(&sc, e));
                let mut rec = Recorder::new(0);
                let s = lp.run(&sc.initial_true().to_vector(), STEPS, &mut rec);
                steps.push(s.steps_completed);
                if s.steps_completed == STEPS {
                    let last = rec.steps.last().expect("steps");
                    psi.push(last.orientation_errors_or_zero().0.abs());
                    if let Some(r) = ref_rec.steps.last() {
                        offsets.push((last.thetadot1_minus - r.thetadot1_minus).abs());
                    }
                }
            }
            let median = |v: &mut Vec<f64>| {
                if v.is_empty() {
                    return "-".to_string();
                }
                v.sort_by(f64::total_cmp);
                format!("{:.1e}", v[v.len() / 2])
            };
            steps.sort_unstable();
            let name = match e {
                Estimator::EkfGeometry => "ekf-geometry",
                Estimator::Bias(_, n) => n,
            };
            format!(
                "| {name} | {label} | {} | {} | {} | {} |",
                psi.len(),
                (steps[3] + steps[4]) as f64 / 2.0,
                median(&mut psi),
                median(&mut offsets)
            )
        })
        .collect();
    rows.iter().for_each(|r| println!("{r}"));
}
