//! The three-link biped's analyses: λ's errors (Fig. 7) and the basin grid, the paper's Fig. 8 (section IV.2.2), over the real `ψ`
//! and `ψ̇` and the estimated `θ̂̇1(T_I⁰)` just before an initial impact, the estimate at
//! `p(θ̂̇1)` (eq. 30) on the controller's zero-dynamics manifold `Ŝ ∩ Ẑ`.

use crate::analysis::basin::{BasinScenario, GridShape, axis_value};
use crate::analysis::poincare::{LambdaScenario, orientation_error, scenario_errors};
use crate::observer::registry::FeedbackPath;
use crate::prepared::{Prepared, RobotScenario, ScenarioError};
use crate::robots::three_link::StateVector;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};

/// The grid (paper: `ψ ∈ [0.8, 1.2] ψ_d`, `ψ̇ ∈ [-0.1, 0.1]`, `θ̂̇1 ∈ [-3, -0.5]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperGrid {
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

impl PaperGrid {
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

    /// `(ψ, ψ̇, θ̂̇1)` of point `index` (row-major: ψ slowest, θ̂̇1 fastest).
    pub fn point(&self, psi_d: f64, index: usize) -> (f64, f64, f64) {
        let it = index % self.n_theta;
        let id = (index / self.n_theta) % self.n_dpsi;
        let ip = index / (self.n_theta * self.n_dpsi);
        (
            axis_value(self.n_psi, self.psi_ratio, ip) * psi_d,
            axis_value(self.n_dpsi, self.dpsi, id),
            axis_value(self.n_theta, self.theta, it),
        )
    }
}

impl GridShape for PaperGrid {
    fn dims(&self) -> Vec<usize> {
        vec![self.n_psi, self.n_dpsi, self.n_theta]
    }
    fn max_steps(&self) -> usize {
        self.max_steps
    }
    fn tolerance(&self) -> f64 {
        self.tolerance
    }
}

/// Steps walked on the true state from the scenario's initial state to find the cycle.
const CYCLE_STEPS: usize = 80;

impl BasinScenario for Scenario {
    type Grid = PaperGrid;
    const GRID_AXES: &'static [&'static str] = &["NPSI", "NDPSI", "NTHETA"];
    const DEFAULT_GRID: &'static str = "5x5x11";
    const CSV_AXES: &'static [&'static str] = &["psi_rad", "dpsi_rad_per_s", "thetadot1_rad_per_s"];
    // Before the columns named their units (docs/conventions.md, "CSV columns").
    const LEGACY_CSV_AXES: Option<&'static [&'static str]> = Some(&["psi", "dpsi", "thetadot1"]);

    fn basin_grid(&self, dims: &[usize], max_steps: usize) -> Result<PaperGrid, ScenarioError> {
        let mut grid = PaperGrid::paper(dims[0], dims[1], dims[2]);
        grid.max_steps = max_steps;
        Ok(grid)
    }

    fn basin_coordinates(&self, grid: &PaperGrid, index: usize) -> Vec<f64> {
        let (psi, dpsi, theta) = grid.point(self.gait.psi_d, index);
        vec![psi, dpsi, theta]
    }

    /// The estimate at `p(θ̂̇1)` (eq. 30) on the controller's zero-dynamics manifold
    /// ([`crate::control::Controller::zero_dynamics_point`]), the real state off it by the
    /// grid's `ψ` and `ψ̇` around the gait's `psi_d`.
    fn basin_start(
        p: &Prepared<Self>,
        grid: &PaperGrid,
        index: usize,
    ) -> Result<(StateVector, StateVector), ScenarioError> {
        let psi_d = p.scenario.gait.psi_d;
        let (psi, dpsi, theta) = grid.point(psi_d, index);
        let controller = p.controller();
        let est = controller
            .zero_dynamics_point(theta)
            .ok_or(ScenarioError::NoZeroDynamics {
                controller: controller.name(),
            })?;
        Ok((est + orientation_error((psi - psi_d, dpsi)), est))
    }

    /// `θ̇1*`: the true-state loop walked from the scenario's initial state.
    fn basin_cycle(&self) -> Result<Option<f64>, ScenarioError> {
        let p = self.prepare(FeedbackPath::TrueState)?;
        let mut lp = p.closed_loop();
        Ok(crate::analysis::cycle_rate(
            &mut lp,
            &self.initial_true().to_vector(),
            CYCLE_STEPS,
        ))
    }
}

impl LambdaScenario for Scenario {
    fn orientation_offset(errors: (f64, f64)) -> StateVector {
        orientation_error(errors)
    }
    /// The scenario's initial errors (true minus estimated `ψ`, `ψ̇`), as in Fig. 7.
    fn default_orientation_errors(&self) -> (f64, f64) {
        scenario_errors(self)
    }
}
