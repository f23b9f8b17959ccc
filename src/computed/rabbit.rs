//! What `reproduce` computes for RABBIT, the paper's future work (issue 16): the walk of the
//! optimised gait under the paper's finite-time feedback from the built-in push, the same loop
//! fed by an encoder-only estimate, the virtual constraints and torques along them, λ of the
//! closed loop beside the hybrid zero dynamics', the full return map's eigenvalues, and the
//! sensor matrix of RABBIT's estimators. Like the rest of [`super`], every number comes from a
//! run of `biped-core`.

use anyhow::{Context, Result};
use biped_core::analysis::poincare::{
    LambdaMap, RETURN_MAP_WARMUP, ReturnMap, lambda_map_with, return_map_of,
};
use biped_core::prepared::RobotScenario;
use biped_core::robots::Robot;
pub use biped_core::robots::rabbit::benchmark::grades;
use biped_core::robots::rabbit::benchmark::{RabbitCell, RabbitMatrix, run_matrix};
use biped_core::robots::rabbit::hzd::{VirtualConstraints, ZeroDynamics, ZeroDynamicsOrbit};
use biped_core::robots::rabbit::{Rabbit, RabbitState};
use biped_core::scenario::{RabbitDerived, RabbitFeedback, RabbitScenario};
use biped_core::simulate::{Recorder, Sample, StepRecord};
use nalgebra::Vector4;
use serde::Serialize;

/// A recorded RABBIT run.
#[derive(Clone, Debug)]
pub struct RabbitRun {
    /// What fed the controller ("true state", "EKF on 4096 counts + 1e-5 rad").
    pub label: String,
    /// Kept samples.
    pub samples: Vec<Sample<RabbitState, Vector4<f64>>>,
    /// Every step.
    pub steps: Vec<StepRecord<RabbitState>>,
    /// How it ended, in words.
    pub outcome: String,
    /// Whether it walked every step asked for.
    pub walked: bool,
    /// The steps asked for.
    pub requested: usize,
}

/// The orbit of the gait's hybrid zero dynamics: the reference.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct OrbitNumbers {
    /// Step duration (s).
    pub period: f64,
    /// Step length (m).
    pub step_length: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// The virtual stance leg's rate before the impact (rad/s): λ's fixed point.
    pub thetadot_minus: f64,
    /// λ's slope there, `δ²`.
    pub slope: f64,
}

/// One point of λ on the zero dynamics: `θ̇⁻ ↦ θ̇⁻` of the next step (rad/s), if it completes.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ZeroDynamicsLambdaPoint {
    /// Before the impact that starts the step (rad/s).
    pub thetadot_minus: f64,
    /// Before the impact that ends it (rad/s).
    pub next: Option<f64>,
}

/// Everything the RABBIT section of the report is drawn from.
#[derive(Debug)]
pub struct RabbitComputed {
    /// The built-in scenario.
    pub scenario: RabbitScenario,
    /// The gait's virtual constraints.
    pub constraints: VirtualConstraints,
    /// The zero dynamics' orbit.
    pub orbit: OrbitNumbers,
    /// The true-state loop from the built-in push.
    pub walk: RabbitRun,
    /// λ of the closed loop (from the zero-dynamics manifold, true state).
    pub lambda: LambdaMap,
    /// λ of the zero dynamics on the same grid.
    pub lambda_zero_dynamics: Vec<ZeroDynamicsLambdaPoint>,
    /// The full return map at the loop's fixed point.
    pub return_map: ReturnMap,
    /// The loop fed by the EKF on encoders ([`ESTIMATED_GRADE`]), at 1 kHz.
    pub walk_estimated: RabbitRun,
    /// Every RABBIT estimator on every sensor grade of [`grades`], nominal plant, one seed.
    pub matrix: Vec<RabbitCell>,
    /// The steps of each of its runs.
    pub matrix_steps: usize,
}

/// The grade of the estimate-based walk: issue 13's goal-1 sensor.
pub const ESTIMATED_GRADE: usize = 4;

/// The estimators' loop rate (Hz): the EKF's exact Jacobians by dual numbers cost about 40 µs a
/// sample on RABBIT (`docs/results.md`), and the estimators' tests run at 1 kHz.
const ESTIMATOR_RATE: f64 = 1000.0;

/// Steps of RABBIT's recorded walk.
pub fn walk_steps(quick: bool) -> usize {
    if quick { 15 } else { 60 }
}

