//! RABBIT's estimators (issue 16 item 4): each started with a wrong `ψ`, `ψ̇` converges before
//! the first impact on the true robot's measurements (through the project's `Sensor`: the
//! estimators receive `Measurement`s, never the state), the EKF's covariance stays symmetric
//! positive definite, the Jacobians match central differences, the general pieces agree with
//! the three-link robot's fast paths, and the observability determinant along the optimised
//! gait.
//!
//! The plant walks one step of the optimised gait from its orbit, driven by the torques that
//! hold the virtual constraints at its true state (`VirtualConstraints::hold`, the ideal
//! input-output linearisation, held over each sample as the loop holds a controller's torque):
//! no feedback controller of RABBIT is needed to produce true measurements.

use biped_core::control::ControllerParams;
use biped_core::control::rabbit::RabbitController;
use biped_core::observer::ekf::{EkfParams, MeasurementNoise};
use biped_core::observer::generic::{rk4_step, rk4_with_jacobian, swing_flow};
use biped_core::observer::lie::lie_map;
use biped_core::observer::registry::{EstimatorContext, EstimatorSettings};
use biped_core::observer::{EkfModel, StateObserver};
use biped_core::robots::rabbit::estimators::RabbitEkf;
use biped_core::robots::rabbit::hzd::{VirtualConstraints, ZeroDynamics};
use biped_core::robots::rabbit::observability::{
    self, PAIRS, RabbitMapEval, best_pair, minima_along_gait,
};
use biped_core::robots::rabbit::smo::{DEFAULT_PAIR, RabbitSmoParams};
use biped_core::robots::rabbit::{Rabbit, RabbitState};
use biped_core::robots::{Friction, Robot};
use biped_core::scenario::RabbitObserverSettings;
use biped_core::scenario::RabbitScenario;
use biped_core::simulate::{ClosedLoop, Feedback, NoHooks, Outcome, SimConfig};
use biped_core::simulate::{Sensor, SensorConfig, VelocitySource};
use nalgebra::{SVector, Vector4};

struct Gait {
    robot: Rabbit,
    vc: VirtualConstraints,
    zd: ZeroDynamics,
    zeta_plus: f64,
}

fn gait() -> Gait {
    let sc = RabbitScenario::rabbit();
    let robot = sc.robot_model().unwrap();
    let vc = sc.virtual_constraints().unwrap().unwrap();
    let zd = vc.zero_dynamics(sc.gait.as_ref().unwrap().nodes).unwrap();
    let orbit = zd.orbit().unwrap();
    Gait {
        robot,
        vc,
        zd,
        zeta_plus: orbit.slope * orbit.zeta_minus,
    }
}

/// One RK4 step of the plant (its own flow, no friction) over `h` in `n` substeps.
fn plant_step(
    robot: &Rabbit,
    x: &RabbitState,
    torque: &Vector4<f64>,
    h: f64,
    n: usize,
) -> RabbitState {
    let mut x = *x;
    let dt = h / n as f64;
    for _ in 0..n {
        let f = |x: &RabbitState| robot.flow(x, torque, Friction::NONE, &mut ());
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (dt / 2.0)));
        let k3 = f(&(x + k2 * (dt / 2.0)));
        let k4 = f(&(x + k3 * dt));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    x
}

/// The estimate's errors `(ψ̂ - ψ, ψ̂̇ - ψ̇)` along one step, one entry per sample.
struct StepRun {
    t: Vec<f64>,
    e_psi: Vec<f64>,
    e_dpsi: Vec<f64>,
    /// Whether the step ended with the swing foot striking the ground ahead.
    landed: bool,
}

impl StepRun {
    /// The largest `|e_ψ|`, `|e_ψ̇|` over the samples from time `from` on.
    fn worst_after(&self, from: f64) -> (f64, f64) {
        let mut w = (0.0f64, 0.0f64);
        for k in 0..self.t.len() {
            if self.t[k] >= from {
                w = (w.0.max(self.e_psi[k].abs()), w.1.max(self.e_dpsi[k].abs()));
            }
        }
        w
    }
    /// The first time after which `|e_ψ| < psi_tol` and `|e_ψ̇| < dpsi_tol` for good.
    fn converged_at(&self, psi_tol: f64, dpsi_tol: f64) -> Option<f64> {
        let last_bad = (0..self.t.len())
            .rev()
            .find(|&k| self.e_psi[k].abs() >= psi_tol || self.e_dpsi[k].abs() >= dpsi_tol);
        match last_bad {
            None => Some(0.0),
            Some(k) if k + 1 < self.t.len() => Some(self.t[k + 1]),
            Some(_) => None,
        }
    }
    fn duration(&self) -> f64 {
        *self.t.last().unwrap()
    }
}

