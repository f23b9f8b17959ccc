//! RABBIT's estimators on a real robot's sensors (issue 16 item 4; the sensor benchmark's
//! matrix of issue 13 reduced to RABBIT): every registered RABBIT estimator × sensor grades
//! {ideal; 16384, 4096, 1024 counts per motor revolution with differentiated velocities; 4096
//! counts + 1e-5 rad of noise} × unmodelled joint friction {0, 0.5 N·m} × model error {0,
//! 5 %} × 4 seeds, 60 steps each from the paper's IV.2.1 errors on `ψ`, `ψ̇` (0.105 rad, 0.05
//! rad/s) at 1 kHz under the contact guard, the controller of `control::rabbit` fed by the
//! estimate. The seed draws the sensor's noise and the model error's signs: seed `k` scales
//! the plant's legs by `1 + s_l F` and its torso by `1 + s_t F` with `(s_l, s_t)` = (+, +),
//! (+, -), (-, +), (-, -) for `k mod 4` = 0..3 (masses, inertias, centres of mass; lengths
//! unchanged).
//!
//! `cargo run --release -p biped-core --example rabbit_estimators` prints a Markdown table
//! (docs/results.md has it).

use biped_core::control::ControllerParams;
use biped_core::control::rabbit::RabbitController;
use biped_core::observer::rabbit::registry::{
    RABBIT_OBSERVERS, RabbitEstimatorContext, RabbitObserverSettings,
};
use biped_core::robots::rabbit::{Rabbit, RabbitModel, RabbitParams, RabbitState};
use biped_core::scenario::RabbitScenario;
use biped_core::simulate::{
    ClosedLoop, Feedback, Guard, Outcome, Recorder, SensorConfig, SimConfig, VelocitySource,
};
use rayon::prelude::*;

const STEPS: usize = 60;
const SEEDS: u64 = 4;
const RATE: f64 = 1000.0;

fn grades() -> Vec<(&'static str, SensorConfig)> {
    let enc = |c: u64, noise: f64| SensorConfig {
        encoder_counts: Some(c),
        noise_std: noise,
        velocities: VelocitySource::Differentiated,
        ..Default::default()
    };
    vec![
        ("ideal", SensorConfig::default()),
        ("16384 counts", enc(16384, 0.0)),
        ("4096 counts", enc(4096, 0.0)),
        ("1024 counts", enc(1024, 0.0)),
        ("4096 + 1e-5 rad", enc(4096, 1e-5)),
    ]
}

fn plant(nominal: &RabbitParams, error: f64, seed: u64) -> Rabbit {
    let (sl, st) = match seed % 4 {
        0 => (1.0, 1.0),
        1 => (1.0, -1.0),
        2 => (-1.0, 1.0),
        _ => (-1.0, -1.0),
    };
    let (fl, ft) = (1.0 + sl * error, 1.0 + st * error);
    let mut p = nominal.clone();
    p.torso_mass *= ft;
    p.torso_inertia *= ft;
    p.torso_com *= ft;
    p.thigh_mass *= fl;
    p.thigh_inertia *= fl;
    p.thigh_com *= fl;
    p.shin_mass *= fl;
    p.shin_inertia *= fl;
    p.shin_com *= fl;
    Rabbit::new(RabbitModel::new(p).expect("a 5 % change keeps the parameters physical"))
}

struct Run {
    walked: bool,
    steps: usize,
    /// `ψ̂ - ψ` before each impact from step 10 on (rad).
    e_psi: Vec<f64>,
    /// `θ̇⁻` of each step from step 30 on (rad/s).
    rates: Vec<f64>,
    outcome: String,
}

