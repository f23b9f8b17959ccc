//! The high-gain observer's gain-versus-noise trade-off (`docs/results.md`, "The high-gain
//! observer"): for each `θ`, from the paper's IV.2.1 initial errors (paper-smo), the
//! convergence time of the first step and the first impact's errors on ideal sensors, then the
//! RMS of `e_ψ = ψ - ψ̂` and `e_ψ̇` over steps 10-60 on ideal sensors, on motor encoders of 16384
//! and 4096 counts per revolution behind the 50:1 gear, and on 4096 counts plus 1e-5 rad of
//! Gaussian noise (seed 0).
//!
//! `cargo run --release -p biped-core --example high_gain`
use biped_core::observer::HighGainSingularity;
use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Sample, SimHooks, StepRecord};
use nalgebra::Vector2;
use rayon::prelude::*;

/// Sums of squared errors over steps `10..=60`, and the step records.
#[derive(Default)]
struct Errors {
    sum_psi: f64,
    sum_dpsi: f64,
    n: usize,
    steps: Vec<StepRecord<StateVector>>,
}

impl SimHooks<StateVector, Vector2<f64>> for Errors {
    fn sample(&mut self, s: &Sample<StateVector, Vector2<f64>>) {
        if s.step >= 10 {
            self.sum_psi += (s.x[5] - s.x_hat[5]).powi(2);
            self.sum_dpsi += (s.x[2] - s.x_hat[2]).powi(2);
            self.n += 1;
        }
    }
    fn step(&mut self, r: &StepRecord<StateVector>) {
        self.steps.push(r.clone());
    }
}

/// The sensor grades of the table: (label, encoder counts, angle noise).
const SENSORS: [(&str, Option<u64>, f64); 4] = [
    ("ideal", None, 0.0),
    ("16384 counts", Some(16384), 0.0),
    ("4096 counts", Some(4096), 0.0),
    ("4096 counts + 1e-5 rad", Some(4096), 1e-5),
];

const THETAS: [f64; 7] = [40.0, 70.0, 100.0, 150.0, 200.0, 300.0, 400.0];

/// The two ways across the singularity of Φ33 (the default first).
const MODES: [(&str, HighGainSingularity); 2] = [
    ("switch", HighGainSingularity::Switch { d_sw: 5.0 }),
    ("damped", HighGainSingularity::Damped { mu: 2.0 }),
];

/// Outcome, steps walked, RMS e_ψ and e_ψ̇ over steps 10-60 (if reached), and the records.
type Run = (
    String,
    usize,
    Option<(f64, f64)>,
    Vec<StepRecord<StateVector>>,
);

fn run(mode: HighGainSingularity, theta: f64, counts: Option<u64>, noise: f64) -> Run {
    let entry = biped_core::scenario::FeedbackKind::parse("high-gain")
        .and_then(|k| k.observer())
        .expect("registered");
    let mut sc = Scenario::paper_smo();
    sc.observer.high_gain.theta = theta;
    sc.observer.high_gain.singularity = mode;
    sc.simulation.sensor.encoder_counts = counts;
    sc.simulation.sensor.noise_std = noise;
    let mut lp = sc
        .closed_loop(FeedbackKind::Observer(entry))
        .expect("valid scenario");
    let mut h = Errors::default();
    let s = lp.run(&sc.initial_true().to_vector(), 60, &mut h);
    let rms = (s.steps_completed >= 60 && h.n > 0).then(|| {
        (
            (h.sum_psi / h.n as f64).sqrt(),
            (h.sum_dpsi / h.n as f64).sqrt(),
        )
    });
    (
        s.outcome.name().to_string(),
        s.steps_completed,
        rms,
        h.steps,
    )
}

/// The true-state loop's `θ̇1⁻` at every step (the reference cycle; it reads no sensor).
fn reference() -> Vec<f64> {
    let sc = Scenario::paper_smo();
    let mut lp = sc
        .closed_loop(FeedbackKind::TrueState)
        .expect("valid scenario");
    let mut h = Errors::default();
    lp.run(&sc.initial_true().to_vector(), 60, &mut h);
    h.steps.iter().map(|r| r.thetadot1_minus).collect()
}

fn main() {
    let truth = reference();
    let jobs: Vec<(usize, f64, usize)> = (0..MODES.len())
        .flat_map(|m| {
            THETAS
                .iter()
                .flat_map(move |&t| (0..SENSORS.len()).map(move |k| (m, t, k)))
        })
        .collect();
    let results: Vec<Run> = jobs
        .par_iter()
        .map(|&(m, t, k)| run(MODES[m].1, t, SENSORS[k].1, SENSORS[k].2))
        .collect();
    let at = |m: usize, i: usize, k: usize| &results[(m * THETAS.len() + i) * SENSORS.len() + k];
    println!("### Ideal sensors: the first step (paper-smo initial errors)\n");
    println!(
        "| singularity | θ (rad/s) | outcome (60 steps) | T_O¹ / T_I¹ (s) | e_ψ, e_ψ̇ at the first impact (rad, rad/s) | RMS e_ψ steps 10-60 (rad) |"
    );
    println!("|---|---|---|---|---|---|");
    for (m, i) in (0..MODES.len()).flat_map(|m| (0..THETAS.len()).map(move |i| (m, i))) {
        let theta = THETAS[i];
        let (outcome, _, rms, steps) = at(m, i, 0);
        let first = steps.first();
        let t_o = first.map_or("-".into(), |r| {
            format!(
                "{} / {:.4}",
                r.observer_converged_at
                    .map_or("not converged".into(), |t| format!("{t:.4}")),
                r.duration
            )
        });
        let e1 = first
            .and_then(|r| r.orientation_errors())
            .map_or("-".into(), |(e, de)| format!("{e:+.1e}, {de:+.1e}"));
        let rms = rms.map_or("-".into(), |(p, _)| format!("{p:.1e}"));
        println!(
            "| {} | {theta} | {outcome} | {t_o} | {e1} | {rms} |",
            MODES[m].0
        );
    }
    println!(
        "\n### RMS e_ψ (rad) / RMS e_ψ̇ (rad/s) over steps 10-60 / largest |θ̇1⁻ - θ̇1⁻ of the \
         true-state loop| over steps 30-60 (rad/s); or the outcome and the steps walked\n"
    );
    let header: Vec<&str> = SENSORS.iter().map(|s| s.0).collect();
    println!("| singularity | θ (rad/s) | {} |", header.join(" | "));
    println!("|---|---|{}", "---|".repeat(SENSORS.len()));
    for (m, i) in (0..MODES.len()).flat_map(|m| (0..THETAS.len()).map(move |i| (m, i))) {
        let cells: Vec<String> = (0..SENSORS.len())
            .map(|k| {
                let (outcome, steps, rms, records) = at(m, i, k);
                match rms {
                    Some((p, d)) => {
                        let off = records[29..]
                            .iter()
                            .zip(&truth[29..])
                            .map(|(r, t)| (r.thetadot1_minus - t).abs())
                            .fold(0.0, f64::max);
                        format!("{p:.1e} / {d:.1e} / {off:.1e}")
                    }
                    None => format!("{outcome} after {steps} steps"),
                }
            })
            .collect();
        println!("| {} | {} | {} |", MODES[m].0, THETAS[i], cells.join(" | "));
    }
}