/// Walks one step of the gait from its orbit's pre-impact state (the paper's convention: the
/// impact map first, for the plant and for the estimate `x_hat0_minus`), sampled at `rate` Hz
/// with the measurements of `sensor`; `on_sample` sees the observer after each update.
fn run_step<O: StateObserver<Rabbit> + ?Sized>(
    g: &Gait,
    obs: &mut O,
    sensor: SensorConfig,
    rate: f64,
    x_hat0_minus: &RabbitState,
    on_sample: &mut dyn FnMut(&O),
) -> StepRun {
    let h = 1.0 / rate;
    let mut x = g.robot.impact(&pre_impact_state(g)).unwrap().x_plus;
    let mut torque = g.vc.hold(&x).unwrap().1;
    obs.reset(x_hat0_minus);
    obs.impact(&torque, 0.0).unwrap();
    let mut sensor = Sensor::new(sensor, g.robot.gear_ratio());
    let mut run = StepRun {
        t: vec![0.0],
        e_psi: vec![],
        e_dpsi: vec![],
        landed: false,
    };
    let err = |x: &RabbitState, xh: &RabbitState| (xh[9] - x[9], xh[4] - x[4]);
    let e = err(&x, &obs.estimate());
    run.e_psi.push(e.0);
    run.e_dpsi.push(e.1);
    let mut t = 0.0;
    while t < 2.0 {
        let xn = plant_step(&g.robot, &x, &torque, h, 2);
        t += h;
        let q = SVector::<f64, 5>::from_fn(|i, _| xn[5 + i]);
        if g.vc.phase(&q) > 0.5 && g.robot.guard(&xn) >= 0.0 {
            run.landed = g.robot.is_foot_strike(&xn);
            break;
        }
        x = xn;
        let m = sensor.measure(t, &g.robot, &x, obs.uses_velocities());
        obs.update(&m, &torque, h)
            .unwrap_or_else(|f| panic!("{} at t = {t}: {}", obs.name(), f.cause));
        on_sample(obs);
        let e = err(&x, &obs.estimate());
        run.t.push(t);
        run.e_psi.push(e.0);
        run.e_dpsi.push(e.1);
        torque = g.vc.hold(&x).unwrap().1;
    }
    run
}

fn pre_impact_state(g: &Gait) -> RabbitState {
    let orbit = g.zd.orbit().unwrap();
    g.zd.pre_impact_state(&orbit)
}

fn with_error(x: &RabbitState, dpsi: f64, ddpsi: f64) -> RabbitState {
    let mut y = *x;
    y[9] += dpsi;
    y[4] += ddpsi;
    y
}

/// The paper's IV.2.1 errors on the unmeasured coordinates: 0.105 rad on `ψ`, 0.05 rad/s on
/// `ψ̇` (`scenarios/paper-smo.toml`), and larger ones.
const STARTS: [(f64, f64); 3] = [(0.105, 0.05), (-0.105, -0.05), (0.2, -0.5)];

fn context<'a>(
    robot: &'a Rabbit,
    settings: &'a RabbitObserverSettings,
    sensor: &'a SensorConfig,
    rate: f64,
) -> EstimatorContext<'a, Rabbit, RabbitObserverSettings> {
    EstimatorContext {
        model: robot,
        settings,
        sensor,
        sample_rate: rate,
        ground_tolerance: 1e-3,
    }
}

/// 4096-count motor encoders plus 1e-5 rad of noise, no tachometer (issue 13's goal-1 grade).
fn encoders() -> SensorConfig {
    SensorConfig {
        encoder_counts: Some(4096),
        noise_std: 1e-5,
        velocities: VelocitySource::Differentiated,
        seed: 7,
        ..Default::default()
    }
}

fn build(
    g: &Gait,
    name: &str,
    sensor: &SensorConfig,
    rate: f64,
    x_hat0: &RabbitState,
) -> Box<dyn StateObserver<Rabbit>> {
    let settings = RabbitObserverSettings::default();
    let e = RabbitObserverSettings::find(name).unwrap();
    (e.build)(&context(&g.robot, &settings, sensor, rate), x_hat0).unwrap()
}

