//! No heap allocation inside the sample loop (ARCHITECTURE.md, principle 10).
//!
//! A counting global allocator (this test binary only) counts the allocations made on the
//! current thread while a flag is set. A closed-loop run allocates a constant number of times
//! (outcome strings and the like, built once); if it allocated per sample or per step, a 6-step
//! run would allocate more than a 2-step run. The controller and each observer are also called
//! directly, many times, and must allocate nothing.
// The workspace denies unsafe code; a global allocator is an `unsafe impl`. Each method only
// counts and forwards its arguments, unchanged, to the system allocator.
#![allow(unsafe_code)]

use biped_core::control::DecouplingController;
use biped_core::observer::StateObserver;
use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{NoHooks, Outcome, Recorder, Sensor};
use nalgebra::Vector2;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // `const` initialisation: reading the flag never allocates nor registers a destructor.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if COUNTING.with(|c| c.get()) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Serialises the counted sections: the tests run on parallel threads and share the counter.
static MEASURING: Mutex<()> = Mutex::new(());

/// Allocations made on this thread by `f`. Only a thread whose flag is set counts, and only one
/// thread at a time has it set, so the difference is `f`'s.
fn allocations<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let _one_at_a_time = MEASURING.lock().unwrap_or_else(|e| e.into_inner());
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (ALLOCATIONS.load(Ordering::Relaxed) - before, r)
}

/// The scenario each feedback path is checked on: a registered observer's own (its registry
/// entry names it), paper-smo for true-state feedback.
fn scenario_for(kind: FeedbackKind) -> Scenario {
    kind.observer().map_or_else(Scenario::paper_smo, |e| {
        Scenario::builtin(e.scenario).unwrap()
    })
}

/// True-state feedback and every registered observer.
fn kinds() -> Vec<FeedbackKind> {
    std::iter::once(FeedbackKind::TrueState)
        .chain(
            biped_core::scenario::OBSERVERS
                .iter()
                .map(|&e| FeedbackKind::Observer(e)),
        )
        .collect()
}

#[test]
fn the_counter_counts() {
    let (n, v) = allocations(|| vec![1.0f64; 16]);
    assert_eq!((n, v.len()), (1, 16));
    let (n, _) = allocations(|| std::hint::black_box(1.0f64).sin());
    assert_eq!(n, 0);
}

#[test]
fn closed_loop_allocations_do_not_grow_with_the_number_of_steps() {
    for kind in kinds() {
        let sc = scenario_for(kind);
        let x0 = sc.initial_true().to_vector();
        // Warm-up: anything lazily initialised on a first run (none expected) happens here.
        let mut lp = sc.closed_loop(kind).unwrap();
        assert_eq!(lp.run(&x0, 1, &mut NoHooks).outcome, Outcome::Walking);
        // A fresh loop for each run: `run` does not reset the observer (a second run on the same
        // `ClosedLoop` starts from the estimate the first one ended with). Building the loop is
        // not counted; the two runs differ only by the 4 extra steps (about 16 000 samples).
        let (mut a, mut b) = (sc.closed_loop(kind).unwrap(), sc.closed_loop(kind).unwrap());
        let (short, s2) = allocations(|| a.run(&x0, 2, &mut NoHooks));
        let (long, s6) = allocations(|| b.run(&x0, 6, &mut NoHooks));
        assert_eq!(s2.outcome, Outcome::Walking, "{kind:?}");
        assert_eq!(s6.outcome, Outcome::Walking, "{kind:?}");
        assert_eq!(
            short, long,
            "{kind:?}: a 2-step run allocates {short} times, a 6-step run {long} times"
        );
        eprintln!("{kind:?}: {short} allocations in a 2-step run, {long} in a 6-step run");
        // And the constant itself is small.
        assert!(short <= 4, "{kind:?}: {short} allocations in a 2-step run");
    }
}

/// The true states and torques of one step of `kind`'s own loop, every sample.
fn recorded_step(sc: &Scenario, kind: FeedbackKind) -> Vec<(f64, StateVector, Vector2<f64>)> {
    let mut lp = sc.closed_loop(kind).unwrap();
    let mut rec = Recorder::new(1);
    lp.run(&sc.initial_true().to_vector(), 1, &mut rec);
    rec.samples.iter().map(|s| (s.t, s.x, s.torque)).collect()
}

