//! The differentiators of `biped_core::sensing` on a known signal, `y = y0 + A sin(ω t)` with
//! `A ω² = L` (so `|ÿ| ≤ L` and the bound is reached), read through a motor encoder behind the
//! paper's 50:1 gear (rounding to the joint resolution `q`) with optional bounded noise, at
//! 10 kHz and 1 kHz. Quantization is treated as noise `N = q/2` (plus the added noise's bound).
//!
//! The reference is the best worst-case error of a robust exact differentiator,
//! `2 sqrt(2 N L) + L Δ / 2` (Seeber et al. arXiv:2111.12638; Aldana-López et al., IEEE TAC
//! 2025). It bounds the worst case over all signals and noise sequences, so one signal may come
//! out below it; the tests check that each differentiator stays within a stated factor of it,
//! and the filtered backward difference within its own proven worst case. `cargo test --release
//! --test differentiators -- --nocapture` prints the table recorded in `docs/decisions.md`.

use biped_core::sensing::differentiator::{
    Differentiator, FilteredBackwardDifference, FilteredBackwardDifferenceParams,
    LevantDifferentiator, LevantParams, optimal_worst_case_error,
};
use std::f64::consts::TAU;

/// SplitMix64: a deterministic generator for the bounded noise (fixed seed, same every run).
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1).
    fn symmetric(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A sensor grade: motor encoder counts per revolution (`None`: exact angles) and the bound of
/// uniform additive noise on the joint angle (rad).
#[derive(Clone, Copy, Debug)]
struct Grade {
    label: &'static str,
    counts: Option<f64>,
    noise: f64,
}

const GEAR: f64 = 50.0;

const GRADES: [Grade; 4] = [
    Grade {
        label: "ideal",
        counts: None,
        noise: 0.0,
    },
    Grade {
        label: "16384 counts",
        counts: Some(16384.0),
        noise: 0.0,
    },
    Grade {
        label: "4096 counts",
        counts: Some(4096.0),
        noise: 0.0,
    },
    Grade {
        label: "4096 + 1e-5 noise",
        counts: Some(4096.0),
        noise: 1e-5,
    },
];

impl Grade {
    fn resolution(&self) -> Option<f64> {
        self.counts.map(|c| TAU / (c * GEAR))
    }
    /// `N`: the bound on the reading's error, added noise plus half a count.
    fn noise_bound(&self) -> f64 {
        self.noise + self.resolution().map_or(0.0, |q| q / 2.0)
    }
}

/// The worst `|ŷ̇ - ẏ|` over samples after `settle` seconds of a `duration`-second run.
fn worst_rate_error(
    d: &mut dyn Differentiator,
    grade: Grade,
    lipschitz: f64,
    dt: f64,
    duration: f64,
    settle: f64,
) -> f64 {
    // One period a second at L = 10 rad/s²; A ω² = L puts |ÿ| at its bound twice a period.
    let omega = TAU * (lipschitz / 10.0).sqrt();
    let amplitude = lipschitz / (omega * omega);
    // A joint angle on the gait (δ1 near -2.6 rad): any chart works, the offset is quantized too.
    let y0 = -2.6;
    let mut rng = SplitMix64(0x5EED_D1FF);
    let n = (duration / dt).round() as usize;
    let mut worst: f64 = 0.0;
    for k in 0..=n {
        let t = k as f64 * dt;
        let mut y = y0 + amplitude * (omega * t).sin() + grade.noise * rng.symmetric();
        if let Some(q) = grade.resolution() {
            y = (y / q).round() * q;
        }
        let e = d.update(y, dt);
        if t >= settle {
            worst = worst.max((e.rate - amplitude * omega * (omega * t).cos()).abs());
        }
    }
    worst
}

struct Row {
    grade: Grade,
    rate_hz: f64,
    lipschitz: f64,
    bound: f64,
    levant: f64,
    filtered: f64,
    filtered_bound: f64,
    tau: f64,
}

fn table() -> Vec<Row> {
    let mut rows = Vec::new();
    for lipschitz in [10.0, 50.0] {
        for rate_hz in [10_000.0, 1_000.0] {
            let dt = 1.0 / rate_hz;
            for grade in GRADES {
                let n = grade.noise_bound();
                let mut levant =
                    LevantDifferentiator::new(LevantParams::with_lipschitz(lipschitz)).unwrap();
                let tau = FilteredBackwardDifference::optimal_time_constant(n, lipschitz, dt);
                let mut filtered =
                    FilteredBackwardDifference::new(FilteredBackwardDifferenceParams {
                        time_constant: tau,
                    })
                    .unwrap();
                let filtered_bound = filtered.worst_case_error(n, lipschitz, dt);
                rows.push(Row {
                    grade,
                    rate_hz,
                    lipschitz,
                    bound: optimal_worst_case_error(n, lipschitz, dt),
                    levant: worst_rate_error(&mut levant, grade, lipschitz, dt, 4.0, 1.0),
                    filtered: worst_rate_error(&mut filtered, grade, lipschitz, dt, 4.0, 1.0),
                    filtered_bound,
                    tau,
                });
            }
        }
    }
    rows
}

/// Levant's differentiator is within this factor of the robust exact optimum on every grade.
/// Levant's continuous-time accuracy `|z1 - ẏ| ≤ μ1 sqrt(N L)` has a gain-dependent `μ1` that
/// the literature does not give in closed form for `k1 = 1.5, k2 = 1.1`; the measured ratio is
/// printed, and this factor leaves a margin above the largest measured one.
const LEVANT_FACTOR: f64 = 3.0;

#[test]
fn differentiation_errors_respect_the_published_bound() {
    let rows = table();
    println!(
        "{:>5} {:>6} {:<18} {:>10} {:>10} {:>6} {:>10} {:>10} {:>8}",
        "L", "rate", "grade", "bound", "levant", "ratio", "filtered", "its bound", "tau"
    );
    for r in &rows {
        println!(
            "{:>5} {:>6} {:<18} {:>10.3e} {:>10.3e} {:>6.2} {:>10.3e} {:>10.3e} {:>8.2e}",
            r.lipschitz,
            r.rate_hz,
            r.grade.label,
            r.bound,
            r.levant,
            r.levant / r.bound,
            r.filtered,
            r.filtered_bound,
            r.tau
        );
    }
    for r in &rows {
        let what = format!("L = {}, {} Hz, {}", r.lipschitz, r.rate_hz, r.grade.label);
        assert!(
            r.levant <= LEVANT_FACTOR * r.bound,
            "{what}: Levant {} > {LEVANT_FACTOR} x {}",
            r.levant,
            r.bound
        );
        // The filter's bound is a proven worst case (FilteredBackwardDifference::worst_case_error).
        assert!(
            r.filtered <= r.filtered_bound * (1.0 + 1e-9),
            "{what}: filtered {} > its bound {}",
            r.filtered,
            r.filtered_bound
        );
        if r.grade.noise_bound() == 0.0 {
            // Exact samples: Levant's discrete sliding mode is the backward difference, whose
            // error is at most L Δ / 2, the bound itself.
            assert!(r.levant <= r.bound * (1.0 + 1e-6), "{what}: {}", r.levant);
        }
    }
}

#[test]
fn the_quantized_joint_speed_is_what_observer_1_was_shown_to_need() {
    // The arithmetic: with a 16384-count encoder and L = 10-50 rad/s² the best
    // worst-case error is 0.02-0.06 rad/s, far above the 1e-3 rad/s that observer 1 tolerates.
    let q = TAU / (16384.0 * GEAR);
    let low = optimal_worst_case_error(q / 2.0, 10.0, 1e-4);
    let high = optimal_worst_case_error(q / 2.0, 50.0, 1e-4);
    assert!((0.015..0.025).contains(&low), "{low}");
    assert!((0.035..0.045).contains(&high), "{high}");
}

#[test]
fn both_differentiators_are_deterministic_and_box_as_trait_objects() {
    let make = || -> Vec<Box<dyn Differentiator>> {
        vec![
            Box::new(LevantDifferentiator::new(LevantParams::with_lipschitz(10.0)).unwrap()),
            Box::new(FilteredBackwardDifference::new(Default::default()).unwrap()),
        ]
    };
    let grade = GRADES[3];
    let a: Vec<f64> = make()
        .iter_mut()
        .map(|d| worst_rate_error(d.as_mut(), grade, 10.0, 1e-3, 1.0, 0.5))
        .collect();
    let b: Vec<f64> = make()
        .iter_mut()
        .map(|d| worst_rate_error(d.as_mut(), grade, 10.0, 1e-3, 1.0, 0.5))
        .collect();
    assert_eq!(a, b);
}

/// The worst case the published bound is about, built: noise that makes two admissible signals
/// read the same. `y_a = 0` and `y_b` a parabola of curvature `L` from `t0` (so `|ÿ| ≤ L` for
/// both) until it reaches `2N` at `t*`, where `ẏ_b = 2√(N L)`; both are read as `y_b / 2`, an
/// error of at most `N` for each. A causal differentiator sees one input and gives one output
/// at `t*`, so on one of the two signals it is off by at least `√(N L)` (within the sampling of
/// `t*`): no differentiator can beat that, and the best worst case `2√(2 N L) + L Δ / 2` is
/// within `2√2` of it. The test checks that both differentiators reach the unavoidable error and
/// stay within the factor already stated for the random case.
#[test]
fn noise_that_hides_a_signal_costs_every_differentiator_the_bounds_order() {
    let dt = 1e-4;
    for lipschitz in [10.0, 100.0] {
        for grade in &GRADES[1..] {
            let n = grade.noise_bound();
            let settle = 0.5;
            let ramp = (4.0 * n / lipschitz).sqrt();
            let steps = ((settle + ramp) / dt).floor() as usize;
            let t_star = steps as f64 * dt;
            let y_b = |t: f64| {
                let s = (t - settle).max(0.0);
                0.5 * lipschitz * s * s
            };
            let rate_b = lipschitz * (t_star - settle);
            let mut levant =
                LevantDifferentiator::new(LevantParams::with_lipschitz(lipschitz)).unwrap();
            let tau = FilteredBackwardDifference::optimal_time_constant(n, lipschitz, dt);
            let mut filtered = FilteredBackwardDifference::new(FilteredBackwardDifferenceParams {
                time_constant: tau,
            })
            .unwrap();
            let mut out = [0.0; 2];
            for k in 0..=steps {
                let t = k as f64 * dt;
                let reading = y_b(t) / 2.0;
                // The reading is within N of both signals.
                assert!(
                    reading.abs() <= n * (1.0 + 1e-12)
                        && (y_b(t) - reading).abs() <= n * (1.0 + 1e-12)
                );
                out[0] = levant.update(reading, dt).rate;
                out[1] = filtered.update(reading, dt).rate;
            }
            // Unavoidable: max(|r - 0|, |r - ẏ_b|) >= ẏ_b / 2, and ẏ_b at the last sample is
            // within one period's curvature of 2√(N L).
            let floor = rate_b / 2.0;
            assert!(rate_b >= 2.0 * (n * lipschitz).sqrt() - lipschitz * dt * 1.000_001);
            let bound = optimal_worst_case_error(n, lipschitz, dt);
            for (name, r) in ["levant", "filtered"].iter().zip(out) {
                let worst = r.abs().max((r - rate_b).abs());
                println!(
                    "L = {lipschitz}, {}: {name} worst {worst:.3e} (floor {floor:.3e}, bound {bound:.3e})",
                    grade.label
                );
                assert!(worst >= floor * (1.0 - 1e-12), "{name}: {worst} < {floor}");
                assert!(
                    worst <= LEVANT_FACTOR * bound,
                    "{name}: {worst} > {LEVANT_FACTOR} x {bound}"
                );
            }
            // The floor is the bound's order: within 2√2 of it, plus the sampling term.
            assert!(
                bound <= 2.0 * 2f64.sqrt() * 2.0 * floor + lipschitz * dt,
                "{bound} vs {floor}"
            );
        }
    }
}