#[test]
fn observer_1_converges_before_the_first_impact_from_the_papers_errors() {
    let g = gait();
    let x0 = pre_impact_state(&g);
    for rate in [1000.0, 10_000.0] {
        for &(dp, dd) in &STARTS[..2] {
            let xh0 = with_error(&x0, dp, dd);
            let mut obs = build(&g, "smo", &SensorConfig::default(), rate, &xh0);
            let run = run_step(
                &g,
                obs.as_mut(),
                SensorConfig::default(),
                rate,
                &xh0,
                &mut |_| {},
            );
            assert!(run.landed, "the plant's step ends with a foot strike");
            let t = run
                .converged_at(1e-3, 1e-2)
                .unwrap_or_else(|| panic!("{rate} Hz from ({dp}, {dd}): no convergence"));
            println!(
                "smo, ideal, {rate} Hz, from ({dp}, {dd}): converged at {t:.4} s of {:.4} s",
                run.duration()
            );
            // Measured: 0.29-0.36 s of a 0.633 s step.
            assert!(
                t < 0.8 * run.duration(),
                "{rate} Hz from ({dp}, {dd}): {t} s"
            );
            let (ep, ed) = run.worst_after(0.9 * run.duration());
            assert!(
                ep < 1e-8 && ed < 1e-6,
                "{rate} Hz from ({dp}, {dd}): {ep:e}, {ed:e}"
            );
        }
    }
}

#[test]
fn observer_1_is_local_a_large_initial_error_is_not_corrected_within_the_step() {
    // 0.2 rad on ψ and -0.5 rad/s on ψ̇ (twice and ten times the paper's): the twisting terms
    // do not bring the estimate back within the step (the observer's convergence is local,
    // docs/decisions.md); the EKF does (next test).
    let g = gait();
    let x0 = pre_impact_state(&g);
    let (dp, dd) = STARTS[2];
    let xh0 = with_error(&x0, dp, dd);
    let mut obs = build(&g, "smo", &SensorConfig::default(), 1000.0, &xh0);
    let run = run_step(
        &g,
        obs.as_mut(),
        SensorConfig::default(),
        1000.0,
        &xh0,
        &mut |_| {},
    );
    assert!(run.converged_at(1e-3, 1e-2).is_none());
    assert!(run.worst_after(0.9 * run.duration()).0 > 1e-2);
}

#[test]
fn the_ekfs_converge_before_the_first_impact_on_ideal_sensors_and_on_encoders() {
    let g = gait();
    let x0 = pre_impact_state(&g);
    for name in ["ekf", "ekf-geometry"] {
        for (label, sensor, tol) in [
            ("ideal", SensorConfig::default(), (1e-4, 1e-3)),
            ("4096 counts + 1e-5 rad", encoders(), (2e-3, 1e-2)),
        ] {
            for &(dp, dd) in &STARTS {
                let xh0 = with_error(&x0, dp, dd);
                let mut obs = build(&g, name, &sensor, 1000.0, &xh0);
                assert!(!obs.uses_velocities(), "{name} reads the angles only");
                let run = run_step(&g, obs.as_mut(), sensor, 1000.0, &xh0, &mut |_| {});
                assert!(run.landed);
                let t = run
                    .converged_at(1e-3, 1e-2)
                    .unwrap_or_else(|| panic!("{name} {label} from ({dp}, {dd}): no convergence"));
                let (ep, ed) = run.worst_after(0.5 * run.duration());
                println!(
                    "{name}, {label}, 1000 Hz, from ({dp}, {dd}): converged at {t:.4} s of {:.4} s; worst over the second half {ep:.1e} rad, {ed:.1e} rad/s",
                    run.duration()
                );
                // Measured: 0.011-0.024 s on ideal sensors, 0.095-0.263 s on encoders (the
                // step lasts 0.634 s).
                assert!(
                    t < 0.5 * run.duration(),
                    "{name} {label} ({dp}, {dd}): {t} s"
                );
                let (ep, ed) = run.worst_after(0.5 * run.duration());
                assert!(
                    ep < tol.0 && ed < tol.1,
                    "{name} {label} from ({dp}, {dd}): {ep:e} rad, {ed:e} rad/s"
                );
            }
        }
    }
}

