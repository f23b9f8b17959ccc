//! The extended Kalman filter (issue 13, item 4b) beyond the shared harness: its covariance
//! stays symmetric positive definite along a long walk, it converges on ideal sensors from the
//! paper's initial error, and it walks on 4096-count motor encoders with the covariances of the
//! sensor model. Numbers quoted in `docs/decisions.md` (section 20) come from these tests
//! (`cargo test --release --test ekf -- --nocapture`).

use biped_core::observer::ekf::{EkfObserver, Matrix6, MeasurementNoise};
use biped_core::observer::{Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use biped_core::robots::angle_diff;
use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{Feedback, Outcome, Sample, SimHooks, StepRecord};
use nalgebra::Vector2;
use std::sync::{Arc, Mutex};

/// What the covariance check found along a run.
#[derive(Debug, Default)]
struct CovarianceLog {
    /// Covariances checked (every sample and every impact).
    checked: usize,
    /// Largest `|P - Pᵀ|`.
    max_asymmetry: f64,
    /// Smallest eigenvalue seen.
    min_eigenvalue: f64,
    /// The first check that failed, if any.
    failure: Option<String>,
}

impl CovarianceLog {
    fn check(&mut self, p: &Matrix6, at: &str) {
        self.checked += 1;
        let asym = (p - p.transpose()).amax();
        self.max_asymmetry = self.max_asymmetry.max(asym);
        let eig = p.symmetric_eigenvalues().min();
        if self.checked == 1 || eig < self.min_eigenvalue {
            self.min_eigenvalue = eig;
        }
        if self.failure.is_none() && (asym != 0.0 || p.cholesky().is_none() || eig <= 0.0) {
            self.failure = Some(format!(
                "{at}: asymmetry {asym:e}, smallest eigenvalue {eig:e}"
            ));
        }
    }
}

/// The filter, with its covariance checked after every update and impact (the loop sees it
/// as any observer).
struct Checked {
    ekf: EkfObserver,
    log: Arc<Mutex<CovarianceLog>>,
    /// Check one update in `every` (impacts always).
    every: usize,
    updates: usize,
}

impl StateObserver for Checked {
    fn name(&self) -> &'static str {
        self.ekf.name()
    }
    fn uses_velocities(&self) -> bool {
        self.ekf.uses_velocities()
    }
    fn estimate(&self) -> StateVector {
        self.ekf.estimate()
    }
    fn initial_estimate(&self) -> StateVector {
        self.ekf.initial_estimate()
    }
    fn update(
        &mut self,
        m: &Measurement,
        torque: &Vector2<f64>,
        dt: f64,
    ) -> Result<(), ObserverFault> {
        let r = self.ekf.update(m, torque, dt);
        self.updates += 1;
        if self.updates.is_multiple_of(self.every) {
            let at = format!("update at t = {}", m.t());
            self.log.lock().unwrap().check(self.ekf.covariance(), &at);
        }
        r
    }
    fn impact(&mut self, torque: &Vector2<f64>, dt: f64) -> Result<StateVector, ObserverFault> {
        let r = self.ekf.impact(torque, dt);
        self.log
            .lock()
            .unwrap()
            .check(self.ekf.covariance(), "impact");
        r
    }
    fn diagnostics(&self) -> ObserverDiagnostics {
        self.ekf.diagnostics()
    }
    fn reset(&mut self, x: &StateVector) {
        self.ekf.reset(x)
    }
}

/// Step records and the RMS estimation errors over the samples of steps `from..=to`.
#[derive(Default)]
struct Errors {
    from: usize,
    to: usize,
    n: usize,
    sum_psi2: f64,
    sum_dpsi2: f64,
    steps: Vec<StepRecord<StateVector>>,
}

impl SimHooks<StateVector, Vector2<f64>> for Errors {
    fn wants_samples(&self) -> bool {
        true
    }
    fn sample(&mut self, s: &Sample<StateVector, Vector2<f64>>) {
        if (self.from..=self.to).contains(&s.step) {
            self.n += 1;
            self.sum_psi2 += angle_diff(s.x[5], s.x_hat[5]).powi(2);
            self.sum_dpsi2 += (s.x[2] - s.x_hat[2]).powi(2);
        }
    }
    fn step(&mut self, r: &StepRecord<StateVector>) {
        self.steps.push(r.clone());
    }
}

