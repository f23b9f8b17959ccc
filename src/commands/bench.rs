//! `biped bench`: how fast the closed loop runs on this machine.
//!
//! For true-state feedback and each observer: the whole loop walked `--steps` steps (wall time,
//! simulated time, real-time factor, samples, cost per sample), then a micro-measurement of the
//! per-sample cost of the controller and the observer alone, single thread: one step of the
//! same loop is recorded (true states and torques at every sample), and its measurements are
//! replayed through a fresh observer exactly as the loop feeds them, with `controller.torque`
//! on each new estimate. The numbers of the development machine are in
//! `crates/biped-core/benches/README.md`.

use crate::cli::BenchArgs;
use crate::config;
use anyhow::{Context, Result};
use biped_core::control::DecouplingController;
use biped_core::observer::Measurement;
use biped_core::robots::three_link::trig::TrigCache;
use biped_core::robots::three_link::{State, StateVector};
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Recorder, Sample, Sensor, SimHooks, StepRecord};
use nalgebra::Vector2;
use serde::Serialize;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Counts the samples and keeps the step records (no per-sample allocation).
#[derive(Default)]
struct Counter {
    samples: usize,
    /// Time of the last sample: the simulated time of a run that ends inside a step.
    last_t: f64,
    steps: Vec<StepRecord<StateVector>>,
}

impl SimHooks<StateVector, Vector2<f64>> for Counter {
    fn sample(&mut self, s: &Sample<StateVector, Vector2<f64>>) {
        self.samples += 1;
        self.last_t = s.t;
    }
    fn step(&mut self, r: &StepRecord<StateVector>) {
        self.steps.push(r.clone());
    }
}

/// Per-sample costs of the controller and the observer on a replayed step (µs, median over the
/// passes).
#[derive(Serialize)]
struct Micro {
    /// Samples in the replayed step (updates per pass).
    samples_per_pass: usize,
    /// Passes over the step.
    passes: usize,
    /// `controller.torque` alone.
    controller_us: f64,
    /// `observer.update` alone (`null` for true-state feedback).
    observer_us: Option<f64>,
    /// `observer.update` then `controller.torque` on the new estimate, as the loop runs them.
    controller_observer_us: f64,
    /// Largest difference between the replayed observer's estimate and the loop's at the
    /// same sample (max norm): the replay times the computation the loop did only if this is
    /// at rounding level (`null` for true-state feedback).
    replay_deviation: Option<f64>,
}

/// One feedback path.
#[derive(Serialize)]
struct Case {
    feedback: &'static str,
    scenario: String,
    outcome: &'static str,
    steps_completed: usize,
    /// Wall time of the whole run (s).
    wall_s: f64,
    /// Simulated time walked (s).
    simulated_s: f64,
    /// Simulated / wall.
    real_time_factor: f64,
    /// Controller/observer samples taken.
    samples: usize,
    /// Wall time per sample of the whole loop: plant integration, impacts, sensor, observer,
    /// controller (µs).
    loop_us_per_sample: f64,
    micro: Option<Micro>,
}

#[derive(Serialize)]
struct Report {
    steps: usize,
    sample_rate_hz: f64,
    cases: Vec<Case>,
}