#[allow(clippy::too_many_arguments)]
fn run(
    nominal: &Rabbit,
    plant: &Rabbit,
    vc: &biped_core::robots::rabbit::hzd::VirtualConstraints,
    name: Option<&str>,
    sensor: SensorConfig,
    friction: f64,
    x0: &RabbitState,
    xh0: &RabbitState,
) -> Run {
    let settings = RabbitObserverSettings::default();
    let feedback = match name {
        None => Feedback::TrueState,
        Some(n) => {
            let e = RABBIT_OBSERVERS.iter().find(|e| e.name == n).unwrap();
            let cx = RabbitEstimatorContext {
                robot: nominal,
                settings: &settings,
                sensor: &sensor,
                sample_rate: RATE,
                ground_tolerance: 1e-3,
            };
            Feedback::Observer((e.build)(&cx, xh0).unwrap())
        }
    };
    let controller = RabbitController::new(
        nominal.model().clone(),
        vc.clone(),
        ControllerParams::default(),
    )
    .unwrap();
    let mut lp = ClosedLoop {
        robot: plant.clone(),
        controller: Box::new(controller),
        feedback,
        config: SimConfig {
            sample_rate: RATE,
            sensor,
            friction,
            guard: Guard::Contact,
            ..Default::default()
        },
    };
    let mut rec = Recorder::new(usize::MAX);
    let r = lp.run_from(x0, xh0, STEPS, &mut rec);
    Run {
        walked: r.outcome == Outcome::Walking && r.steps_completed == STEPS,
        steps: r.steps_completed,
        e_psi: rec
            .steps
            .iter()
            .filter(|s| s.index >= 10)
            .map(|s| s.psi_error_at_impact)
            .collect(),
        rates: rec
            .steps
            .iter()
            .filter(|s| s.index >= 30)
            .map(|s| s.thetadot1_minus)
            .collect(),
        outcome: r.outcome.describe(),
    }
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn main() {
    let sc = RabbitScenario::rabbit();
    let nominal = sc.robot_model().unwrap();
    let vc = sc.virtual_constraints().unwrap().unwrap();
    let zd = vc.zero_dynamics(sc.gait.as_ref().unwrap().nodes).unwrap();
    let orbit = zd.orbit().unwrap();
    let x0 = zd.pre_impact_state(&orbit);
    let mut xh0 = x0;
    xh0[9] += 0.105;
    xh0[4] += 0.05;
    let grades = grades();
    let mut cells = Vec::new();
    for e in RABBIT_OBSERVERS {
        for (g, sensor) in &grades {
            for friction in [0.0, 0.5] {
                for error in [0.0, 0.05] {
                    cells.push((e.name, *g, *sensor, friction, error));
                }
            }
        }
    }
    // The same plant's true-state cycle: θ̇⁻ from step 30 on.
    let refs: Vec<((u64, u64, u64), f64)> = [0.0, 0.5]
        .into_iter()
        .flat_map(|f| [0.0, 0.05].into_iter().map(move |e| (f, e)))
        .flat_map(|(f, e)| (0..SEEDS).map(move |s| (f, e, s)))
        .collect::<Vec<_>>()
        .par_iter()
        .map(|&(f, e, s)| {
            let p = plant(nominal.model().params(), e, s);
            let r = run(
                &nominal,
                &p,
                &vc,
                None,
                SensorConfig::default(),
                f,
                &x0,
                &x0,
            );
            assert!(
                r.walked,
                "true state, friction {f}, error {e}, seed {s}: {}",
                r.outcome
            );
            let mean = r.rates.iter().sum::<f64>() / r.rates.len() as f64;
            ((f.to_bits(), e.to_bits(), s), mean)
        })
        .collect();
    let reference = |f: f64, e: f64, s: u64| {
        refs.iter()
            .find(|(k, _)| *k == (f.to_bits(), e.to_bits(), s))
            .unwrap()
            .1
    };
    let rows: Vec<String> = cells
        .par_iter()
        .map(|&(name, g, sensor, friction, error)| {
            let runs: Vec<(Run, u64)> = (0..SEEDS)
                .map(|seed| {
                    let p = plant(nominal.model().params(), error, seed);
                    let sensor = SensorConfig { seed, ..sensor };
                    (run(&nominal, &p, &vc, Some(name), sensor, friction, &x0, &xh0), seed)
                })
                .collect();
            let walks = runs.iter().filter(|(r, _)| r.walked).count();
            let mut steps: Vec<usize> = runs.iter().map(|(r, _)| r.steps).collect();
            steps.sort_unstable();
            let median = (steps[(SEEDS as usize - 1) / 2] + steps[SEEDS as usize / 2]) as f64 / 2.0;
            let walked: Vec<&(Run, u64)> = runs.iter().filter(|(r, _)| r.walked).collect();
            let (psi, offset) = if walked.is_empty() {
                ("-".to_string(), "-".to_string())
            } else {
                let e: Vec<f64> = walked.iter().flat_map(|(r, _)| r.e_psi.clone()).collect();
                let off = walked
                    .iter()
                    .flat_map(|(r, s)| {
                        let c = reference(friction, error, *s);
                        r.rates.iter().map(move |v| (v - c).abs())
                    })
                    .fold(0.0f64, f64::max);
                (format!("{:.1e}", rms(&e)), format!("{off:.1e}"))
            };
            let why = runs
                .iter()
                .find(|(r, _)| !r.walked)
                .map(|(r, s)| format!("seed {s}: {}", r.outcome))
                .unwrap_or_default();
            format!(
                "| {name} | {g} | {friction} | {:.0} % | {walks}/{SEEDS} | {median} | {psi} | {offset} | {why} |",
                error * 100.0
            )
        })
        .collect();
    println!(
        "| estimator | sensor | friction (N·m) | model error | walks | median steps | RMS e_ψ, steps 10-60 (rad) | max |θ̇⁻ - true-state cycle|, steps 30-60 (rad/s) | first failure |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        println!("{r}");
    }
}