#[test]
fn the_high_gain_observer_converges_before_the_first_impact_and_trades_noise_for_speed() {
    use biped_core::robots::rabbit::high_gain::{RabbitHighGain, RabbitHighGainParams};
    let g = gait();
    let x0 = pre_impact_state(&g);
    let h = 1e-3;
    // θ = 35 and 70 (the default) rad/s: faster convergence, more noise.
    let mut times = Vec::new();
    let mut noise = Vec::new();
    for theta in [35.0, 70.0] {
        let params = RabbitHighGainParams {
            theta,
            ..Default::default()
        };
        let mut slowest = 0.0f64;
        for (label, sensor) in [
            ("ideal", SensorConfig::default()),
            ("4096 counts + 1e-5 rad", encoders()),
        ] {
            let mut worst = (0.0f64, 0.0f64);
            for &(dp, dd) in &STARTS {
                let xh0 = with_error(&x0, dp, dd);
                let mut obs = RabbitHighGain::new(g.robot.clone(), params, xh0, h).unwrap();
                let run = run_step(&g, &mut obs, sensor, 1000.0, &xh0, &mut |_| {});
                assert!(run.landed);
                let t = run.converged_at(1e-3, 1e-2);
                let (ep, ed) = run.worst_after(0.5 * run.duration());
                println!(
                    "high-gain theta {theta}, {label}, 1000 Hz, from ({dp}, {dd}): converged at {t:?} s of {:.4} s; worst over the second half {ep:.1e} rad, {ed:.1e} rad/s",
                    run.duration()
                );
                if label == "ideal" {
                    // Converged before the impact at every θ; at the default within half
                    // the step (measured: 0.156-0.200 s of 0.634 s, residual 6e-7 rad).
                    let t = t.unwrap_or_else(|| panic!("theta {theta} from ({dp}, {dd})"));
                    if theta == 70.0 {
                        assert!(t < 0.5 * run.duration(), "theta {theta}: {t}");
                        assert!(ep < 1e-5 && ed < 1e-4, "theta {theta}: {ep:e} {ed:e}");
                    }
                    slowest = slowest.max(t);
                } else {
                    worst = (worst.0.max(ep), worst.1.max(ed));
                    if (dp, dd) == STARTS[0] {
                        // The noise's share: e_ψ̇ over the step's last fifth, from the paper's
                        // error (the transient is over by then).
                        noise.push(run.worst_after(0.8 * run.duration()).1);
                    }
                }
            }
            if label != "ideal" {
                // Measured at θ = 70: 2.9e-3 rad, 4.2e-2 rad/s.
                assert!(worst.0 < 2e-2 && worst.1 < 0.5, "theta {theta}: {worst:?}");
            }
        }
        times.push(slowest);
    }
    assert!(times[0] > times[1], "convergence times {times:?}");
    assert!(noise[0] < noise[1], "errors on encoders {noise:?}");
    // At θ = 140 the transient's peaking ends the estimate even on ideal sensors: from the
    // paper's error it has not converged at the impact (e_ψ 0.099 rad, e_ψ̇ 2.7 rad/s over the
    // step's second half), as the three-link robot's observer at θ = 300.
    let params = RabbitHighGainParams {
        theta: 140.0,
        ..Default::default()
    };
    let xh0 = with_error(&x0, 0.105, 0.05);
    let mut obs = RabbitHighGain::new(g.robot.clone(), params, xh0, h).unwrap();
    let run = run_step(
        &g,
        &mut obs,
        SensorConfig::default(),
        1000.0,
        &xh0,
        &mut |_| {},
    );
    assert!(run.converged_at(1e-3, 1e-2).is_none());
}

/// The covariance's asymmetry and its smallest eigenvalue.
fn spd(p: &nalgebra::SMatrix<f64, 10, 10>) -> (f64, f64) {
    let asym = (p - p.transpose()).amax();
    let min_eig = p.symmetric_eigenvalues().min();
    (asym, min_eig)
}

#[test]
fn the_ekf_covariance_stays_symmetric_positive_definite_through_steps_and_impacts() {
    let g = gait();
    let x0 = pre_impact_state(&g);
    let xh0 = with_error(&x0, 0.105, 0.05);
    let sensor = encoders();
    let noise = MeasurementNoise::from_sensor(&sensor, 50.0, 1e-3);
    let mut ekf = RabbitEkf::new(g.robot.clone(), EkfParams::default(), noise, xh0)
        .unwrap()
        .with_contact_geometry(1e-3, 1000.0);
    let mut worst = (0.0f64, f64::INFINITY);
    let mut samples = 0;
    for _ in 0..3 {
        let run = run_step(&g, &mut ekf, sensor, 1000.0, &xh0, &mut |o: &RabbitEkf| {
            let (a, e) = spd(o.covariance());
            worst = (worst.0.max(a), worst.1.min(e));
            assert!(o.covariance().cholesky().is_some());
            samples += 1;
        });
        assert!(run.landed);
        // The impact: the covariance through the impact map's Jacobian and the geometry.
        ekf.impact(&Vector4::zeros(), 0.0).unwrap();
        let (a, e) = spd(ekf.covariance());
        worst = (worst.0.max(a), worst.1.min(e));
        assert!(ekf.covariance().cholesky().is_some());
    }
    assert!(samples > 1800, "{samples}");
    assert_eq!(worst.0, 0.0, "symmetrised at every step");
    assert!(worst.1 > 0.0, "smallest eigenvalue {:e}", worst.1);
}

