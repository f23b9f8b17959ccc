//! Robustness studies of the observer-based loop (the tables of `docs/results.md`):
//! residual estimation error against the sample rate for both discretizations, measurement
//! noise, encoder quantization, Coulomb friction.
//!
//! `cargo run --release -p biped-core --example robustness`
use biped_core::observer::Discretization;
use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Sample, SimHooks, StepRecord};
use nalgebra::Vector2;
use rayon::prelude::*;

#[derive(Default)]
struct Residual {
    from_step: usize,
    psi: f64,
    dpsi: f64,
    steps: Vec<StepRecord<StateVector>>,
}

impl SimHooks<StateVector, Vector2<f64>> for Residual {
    fn sample(&mut self, s: &Sample<StateVector, Vector2<f64>>) {
        if s.step >= self.from_step {
            self.psi = self.psi.max((s.x[5] - s.x_hat[5]).abs());
            self.dpsi = self.dpsi.max((s.x[2] - s.x_hat[2]).abs());
        }
    }
    fn step(&mut self, r: &StepRecord<StateVector>) {
        self.steps.push(r.clone());
    }
}

fn run(sc: &Scenario, kind: FeedbackKind, steps: usize, from: usize) -> (String, Residual) {
    let mut lp = sc.closed_loop(kind).unwrap();
    let mut h = Residual {
        from_step: from,
        ..Default::default()
    };
    let s = lp.run(&sc.initial_true().to_vector(), steps, &mut h);
    (s.outcome.name().to_string(), h)
}

fn base(kind: FeedbackKind) -> Scenario {
    if kind == FeedbackKind::SMO {
        Scenario::paper_smo()
    } else {
        Scenario::paper_step_by_step()
    }
}

fn name(kind: FeedbackKind) -> &'static str {
    if kind == FeedbackKind::SMO {
        "observer 1"
    } else {
        "observer 2"
    }
}