/// The scenario each path runs on by default: the one its registry entry names (observer 2 on
/// its own: from paper-smo's initial error it falls before the first impact), paper-smo for
/// true-state feedback.
fn default_scenario(kind: FeedbackKind) -> Scenario {
    match kind {
        FeedbackKind::Observer(e) => {
            Scenario::builtin(e.scenario).unwrap_or_else(Scenario::paper_smo)
        }
        FeedbackKind::TrueState => Scenario::paper_smo(),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Repeats `pass` (which returns its own timed duration) at least 3 times and until 0.3 s have
/// been timed (at most 50 times); returns the median duration and the number of passes.
fn repeat(mut pass: impl FnMut() -> Result<Duration>) -> Result<(f64, usize)> {
    let mut times = Vec::new();
    let mut total = Duration::ZERO;
    while times.len() < 3 || (total < Duration::from_millis(300) && times.len() < 50) {
        let d = pass()?;
        total += d;
        times.push(d.as_secs_f64());
    }
    let n = times.len();
    Ok((median(times), n))
}

/// The micro-measurement on the step that follows the pre-impact states `x_minus`, `x_hat_minus`.
fn micro(
    sc: &Scenario,
    kind: FeedbackKind,
    last: &StepRecord<StateVector>,
    ctl: &DecouplingController,
) -> Result<Option<Micro>> {
    let mut s = sc.clone();
    s.initial.true_state = State::from_vector(&last.x_minus).to_paper();
    s.initial.estimate = State::from_vector(&last.x_hat_minus).to_paper();
    let mut lp = s.closed_loop(kind)?;
    let mut rec = Recorder::new(1);
    lp.run(&last.x_minus, 1, &mut rec);
    if rec.steps.is_empty() || rec.samples.len() < 2 {
        return Ok(None);
    }
    let x: Vec<StateVector> = rec.samples.iter().map(|p| p.x).collect();
    let x_hat: Vec<StateVector> = rec.samples.iter().map(|p| p.x_hat).collect();
    let torque: Vec<Vector2<f64>> = rec.samples.iter().map(|p| p.torque).collect();
    let n = x.len() - 1;
    let per_sample = |d: f64| d / n as f64 * 1e6;
    let (ctl_s, passes) = repeat(|| {
        // One sin_cos cache across the samples, as the loop keeps it.
        let mut trig = TrigCache::new();
        let t0 = Instant::now();
        for xh in &x_hat[1..] {
            black_box(ctl.torque_cached(black_box(xh), &mut trig).ok());
        }
        Ok(t0.elapsed())
    })?;
    if kind == FeedbackKind::TrueState {
        return Ok(Some(Micro {
            samples_per_pass: n,
            passes,
            controller_us: per_sample(ctl_s),
            observer_us: None,
            controller_observer_us: per_sample(ctl_s),
            replay_deviation: None,
        }));
    }
    let h = 1.0 / s.simulation.sample_rate;
    let probe = s.observer(kind)?.context("an observer")?;
    let mut sensor = Sensor::new(s.simulation.sensor, s.model.gear_ratio);
    let robot = s.robot()?;
    let meas: Vec<Measurement> = (1..x.len())
        .map(|k| sensor.measure(rec.samples[k].t, &robot, &x[k], probe.uses_velocities()))
        .collect();
    // A fresh observer holding the pre-impact estimate, through the impact map as in the loop.
    let fresh = || -> Result<_> {
        let mut o = s.observer(kind)?.context("an observer")?;
        o.impact(&Vector2::zeros(), 0.0)
            .map_err(|e| anyhow::anyhow!("observer impact: {}", e.cause))?;
        Ok(o)
    };
    // The replay must reproduce the loop's estimates, or it times another computation (an
    // observer that diverged from a wrong start costs differently per sample).
    let mut o = fresh()?;
    let mut replay_deviation = 0.0f64;
    for k in 0..n {
        let _ = o.update(&meas[k], &torque[k], h);
        replay_deviation = replay_deviation.max((o.estimate() - x_hat[k + 1]).amax());
    }
    let (obs_s, _) = repeat(|| {
        let mut o = fresh()?;
        let t0 = Instant::now();
        for k in 0..n {
            black_box(o.update(&meas[k], &torque[k], h).is_ok());
        }
        Ok(t0.elapsed())
    })?;
    let (both_s, _) = repeat(|| {
        let mut o = fresh()?;
        let mut trig = TrigCache::new();
        let t0 = Instant::now();
        for k in 0..n {
            black_box(o.update(&meas[k], &torque[k], h).is_ok());
            black_box(ctl.torque_cached(&o.estimate(), &mut trig).ok());
        }
        Ok(t0.elapsed())
    })?;
    Ok(Some(Micro {
        samples_per_pass: n,
        passes,
        controller_us: per_sample(ctl_s),
        observer_us: Some(per_sample(obs_s)),
        controller_observer_us: per_sample(both_s),
        replay_deviation: Some(replay_deviation),
    }))
}

fn case(sc: &Scenario, kind: FeedbackKind, steps: usize) -> Result<Case> {
    let mut lp = sc
        .closed_loop(kind)
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name)))?;
    let ctl = DecouplingController::for_robot(&lp.robot, sc.controller)?;
    let x0 = sc.initial_true().to_vector();
    let mut hooks = Counter::default();
    let t0 = Instant::now();
    let summary = lp.run(&x0, steps, &mut hooks);
    let wall = t0.elapsed().as_secs_f64();
    let simulated = hooks
        .steps
        .last()
        .map_or(0.0, |r| r.t_impact)
        .max(hooks.last_t);
    let micro = match hooks.steps.last() {
        Some(last) => micro(sc, kind, last, &ctl)?,
        None => None,
    };
    Ok(Case {
        feedback: config::feedback_name(kind),
        scenario: sc.name.clone(),
        outcome: summary.outcome.name(),
        steps_completed: summary.steps_completed,
        wall_s: wall,
        simulated_s: simulated,
        real_time_factor: simulated / wall,
        samples: hooks.samples,
        loop_us_per_sample: wall / hooks.samples.max(1) as f64 * 1e6,
        micro,
    })
}