/// Points of RABBIT's λ grid.
fn lambda_points(quick: bool) -> usize {
    if quick { 7 } else { 25 }
}

/// λ's grid (rad/s): around the gait's `θ̇⁻* ≈ -1.41`, from where a step barely completes to
/// twice as fast.
pub const LAMBDA_RANGE: [f64; 2] = [-2.2, -0.9];

/// Keep one sample in this many (1 ms at RABBIT's 10 kHz).
const RECORD_EVERY: usize = 10;

/// The scenario with a sensor grade of [`grades`] and the estimators' rate.
fn with_sensor(sc: &RabbitScenario, grade: usize) -> RabbitScenario {
    let mut sc = sc.clone();
    sc.simulation.sensor = grades()[grade].1;
    sc.simulation.sample_rate = ESTIMATOR_RATE;
    sc
}

/// Steps of each run of the matrix.
fn matrix_steps(quick: bool) -> usize {
    if quick { 6 } else { 20 }
}

fn run(sc: &RabbitScenario, kind: RabbitFeedback, label: &str, steps: usize) -> Result<RabbitRun> {
    let p = sc
        .prepare(kind)
        .with_context(|| format!("scenario `{}`", sc.name))?;
    let mut rec = Recorder::<RabbitState, Vector4<f64>>::new(RECORD_EVERY);
    let s = p.run(steps, &mut rec);
    Ok(RabbitRun {
        label: label.into(),
        samples: rec.samples,
        steps: rec.steps,
        walked: s.steps_completed == steps,
        requested: steps,
        outcome: s.outcome.describe(),
    })
}

fn orbit_numbers(robot: &Rabbit, zd: &ZeroDynamics, orbit: &ZeroDynamicsOrbit) -> OrbitNumbers {
    OrbitNumbers {
        period: orbit.period,
        step_length: orbit.step_length,
        speed: orbit.speed,
        thetadot_minus: robot.stance_leg_rate(&zd.pre_impact_state(orbit)),
        slope: orbit.slope,
    }
}

/// Computes RABBIT's section (the independent parts in parallel).
pub fn compute(quick: bool) -> Result<RabbitComputed> {
    let sc = RabbitScenario::rabbit();
    let truth = sc.prepare(RabbitFeedback::TrueState)?;
    let RabbitDerived {
        zero_dynamics: zd,
        orbit,
        virtual_constraints: constraints,
    } = truth.derived.clone();
    let robot = truth.model.clone();
    let orbit = orbit_numbers(&robot, &zd, &orbit);
    let points = lambda_points(quick);
    let grid: Vec<f64> = (0..points)
        .map(|i| {
            LAMBDA_RANGE[0] + (LAMBDA_RANGE[1] - LAMBDA_RANGE[0]) * i as f64 / (points - 1) as f64
        })
        .collect();
    let make = || truth.closed_loop();
    let ((walk, return_map), lambda) = rayon::join(
        || {
            rayon::join(
                || {
                    run(
                        &sc,
                        RabbitFeedback::TrueState,
                        "true state",
                        walk_steps(quick),
                    )
                },
                || {
                    return_map_of(&sc, RabbitFeedback::TrueState, RETURN_MAP_WARMUP)
                        .map_err(anyhow::Error::from)
                },
            )
        },
        || {
            lambda_map_with(
                &make,
                LAMBDA_RANGE[0],
                LAMBDA_RANGE[1],
                points,
                &RabbitState::zeros(),
                [0.0, 0.0],
            )
        },
    );
    // The animation's three steps, the estimate drawn over the robot.
    let (walk_estimated, matrix) = rayon::join(
        || {
            let kind = RabbitFeedback::parse("ekf").context("the EKF is registered on RABBIT")?;
            run(
                &with_sensor(&sc, ESTIMATED_GRADE),
                kind,
                &format!("EKF on {}, no tachometer", grades()[ESTIMATED_GRADE].0),
                3,
            )
        },
        || run_matrix(&sc, &RabbitMatrix::nominal(matrix_steps(quick))),
    );
    let lambda_zero_dynamics = grid
        .iter()
        .map(|&t| ZeroDynamicsLambdaPoint {
            thetadot_minus: t,
            next: zd.lambda(t),
        })
        .collect();
    Ok(RabbitComputed {
        constraints,
        orbit,
        walk: walk?,
        lambda,
        lambda_zero_dynamics,
        return_map: return_map?,
        walk_estimated: walk_estimated?,
        matrix: matrix?,
        matrix_steps: matrix_steps(quick),
        scenario: sc,
    })
}
