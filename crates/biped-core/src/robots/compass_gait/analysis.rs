//! The passive compass gait's basin grid: the post-impact leg rates, the legs at the cycle's
//! post-impact angles, around the cycle's own rates (an odd grid has the cycle at its centre).

use crate::analysis::basin::{AxesGrid, BasinScenario, grid_values};
use crate::analysis::poincare::LambdaScenario;
use crate::observer::registry::FeedbackPath;
use crate::prepared::{Prepared, RobotScenario, ScenarioError};
use crate::robots::Robot;
use crate::robots::compass_gait::CompassState;
use crate::scenario::CompassGaitScenario;
use crate::simulate::{LimitCycle, Recorder, StartAt, StepRecord};
use serde::{Deserialize, Serialize};

/// Half-widths of the grid (rad/s): the post-impact leg rates range over the cycle's own
/// (about 1.09 and 0.38 rad/s for Drake's walker) plus or minus these.
const STANCE_HALF_WIDTH: f64 = 0.3;
const SWING_HALF_WIDTH: f64 = 0.6;

/// Steps walked from the scenario's initial state to find the cycle.
pub const CYCLE_STEPS: usize = 60;

/// The cycle is found once the last two steps' `θ̇_st⁻` agree within this (rad/s).
pub const CYCLE_TOLERANCE: f64 = 1e-9;

/// The ranges of the compass gait's grid over the post-impact `[θ̇_st, θ̇_sw]`, and the legs'
/// angles every point starts at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompassAxes {
    /// Range of the post-impact `θ̇_st` (rad/s).
    pub thetadot_stance: [f64; 2],
    /// Range of the post-impact `θ̇_sw` (rad/s).
    pub thetadot_swing: [f64; 2],
    /// The legs' angles `[θ_st, θ_sw]` at every point: the cycle's post-impact ones (rad).
    pub configuration: [f64; 2],
}

/// The compass gait's basin grid.
pub type CompassGrid = AxesGrid<CompassAxes>;

/// The period-one cycle the walk from the scenario's initial state settles on, if its last two
/// steps agree within [`CYCLE_TOLERANCE`], with its pre- and post-impact states
/// `[θ̇_st, θ̇_sw, θ_st, θ_sw]`.
pub fn cycle_of_walk(
    sc: &CompassGaitScenario,
) -> Result<Option<(LimitCycle, CompassState, CompassState)>, ScenarioError> {
    let p = sc.prepare(FeedbackPath::TrueState)?;
    let mut rec = Recorder::new(0);
    p.run(CYCLE_STEPS, &mut rec);
    Ok(cycle_of(&p.model, &rec.steps))
}

/// The cycle of the last steps of a walk, if the last two agree within [`CYCLE_TOLERANCE`],
/// with its pre- and post-impact states.
pub fn cycle_of(
    robot: &crate::robots::compass_gait::CompassGait,
    steps: &[StepRecord<CompassState>],
) -> Option<(LimitCycle, CompassState, CompassState)> {
    let cycle = LimitCycle::detect(steps, CYCLE_TOLERANCE)?;
    let last = steps.last()?;
    let plus = Robot::impact(robot, &last.x_minus)?.x_plus;
    Some((cycle, last.x_minus, plus))
}

impl BasinScenario for CompassGaitScenario {
    type Grid = CompassGrid;
    const GRID_AXES: &'static [&'static str] = &["NSTANCE", "NSWING"];
    const DEFAULT_GRID: &'static str = "20x20";
    const CSV_AXES: &'static [&'static str] =
        &["thetadot_stance_rad_per_s", "thetadot_swing_rad_per_s"];
    // Each point starts in the swing phase, just after an impact.
    const START_AT: StartAt = StartAt::Swing;

    /// The grid around the cycle's post-impact state; a walk that settles on no cycle is
    /// refused (the grid has no centre).
    fn basin_grid(&self, dims: &[usize], max_steps: usize) -> Result<CompassGrid, ScenarioError> {
        let Some((_, _, plus)) = cycle_of_walk(self)? else {
            return Err(ScenarioError::NoCycle { steps: CYCLE_STEPS });
        };
        let around = |c: f64, w: f64| [c - w, c + w];
        Ok(CompassGrid {
            dims: dims.to_vec(),
            axes: CompassAxes {
                thetadot_stance: around(plus[0], STANCE_HALF_WIDTH),
                thetadot_swing: around(plus[1], SWING_HALF_WIDTH),
                configuration: [plus[2], plus[3]],
            },
            max_steps,
            tolerance: 1e-6,
        })
    }

    fn basin_coordinates(&self, grid: &CompassGrid, index: usize) -> Vec<f64> {
        grid_values(
            &grid.dims,
            &[grid.axes.thetadot_stance, grid.axes.thetadot_swing],
            index,
        )
    }

    fn basin_start(
        p: &Prepared<Self>,
        grid: &CompassGrid,
        index: usize,
    ) -> Result<(CompassState, CompassState), ScenarioError> {
        let v = p.scenario.basin_coordinates(grid, index);
        let [st, sw] = grid.axes.configuration;
        let x = CompassState::new(v[0], v[1], st, sw);
        Ok((x, x))
    }

    fn basin_cycle(&self) -> Result<Option<f64>, ScenarioError> {
        Ok(cycle_of_walk(self)?.map(|(c, _, _)| c.thetadot1_minus))
    }
}

/// The passive walker has no controller and so no zero-dynamics manifold to start λ on: the
/// loop's controller refuses it (`ScenarioError::NoZeroDynamics`) before a sweep starts. It has
/// no torso either: the offset is zero.
impl LambdaScenario for CompassGaitScenario {
    fn orientation_offset(_: (f64, f64)) -> CompassState {
        CompassState::zeros()
    }
    fn default_orientation_errors(&self) -> (f64, f64) {
        (0.0, 0.0)
    }
}