/// States along the gait and off it (both signs of every rate).
fn test_states(g: &Gait) -> Vec<RabbitState> {
    let mut v: Vec<RabbitState> = observability::gait_states(&g.zd, g.zeta_plus)
        .into_iter()
        .step_by(10)
        .map(|(_, x)| x)
        .collect();
    let base = pre_impact_state(g);
    for k in 0..4 {
        let t = k as f64 * 0.7;
        let mut x = base;
        for i in 0..10 {
            x[i] += 0.3 * (1.3 * t + i as f64).sin();
        }
        v.push(x);
    }
    v
}

fn central_difference(
    x: &RabbitState,
    f: impl Fn(&RabbitState) -> RabbitState,
    h: f64,
) -> nalgebra::SMatrix<f64, 10, 10> {
    let mut j = nalgebra::SMatrix::<f64, 10, 10>::zeros();
    for c in 0..10 {
        let mut xp = *x;
        let mut xm = *x;
        xp[c] += h;
        xm[c] -= h;
        j.set_column(c, &((f(&xp) - f(&xm)) / (2.0 * h)));
    }
    j
}

fn assert_close(
    a: &nalgebra::SMatrix<f64, 10, 10>,
    b: &nalgebra::SMatrix<f64, 10, 10>,
    rel: f64,
    what: &str,
) {
    for r in 0..10 {
        for c in 0..10 {
            let tol = rel * (1.0 + a[(r, c)].abs().max(b[(r, c)].abs()));
            assert!(
                (a[(r, c)] - b[(r, c)]).abs() < tol,
                "{what} ({r},{c}): {} vs {}",
                a[(r, c)],
                b[(r, c)]
            );
        }
    }
}

#[test]
fn the_ekfs_jacobians_match_central_differences() {
    let g = gait();
    let torque = Vector4::new(20.0, -15.0, 8.0, -5.0);
    for x in test_states(&g) {
        let h = 1e-3;
        let (xn, f) = rk4_with_jacobian::<_, 5, 4, 10>(&g.robot, &x, &torque, h).unwrap();
        let step = |x: &RabbitState| rk4_step::<_, f64, 5, 4, 10>(&g.robot, x, &torque, h).unwrap();
        assert!(
            (xn - step(&x)).amax() < 1e-14,
            "the dual step's value is the f64 step"
        );
        assert_close(&f, &central_difference(&x, step, 1e-6), 1e-7, "RK4 step");
        // The generic flow is the robot's (Gaussian elimination against Cholesky).
        let flow = swing_flow::<_, f64, 5, 4, 10>(&g.robot, &x, &torque).unwrap();
        let robot_flow = g.robot.flow(&x, &torque, Friction::NONE, &mut ());
        assert!((flow - robot_flow).amax() < 1e-10 * (1.0 + robot_flow.amax()));
        let (xp, jd) = g.robot.impact_with_jacobian(&x).unwrap();
        let imp = |x: &RabbitState| g.robot.impact(x).unwrap().x_plus;
        assert!((xp - imp(&x)).amax() < 1e-12);
        assert_close(&jd, &central_difference(&x, imp, 1e-6), 1e-6, "impact map");
        let ev = RabbitMapEval::new(&g.robot, DEFAULT_PAIR, &x, &torque).unwrap();
        let fl = |x: &RabbitState| g.robot.flow(x, &torque, Friction::NONE, &mut ());
        assert_close(
            &ev.jacobian,
            &central_difference(&x, fl, 1e-6),
            1e-6,
            "flow",
        );
    }
}

#[test]
fn the_general_flow_is_the_three_link_robots_own() {
    use biped_core::robots::three_link::{
        BipedModel, Gait as ThreeLinkGait, StateVector, ThreeLinkBiped,
    };
    let robot = ThreeLinkBiped::new(BipedModel::paper(), ThreeLinkGait::default());
    let torque = nalgebra::Vector2::new(12.0, -7.0);
    for x in [
        [-1.2, 0.9, 0.3, -2.9, -2.5, -0.45],
        [-1.4, 1.3, 0.1, -2.7, -2.4, -0.45],
    ] {
        let x = StateVector::from_column_slice(&x);
        let a = swing_flow::<_, f64, 3, 2, 6>(&robot, &x, &torque).unwrap();
        let b = robot.flow(&x, &torque, Friction::NONE, &mut Default::default());
        assert!((a - b).amax() < 1e-11 * (1.0 + b.amax()), "{a} vs {b}");
    }
}

