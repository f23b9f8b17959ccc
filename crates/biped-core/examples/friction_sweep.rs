//! The friction sweep of `docs/results.md` (issue 12): Coulomb friction with stiction in the
//! hip joints of the plant (eq. 47, regularised over `friction_velocity`, `docs/decisions.md`
//! §12), 0 to 50 N·m, for true-state feedback and each registered observer, 20 steps each.
//! Every row ends in an outcome with its cause; none runs unbounded (the work budget).
//!
//! `cargo run --release -p biped-core --example friction_sweep`
use biped_core::robots::three_link::StateVector;
use biped_core::scenario::OBSERVERS;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Recorder, StepRecord};
use rayon::prelude::*;
use std::time::Instant;

const FRICTION: [f64; 9] = [0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 50.0];
const STEPS: usize = 20;

fn main() {
    let kinds: Vec<FeedbackKind> = std::iter::once(FeedbackKind::TrueState)
        .chain(OBSERVERS.iter().map(|&e| FeedbackKind::Observer(e)))
        .collect();
    let jobs: Vec<(FeedbackKind, f64)> = kinds
        .iter()
        .flat_map(|&k| FRICTION.iter().map(move |&f| (k, f)))
        .collect();
    println!(
        "| feedback | friction (N·m) | outcome | steps | psi error at last impact (rad) | thetadot1- (rad/s) | step period (s) | wall (s) | why it stopped |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let rows: Vec<String> = jobs
        .par_iter()
        .map(|&(k, f)| {
            // Each observer on its own scenario (observer 2 falls from paper-smo's initial
            // error); true-state feedback on paper-smo.
            let mut sc = match k {
                FeedbackKind::Observer(e) => {
                    Scenario::builtin(e.scenario).expect("a built-in scenario")
                }
                FeedbackKind::TrueState => Scenario::paper_smo(),
            };
            sc.simulation.friction = f;
            let mut lp = sc.closed_loop(k).expect("a valid scenario");
            let mut rec = Recorder::new(0);
            let t0 = Instant::now();
            let s = lp.run(&sc.initial_true().to_vector(), STEPS, &mut rec);
            let wall = t0.elapsed().as_secs_f64();
            let last: Option<&StepRecord<StateVector>> = rec.steps.last();
            let why = if s.steps_completed == STEPS {
                "-".to_string()
            } else {
                s.outcome.describe()
            };
            format!(
                "| {} | {f} | {} | {} | {} | {} | {} | {wall:.2} | {why} |",
                k.name(),
                s.outcome.name(),
                s.steps_completed,
                last.and_then(|r| r.psi_error_at_impact)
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
