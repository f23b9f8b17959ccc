//! The Rust side of `python/benchmarks/walk.py`: the 10-step walk of `paper-smo` on observer
//! 1, through the library, timed. Prints one JSON line: the median and minimum wall time of one
//! walk (s) over `--repeats` walks (default 200), and the samples of a walk.
//!
//! `cargo run --release -p biped-core --example walk_timing -- 200`

use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Recorder, SimHooks};
use nalgebra::Vector2;
use std::time::Instant;

/// Counts the samples (and keeps one in 10, as `biped_observer.simulate` does by default).
struct Count(usize, Recorder<StateVector, Vector2<f64>>);
impl SimHooks<StateVector, Vector2<f64>> for Count {
    fn sample(&mut self, s: &biped_core::simulate::Sample<StateVector, Vector2<f64>>) {
        self.0 += 1;
        self.1.sample(s);
    }
    fn step(&mut self, r: &biped_core::simulate::StepRecord<StateVector>) {
        self.1.step(r);
    }
}

fn main() {
    let repeats: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(200);
    let sc = Scenario::paper_smo();
    let mut times = Vec::with_capacity(repeats);
    let mut samples = 0;
    for _ in 0..repeats {
        let t = Instant::now();
        // What one `simulate` call does: build the loop, walk, keep the records.
        let mut lp = sc
            .closed_loop(FeedbackKind::SMO)
            .expect("the paper's scenario builds");
        let mut hooks = Count(0, Recorder::new(10));
        let s = lp.run(&sc.initial_true().to_vector(), 10, &mut hooks);
        std::hint::black_box(&s);
        times.push(t.elapsed().as_secs_f64());
        samples = hooks.0;
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{{\"median_s\": {}, \"min_s\": {}, \"repeats\": {repeats}, \"samples\": {samples}}}",
        times[repeats / 2],
        times[0]
    );
}
