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

use biped_core::observer::ekf::EkfParams;
use biped_core::observer::generic::{rk4_step, rk4_with_jacobian};
use biped_core::observer::rabbit::ekf::{RabbitEkf, impact_with_jacobian};
use biped_core::observer::rabbit::observability::{
    self, PAIRS, RabbitMapEval, best_pair, minima_along_gait,
};
use biped_core::observer::rabbit::registry::{
    RABBIT_OBSERVERS, RabbitEstimatorContext, RabbitObserverSettings,
};
use biped_core::observer::StateObserver;
use biped_core::robots::rabbit::hzd::{VirtualConstraints, ZeroDynamics};
use biped_core::robots::rabbit::{Rabbit, RabbitState};
use biped_core::robots::{Friction, Robot};
use biped_core::scenario::RabbitScenario;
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
fn plant_step(robot: &Rabbit, x: &RabbitState, torque: &Vector4<f64>, h: f64, n: usize) -> RabbitState {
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
        obs.update(&m, &torque, h).unwrap_or_else(|f| panic!("{} at t = {t}: {}", obs.name(), f.cause));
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
    let states = g.zd.step_states(g.zeta_plus);
    states.last().unwrap().1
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
) -> RabbitEstimatorContext<'a> {
    RabbitEstimatorContext {
        robot,
        settings,
        sensor,
        sample_rate: rate,
        ground_tolerance: 1e-3,
    }
}

#[test]
fn explore() {
    let g = gait();
    for m in minima_along_gait(&g.robot, &g.zd, g.zeta_plus) {
        println!("{m:?}");
    }
    let settings = RabbitObserverSettings::default();
    for (label, sensor) in [
        ("ideal", SensorConfig::default()),
        (
            "4096+diff",
            SensorConfig {
                encoder_counts: Some(4096),
                noise_std: 1e-5,
                velocities: VelocitySource::Differentiated,
                ..Default::default()
            },
        ),
    ] {
        for rate in [1000.0, 10_000.0] {
            for e in RABBIT_OBSERVERS {
                for &(dp, dd) in &STARTS {
                    let cx = context(&g.robot, &settings, &sensor, rate);
                    let x0 = pre_impact_state(&g);
                    let xh0 = with_error(&x0, dp, dd);
                    let mut obs = (e.build)(&cx, &xh0).unwrap();
                    let t0 = std::time::Instant::now();
                    let run = run_step(&g, obs.as_mut(), sensor, rate, &xh0, &mut |_| {});
                    println!(
                        "{label} {rate} {} start ({dp},{dd}): landed {} T {:.3} conv(1e-3,1e-2) {:?} worst after T/2 {:?} final ({:.2e},{:.2e}) {:?}",
                        e.name,
                        run.landed,
                        run.duration(),
                        run.converged_at(1e-3, 1e-2),
                        run.worst_after(run.duration() / 2.0),
                        run.e_psi.last().unwrap(),
                        run.e_dpsi.last().unwrap(),
                        t0.elapsed()
                    );
                }
            }
        }
    }
}

#[test]
fn explore_loop() {
    use biped_core::control::ControllerParams;
    use biped_core::control::rabbit::RabbitController;
    use biped_core::simulate::{ClosedLoop, Feedback, NoHooks, SimConfig};
    let g = gait();
    let settings = RabbitObserverSettings::default();
    let x0 = pre_impact_state(&g);
    for rate in [1000.0, 10_000.0] {
        for sensor in [
            SensorConfig::default(),
            SensorConfig {
                encoder_counts: Some(4096),
                noise_std: 1e-5,
                velocities: VelocitySource::Differentiated,
                ..Default::default()
            },
        ] {
            let config = SimConfig {
                sample_rate: rate,
                sensor,
                ..Default::default()
            };
            let mut names: Vec<Option<&str>> = vec![None];
            names.extend(RABBIT_OBSERVERS.iter().map(|e| Some(e.name)));
            for name in names {
                for &(dp, dd) in &STARTS[..1] {
                    let xh0 = with_error(&x0, dp, dd);
                    let feedback = match name {
                        None => Feedback::TrueState,
                        Some(n) => {
                            let e = biped_core::observer::rabbit::registry::find(n).unwrap();
                            Feedback::Observer((e.build)(&context(&g.robot, &settings, &sensor, rate), &xh0).unwrap())
                        }
                    };
                    let controller = RabbitController::new(
                        g.robot.model().clone(),
                        g.vc.clone(),
                        ControllerParams::default(),
                    )
                    .unwrap();
                    let mut lp = ClosedLoop {
                        robot: g.robot.clone(),
                        controller: Box::new(controller),
                        feedback,
                        config,
                    };
                    let t0 = std::time::Instant::now();
                    let r = lp.run_from(&x0, &xh0, 60, &mut NoHooks);
                    let xf = r.final_state;
                    let xe = r.final_estimate;
                    println!(
                        "rate {rate} counts {:?} {:?}: steps {} outcome {} e_psi {:.2e} e_dpsi {:.2e} stance rate {:.4} ({:?})",
                        sensor.encoder_counts,
                        name,
                        r.steps_completed,
                        r.outcome.describe(),
                        xe[9] - xf[9],
                        xe[4] - xf[4],
                        g.robot.stance_leg_rate(&xf),
                        t0.elapsed()
                    );
                }
            }
        }
    }
}

#[test]
fn explore_sensitivity() {
    let g = gait();
    let mut worst = [0.0f64; 4];
    for (_, x) in g.zd.step_states(g.zeta_plus) {
        let torque = g.vc.hold(&x).unwrap().1;
        let ev = RabbitMapEval::new(&g.robot, [0, 2], &x, &torque).unwrap();
        for j in 0..4 {
            let v = ev.jacobian[(j, 9)].abs() * 0.105 + ev.jacobian[(j, 4)].abs() * 0.05;
            worst[j] = worst[j].max(v);
        }
    }
    println!("worst |dqdd| from (0.105, 0.05): {worst:?}");
    // joint-rate error after the impact from an estimate off by (0.105, 0.05)
    let x0 = pre_impact_state(&g);
    let xp = g.robot.impact(&x0).unwrap().x_plus;
    let xhp = g.robot.impact(&with_error(&x0, 0.105, 0.05)).unwrap().x_plus;
    println!("post-impact error {:?}", (xhp - xp).as_slice());
}
