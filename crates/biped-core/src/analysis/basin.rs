//! The basin of attraction over initial estimation errors (Fig. 8): a grid over the real `ψ`,
//! `ψ̇` and the estimated `θ̂̇1(T_I⁰)` just before an initial impact, the estimate on `Ŝ ∩ Ẑ`;
//! each point is marked by whether the closed loop reaches the stable cycle, and in how many
//! steps. Points are independent and run in parallel; a grid can be split into shards.

use super::MakeLoop;
use super::poincare::orientation_error;
use crate::control::Controller;
use crate::prepared::RobotScenario;
use crate::robots::Robot;
use crate::robots::three_link::{StateVector, ThreeLinkBiped};
use crate::scenario::{FeedbackKind, Scenario, ScenarioError};
use crate::simulate::{Outcome, Recorder, StartAt};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The grid (paper: `ψ ∈ [0.8, 1.2] ψ_d`, `ψ̇ ∈ [-0.1, 0.1]`, `θ̂̇1 ∈ [-3, -0.5]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BasinGrid {
    /// Number of values of the real `ψ`.
    pub n_psi: usize,
    /// Number of values of the real `ψ̇`.
    pub n_dpsi: usize,
    /// Number of values of `θ̂̇1(T_I⁰)`.
    pub n_theta: usize,
    /// Range of the real `ψ` as multiples of `ψ_d`.
    pub psi_ratio: [f64; 2],
    /// Range of the real `ψ̇` (rad/s).
    pub dpsi: [f64; 2],
    /// Range of `θ̂̇1(T_I⁰)` (rad/s).
    pub theta: [f64; 2],
    /// Steps walked from each point.
    pub max_steps: usize,
    /// A point has converged once `|θ̇1⁻ - θ̇1*|` stays below this (rad/s).
    pub tolerance: f64,
}

impl BasinGrid {
    /// The paper's ranges with `n` values on each axis.
    pub fn paper(n_psi: usize, n_dpsi: usize, n_theta: usize) -> Self {
        Self {
            n_psi,
            n_dpsi,
            n_theta,
            psi_ratio: [0.8, 1.2],
            dpsi: [-0.1, 0.1],
            theta: [-3.0, -0.5],
            max_steps: 25,
            tolerance: 1e-3,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.n_psi * self.n_dpsi * self.n_theta
    }

    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn axis(n: usize, r: [f64; 2], i: usize) -> f64 {
        if n <= 1 {
            0.5 * (r[0] + r[1])
        } else {
            r[0] + (r[1] - r[0]) * i as f64 / (n - 1) as f64
        }
    }

    /// `(ψ, ψ̇, θ̂̇1)` of point `index` (row-major: ψ slowest, θ̂̇1 fastest).
    pub fn point(&self, psi_d: f64, index: usize) -> (f64, f64, f64) {
        let it = index % self.n_theta;
        let id = (index / self.n_theta) % self.n_dpsi;
        let ip = index / (self.n_theta * self.n_dpsi);
        (
            Self::axis(self.n_psi, self.psi_ratio, ip) * psi_d,
            Self::axis(self.n_dpsi, self.dpsi, id),
            Self::axis(self.n_theta, self.theta, it),
        )
    }

    /// Indices of shard `k` of `n` (1-based `k`): contiguous blocks, so shards of a job
    /// array cover the grid once.
    pub fn shard(&self, k: usize, n: usize) -> std::ops::Range<usize> {
        let len = self.len();
        let start = len * (k - 1) / n;
        let end = len * k / n;
        start..end
    }
}

/// The result at one grid point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BasinPoint {
    /// Index in the grid.
    pub index: usize,
    /// Real `ψ(T_I⁰)` (rad).
    pub psi: f64,
    /// Real `ψ̇(T_I⁰)` (rad/s).
    pub dpsi: f64,
    /// `θ̂̇1(T_I⁰)` (rad/s).
    pub thetadot1: f64,
    /// Whether the loop reached the cycle.
    pub converged: bool,
    /// Step from which `θ̇1⁻` stayed within the tolerance of the cycle.
    pub steps: Option<usize>,
    /// The run's outcome (`walking`, `fell`, ...).
    pub outcome: String,
}

/// `θ̇1*` of the stable cycle: the true-state loop walked from the scenario's initial state.
pub fn cycle_thetadot1(sc: &Scenario) -> Result<Option<f64>, ScenarioError> {
    let mut lp = sc.closed_loop(FeedbackKind::TrueState)?;
    Ok(super::cycle_rate(
        &mut lp,
        &sc.initial_true().to_vector(),
        80,
    ))
}

/// Walks `steps` steps of `lp` from the true state `x` and the estimate `x_hat` (taken where
/// `at` says) and returns the outcome and the stance leg's rate before each impact.
pub fn walk_from<R: Robot>(
    lp: &mut crate::simulate::ClosedLoop<R>,
    at: StartAt,
    x: &R::State,
    x_hat: &R::State,
    steps: usize,
) -> (Outcome, Vec<f64>) {
    let mut rec = Recorder::<R::State, R::Torque>::new(0);
    let out = lp.run_at(at, x, x_hat, steps, &mut rec);
    (
        out.outcome,
        rec.steps.iter().map(|r| r.thetadot1_minus).collect(),
    )
}

/// Walks the starting points `start(i)` (true state and estimate, taken where `at` says) for
/// `i` in `range`, in parallel on one loop per worker built by `make` (any robot, controller
/// and observer), calling `progress` after each; the results come in index order, whatever
/// the number of threads.
pub fn walk_points<R, F>(
    make: &MakeLoop<'_, R>,
    at: StartAt,
    start: F,
    range: std::ops::Range<usize>,
    steps: usize,
    progress: &(dyn Fn() + Sync),
) -> Vec<(Outcome, Vec<f64>)>
where
    R: Robot,
    F: Fn(usize) -> (R::State, R::State) + Sync,
{
    let indices: Vec<usize> = range.collect();
    walk_indices(make, at, start, &indices, steps, &|_, _, _| progress())
}

/// [`walk_points`] over any list of indices (the points a resumed sweep still lacks), calling
/// `done(i, outcome, rates)` with each point as it completes, in completion order (which
/// depends on the threads); the results come in the order of `indices`.
///
/// A point's result does not depend on which worker's loop walked it or on what that loop
/// walked before ([`crate::simulate::ClosedLoop::run_from`] starts afresh), so any split of
/// the indices gives the same results.
pub fn walk_indices<R, F>(
    make: &MakeLoop<'_, R>,
    at: StartAt,
    start: F,
    indices: &[usize],
    steps: usize,
    done: &(dyn Fn(usize, &Outcome, &[f64]) + Sync),
) -> Vec<(Outcome, Vec<f64>)>
where
    R: Robot,
    F: Fn(usize) -> (R::State, R::State) + Sync,
{
    indices
        .par_iter()
        .map_init(make, |lp, &i| {
            let (x, xh) = start(i);
            let w = walk_from(lp, at, &x, &xh, steps);
            done(i, &w.0, &w.1);
            w
        })
        .collect()
}

/// The three-link grid's starting point `index`: the estimate at `p(θ̂̇1)` (eq. 30) on the
/// controller's zero-dynamics manifold ([`Controller::zero_dynamics_point`]), the real state
/// off it by the grid's `ψ` and `ψ̇` around the gait's `psi_d`.
fn grid_start(
    controller: &dyn Controller<ThreeLinkBiped>,
    psi_d: f64,
    grid: &BasinGrid,
    index: usize,
) -> Result<(StateVector, StateVector), ScenarioError> {
    let (psi, dpsi, theta) = grid.point(psi_d, index);
    let est = controller
        .zero_dynamics_point(theta)
        .ok_or(ScenarioError::NoZeroDynamics {
            controller: controller.name(),
        })?;
    Ok((est + orientation_error((psi - psi_d, dpsi)), est))
}

/// Walks one grid point and returns its outcome and the `θ̇1⁻` of each step.
fn walk_point(
    sc: &Scenario,
    kind: FeedbackKind,
    grid: &BasinGrid,
    index: usize,
) -> Result<(Outcome, Vec<f64>), ScenarioError> {
    let p = sc.prepare(kind)?;
    let mut lp = p.closed_loop();
    let (x, xh) = grid_start(p.controller(), sc.gait.psi_d, grid, index)?;
    Ok(walk_from(
        &mut lp,
        StartAt::BeforeImpact,
        &x,
        &xh,
        grid.max_steps,
    ))
}

/// The step (from 1) from which the stance leg rates before impact `rates` stayed within `tol`
/// of the cycle's `cycle` until the end, if they did at the last step.
pub fn settled_since(rates: &[f64], cycle: f64, tol: f64) -> Option<usize> {
    let mut since = None;
    for (k, v) in rates.iter().enumerate() {
        if (v - cycle).abs() < tol {
            since.get_or_insert(k + 1);
        } else {
            since = None;
        }
    }
    since
}

/// Evaluates one grid point against the cycle `θ̇1* = cycle`.
pub fn basin_point(
    sc: &Scenario,
    kind: FeedbackKind,
    grid: &BasinGrid,
    cycle: f64,
    index: usize,
) -> Result<BasinPoint, ScenarioError> {
    let (outcome, td) = walk_point(sc, kind, grid, index)?;
    Ok(judge(
        grid,
        sc.gait.psi_d,
        cycle,
        &WalkedPoint::new(index, &outcome, &td),
    ))
}

/// One grid point walked but not yet judged against the cycle: what a checkpoint of a basin
/// sweep keeps. Judging needs the cycle's `θ̇1*`, which is found while the points walk, so the
/// walk's raw result is what can be saved as each point completes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WalkedPoint {
    /// Index in the grid.
    pub index: usize,
    /// The run's outcome name ([`Outcome::name`]: `walking`, `fell`, ...).
    pub outcome: String,
    /// The stance leg's rate before each impact, `θ̇1⁻` (rad/s).
    pub rates: Vec<f64>,
}

impl WalkedPoint {
    fn new(index: usize, outcome: &Outcome, rates: &[f64]) -> Self {
        Self {
            index,
            outcome: outcome.name().to_string(),
            rates: rates.to_vec(),
        }
    }
}

/// Walks the grid points `indices` of the scenario's loop in parallel, calling `done` with each
/// as it completes (in completion order, from the worker threads); the results come in the
/// order of `indices`.
pub fn walk_grid(
    sc: &Scenario,
    kind: FeedbackKind,
    grid: &BasinGrid,
    indices: &[usize],
    done: &(dyn Fn(&WalkedPoint) + Sync),
) -> Result<Vec<WalkedPoint>, ScenarioError> {
    let p = sc.prepare(kind)?;
    let controller = p.controller();
    // The controller defines its zero dynamics or not at all: ask once, before the workers.
    grid_start(controller, sc.gait.psi_d, grid, 0)?;
    let make = || p.closed_loop();
    let walked = walk_indices(
        &make,
        StartAt::BeforeImpact,
        |i| {
            grid_start(controller, sc.gait.psi_d, grid, i)
                .unwrap_or((StateVector::zeros(), StateVector::zeros()))
        },
        indices,
        grid.max_steps,
        &|i, o, rates| done(&WalkedPoint::new(i, o, rates)),
    );
    Ok(indices
        .iter()
        .zip(walked)
        .map(|(&i, (o, rates))| WalkedPoint::new(i, &o, &rates))
        .collect())
}

/// Judges a walked point against the cycle `θ̇1* = cycle` (NaN if there is none: then no point
/// converges), as [`basin`] does.
pub fn judge(grid: &BasinGrid, psi_d: f64, cycle: f64, w: &WalkedPoint) -> BasinPoint {
    let (psi, dpsi, theta) = grid.point(psi_d, w.index);
    let since = settled_since(&w.rates, cycle, grid.tolerance);
    let converged = w.outcome == Outcome::Walking.name() && since.is_some();
    BasinPoint {
        index: w.index,
        psi,
        dpsi,
        thetadot1: theta,
        converged,
        steps: if converged { since } else { None },
        outcome: w.outcome.clone(),
    }
}

/// Evaluates the indices `range` of the grid in parallel, calling `progress` after each point.
pub fn basin(
    sc: &Scenario,
    kind: FeedbackKind,
    grid: &BasinGrid,
    range: std::ops::Range<usize>,
    progress: &(dyn Fn() + Sync),
) -> Result<(f64, Vec<BasinPoint>), ScenarioError> {
    let indices: Vec<usize> = range.collect();
    // The cycle's θ̇1* is only needed to classify the points: find it while the points walk.
    let (cycle, walked) = rayon::join(
        || cycle_thetadot1(sc),
        || walk_grid(sc, kind, grid, &indices, &|_| progress()),
    );
    let cycle = cycle?.unwrap_or(f64::NAN);
    let pts = walked?
        .iter()
        .map(|w| judge(grid, sc.gait.psi_d, cycle, w))
        .collect();
    Ok((cycle, pts))
}
