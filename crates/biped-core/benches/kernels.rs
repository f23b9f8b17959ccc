//! Per-call costs of the kernels the closed loop runs every sample or every step: the swing
//! dynamics, the controller, one update of each observer, the observability maps and the
//! impact map. All on states of a settled walk (see `common`). Numbers in `README.md`.
// `criterion_group!` defines an undocumented `pub fn` (a lint attribute on the macro call is
// ignored); a benchmark has no API to document.
#![allow(missing_docs)]

mod common;

use biped_core::control::{DecouplingController, generalised};
use biped_core::observer::ekf::{EkfObserver, MeasurementNoise};
use biped_core::observer::high_gain::HighGainObserver;
use biped_core::observer::observability::{self, ObservabilityMap};
use biped_core::observer::{Discretization, StateObserver, StepByStepObserver, TwistingObserver};
use biped_core::robots::three_link::trig::TrigCache;
use biped_core::robots::three_link::{BipedModel, State};
use biped_core::scenario::{FeedbackKind, Scenario};
use common::{
    RecordedStep, Replay, max_abs_diff, record_step, scenario_for, settled, with_discretization,
};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

/// A settled scenario and its first step, every sample recorded.
fn recorded(sc: Scenario, kind: FeedbackKind) -> (Scenario, RecordedStep) {
    let s = settled(&sc, kind);
    let step = record_step(&s, kind);
    (s, step)
}

fn controller(sc: &Scenario) -> DecouplingController {
    DecouplingController::new(sc.biped().unwrap(), sc.controller, sc.gait).unwrap()
}

fn model_benches(c: &mut Criterion) {
    let (sc, step) = recorded(
        scenario_for(FeedbackKind::TrueState),
        FeedbackKind::TrueState,
    );
    let model = BipedModel::paper();
    // A mid-step state and torque of the settled gait.
    let mid = step.x.len() / 2;
    let x = step.x[mid];
    let tau = generalised(&step.torque[mid]);
    c.bench_function("model/flow", |b| {
        b.iter(|| model.flow(black_box(&x), black_box(&tau)))
    });
    c.bench_function("model/drift_jacobian", |b| {
        b.iter(|| model.drift_jacobian(black_box(&x)))
    });
    let x_minus = State::from_paper(sc.initial.true_state).to_vector();
    c.bench_function("model/impact", |b| {
        b.iter(|| model.impact(black_box(&x_minus)))
    });
    let mut g = c.benchmark_group("observability/evaluate");
    for map in ObservabilityMap::ALL {
        g.bench_function(map.name(), |b| {
            b.iter(|| observability::evaluate(&model, black_box(map), black_box(&x)))
        });
    }
    // The nested-dual reference the fast Φ42 is tested against.
    g.bench_function("phi42_nested_duals", |b| {
        b.iter(|| {
            observability::evaluate_reference(
                &model,
                black_box(ObservabilityMap::Phi42),
                black_box(&x),
            )
        })
    });
    g.finish();
}

fn controller_benches(c: &mut Criterion) {
    let (sc, step) = recorded(scenario_for(FeedbackKind::SMO), FeedbackKind::SMO);
    let ctl = controller(&sc);
    let xs = &step.x_hat;
    let mut g = c.benchmark_group("controller");
    // Cycle over the step's estimates so branches and saturation see the real mix.
    let mut i = 0;
    g.bench_function("torque", |b| {
        b.iter(|| {
            i = (i + 1) % xs.len();
            ctl.torque(black_box(&xs[i]))
        })
    });
    // As the loop calls it: consecutive estimates, one cache kept across them.
    let mut trig = TrigCache::new();
    g.bench_function("torque_cached", |b| {
        b.iter(|| {
            i = (i + 1) % xs.len();
            ctl.torque_cached(black_box(&xs[i]), &mut trig)
        })
    });
    g.bench_function("lie_derivatives", |b| {
        b.iter(|| {
            i = (i + 1) % xs.len();
            ctl.lie_derivatives(black_box(&xs[i]))
        })
    });
    g.bench_function("lie_derivatives_ad", |b| {
        b.iter(|| {
            i = (i + 1) % xs.len();
            ctl.lie_derivatives_ad(black_box(&xs[i]))
        })
    });
    g.finish();
}