#[test]
fn the_observability_determinant_is_the_general_lie_maps_and_ignores_the_torque() {
    let g = gait();
    for x in test_states(&g) {
        let (q, qd) = observability::split(&x);
        for pair in PAIRS {
            let [a, b] = pair;
            // Φ_ab = [q̇_0..3, q̈_a, q_0..3, q̈_b]: rows (joint, order) of the general map.
            let rows = [
                (0, 1),
                (1, 1),
                (2, 1),
                (3, 1),
                (a, 2),
                (0, 0),
                (1, 0),
                (2, 0),
                (3, 0),
                (b, 2),
            ];
            let (_, j) = lie_map::<_, 5, 4>(&g.robot, &q, &qd, &rows).unwrap();
            let lu = j.determinant();
            let zero = RabbitMapEval::new(&g.robot, pair, &x, &Vector4::zeros())
                .unwrap()
                .det();
            let forced =
                RabbitMapEval::new(&g.robot, pair, &x, &Vector4::new(30.0, -20.0, 10.0, 5.0))
                    .unwrap()
                    .det();
            assert!(
                (lu - zero).abs() < 1e-9 * (1.0 + lu.abs()),
                "{pair:?}: {lu} vs {zero}"
            );
            assert!(
                (forced - zero).abs() < 1e-9 * (1.0 + zero.abs()),
                "{pair:?}: {forced} vs {zero}"
            );
        }
    }
}

#[test]
fn the_solve_inverts_the_map() {
    let g = gait();
    let torque = Vector4::new(20.0, -15.0, 8.0, -5.0);
    let x = pre_impact_state(&g);
    let ev = RabbitMapEval::new(&g.robot, DEFAULT_PAIR, &x, &torque).unwrap();
    let dm = [0.1, -0.2, 0.3, 0.05, -0.01, 0.02, 0.03, -0.04];
    let dz = [0.7, -0.3];
    let dx = ev.solve(&dm, dz).unwrap();
    // dΦ dx: the measured rows return themselves, the acceleration rows dz.
    let jdx = ev.jacobian * dx;
    let [a, b] = DEFAULT_PAIR;
    assert!((jdx[a] - dz[0]).abs() < 1e-12 && (jdx[b] - dz[1]).abs() < 1e-12);
    for (k, c) in [0, 1, 2, 3, 5, 6, 7, 8].into_iter().enumerate() {
        assert_eq!(dx[c], dm[k]);
    }
}

#[test]
fn along_the_optimised_gait_only_the_stance_hip_with_a_knee_stays_observable() {
    // The determinant of each pair's map along the stored gait's step (61 phase nodes):
    // docs/results.md lists the numbers.
    let g = gait();
    let m = minima_along_gait(&g.robot, &g.zd, g.zeta_plus);
    assert_eq!(m.len(), 6);
    for d in &m {
        let hip_and_knee = d.pair[0] == 0 && d.pair[1] >= 2;
        assert_eq!(d.changes_sign, !hip_and_knee, "{d:?}");
    }
    let best = best_pair(&g.robot, &g.zd, g.zeta_plus).unwrap();
    assert_eq!(
        best.pair, DEFAULT_PAIR,
        "observer 1's default pair is the best one"
    );
    // (δ1, κ1): 4.43 at s = 0.70; (δ1, δ2), the three-link robot's pair, crosses zero near
    // s = 0.52.
    assert!(best.min_abs > 4.0 && best.min_abs < 5.0, "{best:?}");
    assert!((best.at_phase - 0.7).abs() < 0.02, "{best:?}");
    let hips = m.iter().find(|d| d.pair == [0, 1]).unwrap();
    assert!(
        hips.min_abs < 0.2 && (hips.at_phase - 0.52).abs() < 0.05,
        "{hips:?}"
    );
    // The default D_min never scales the correction on the gait.
    assert!(best.min_abs > RabbitSmoParams::default().d_min);
}

