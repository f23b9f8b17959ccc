//! The closed loop ([`ClosedLoop`]): plant, sensor, observer (or true-state feedback) and
//! controller, and the run from an initial state to its [`RunSummary`].

use super::run::Run;
use super::{RunSummary, SimConfig, SimHooks, StartAt};
use crate::control::Controller;
use crate::observer::StateObserver;
use crate::robots::{OdeState, Robot, angle_diff};

/// Where the controller's state comes from.
pub enum Feedback<R: Robot> {
    /// The controller reads the plant's true state (the reference case).
    TrueState,
    /// The controller reads an observer's estimate; the observer reads only
    /// [`Sensor`](super::Sensor) output.
    Observer(Box<dyn StateObserver<R>>),
}

impl<R: Robot> std::fmt::Debug for Feedback<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Feedback::TrueState => write!(f, "TrueState"),
            Feedback::Observer(o) => write!(f, "Observer({})", o.name()),
        }
    }
}

impl<R: Robot> Feedback<R> {
    /// What the controller reads when the plant is at `x`: `x` itself, or the observer's
    /// current estimate.
    pub fn estimate(&self, x: &R::State) -> R::State {
        match self {
            Feedback::TrueState => *x,
            Feedback::Observer(o) => o.estimate(),
        }
    }

    /// Whether the sensor must give the joint velocities: those observers that use them, and
    /// true-state feedback (the whole state).
    pub fn uses_velocities(&self) -> bool {
        match self {
            Feedback::TrueState => true,
            Feedback::Observer(o) => o.uses_velocities(),
        }
    }
}

/// The closed loop: plant, sensor, observer (or true-state feedback) and controller, for any
/// [`Robot`] (the three-link biped by default).
pub struct ClosedLoop<R: Robot> {
    /// The plant. Observers and controllers carry their own models (equal to the plant's in
    /// the paper's scenarios; the plant alone has the joint friction).
    pub robot: R,
    /// The controller ([`crate::control::Passive`] for a passive robot).
    pub controller: Box<dyn Controller<R>>,
    /// The feedback path.
    pub feedback: Feedback<R>,
    /// Run settings.
    pub config: SimConfig,
}

impl<R: Robot> std::fmt::Debug for ClosedLoop<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClosedLoop")
            .field("robot", &self.robot)
            .field("controller", &self.controller.name())
            .field("feedback", &self.feedback)
            .field("config", &self.config)
            .finish()
    }
}

/// Which angle, if any, and by how much an estimate's error exceeds `bound` (rad, modulo 2π).
fn angle_error_beyond<R: Robot>(
    robot: &R,
    x: &R::State,
    xh: &R::State,
    bound: f64,
) -> Option<(usize, f64)> {
    let (a, b) = (x.as_slice(), xh.as_slice());
    robot
        .angle_indices()
        .map(|i| (i, angle_diff(a[i], b[i])))
        .find(|(_, e)| e.abs() > bound)
}

impl<R: Robot> ClosedLoop<R> {
    /// Why the estimate `e` cannot be used, judged physically: not finite, the estimated
    /// orientation (ψ̂, the torso) past horizontal, or an angle error (modulo 2π) above
    /// `max_estimation_error`. The controller would silently act on a diverged estimate
    /// otherwise.
    pub(super) fn estimate_fault(&self, x: &R::State, e: &R::State) -> Option<String> {
        if !e.is_finite() {
            return Some("non-finite estimate".into());
        }
        let names = self.robot.state_names();
        let io = self.robot.orientation_index();
        // cos ψ̂ ≤ 0, without the cosine: ψ̂ taken into [-π, π) is at least π/2 from 0.
        let psi_hat = crate::robots::wrap_angle(e.as_slice()[io]);
        if psi_hat.abs() >= std::f64::consts::FRAC_PI_2 {
            return Some(format!(
                "estimate diverged: {}_hat = {psi_hat:.3} rad (modulo 2 pi) is past horizontal",
                names[io]
            ));
        }
        angle_error_beyond(&self.robot, x, e, self.config.max_estimation_error).map(|(i, err)| {
            format!(
                "estimate diverged: error on {} = {:.3} rad (modulo 2 pi), above the bound {:.4} rad",
                names[i], err, self.config.max_estimation_error
            )
        })
    }

    /// Runs the loop from the paper's kind of initial condition: the true state just *before*
    /// an impact (section IV.2.2, Fig. 6; see `docs/conventions.md`), the observer starting
    /// from the initial estimate it was built with. See [`Self::run_from`].
    pub fn run(
        &mut self,
        x0_minus: &R::State,
        steps: usize,
        hooks: &mut dyn SimHooks<R::State, R::Torque>,
    ) -> RunSummary<R::State> {
        let xh0 = match &self.feedback {
            Feedback::Observer(o) => o.initial_estimate(),
            Feedback::TrueState => *x0_minus,
        };
        self.run_from(x0_minus, &xh0, steps, hooks)
    }

    /// Runs the loop from the true state `x0_minus` and the estimate `x_hat0_minus`, both just
    /// before an impact: the impact map is applied to both (the observer restarts from
    /// `x_hat0_minus` with no memory of an earlier run), then `steps` steps are walked. The
    /// analyses call this for every grid point on one loop per thread. `x_hat0_minus` is
    /// ignored with true-state feedback.
    pub fn run_from(
        &mut self,
        x0_minus: &R::State,
        x_hat0_minus: &R::State,
        steps: usize,
        hooks: &mut dyn SimHooks<R::State, R::Torque>,
    ) -> RunSummary<R::State> {
        self.run_at(StartAt::BeforeImpact, x0_minus, x_hat0_minus, steps, hooks)
    }

    /// Runs the loop from a state inside a step (the swing phase, e.g. Drake's compass-gait
    /// initial condition with the legs together): no impact map first. The observer, if any,
    /// restarts from `x_hat0`.
    pub fn run_from_swing(
        &mut self,
        x0: &R::State,
        x_hat0: &R::State,
        steps: usize,
        hooks: &mut dyn SimHooks<R::State, R::Torque>,
    ) -> RunSummary<R::State> {
        self.run_at(StartAt::Swing, x0, x_hat0, steps, hooks)
    }
    /// Runs the loop from the true state `x0_minus` and the estimate `x_hat0_minus` taken where
    /// `start` says ([`Self::run_from`], [`Self::run_from_swing`]).
    pub fn run_at(
        &mut self,
        start: StartAt,
        x0_minus: &R::State,
        x_hat0_minus: &R::State,
        steps: usize,
        hooks: &mut dyn SimHooks<R::State, R::Torque>,
    ) -> RunSummary<R::State> {
        Run::new(self, hooks).run(start, x0_minus, x_hat0_minus, steps)
    }
}