fn observer_benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("observer/update");
    // Observer 1, Prop. 3, both discretizations; each replays a step of its own closed loop, so
    // the replayed estimate must end where the loop's did.
    for (name, d) in [
        ("smo_implicit", Discretization::Implicit),
        ("smo_explicit", Discretization::Explicit),
    ] {
        let base = with_discretization(scenario_for(FeedbackKind::SMO), d);
        let (sc, step) = recorded(base, FeedbackKind::SMO);
        let x0 = State::from_paper(sc.initial.estimate).to_vector();
        let obs = TwistingObserver::new(sc.biped().unwrap(), sc.observer.smo, x0).unwrap();
        let mut r = Replay::new(obs, &sc, &step);
        let end = r.run_once();
        assert!(
            max_abs_diff(&end, step.x_hat.last().unwrap()) < 1e-9,
            "{name} replay"
        );
        g.bench_function(name, |b| b.iter(|| r.update()));
        assert_eq!(r.faults, 0, "{name}");
    }
    // Observer 2 replayed on a step of its own loop, held in {3,3} (D_SW tiny: never switches)
    // or in {4,2} (D_SW huge: switches at the first sample).
    let (sc, step) = recorded(
        scenario_for(FeedbackKind::STEP_BY_STEP),
        FeedbackKind::STEP_BY_STEP,
    );
    for (name, d_sw) in [("step_by_step_33", 1e-300), ("step_by_step_42", 1e300)] {
        let mut p = sc.observer.step_by_step;
        p.d_sw = d_sw;
        let x0 = State::from_paper(sc.initial.estimate).to_vector();
        let obs = StepByStepObserver::new(sc.biped().unwrap(), p, x0).unwrap();
        let mut r = Replay::new(obs, &sc, &step);
        let end = r.run_once();
        let switched = r.obs.is_switched();
        assert_eq!(switched, d_sw > 1.0, "{name}: mode");
        eprintln!(
            "{name}: replayed step of {} samples, |x_hat - x| at the end = {:.1e}",
            r.len(),
            max_abs_diff(&end, step.x.last().unwrap())
        );
        g.bench_function(name, |b| b.iter(|| r.update()));
        assert_eq!(r.faults, 0, "{name}");
        assert_eq!(r.obs.is_switched(), d_sw > 1.0, "{name}: mode");
    }
    // The extended Kalman filter on a step of its own loop (angles only, ideal sensors).
    let mut r = ekf_replay();
    g.bench_function("ekf", |b| b.iter(|| r.update()));
    assert_eq!(r.faults, 0, "ekf");
    // The EKF with the impact geometry (its pseudo-measurement acts at impacts only; the
    // samples are the EKF's, on a step of its own loop).
    let mut r = ekf_geometry_replay();
    g.bench_function("ekf_geometry", |b| b.iter(|| r.update()));
    assert_eq!(r.faults, 0, "ekf_geometry");
    // The high-gain observer on Φ33, on a step of its own loop.
    let mut r = high_gain_replay();
    g.bench_function("high_gain", |b| b.iter(|| r.update()));
    assert_eq!(r.faults, 0, "high_gain");
    g.finish();
}

/// A replay of a settled step of the loop of the registry's observer `entry`, with the
/// observer `build` makes from the step's scenario and initial estimate, checked to reproduce
/// the loop's estimate.
fn replay_of<O: StateObserver + Clone>(
    entry: &'static biped_core::robots::three_link::estimators::ThreeLinkEstimator,
    build: impl Fn(&Scenario, biped_core::robots::three_link::StateVector) -> O,
) -> Replay<O> {
    let kind = FeedbackKind::Observer(entry);
    let (sc, step) = recorded(scenario_for(kind), kind);
    let x0 = State::from_paper(sc.initial.estimate).to_vector();
    let mut r = Replay::new(build(&sc, x0), &sc, &step);
    let end = r.run_once();
    assert!(
        max_abs_diff(&end, step.x_hat.last().unwrap()) < 1e-9,
        "{} replay",
        entry.name
    );
    r
}