fn main() {
    let kinds = [FeedbackKind::SMO, FeedbackKind::STEP_BY_STEP];
    println!("## Residual estimation error against the sample rate (max over steps 3-5)\n");
    println!(
        "| observer | discretization | rate (kHz) | outcome | max abs(psi - psi_hat) (rad) | max abs(dpsi - dpsi_hat) (rad/s) |"
    );
    println!("|---|---|---|---|---|---|");
    let mut jobs = vec![];
    for k in kinds {
        for d in [Discretization::Explicit, Discretization::Implicit] {
            for r in [1.0, 2.0, 5.0, 10.0, 20.0] {
                jobs.push((k, d, r));
            }
        }
    }
    let rows: Vec<String> = jobs
        .par_iter()
        .map(|&(k, d, r)| {
            let mut sc = base(k);
            sc.simulation.sample_rate = r * 1000.0;
            sc.observer.smo.discretization = d;
            sc.observer.step_by_step.discretization = d;
            let (o, h) = run(&sc, k, 5, 3);
            format!(
                "| {} | {:?} | {r} | {o} | {:.2e} | {:.2e} |",
                name(k),
                d,
                h.psi,
                h.dpsi
            )
        })
        .collect();
    rows.iter().for_each(|r| println!("{r}"));

    println!(
        "\n## Measurement noise (20 steps; errors at the last impact, cycle from the last step)\n"
    );
    println!(
        "| observer | angle noise (rad) | velocity noise (rad/s) | outcome | steps | psi error (rad) | dpsi error (rad/s) | thetadot1- (rad/s) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut jobs = vec![];
    for n in [0.0, 1e-6, 1e-5, 1e-4, 1e-3] {
        jobs.push((FeedbackKind::SMO, n, 0.0));
        jobs.push((FeedbackKind::STEP_BY_STEP, n, 0.0));
    }
    for v in [1e-4, 1e-3, 1e-2, 1e-1] {
        jobs.push((FeedbackKind::SMO, 0.0, v));
    }
    let rows: Vec<String> = jobs
        .par_iter()
        .map(|&(k, n, v)| {
            let mut sc = base(k);
            sc.simulation.sensor.noise_std = n;
            sc.simulation.sensor.velocity_noise_std = v;
            sc.simulation.sensor.seed = 7;
            let (o, h) = run(&sc, k, 20, 1);
            let last = h.steps.last();
            format!(
                "| {} | {n:e} | {v:e} | {o} | {} | {} | {} | {} |",
                name(k),
                h.steps.len(),
                last.and_then(|r| r.psi_error_at_impact)
                    .map(|e| format!("{e:+.1e}"))
                    .unwrap_or("-".into()),
                last.and_then(|r| r.dpsi_error_at_impact)
                    .map(|e| format!("{e:+.1e}"))
                    .unwrap_or("-".into()),
                last.map(|r| format!("{:.5}", r.thetadot1_minus))
                    .unwrap_or("-".into()),
            )
        })
        .collect();
    rows.iter().for_each(|r| println!("{r}"));

    println!("\n## Encoder quantization (motor side, gear ratio 50; 20 steps)\n");
    println!(
        "| observer | counts/rev | joint resolution (rad) | outcome | steps | psi error (rad) | dpsi error (rad/s) |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut jobs = vec![];
    for c in [500u64, 1000, 2000, 4096, 16384] {
        jobs.push((FeedbackKind::SMO, c));
        jobs.push((FeedbackKind::STEP_BY_STEP, c));
    }
    let rows: Vec<String> = jobs
        .par_iter()
        .map(|&(k, c)| {
            let mut sc = base(k);
            sc.simulation.sensor.encoder_counts = Some(c);
            let (o, h) = run(&sc, k, 20, 1);
            let last = h.steps.last();
            format!(
                "| {} | {c} | {:.2e} | {o} | {} | {} | {} |",
                name(k),
                std::f64::consts::TAU / (c as f64 * 50.0),
                h.steps.len(),
                last.and_then(|r| r.psi_error_at_impact)
                    .map(|e| format!("{e:+.1e}"))
                    .unwrap_or("-".into()),
                last.and_then(|r| r.dpsi_error_at_impact)
                    .map(|e| format!("{e:+.1e}"))
                    .unwrap_or("-".into()),
            )
        })
        .collect();
    rows.iter().for_each(|r| println!("{r}"));

    println!("\n## Coulomb friction in the plant (60 steps)\n");
    println!(
        "| feedback | friction (N.m) | outcome | steps | psi error at last impact (rad) | dpsi error (rad/s) | thetadot1- (rad/s) | step period (s) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let jobs = [
        (FeedbackKind::TrueState, 2.0),
        (FeedbackKind::SMO, 2.0),
        (FeedbackKind::STEP_BY_STEP, 2.0),
        (FeedbackKind::SMO, 0.5),
        (FeedbackKind::SMO, 1.0),
    ];
    let rows: Vec<String> = jobs
        .par_iter()
        .map(|&(k, f)| {
            let mut sc = if k == FeedbackKind::STEP_BY_STEP {
                Scenario::paper_step_by_step()
            } else {
                Scenario::paper_smo()
            };
            sc.simulation.friction = f;
            let (o, h) = run(&sc, k, 60, 1);
            let last = h.steps.last();
            format!(
                "| {} | {f} | {o} | {} | {} | {} | {} | {} |",
                k.name(),
                h.steps.len(),
                last.and_then(|r| r.psi_error_at_impact)
                    .map(|e| format!("{e:+.2e}"))
                    .unwrap_or("-".into()),
                last.and_then(|r| r.dpsi_error_at_impact)
                    .map(|e| format!("{e:+.2e}"))
                    .unwrap_or("-".into()),
                last.map(|r| format!("{:.5}", r.thetadot1_minus))
                    .unwrap_or("-".into()),
                last.map(|r| format!("{:.4}", r.duration))
                    .unwrap_or("-".into()),
            )
        })
        .collect();
    rows.iter().for_each(|r| println!("{r}"));
}