pub fn run(a: &BenchArgs) -> Result<()> {
    if a.steps == 0 || a.steps > 10_000 {
        return Err(crate::bad_input(format!(
            "--steps {}: must be in 1..=10000",
            a.steps
        )));
    }
    let given = a.scenario.scenario.is_some() || a.scenario.config.is_some();
    let given_sc = if given {
        Some(config::load_three_link(&a.scenario, "bench")?)
    } else {
        None
    };
    let mut cases = Vec::new();
    // True-state feedback, then every registered observer.
    let kinds = std::iter::once(FeedbackKind::TrueState).chain(
        biped_core::scenario::OBSERVERS
            .iter()
            .map(|e| FeedbackKind::Observer(e)),
    );
    for kind in kinds {
        let sc = given_sc.clone().unwrap_or_else(|| default_scenario(kind));
        cases.push(case(&sc, kind, a.steps)?);
    }
    let report = Report {
        steps: a.steps,
        sample_rate_hz: given_sc
            .as_ref()
            .map_or(Scenario::paper_smo().simulation.sample_rate, |s| {
                s.simulation.sample_rate
            }),
        cases,
    };
    if a.json {
        crate::outln!("{}", serde_json::to_string(&report)?)?;
        return Ok(());
    }
    crate::outln!(
        "closed loop, {} steps, {} Hz sampling, one thread",
        report.steps,
        report.sample_rate_hz
    )?;
    let mut rows = vec![
        [
            "feedback",
            "scenario",
            "outcome",
            "wall s",
            "sim s",
            "x real",
            "samples",
            "us/sample",
            "|",
            "ctl us",
            "obs us",
            "c+o us",
            "replay dev",
        ]
        .map(String::from),
    ];
    for c in &report.cases {
        let (ctl, obs, both, dev) = match &c.micro {
            Some(m) => (
                format!("{:.3}", m.controller_us),
                m.observer_us.map_or("-".into(), |v| format!("{v:.3}")),
                format!("{:.3}", m.controller_observer_us),
                m.replay_deviation
                    .map_or("-".into(), |v| format!("{v:.1e}")),
            ),
            None => ("-".into(), "-".into(), "-".into(), "-".into()),
        };
        rows.push([
            c.feedback.to_string(),
            c.scenario.clone(),
            c.outcome.to_string(),
            format!("{:.4}", c.wall_s),
            format!("{:.4}", c.simulated_s),
            format!("{:.1}", c.real_time_factor),
            c.samples.to_string(),
            format!("{:.3}", c.loop_us_per_sample),
            "|".into(),
            ctl,
            obs,
            both,
            dev,
        ]);
    }
    // Columns as wide as their widest cell, so long scenario or outcome names
    // (`integration-failed`) do not shift the numbers; text left, numbers right.
    let widths: Vec<usize> = (0..rows[0].len())
        .map(|j| rows.iter().map(|r| r[j].chars().count()).max().unwrap_or(0))
        .collect();
    for r in &rows {
        let cells: Vec<String> = r
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(j, (c, &w))| {
                if j < 3 {
                    format!("{c:<w$}")
                } else {
                    format!("{c:>w$}")
                }
            })
            .collect();
        crate::outln!("{}", cells.join(" "))?;
    }
    crate::outln!(
        "x real = simulated / wall time; us/sample = whole loop (plant integration included); \
         ctl/obs/c+o = controller.torque, observer.update, both, per sample on a replayed step; \
         replay dev = largest difference between the replayed and the loop's estimates"
    )?;
    Ok(())
}