#[test]
fn the_registry_builds_every_estimator_and_names_the_three_link_ones_it_generalises() {
    let g = gait();
    let x0 = pre_impact_state(&g);
    let names = RabbitObserverSettings::names();
    assert_eq!(names, ["smo", "high-gain", "ekf", "ekf-geometry"]);
    let three_link: Vec<&str> = biped_core::scenario::OBSERVERS
        .iter()
        .map(|e| e.name)
        .collect();
    for n in &names {
        assert!(
            three_link.contains(n),
            "{n} generalises a three-link estimator"
        );
        let obs = build(&g, n, &SensorConfig::default(), 1000.0, &x0);
        assert_eq!(obs.name(), *n);
        assert_eq!(obs.initial_estimate(), x0);
    }
    let supported: Vec<&str> = three_link
        .iter()
        .copied()
        .filter(|n| RabbitObserverSettings::find(n).is_some())
        .collect();
    assert_eq!(supported, ["smo", "high-gain", "ekf", "ekf-geometry"]);
    assert!(
        RabbitObserverSettings::find("smo-adaptive").is_none()
            && RabbitObserverSettings::find("step-by-step").is_none()
    );
}

#[test]
fn bad_settings_name_the_field() {
    let mut s = RabbitObserverSettings::default();
    s.smo.pair = [1, 1];
    let e = s.validate().unwrap_err();
    assert_eq!(e.field, "smo.pair");
    assert!(e.to_string().contains("two different joints"), "{e}");
    let mut s = RabbitObserverSettings::default();
    s.smo.lambda_big_m = 10.0;
    let e = s.validate().unwrap_err();
    assert_eq!(e.field, "smo.lambda_M");
    assert!(e.to_string().contains("eq. 22"), "{e}");
    let mut s = RabbitObserverSettings::default();
    s.ekf.initial_angle_std = 0.0;
    assert_eq!(s.validate().unwrap_err().field, "ekf.initial_angle_std");
    let mut s = RabbitObserverSettings::default();
    s.high_gain.theta = -1.0;
    assert_eq!(s.validate().unwrap_err().field, "high_gain.theta");
    let hg = biped_core::robots::rabbit::high_gain::RabbitHighGainParams {
        theta: 3000.0,
        ..Default::default()
    };
    let e = hg.validate_at(1e-3).unwrap_err();
    assert!(e.to_string().contains("theta h = 3.000 must be < 2"), "{e}");
    // Unknown keys are refused; omitted ones take the defaults.
    let parsed: RabbitObserverSettings = toml_like("smo", "lambda_m = 4.0");
    assert_eq!(parsed.smo.lambda_m, 4.0);
    assert_eq!(parsed.ekf, EkfParams::default());
}

/// A settings table with one key set, through serde_json (the crate has no TOML parser; the
/// scenario's TOML goes through the same derive).
fn toml_like(table: &str, kv: &str) -> RabbitObserverSettings {
    let (k, v) = kv.split_once(" = ").unwrap();
    let json = format!("{{\"{table}\": {{\"{k}\": {v}}}}}");
    let bad = format!("{{\"{table}\": {{\"no_such_key\": 1}}}}");
    assert!(serde_json::from_str::<RabbitObserverSettings>(&bad).is_err());
    serde_json::from_str(&json).unwrap()
}

/// RABBIT's closed loop: the plant, RABBIT's feedback controller (`control::rabbit`) fed by the estimate of
/// `name` (or the true state), at 1 kHz.
fn closed_loop(
    g: &Gait,
    name: Option<&str>,
    sensor: SensorConfig,
    xh0: &RabbitState,
) -> ClosedLoop<Rabbit> {
    let rate = 1000.0;
    let feedback = match name {
        None => Feedback::TrueState,
        Some(n) => Feedback::Observer(build(g, n, &sensor, rate, xh0)),
    };
    let controller = RabbitController::new(
        g.robot.model().clone(),
        g.vc.clone(),
        ControllerParams::default(),
    )
    .unwrap();
    ClosedLoop {
        robot: g.robot.clone(),
        controller: Box::new(controller),
        feedback,
        config: SimConfig {
            sample_rate: rate,
            sensor,
            ..Default::default()
        },
    }
}

