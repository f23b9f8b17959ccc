//! RABBIT's basin grid (`docs/decisions.md` §27): the start is the pre-impact state on the
//! controller's zero-dynamics manifold whose virtual stance leg turns at `θ̇⁻`, with the torso
//! turned by `Δψ` and turning `Δψ̇` faster against the legs, whose absolute angles and rates
//! stay (`ψ + Δψ`, `δi - Δψ`, and the same for the rates): the feet stay on the ground and
//! `θ̇⁻` stays. As on the three-link biped (Fig. 8), the offsets are the robot's, the estimate
//! starts on the manifold: with an estimator the grid is over initial orientation errors.

use crate::analysis::basin::{AxesGrid, BasinScenario, grid_values};
use crate::analysis::poincare::LambdaScenario;
use crate::observer::registry::FeedbackPath;
use crate::prepared::{Prepared, RobotScenario, ScenarioError};
use crate::robots::rabbit::RabbitState;
use crate::scenario::RabbitScenario;
use serde::{Deserialize, Serialize};

/// The ranges of RABBIT's grid over `[Δψ, Δψ̇, θ̇⁻]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RabbitAxes {
    /// Range of `Δψ` (rad).
    pub dpsi_offset: [f64; 2],
    /// Range of `Δψ̇` (rad/s).
    pub dpsidot_offset: [f64; 2],
    /// Range of `θ̇⁻` (rad/s).
    pub thetadot_minus: [f64; 2],
}

/// RABBIT's basin grid.
pub type RabbitGrid = AxesGrid<RabbitAxes>;

impl AxesGrid<RabbitAxes> {
    /// `(Δψ, Δψ̇, θ̇⁻)` of point `index` (θ̇⁻ fastest).
    pub fn point(&self, index: usize) -> [f64; 3] {
        let a = &self.axes;
        let v = grid_values(
            &self.dims,
            &[a.dpsi_offset, a.dpsidot_offset, a.thetadot_minus],
            index,
        );
        [v[0], v[1], v[2]]
    }
}

/// The state offset that turns the torso alone by `Δψ` and its rate by `Δψ̇`, the legs'
/// absolute angles and rates kept: `ψ + Δψ`, `δi - Δψ` (and the same for the rates) in
/// `x = [δ̇1, δ̇2, κ̇1, κ̇2, ψ̇, δ1, δ2, κ1, κ2, ψ]`; the knees' relative angles stay.
pub fn torso_offset((dpsi, dpsidot): (f64, f64)) -> RabbitState {
    let mut x = RabbitState::zeros();
    for (i, d) in [(0, -dpsidot), (1, -dpsidot), (4, dpsidot)] {
        x[i] += d;
    }
    for (i, d) in [(5, -dpsi), (6, -dpsi), (9, dpsi)] {
        x[i] += d;
    }
    x
}

/// Steps walked from the gait's fixed point to find the closed loop's cycle (the loop
/// contracts by about `δ² ≈ 0.62` a step).
const CYCLE_STEPS: usize = 40;

impl BasinScenario for RabbitScenario {
    type Grid = RabbitGrid;
    const GRID_AXES: &'static [&'static str] = &["NPSI", "NDPSI", "NTHETA"];
    const DEFAULT_GRID: &'static str = "5x5x11";
    const CSV_AXES: &'static [&'static str] = &[
        "dpsi_offset_rad",
        "dpsidot_offset_rad_per_s",
        "thetadot_minus_rad_per_s",
    ];

    fn basin_grid(&self, dims: &[usize], max_steps: usize) -> Result<RabbitGrid, ScenarioError> {
        Ok(RabbitGrid {
            dims: dims.to_vec(),
            axes: RabbitAxes {
                dpsi_offset: [-0.1, 0.1],
                dpsidot_offset: [-0.5, 0.5],
                thetadot_minus: [-3.0, -0.5],
            },
            max_steps,
            tolerance: 1e-3,
        })
    }

    fn basin_coordinates(&self, grid: &RabbitGrid, index: usize) -> Vec<f64> {
        grid.point(index).to_vec()
    }

    fn basin_start(
        p: &Prepared<Self>,
        grid: &RabbitGrid,
        index: usize,
    ) -> Result<(RabbitState, RabbitState), ScenarioError> {
        let [dpsi, dpsidot, thetadot] = grid.point(index);
        let controller = p.controller();
        // eq. 30's `p(θ̇)`, through the controller.
        let on_z =
            controller
                .zero_dynamics_point(thetadot)
                .ok_or(ScenarioError::NoZeroDynamics {
                    controller: controller.name(),
                })?;
        Ok((on_z + torso_offset((dpsi, dpsidot)), on_z))
    }

    /// `θ̇⁻*`: the true-state loop walked from the gait's fixed point.
    fn basin_cycle(&self) -> Result<Option<f64>, ScenarioError> {
        let p = self.prepare(FeedbackPath::TrueState)?;
        let fixed = p.derived.zero_dynamics.pre_impact_state(&p.derived.orbit);
        let mut lp = p.closed_loop();
        Ok(crate::analysis::cycle_rate(&mut lp, &fixed, CYCLE_STEPS))
    }
}

impl LambdaScenario for RabbitScenario {
    fn orientation_offset(errors: (f64, f64)) -> RabbitState {
        torso_offset(errors)
    }
    /// None: RABBIT's λ is compared with its zero dynamics' own, from the manifold.
    fn default_orientation_errors(&self) -> (f64, f64) {
        (0.0, 0.0)
    }
}