impl Errors {
    fn rms(&self) -> (f64, f64) {
        let n = self.n.max(1) as f64;
        ((self.sum_psi2 / n).sqrt(), (self.sum_dpsi2 / n).sqrt())
    }
}

fn ekf_for(sc: &Scenario) -> EkfObserver {
    EkfObserver::new(
        sc.robot().unwrap(),
        sc.observer.ekf,
        MeasurementNoise::from_sensor(
            &sc.simulation.sensor,
            sc.model.gear_ratio,
            1.0 / sc.simulation.sample_rate,
        ),
        sc.initial_estimate().to_vector(),
    )
    .unwrap()
}

/// Walks `steps` steps of `sc` with the checked filter; returns the outcome, the steps walked,
/// the errors and the covariance log.
fn walk_checked(
    sc: &Scenario,
    steps: usize,
    every: usize,
) -> (Outcome, usize, Errors, CovarianceLog) {
    let log = Arc::new(Mutex::new(CovarianceLog::default()));
    let mut lp = sc.closed_loop(FeedbackKind::TrueState).unwrap();
    lp.feedback = Feedback::Observer(Box::new(Checked {
        ekf: ekf_for(sc),
        log: log.clone(),
        every,
        updates: 0,
    }));
    let mut errors = Errors {
        from: 10,
        to: steps,
        ..Default::default()
    };
    let s = lp.run(&sc.initial_true().to_vector(), steps, &mut errors);
    let log = std::mem::take(&mut *log.lock().unwrap());
    (s.outcome, s.steps_completed, errors, log)
}

fn assert_spd(log: &CovarianceLog, steps: usize) {
    eprintln!(
        "{steps} steps: {} covariances checked, max |P - Pᵀ| = {:e}, smallest eigenvalue {:e}",
        log.checked, log.max_asymmetry, log.min_eigenvalue
    );
    assert!(log.failure.is_none(), "{}", log.failure.as_deref().unwrap());
    assert!(log.checked > steps, "{}", log.checked);
}

#[test]
fn the_covariance_stays_symmetric_positive_definite_along_the_walk() {
    // 100 steps, every covariance checked (about 0.4 M); the 1000-step run is the ignored test
    // below.
    let sc = Scenario::paper_smo();
    let (outcome, walked, _, log) = walk_checked(&sc, 100, 1);
    assert_eq!((outcome, walked), (Outcome::Walking, 100));
    assert_spd(&log, 100);
}

#[test]
fn the_covariance_stays_symmetric_positive_definite_over_1000_steps_sampled() {
    // Issue 13: over 1000 steps. The covariance after every impact and after one update in
    // 200 is checked (about 20 k of the 4 M), which keeps this within seconds; the ignored
    // test below checks every one.
    for counts in [None, Some(4096)] {
        let mut sc = Scenario::paper_smo();
        sc.simulation.sensor.encoder_counts = counts;
        let (outcome, walked, _, log) = walk_checked(&sc, 1000, 200);
        assert_eq!((outcome, walked), (Outcome::Walking, 1000), "{counts:?}");
        assert_spd(&log, 1000);
    }
}

#[test]
#[ignore = "1000 steps, about a minute in release; run with --ignored"]
fn the_covariance_stays_symmetric_positive_definite_over_1000_steps() {
    for counts in [None, Some(4096)] {
        let mut sc = Scenario::paper_smo();
        sc.simulation.sensor.encoder_counts = counts;
        let (outcome, walked, _, log) = walk_checked(&sc, 1000, 1);
        assert_eq!((outcome, walked), (Outcome::Walking, 1000), "{counts:?}");
        assert_spd(&log, 1000);
    }
}