fn ekf_geometry_replay() -> Replay<EkfObserver> {
    replay_of(
        &biped_core::robots::three_link::estimators::EKF_GEOMETRY,
        |sc, x0| {
            let noise = MeasurementNoise::from_sensor(
                &sc.simulation.sensor,
                sc.model.gear_ratio,
                1.0 / sc.simulation.sample_rate,
            );
            EkfObserver::new(sc.robot().unwrap(), sc.observer.ekf, noise, x0)
                .unwrap()
                .with_contact_geometry(sc.simulation.ground_tolerance, sc.simulation.sample_rate)
        },
    )
}

fn high_gain_replay() -> Replay<HighGainObserver> {
    replay_of(
        &biped_core::robots::three_link::estimators::HIGH_GAIN,
        |sc, x0| HighGainObserver::new(sc.biped().unwrap(), sc.observer.high_gain, x0).unwrap(),
    )
}

/// The EKF replaying a settled step of its own closed loop, checked to reproduce it.
fn ekf_replay() -> Replay<EkfObserver> {
    let kind = FeedbackKind::Observer(&biped_core::robots::three_link::estimators::EKF);
    let (sc, step) = recorded(scenario_for(kind), kind);
    let x0 = State::from_paper(sc.initial.estimate).to_vector();
    let noise = MeasurementNoise::from_sensor(
        &sc.simulation.sensor,
        sc.model.gear_ratio,
        1.0 / sc.simulation.sample_rate,
    );
    let obs = EkfObserver::new(sc.robot().unwrap(), sc.observer.ekf, noise, x0).unwrap();
    let mut r = Replay::new(obs, &sc, &step);
    let end = r.run_once();
    assert!(
        max_abs_diff(&end, step.x_hat.last().unwrap()) < 1e-9,
        "ekf replay"
    );
    r
}

/// Controller plus observer on one sample, as the loop runs them.
fn per_sample_benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("per_sample");
    let (sc, step) = recorded(scenario_for(FeedbackKind::SMO), FeedbackKind::SMO);
    let ctl = controller(&sc);
    let x0 = State::from_paper(sc.initial.estimate).to_vector();
    let obs = TwistingObserver::new(sc.biped().unwrap(), sc.observer.smo, x0).unwrap();
    let mut r = Replay::new(obs, &sc, &step);
    // The loop keeps one sin_cos cache for the controller across samples; so does the bench.
    let mut trig = TrigCache::new();
    g.bench_function("controller+smo", |b| {
        b.iter(|| {
            r.update();
            ctl.torque_cached(&r.obs.estimate(), &mut trig)
        })
    });
    let (sc, step) = recorded(
        scenario_for(FeedbackKind::STEP_BY_STEP),
        FeedbackKind::STEP_BY_STEP,
    );
    let ctl = controller(&sc);
    let x0 = State::from_paper(sc.initial.estimate).to_vector();
    let obs = StepByStepObserver::new(sc.biped().unwrap(), sc.observer.step_by_step, x0).unwrap();
    let mut r = Replay::new(obs, &sc, &step);
    let mut trig = TrigCache::new();
    g.bench_function("controller+step_by_step", |b| {
        b.iter(|| {
            r.update();
            ctl.torque_cached(&r.obs.estimate(), &mut trig)
        })
    });
    let mut r = ekf_replay();
    let mut trig = TrigCache::new();
    g.bench_function("controller+ekf", |b| {
        b.iter(|| {
            r.update();
            ctl.torque_cached(&r.obs.estimate(), &mut trig)
        })
    });
    let mut r = ekf_geometry_replay();
    let mut trig = TrigCache::new();
    g.bench_function("controller+ekf_geometry", |b| {
        b.iter(|| {
            r.update();
            ctl.torque_cached(&r.obs.estimate(), &mut trig)
        })
    });
    let mut r = high_gain_replay();
    let mut trig = TrigCache::new();
    g.bench_function("controller+high_gain", |b| {
        b.iter(|| {
            r.update();
            ctl.torque_cached(&r.obs.estimate(), &mut trig)
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    model_benches,
    controller_benches,
    observer_benches,
    per_sample_benches
);
criterion_main!(benches);
