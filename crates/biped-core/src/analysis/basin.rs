//! Basins of attraction, for every robot behind one trait ([`BasinScenario`]): a grid over a
//! robot's starting states (the paper's Fig. 8 for the three-link biped: the real `ψ`, `ψ̇` and
//! the estimated `θ̂̇1(T_I⁰)` just before an initial impact, the estimate on `Ŝ ∩ Ẑ`); each point
//! is marked by whether the closed loop reaches the stable cycle, and in how many steps.
//! Points are independent and run in parallel; a grid can be split into shards, and a sweep's
//! walked points ([`WalkedPoint`]) are what a checkpoint keeps.
//!
//! A robot's grid (its axes, their ranges, how a point becomes a starting state and where
//! the cycle is) is the robot's own (`robots::*::basin`); the sweep, the judging and the
//! shards are this module's, the same for every robot.

use super::MakeLoop;
use crate::prepared::{Prepared, RobotScenario, ScenarioError};
use crate::robots::Robot;
use crate::simulate::{Outcome, Recorder, StartAt};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A robot's basin grid: how many points, how long each walks, when it has converged.
pub trait GridShape {
    /// The number of values on each axis (row-major: the first axis slowest).
    fn dims(&self) -> Vec<usize>;
    /// Steps walked from each point.
    fn max_steps(&self) -> usize;
    /// A point has converged once `|θ̇1⁻ - θ̇1*|` (the stance leg's rate before impact) stays
    /// below this (rad/s).
    fn tolerance(&self) -> f64;

    /// Number of points.
    fn len(&self) -> usize {
        self.dims().iter().product()
    }

    /// Whether the grid is empty.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Indices of shard `k` of `n` (1-based `k`): contiguous blocks, so shards of a job
    /// array cover the grid once.
    fn shard(&self, k: usize, n: usize) -> std::ops::Range<usize> {
        let len = self.len();
        len * (k - 1) / n..len * k / n
    }
}

/// A grid of `dims` values on each axis, whose ranges (and whatever else places a point) are
/// the robot's own named fields `axes` (flattened into `basin.json`'s `grid`), with the steps
/// walked from each point and the tolerance that judges them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxesGrid<A> {
    /// Values on each axis.
    pub dims: Vec<usize>,
    /// The axes' ranges, the robot's own fields.
    #[serde(flatten)]
    pub axes: A,
    /// Steps walked from each point.
    pub max_steps: usize,
    /// A point has converged once `|θ̇1⁻ - θ̇1*|` stays below this (rad/s).
    pub tolerance: f64,
}

impl<A> GridShape for AxesGrid<A> {
    fn dims(&self) -> Vec<usize> {
        self.dims.clone()
    }
    fn max_steps(&self) -> usize {
        self.max_steps
    }
    fn tolerance(&self) -> f64 {
        self.tolerance
    }
}

/// A robot's scenario whose closed loop has a basin of attraction: the grid it sweeps and
/// where each of the grid's points starts. Implemented in each robot's folder.
pub trait BasinScenario: RobotScenario {
    /// The grid: its axes' counts and ranges, as `basin.json` records it.
    type Grid: GridShape
        + Clone
        + std::fmt::Debug
        + PartialEq
        + Serialize
        + serde::de::DeserializeOwned
        + Send
        + Sync;
    /// The axes as `--grid` names their counts (`NPSI`, ...).
    const GRID_AXES: &'static [&'static str];
    /// `--grid`'s default.
    const DEFAULT_GRID: &'static str;
    /// The axes' columns in `basin.csv`, each with its unit (docs/conventions.md).
    const CSV_AXES: &'static [&'static str];
    /// The axes' columns as an earlier version wrote them, if it named them otherwise (`merge`
    /// and `--resume` still read such files, the fingerprints deciding whether the points
    /// belong to the same sweep).
    const LEGACY_CSV_AXES: Option<&'static [&'static str]> = None;
    /// Where each point's state is taken.
    const START_AT: StartAt = StartAt::BeforeImpact;

    /// The grid with `dims` values on the axes and `max_steps` steps from each point.
    fn basin_grid(&self, dims: &[usize], max_steps: usize) -> Result<Self::Grid, ScenarioError>;

    /// The axes' values at point `index` (the columns [`Self::CSV_AXES`]).
    fn basin_coordinates(&self, grid: &Self::Grid, index: usize) -> Vec<f64>;

    /// The true state and the estimate point `index` starts from (taken where
    /// [`Self::START_AT`] says), built from the prepared scenario (its controller's zero
    /// dynamics where the grid starts on them).
    fn basin_start(
        p: &Prepared<Self>,
        grid: &Self::Grid,
        index: usize,
    ) -> Result<(StateOf<Self>, StateOf<Self>), ScenarioError>;

    /// The stance leg's rate before impact on the stable cycle the points are judged against
    /// (`None` if the scenario's true-state walk settles on none: then no point converges).
    fn basin_cycle(&self) -> Result<Option<f64>, ScenarioError>;
}

/// The state of the robot of scenario `S`.
pub type StateOf<S> = <<S as RobotScenario>::Robot as Robot>::State;