#[test]
fn on_ideal_sensors_it_converges_from_the_papers_initial_error_and_walks() {
    // Section IV.2.1's initial error: 0.105 rad on ψ, 0.05 rad/s on ψ̇ (before the impact).
    let sc = Scenario::paper_smo();
    let (outcome, walked, errors, _) = walk_checked(&sc, 20, 1000);
    assert_eq!((outcome, walked), (Outcome::Walking, 20));
    let first = &errors.steps[0];
    eprintln!(
        "ideal sensors: first impact e_psi = {:e} rad, e_dpsi = {:e} rad/s, T_O = {:?} s",
        first.psi_error_at_impact.unwrap(),
        first.dpsi_error_at_impact.unwrap(),
        first.observer_converged_at
    );
    assert!(first.psi_error_at_impact.unwrap().abs() < 1e-5);
    assert!(first.dpsi_error_at_impact.unwrap().abs() < 1e-3);
    let worst = errors.steps[1..]
        .iter()
        .map(|r| r.psi_error_at_impact.unwrap().abs())
        .fold(0.0, f64::max);
    let last = errors.steps.last().unwrap();
    eprintln!(
        "steps 2-20: largest |e_psi| at an impact {worst:e} rad; step 20: {:e} rad",
        last.psi_error_at_impact.unwrap()
    );
    assert!(worst < 1e-5, "{worst}");
    assert!(last.psi_error_at_impact.unwrap().abs() < 1e-9);
}

#[test]
fn on_4096_count_encoders_with_angles_only_it_walks_60_steps() {
    // Motor-side encoders of 4096 counts per revolution behind the 50:1 gear: 3.1e-5 rad at the
    // joint, R = q²/12 from the sensor model; no velocity measurement.
    let mut sc = Scenario::paper_smo();
    sc.simulation.sensor.encoder_counts = Some(4096);
    let ekf = ekf_for(&sc);
    assert!(!ekf.uses_velocities());
    let (outcome, walked, errors, log) = walk_checked(&sc, 60, 1);
    let (rms_psi, rms_dpsi) = errors.rms();
    let at_impacts: Vec<f64> = errors.steps[9..]
        .iter()
        .map(|r| r.psi_error_at_impact.unwrap().abs())
        .collect();
    eprintln!(
        "4096 counts: {outcome:?} after {walked} steps; steps 10-60: RMS e_psi = {rms_psi:e} rad, \
         RMS e_dpsi = {rms_dpsi:e} rad/s, largest |e_psi| at an impact {:e} rad",
        at_impacts.iter().copied().fold(0.0, f64::max)
    );
    eprintln!(
        "step 10: e_psi = {:e}, step 60: e_psi = {:e}, {} samples",
        errors.steps[9].psi_error_at_impact.unwrap(),
        errors.steps[59].psi_error_at_impact.unwrap(),
        errors.n
    );
    assert_eq!((outcome, walked), (Outcome::Walking, 60));
    assert_spd(&log, 60);
    assert!(rms_psi < 1e-3, "{rms_psi}");
}

/// Largest entry of `a - b` relative to the largest entry of `b`.
fn relative_difference(a: &[f64], b: &[f64]) -> f64 {
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()));
    diff / b.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Issue 22 item 2: the three-link biped's closed-form fast path behind the one EKF