#[test]
fn the_estimate_based_loop_walks_60_steps_on_rabbit() {
    let g = gait();
    let x0 = pre_impact_state(&g);
    let xh0 = with_error(&x0, 0.105, 0.05);
    let reference =
        closed_loop(&g, None, SensorConfig::default(), &x0).run_from(&x0, &x0, 60, &mut NoHooks);
    assert_eq!(reference.steps_completed, 60);
    let rate_ref = g.robot.stance_leg_rate(&reference.final_state);
    for (name, sensor) in [
        ("smo", SensorConfig::default()),
        ("ekf", SensorConfig::default()),
        ("ekf", encoders()),
        ("ekf-geometry", encoders()),
        ("high-gain", SensorConfig::default()),
        ("high-gain", encoders()),
    ] {
        let r = closed_loop(&g, Some(name), sensor, &xh0).run_from(&x0, &xh0, 60, &mut NoHooks);
        assert_eq!(
            r.outcome,
            Outcome::Walking,
            "{name}: {}",
            r.outcome.describe()
        );
        assert_eq!(r.steps_completed, 60, "{name}: {}", r.outcome.describe());
        let e_psi = r.final_estimate[9] - r.final_state[9];
        let offset = g.robot.stance_leg_rate(&r.final_state) - rate_ref;
        println!(
            "{name}, {:?} counts: {} steps, final e_psi {e_psi:.1e} rad, stance-leg rate {offset:.1e} rad/s off the true-state loop",
            sensor.encoder_counts, r.steps_completed
        );
        // Measured: |e_ψ| 1e-12 (ideal), 5e-5 (encoders); θ̇ offsets 1e-9 and 7e-4 rad/s.
        assert!(e_psi.abs() < 1e-3, "{name}: e_psi {e_psi:e}");
        assert!(
            offset.abs() < 1e-2,
            "{name}: stance-leg rate {offset:e} rad/s off the true-state cycle"
        );
    }
}

#[test]
fn observer_1_does_not_walk_on_encoders() {
    // As on the three-link robot (docs/results.md, "Hardening the paper's observers"): with
    // velocities differentiated from 4096-count encoders, observer 1's estimate leaves the
    // gait within the first steps.
    let g = gait();
    let x0 = pre_impact_state(&g);
    let xh0 = with_error(&x0, 0.105, 0.05);
    let r = closed_loop(&g, Some("smo"), encoders(), &xh0).run_from(&x0, &xh0, 60, &mut NoHooks);
    assert!(r.steps_completed < 5, "{}", r.outcome.describe());
}

#[test]
fn the_double_support_psi_is_the_true_psi_at_every_impact_to_the_encoder_resolution() {
    use biped_core::robots::rabbit::geometry::{double_support_psi, psi_gradient};
    use biped_core::simulate::Recorder;
    let g = gait();
    let x0 = pre_impact_state(&g);
    let mut rec = Recorder::new(usize::MAX);
    let r = closed_loop(&g, None, SensorConfig::default(), &x0).run_from(&x0, &x0, 10, &mut rec);
    assert_eq!(r.steps_completed, 10);
    let counts = 4096;
    let mut sensor = Sensor::new(
        SensorConfig {
            encoder_counts: Some(counts),
            ..Default::default()
        },
        g.robot.gear_ratio(),
    );
    let resolution = std::f64::consts::TAU / (counts as f64 * g.robot.gear_ratio());
    assert_eq!(rec.steps.len(), 10);
    for s in &rec.steps {
        let x = s.x_minus;
        // Exact joints: the true ψ to rounding (the foot is on the ground at the impact).
        let exact = double_support_psi(g.robot.model(), &g.robot.joint_angles(&x)).unwrap();
        assert!(
            (exact - x[9]).abs() < 1e-9,
            "step {}: {exact} vs {}",
            s.index,
            x[9]
        );
        // From the encoders: within |∂ψ/∂y|₁ times half a count.
        let m = sensor.measure(s.t_impact, &g.robot, &x, false);
        let y = m.q_rel();
        let psi = double_support_psi(g.robot.model(), &y).unwrap();
        let bound = psi_gradient(g.robot.model(), &y).abs().sum() * resolution / 2.0;
        assert!(
            (psi - x[9]).abs() <= bound * 1.01 + 1e-9,
            "step {}: {:e} > {bound:e}",
            s.index,
            (psi - x[9]).abs()
        );
    }
    // The gradient against central differences.
    let y = g.robot.joint_angles(&x0);
    let gr = psi_gradient(g.robot.model(), &y);
    for i in 0..4 {
        let h = 1e-6;
        let (mut yp, mut ym) = (y, y);
        yp[i] += h;
        ym[i] -= h;
        let fd = (double_support_psi(g.robot.model(), &yp).unwrap()
            - double_support_psi(g.robot.model(), &ym).unwrap())
            / (2.0 * h);
        assert!((fd - gr[i]).abs() < 1e-7, "{i}: {fd} vs {}", gr[i]);
    }
}
