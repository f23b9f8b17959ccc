//! Whole-loop costs: one walking step of the closed loop (true-state feedback and each
//! observer), one evaluation of the restricted Poincaré map λ, and a 100-point basin sweep.
//! Numbers in `README.md`.
// `criterion_group!` defines an undocumented `pub fn` (a lint attribute on the macro call is
// ignored); a benchmark has no API to document.
#![allow(missing_docs)]

mod common;

use biped_core::analysis::basin::{GridShape, basin};
use biped_core::analysis::poincare::{lambda_at, scenario_errors};
use biped_core::observer::Discretization;
use biped_core::prepared::RobotScenario;
use biped_core::robots::three_link::analysis::PaperGrid;
use biped_core::scenario::FeedbackKind;
use biped_core::simulate::{NoHooks, Outcome};
use common::{scenario_for, settled, with_discretization};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use std::time::Duration;

/// One step from the pre-impact state of the 20th step of a settled walk. Building the loop
/// (validation, model, observer) is set-up, not timed.
fn step_benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("walk/one_step");
    g.sample_size(20);
    g.measurement_time(Duration::from_secs(8));
    let cases = [
        (
            "true_state",
            FeedbackKind::TrueState,
            Discretization::Implicit,
        ),
        ("smo_implicit", FeedbackKind::SMO, Discretization::Implicit),
        ("smo_explicit", FeedbackKind::SMO, Discretization::Explicit),
        (
            "step_by_step",
            FeedbackKind::STEP_BY_STEP,
            Discretization::Implicit,
        ),
    ];
    for (name, kind, d) in cases {
        let sc = settled(&with_discretization(scenario_for(kind), d), kind);
        let x0 = sc.initial_true().to_vector();
        let mut lp = sc.closed_loop(kind).unwrap();
        assert_eq!(lp.run(&x0, 1, &mut NoHooks).outcome, Outcome::Walking);
        g.bench_function(name, |b| {
            b.iter_batched(
                || sc.closed_loop(kind).unwrap(),
                |mut lp| lp.run(&x0, 1, &mut NoHooks),
                BatchSize::PerIteration,
            )
        });
    }
    g.finish();
}

/// λ at θ̂̇1(T_I⁰) = -1.4 rad/s (then θ̂̇1(T_I¹) ≈ -1.627, next to the fixed point -1.615) (two steps of the observer-1 loop).
fn lambda_bench(c: &mut Criterion) {
    let sc = scenario_for(FeedbackKind::SMO);
    let errors = scenario_errors(&sc);
    let p = lambda_at(&sc, FeedbackKind::SMO, -1.4, errors).unwrap();
    assert!(
        p.lambda.is_some(),
        "lambda undefined at -1.4: {:?}",
        p.reason
    );
    let mut g = c.benchmark_group("poincare");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("lambda_at", |b| {
        b.iter(|| lambda_at(&sc, FeedbackKind::SMO, -1.4, errors).unwrap())
    });
    g.finish();
}

/// A 4x5x5 basin (100 points, 6 steps each, observer 1), in parallel on rayon's default pool;
/// includes the 80-step true-state walk that locates the cycle.
fn basin_bench(c: &mut Criterion) {
    let sc = scenario_for(FeedbackKind::SMO);
    let mut grid = PaperGrid::paper(4, 5, 5);
    grid.max_steps = 6;
    let mut g = c.benchmark_group("basin");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(60));
    g.bench_function("4x5x5_6steps", |b| {
        b.iter(|| {
            let p = sc.prepare(FeedbackKind::SMO).unwrap();
            basin(&p, &grid, 0..grid.len(), &|| {}).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, step_benches, lambda_bench, basin_bench);
criterion_main!(benches);