/// The value `i` of `n` evenly spaced in `r` (the middle for one).
pub fn axis_value(n: usize, r: [f64; 2], i: usize) -> f64 {
    if n <= 1 {
        0.5 * (r[0] + r[1])
    } else {
        r[0] + (r[1] - r[0]) * i as f64 / (n - 1) as f64
    }
}

/// The values of point `index` of a row-major grid with `dims` values on axes spanning
/// `ranges` (the last axis fastest).
pub fn grid_values(dims: &[usize], ranges: &[[f64; 2]], index: usize) -> Vec<f64> {
    let mut rest = index;
    let mut out = vec![0.0; dims.len()];
    for k in (0..dims.len()).rev() {
        out[k] = axis_value(dims[k], ranges[k], rest % dims[k]);
        rest /= dims[k];
    }
    out
}

/// The result at one grid point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BasinPoint {
    /// Index in the grid.
    pub index: usize,
    /// The axes' values ([`BasinScenario::CSV_AXES`]; for the three-link biped the real
    /// `ψ(T_I⁰)` (rad), the real `ψ̇(T_I⁰)` (rad/s) and `θ̂̇1(T_I⁰)` (rad/s)).
    pub coordinates: Vec<f64>,
    /// Whether the loop reached the cycle.
    pub converged: bool,
    /// Step from which `θ̇1⁻` stayed within the tolerance of the cycle.
    pub steps: Option<usize>,
    /// The run's outcome (`walking`, `fell`, ...).
    pub outcome: String,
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
    /// The walk of point `index`: its outcome and the stance leg's rate before each impact.
    pub fn new(index: usize, outcome: &Outcome, rates: &[f64]) -> Self {
        Self {
            index,
            outcome: outcome.name().to_string(),
            rates: rates.to_vec(),
        }
    }
}

/// Walks the grid points `indices` of the prepared loop in parallel, calling `done` with each
/// as it completes (in completion order, from the worker threads); the results come in the
/// order of `indices`. A grid whose start cannot be built (a controller without zero
/// dynamics) is refused before any worker starts.
pub fn walk_grid<S: BasinScenario>(
    p: &Prepared<S>,
    grid: &S::Grid,
    indices: &[usize],
    done: &(dyn Fn(&WalkedPoint) + Sync),
) -> Result<Vec<WalkedPoint>, ScenarioError> {
    let make = || p.closed_loop();
    walk_grid_with(p, &make, grid, indices, done)
}

/// [`walk_grid`] on loops built by `make` (a user's own observer in the prepared loop).
pub fn walk_grid_with<S: BasinScenario>(
    p: &Prepared<S>,
    make: &MakeLoop<'_, S::Robot>,
    grid: &S::Grid,
    indices: &[usize],
    done: &(dyn Fn(&WalkedPoint) + Sync),
) -> Result<Vec<WalkedPoint>, ScenarioError> {
    let starts = indices
        .par_iter()
        .map(|&i| S::basin_start(p, grid, i))
        .collect::<Result<Vec<_>, _>>()?;
    let at: Vec<usize> = (0..indices.len()).collect();
    let walked = walk_indices(
        make,
        S::START_AT,
        |k| starts[k],
        &at,
        grid.max_steps(),
        &|k, o, rates| done(&WalkedPoint::new(indices[k], o, rates)),
    );
    Ok(indices
        .iter()
        .zip(walked)
        .map(|(&i, (o, rates))| WalkedPoint::new(i, &o, &rates))
        .collect())
}

/// Judges a walked point against the cycle's `θ̇1* = cycle` (NaN if there is none: then no
/// point converges).
pub fn judge<S: BasinScenario>(sc: &S, grid: &S::Grid, cycle: f64, w: &WalkedPoint) -> BasinPoint {
    let since = settled_since(&w.rates, cycle, grid.tolerance());
    let converged = w.outcome == Outcome::Walking.name() && since.is_some();
    BasinPoint {
        index: w.index,
        coordinates: sc.basin_coordinates(grid, w.index),
        converged,
        steps: if converged { since } else { None },
        outcome: w.outcome.clone(),
    }
}

/// Evaluates the indices `range` of the grid in parallel, calling `progress` after each point;
/// returns the cycle's `θ̇1*` (NaN if there is none) and the points in index order.
pub fn basin<S: BasinScenario>(
    p: &Prepared<S>,
    grid: &S::Grid,
    range: std::ops::Range<usize>,
    progress: &(dyn Fn() + Sync),
) -> Result<(f64, Vec<BasinPoint>), ScenarioError> {
    let indices: Vec<usize> = range.collect();
    // The cycle's θ̇1* is only needed to classify the points: find it while the points walk.
    let (cycle, walked) = rayon::join(
        || p.scenario.basin_cycle(),
        || walk_grid(p, grid, &indices, &|_| progress()),
    );
    let cycle = cycle?.unwrap_or(f64::NAN);
    let pts = walked?
        .iter()
        .map(|w| judge(&p.scenario, grid, cycle, w))
        .collect();
    Ok((cycle, pts))
}
