//! Issue 13, item 4d: the paper's two observers before and after hardening, on the benchmark's
//! sensor grades (contact guard, sampled contact switch, differentiated velocities on the
//! encoders), 8 seeds, 60 steps, from two starts:
//!
//! * `paper`: the estimate of section IV.2.1 (ψ off by 0.105 rad), as in the benchmark;
//! * `exact`: the estimate started at the true state, which removes the transient and leaves
//!   only what the noise does to an estimate that has already converged.
//!
//! Variants:
//! * observer 1 (`smo`): the paper's constant twisting gains;
//! * `smo-adaptive`: the same with the gain adaptation of Plestan et al. (2010) matched to the
//!   noise (`observer::AdaptiveGains`; `ε` = one standard deviation of the velocity reading's
//!   error);
//! * `smo, gains/100`: constant gains at the adaptation's floor (λ_m = 0.1, λ_M = 0.5);
//! * observer 2 (`step-by-step`): the paper's settings (implicit signs, raw multipliers as the
//!   equivalent injections of stages 2-3);
//! * `step-by-step, filtered`: every equivalent injection low-pass filtered, the time constant
//!   matched to the noise, `τ = √(N/L)` (the balance of the filtered difference's noise gain
//!   `N/τ` against its lag `L τ`) with `N = q/2` the quantization bound and `L = 100 rad/s²`.
//!
//! `cargo run --release -p biped-core --example harden_paper_observers`
use biped_core::analysis::benchmark::{GRADES, SensorGrade};
use biped_core::robots::three_link::StateVector;
use nalgebra::Vector2;

use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Guard, Sample, SimHooks, StepRecord};
use rayon::prelude::*;

const SEEDS: u64 = 8;
const STEPS: usize = 60;
const STATS_FROM: usize = 10;

#[derive(Clone, Copy, PartialEq)]
enum Variant {
    Smo,
    SmoAdaptive,
    SmoSmallGains,
    StepByStep,
    StepByStepFiltered,
}

impl Variant {
    fn name(self) -> &'static str {
        match self {
            Variant::Smo => "smo (paper)",
            Variant::SmoAdaptive => "smo-adaptive",
            Variant::SmoSmallGains => "smo, gains/100",
            Variant::StepByStep => "step-by-step (paper)",
            Variant::StepByStepFiltered => "step-by-step, filtered",
        }
    }

    /// The run's scenario and estimator.
    fn setup(self, grade: &SensorGrade, seed: u64, exact: bool) -> (Scenario, FeedbackKind) {
        let mut sc = Scenario::paper_smo();
        sc.simulation.guard = Guard::Contact;
        sc.simulation.sensor = grade.sensor(seed);
        if exact {
            sc.initial.estimate = sc.initial.true_state;
        }
        let name = match self {
            Variant::Smo | Variant::SmoSmallGains => "smo",
            Variant::SmoAdaptive => "smo-adaptive",
            Variant::StepByStep | Variant::StepByStepFiltered => "step-by-step",
        };
        if self == Variant::SmoSmallGains {
            let g = &mut sc.observer.smo;
            g.lambda_m2 /= 100.0;
            g.lambda_big_m2 /= 100.0;
            g.lambda_m4 /= 100.0;
            g.lambda_big_m4 /= 100.0;
        }
        if self == Variant::StepByStepFiltered {
            let q = grade.encoder_counts.map_or(0.0, |c| {
                std::f64::consts::TAU / (c as f64 * sc.model.gear_ratio)
            });
            let p = &mut sc.observer.step_by_step;
            p.filter_all_equivalents = true;
            // On ideal sensors N = 0 would give τ = 0: keep one sample period.
            p.filter_time_constant = (q / 2.0 / 100.0)
                .sqrt()
                .max(1.0 / sc.simulation.sample_rate);
        }
        let entry = FeedbackKind::parse(name)
            .and_then(|k| k.observer())
            .expect("a registered observer");
        (sc, FeedbackKind::Observer(entry))
    }
}

struct Stats {
    sum: f64,
    n: usize,
    rates: Vec<f64>,
}
impl SimHooks<StateVector, Vector2<f64>> for Stats {
    fn sample(&mut self, s: &Sample<StateVector, Vector2<f64>>) {
        if s.step >= STATS_FROM {
            let e = biped_core::robots::angle_diff(s.x[5], s.x_hat[5]);
            self.sum += e * e;
            self.n += 1;
        }
    }
    fn step(&mut self, r: &StepRecord<StateVector>) {
        self.rates.push(r.thetadot1_minus);
    }
}

fn walk(sc: &Scenario, kind: FeedbackKind) -> (usize, Stats) {
    let mut lp = sc.closed_loop(kind).expect("a valid scenario");
    let mut st = Stats {
        sum: 0.0,
        n: 0,
        rates: Vec::new(),
    };
    let s = lp.run(&sc.initial_true().to_vector(), STEPS, &mut st);
    (s.steps_completed, st)
}

fn main() {
    let variants = [
        Variant::Smo,
        Variant::SmoAdaptive,
        Variant::SmoSmallGains,
        Variant::StepByStep,
        Variant::StepByStepFiltered,
    ];
    let grades = &GRADES[..4];
    let mut jobs = Vec::new();
    for &v in &variants {
        for exact in [false, true] {
            for g in grades {
                jobs.push((v, exact, *g));
            }
        }
    }
    println!(
        "| variant | start | sensors | walks (of {SEEDS}) | median steps | RMS e_psi, steps {STATS_FROM}-{STEPS}, walkers (rad) | max offset of thetadot1- from the true-state cycle, steps 30-{STEPS} (rad/s) |"
    );
    println!("|---|---|---|---|---|---|---|");
    let rows: Vec<String> = jobs
        .par_iter()
        .map(|&(v, exact, g)| {
            let mut steps = Vec::new();
            let mut rms = Vec::new();
            let mut offset: f64 = 0.0;
            let mut walkers = 0;
            for seed in 0..SEEDS {
                let (sc, kind) = v.setup(&g, seed, exact);
                let (n, st) = walk(&sc, kind);
                steps.push(n);
                if n == STEPS {
                    walkers += 1;
                    rms.push((st.sum / st.n as f64).sqrt());
                    let (_, reference) = walk(&sc, FeedbackKind::TrueState);
                    if let Some(r) = reference.rates.last() {
                        for x in &st.rates[29..] {
                            offset = offset.max((x - r).abs());
                        }
                    }
                }
            }
            steps.sort_unstable();
            let median = (steps[3] + steps[4]) as f64 / 2.0;
            let rms_text = if rms.is_empty() {
                "-".to_string()
            } else {
                let mean = rms.iter().sum::<f64>() / rms.len() as f64;
                format!("{mean:.1e}")
            };
            let offset_text = if walkers > 0 {
                format!("{offset:.1e}")
            } else {
                "-".into()
            };
            format!(
                "| {} | {} | {} | {walkers} | {median} | {rms_text} | {offset_text} |",
                v.name(),
                if exact { "exact" } else { "paper" },
                g.name,
            )
        })
        .collect();
    rows.iter().for_each(|r| println!("{r}"));
}