#[test]
fn controller_and_observer_updates_allocate_nothing() {
    for kind in kinds().into_iter().skip(1) {
        let sc = scenario_for(kind);
        let model = sc.biped().unwrap();
        let ctl = DecouplingController::new(model, sc.controller, sc.gait).unwrap();
        // Built by the registry's constructor, outside the counted section.
        let mut obs: Box<dyn StateObserver> = sc.observer(kind).unwrap().unwrap();
        let robot = sc.robot().unwrap();
        let samples = recorded_step(&sc, kind);
        let h = 1.0 / sc.simulation.sample_rate;
        let mut sensor = Sensor::new(sc.simulation.sensor, sc.model.gear_ratio);
        let meas: Vec<_> = samples
            .iter()
            .map(|(t, x, _)| sensor.measure(*t, &robot, x, obs.uses_velocities()))
            .collect();
        obs.impact(&Vector2::zeros(), 0.0).unwrap();
        // The diagnostics are read at every sample, as the loop reads them.
        let (n, (ok, switches)) = allocations(|| {
            let (mut ok, mut switches) = (true, 0);
            for k in 1..samples.len() {
                ok &= obs.update(&meas[k], &samples[k - 1].2, h).is_ok();
                ok &= ctl.torque(&obs.estimate()).is_ok();
                switches += obs.diagnostics().switched as usize;
            }
            (ok, switches)
        });
        assert!(ok, "{kind:?}: an update or a torque failed");
        assert_eq!(
            n,
            0,
            "{kind:?}: {n} allocations in {} samples of update + torque",
            samples.len() - 1
        );
        let high_gain =
            FeedbackKind::Observer(&biped_core::robots::three_link::estimators::HIGH_GAIN);
        // The recorded step crosses the singularity of Φ33, so the observers that switch to
        // {4,2} there exercised it too, once; the others have no indices to switch.
        let switching = kind == FeedbackKind::STEP_BY_STEP || kind == high_gain;
        assert_eq!(
            switches, switching as usize,
            "{kind:?} reported {switches} switches of its indices during the step"
        );
        let (n, _) = allocations(|| obs.impact(&Vector2::zeros(), 1e-4).unwrap());
        assert_eq!(n, 0, "{kind:?}: the observer's impact allocates {n} times");
    }
}

#[test]
fn rabbits_estimators_allocate_nothing_per_sample() {
    // The estimators only: RABBIT's controller (`control::rabbit`) is checked by
    // `rabbits_controller_allocates_nothing_per_sample`.
    use biped_core::observer::registry::EstimatorContext;
    use biped_core::scenario::{
        RABBIT_OBSERVERS, RabbitFeedback, RabbitObserverSettings, RabbitScenario,
    };
    use nalgebra::Vector4;
    let sc = RabbitScenario::rabbit();
    let robot = sc.robot_model().unwrap();
    let x0 = sc.initial_state().unwrap().unwrap();
    // One recorded step of the true-state loop at the scenario's sample rate.
    let mut lp = sc.closed_loop(RabbitFeedback::TrueState).unwrap();
    let mut rec = Recorder::new(1);
    lp.run(&x0, 1, &mut rec);
    let samples: Vec<_> = rec.samples.iter().map(|s| (s.t, s.x, s.torque)).collect();
    assert!(samples.len() > 100);
    let h = 1.0 / sc.simulation.sample_rate;
    let settings = RabbitObserverSettings::default();
    for e in RABBIT_OBSERVERS {
        let cx = EstimatorContext {
            model: &robot,
            settings: &settings,
            sensor: &sc.simulation.sensor,
            sample_rate: sc.simulation.sample_rate,
            ground_tolerance: sc.simulation.ground_tolerance,
        };
        let mut obs = (e.build)(&cx, &x0).unwrap();
        let mut sensor = Sensor::new(sc.simulation.sensor, robot.model().params().gear_ratio);
        let meas: Vec<_> = samples
            .iter()
            .map(|(t, x, _)| sensor.measure(*t, &robot, x, obs.uses_velocities()))
            .collect();
        obs.impact(&Vector4::zeros(), 0.0).unwrap();
        let (n, ok) = allocations(|| {
            let mut ok = true;
            for k in 1..samples.len() {
                ok &= obs.update(&meas[k], &samples[k - 1].2, h).is_ok();
            }
            ok
        });
        assert!(ok, "{}: an update failed", e.name);
        assert_eq!(
            n,
            0,
            "{}: {n} allocations in {} samples",
            e.name,
            samples.len() - 1
        );
        let (n, _) = allocations(|| obs.impact(&Vector4::zeros(), 1e-4).unwrap());
        assert_eq!(
            n, 0,
            "{}: the estimator's impact allocates {n} times",
            e.name
        );
    }
}

#[test]
fn rabbits_controller_allocates_nothing_per_sample() {
    // The virtual constraints' Bézier evaluation kept its de Casteljau array on the heap (two
    // allocations a sample) until it moved to the stack.
    use biped_core::control::Controller;
    use biped_core::scenario::RabbitScenario;
    let sc = RabbitScenario::rabbit();
    let x0 = sc.initial_state().unwrap().unwrap();
    let mut lp = sc
        .closed_loop(biped_core::scenario::RabbitFeedback::TrueState)
        .unwrap();
    let mut rec = Recorder::new(1);
    lp.run(&x0, 1, &mut rec);
    let states: Vec<_> = rec.samples.iter().map(|s| s.x).collect();
    assert!(states.len() > 100);
    let mut ctl = sc.controller().unwrap();
    let (n, ok) = allocations(|| states.iter().all(|x| ctl.torque(x).is_ok()));
    assert!(ok, "the feedback failed on the recorded step");
    assert_eq!(n, 0, "{n} allocations in {} samples", states.len());
}