/// (`robots/three_link/ekf.rs`) computes what the general default (`observer::ekf::general`,
/// `observer::generic::rk4_with_jacobian`) computes on the same robot, to 1e-12 relative to the
/// largest entry: the RK4 prediction and
/// its Jacobian, the process noise, the impact map and its Jacobian, the contact
/// pseudo-measurement's gradient, and the encoder update (one joint update against two
/// sequential ones), at states on the gait and off it, with and without velocities measured.
#[test]
fn the_three_link_fast_path_equals_the_general_ekf_model() {
    use biped_core::observer::ekf::{EkfModel, EkfParams, general};
    use biped_core::observer::generic::rk4_with_jacobian;
    use biped_core::simulate::{Sensor, SensorConfig};
    const TOL: f64 = 1e-12;
    let robot = Scenario::paper_smo().robot().unwrap();
    let noise = MeasurementNoise::from_sensor(&SensorConfig::default(), 50.0, 1e-3);
    let mut sensor = Sensor::new(SensorConfig::default(), 50.0);
    let (h, sigma_tau) = (1e-3, 0.3);
    let mut worst = [0.0f64; 8];
    let mut note = |k: usize, a: &[f64], b: &[f64], what: &str, x: &StateVector| {
        let d = relative_difference(a, b);
        worst[k] = worst[k].max(d);
        assert!(d <= TOL, "{what} at {x:?}: relative difference {d:e}");
    };
    for (x, torque) in [
        ([-1.5, 1.5, 0.0, -2.8798, -2.3562, -0.5236], [0.0, 0.0]),
        ([-1.2, 0.9, 0.3, -2.9, -2.5, -0.45], [12.0, -7.0]),
        ([-1.4, 1.3, 0.1, -2.7, -2.4, -0.45], [-30.0, 25.0]),
        ([0.5, -2.0, -0.8, -3.3, -2.2, -0.6], [5.0, 40.0]),
        ([2.0, -1.0, 1.5, -2.6, -2.9, 0.2], [-60.0, -10.0]),
    ] {
        let x = StateVector::from_column_slice(&x);
        let torque = Vector2::new(torque[0], torque[1]);
        let mut cache = Default::default();
        let (xf, ff) = robot
            .step_with_jacobian(&mut cache, &x, &torque, h)
            .unwrap();
        let (xg, fg) = rk4_with_jacobian::<_, 3, 2, 6>(&robot, &x, &torque, h).unwrap();
        note(0, xf.as_slice(), xg.as_slice(), "RK4 step", &x);
        note(1, ff.as_slice(), fg.as_slice(), "RK4 step's Jacobian", &x);
        let qf = robot.process_noise(&mut cache, &x, sigma_tau, h).unwrap();
        let qg = general::process_noise(&robot, &x, sigma_tau, h).unwrap();
        note(2, qf.as_slice(), qg.as_slice(), "process noise", &x);
        let (pf, jf) = robot.impact_with_jacobian(&x).unwrap();
        let (pg, jg) = general::impact_with_jacobian(&robot, &x).unwrap();
        note(3, pf.as_slice(), pg.as_slice(), "impact map", &x);
        note(4, jf.as_slice(), jg.as_slice(), "impact map's Jacobian", &x);
        let (zf, gf) = robot.swing_foot_height_gradient(&x).unwrap();
        let (zg, gg) = general::swing_foot_height_gradient(&robot, &x).unwrap();
        note(5, &[zf], &[zg], "swing foot height", &x);
        note(
            5,
            gf.as_slice(),
            gg.as_slice(),
            "swing foot height's gradient",
            &x,
        );
        // The encoder update from a full covariance (one prediction of P0), with the
        // measurement of a state off the estimate.
        let p0: Matrix6 = EkfParams::default().initial_covariance();
        let p = ff * p0 * ff.transpose() + qf;
        let mut x_true = x;
        x_true[3] += 2e-3;
        x_true[4] -= 1e-3;
        x_true[0] += 0.05;
        x_true[1] -= 0.03;
        for velocities in [false, true] {
            let m = sensor.measure(0.0, &robot, &x_true, velocities);
            let (mut xa, mut pa) = (x, p);
            robot.encoder_update(&mut xa, &mut pa, &m, &noise).unwrap();
            let (mut xb, mut pb) = (x, p);
            general::encoder_update::<3, 2, 6>(&mut xb, &mut pb, &m, &noise).unwrap();
            note(
                6,
                xa.as_slice(),
                xb.as_slice(),
                "encoder update's estimate",
                &x,
            );
            note(
                7,
                pa.as_slice(),
                pb.as_slice(),
                "encoder update's covariance",
                &x,
            );
        }
    }
    eprintln!(
        "fast path against the general default, largest relative differences: step {:e}, F {:e}, \
         Q {:e}, impact {:e}, J_impact {:e}, foot height {:e}, update x {:e}, P {:e}",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5], worst[6], worst[7]
    );
}
