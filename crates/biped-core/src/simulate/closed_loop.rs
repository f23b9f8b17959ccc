//! The closed loop ([`ClosedLoop`]): plant, sensor, observer (or true-state feedback) and
//! controller, and the run from an initial state to its [`RunSummary`].

use super::dopri::{self, Dopri5};
use super::{
    ContactSensing, Guard, Outcome, RunSummary, Sample, Sensor, SimConfig, SimHooks, StartAt,
    StepRecord,
};
use crate::control::{ControlError, Controller};
use crate::observer::{ObserverDiagnostics, StateObserver};
use crate::robots::three_link::ThreeLinkBiped;
use crate::robots::{OdeState, Robot, angle_diff};

/// Where the controller's state comes from.
pub enum Feedback<R: Robot = ThreeLinkBiped> {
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

/// Tracks from when a condition has held without interruption.
#[derive(Clone, Copy, Default)]
struct Since(Option<f64>);
impl Since {
    fn update(&mut self, ok: bool, t: f64) {
        if !ok {
            self.0 = None;
        } else if self.0.is_none() {
            self.0 = Some(t);
        }
    }
}

/// The closed loop: plant, sensor, observer (or true-state feedback) and controller, for any
/// [`Robot`] (the three-link biped by default).
pub struct ClosedLoop<R: Robot = ThreeLinkBiped> {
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

enum Integration<S> {
    Reached(S),
    Impact { t: f64, x_minus: S },
    Failed(Outcome),
}

impl<R: Robot> ClosedLoop<R> {
    /// Why the estimate `e` cannot be used, judged physically: not finite, the estimated
    /// orientation (ψ̂, the torso) past horizontal, or an angle error (modulo 2π) above
    /// `max_estimation_error`. The controller would silently act on a diverged estimate
    /// otherwise.
    fn estimate_fault(&self, x: &R::State, e: &R::State) -> Option<String> {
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

    /// A fall at `x`: the robot's own criteria ([`Robot::fall`]), or the swing foot deeper than
    /// `max_foot_penetration` below the ground.
    fn fall(&self, x: &R::State, pose: &crate::robots::Pose) -> Option<String> {
        self.robot.fall(x, pose).or_else(|| {
            let depth = -pose.swing_foot_height;
            (depth > self.config.max_foot_penetration).then(|| {
                format!(
                    "swing foot driven {depth:.3} m into the ground (limit {} m)",
                    self.config.max_foot_penetration
                )
            })
        })
    }

    /// Integrates the plant from `x0` at `t0` to `t1` under a held torque, stopping at an impact.
    #[allow(clippy::too_many_arguments)]
    fn integrate(
        &self,
        ig: &mut Dopri5<R::State>,
        (t0, t1): (f64, f64),
        x0: &R::State,
        torque: &R::Torque,
        min_foot: &mut f64,
        cache: &mut R::Cache,
    ) -> Integration<R::State> {
        // One cache serves the stages, the step-end pose and the next samples (for the
        // three-link biped the anchor moves only when an angle has moved 1/64 rad from it).
        let robot = &self.robot;
        let friction = crate::robots::Friction {
            torque: self.config.friction,
            velocity: self.config.friction_velocity,
        };
        let mut t = t0;
        let mut x = *x0;
        let mut k = robot.flow(&x, torque, friction, cache);
        // The step's event function: the robot's guard, or with the contact guard
        // `min(guard, tol - swing foot height)`, which becomes >= 0 at the first instant both
        // the step angle is reached and the foot is within `tol` of the ground. Its own cache,
        // so locating an event does not disturb the flow's.
        let contact = self.config.guard == Guard::Contact;
        let tol = self.config.ground_tolerance;
        let mut event_cache = R::Cache::default();
        let mut event = |x: &R::State| -> (f64, f64) {
            let a = robot.guard(x);
            if contact {
                let h = robot.pose(x, &mut event_cache).swing_foot_height;
                (a, a.min(tol - h))
            } else {
                (a, a)
            }
        };
        let (mut a0, mut g0) = event(&x);
        while t < t1 {
            let mut f = |_t: f64, x: &R::State| robot.flow(x, torque, friction, cache);
            let (ds, k1) = match ig.step(&mut f, t, &x, &k, t1) {
                Ok(r) => r,
                Err(e) => {
                    return Integration::Failed(Outcome::IntegrationFailed {
                        t,
                        cause: e.to_string(),
                    });
                }
            };
            // The work budget, counted from the run's start: a joint chattering in friction or
            // a stiff state would otherwise crawl without reaching h_min.
            let used = ig.evaluations() as f64;
            let allowed = self.config.max_evaluations_per_second * (ds.t1() + t1 - t0);
            if used > allowed {
                return Integration::Failed(Outcome::IntegrationFailed {
                    t: ds.t1(),
                    cause: format!(
                        "work budget exceeded: {used:.0} integrator evaluations by t = {:.4} s, more than {:.0e} per simulated second (a stiff or chattering state; simulation.max_evaluations_per_second raises the budget)",
                        ds.t1(),
                        self.config.max_evaluations_per_second
                    ),
                });
            }
            let x1 = ds.y1();
            let (a1, g1) = event(&x1);
            // A guard on angles is 2π-periodic (wrapped): its jump of about 2π at the wrap is
            // not a crossing; one integrator step moves it far less than π.
            if g0 < 0.0 && g1 >= 0.0 && (a1 - a0).abs() < std::f64::consts::PI {
                let poly = ds.polynomial();
                let ti = dopri::find_root(|s| event(&poly.eval(s)).1, ds.t0, ds.t1(), 1e-13);
                let xm = poly.eval(ti);
                if robot.is_foot_strike(&xm) {
                    return Integration::Impact { t: ti, x_minus: xm };
                }
            }
            let pose = robot.pose(&x1, cache);
            *min_foot = min_foot.min(pose.swing_foot_height);
            if let Some(reason) = self.fall(&x1, &pose) {
                return Integration::Failed(Outcome::Fell {
                    t: ds.t1(),
                    cause: reason,
                });
            }
            t = ds.t1();
            x = x1;
            k = k1;
            (a0, g0) = (a1, g1);
        }
        Integration::Reached(x)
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
        let h = 1.0 / self.config.sample_rate;
        let mut sensor = Sensor::new(self.config.sensor, self.robot.gear_ratio());
        let mut ig = Dopri5::<R::State>::new(self.config.tolerances, h);
        let mut cache = R::Cache::default();
        let uses_vel = match &self.feedback {
            Feedback::Observer(o) => o.uses_velocities(),
            Feedback::TrueState => true,
        };
        let io = self.robot.orientation_index();
        // x = [q̇; q]: the orientation's velocity sits N places before its angle.
        let iv = io - self.robot.angle_indices().len();
        let cfg = self.config;
        let mut t = 0.0;
        let finish = |outcome: Outcome, done: usize, x: &R::State, xh: &R::State| RunSummary {
            outcome,
            steps_completed: done,
            final_state: *x,
            final_estimate: *xh,
        };
        let mut x = match start {
            StartAt::Swing => *x0_minus,
            StartAt::BeforeImpact => match self.robot.impact(x0_minus) {
                Some(r) => r.x_plus,
                None => return finish(Outcome::ImpactFault { t }, 0, x0_minus, x0_minus),
            },
        };
        let mut torque = R::Torque::zeros();
        self.controller.reset();
        if let Feedback::Observer(o) = &mut self.feedback {
            // A run starts from the given estimate, whatever an earlier run left.
            o.reset(x_hat0_minus);
            if start == StartAt::BeforeImpact
                && let Err(e) = o.impact(&torque, 0.0)
            {
                return finish(
                    Outcome::ObserverFault { t, cause: e.cause },
                    0,
                    &x,
                    &o.estimate(),
                );
            }
        }
        // The physical start of the current step (its previous impact); with a sampled contact
        // switch the step's samples start at the first sample after it.
        let mut t_step = t;
        let sampled_contact = cfg.sensor.contact == ContactSensing::Sampled;
        for index in 1..=steps {
            let t_start = t;
            let mut k = 0usize;
            let mut obs_since = Since::default();
            let mut ctl_since = Since::default();
            let mut switched_at = None;
            let mut last_indices = None;
            let mut max_torque = 0.0f64;
            let mut saturated = 0usize;
            let mut min_foot = f64::INFINITY;
            let mut t_sample;
            let (t_i, x_minus) = loop {
                // Sample: measure, estimate, control.
                let mut diag = ObserverDiagnostics::default();
                let xhat = match &mut self.feedback {
                    Feedback::TrueState => x,
                    Feedback::Observer(o) => {
                        if k > 0 {
                            let m = sensor.measure(t, &self.robot, &x, uses_vel);
                            if let Err(e) = o.update(&m, &torque, h) {
                                return finish(
                                    Outcome::ObserverFault { t, cause: e.cause },
                                    index - 1,
                                    &x,
                                    &o.estimate(),
                                );
                            }
                        }
                        diag = o.diagnostics();
                        o.estimate()
                    }
                };
                if matches!(self.feedback, Feedback::Observer(_))
                    && let Some(cause) = self.estimate_fault(&x, &xhat)
                {
                    return finish(Outcome::ObserverFault { t, cause }, index - 1, &x, &xhat);
                }
                if let Some(prev) = last_indices
                    && prev != diag.indices
                    && switched_at.is_none()
                {
                    switched_at = Some(t - t_start);
                }
                last_indices = Some(diag.indices);
                let out = match self.controller.torque(&xhat) {
                    Ok(o) => o,
                    Err(e) => {
                        let cause = match e {
                            ControlError::SingularDecoupling { .. } | ControlError::NonFinite => {
                                e.to_string()
                            }
                            other => other.to_string(),
                        };
                        return finish(Outcome::ControlFault { t, cause }, index - 1, &x, &xhat);
                    }
                };
                torque = out.torque;
                max_torque = max_torque.max(torque.max_abs());
                saturated += out.saturated as usize;
                let tl = t - t_start;
                let (xs, xhs) = (x.as_slice(), xhat.as_slice());
                obs_since.update(
                    angle_diff(xs[io], xhs[io]).abs() < cfg.psi_tolerance
                        && (xs[iv] - xhs[iv]).abs() < cfg.dpsi_tolerance,
                    tl,
                );
                let v_true = self.controller.outputs(&x);
                ctl_since.update(v_true.max_abs() < cfg.output_tolerance, tl);
                if hooks.wants_samples() {
                    let pose = self.robot.pose(&x, &mut cache);
                    hooks.sample(&Sample {
                        t,
                        step: index,
                        x,
                        x_hat: xhat,
                        torque,
                        v: v_true,
                        det: diag.det,
                        swing_foot_height: pose.swing_foot_height,
                    });
                }
                // Hold the torque over one period.
                t_sample = t;
                let t_next = t_start + (k + 1) as f64 * h;
                match self.integrate(&mut ig, (t, t_next), &x, &torque, &mut min_foot, &mut cache) {
                    Integration::Reached(x1) => {
                        x = x1;
                        t = t_next;
                    }
                    Integration::Impact { t: ti, x_minus } => break (ti, x_minus),
                    Integration::Failed(o) => {
                        let xh = self.current_estimate(&x);
                        return finish(o, index - 1, &x, &xh);
                    }
                }
                k += 1;
                if t - t_start > cfg.max_step_duration {
                    let xh = self.current_estimate(&x);
                    return finish(Outcome::NoImpact { t }, index - 1, &x, &xh);
                }
            };
            // Impact: the plant's, then the observer's (it senses the contact at once).
            let Some(imp) = self.robot.impact(&x_minus) else {
                return finish(
                    Outcome::ImpactFault { t: t_i },
                    index - 1,
                    &x_minus,
                    &x_minus,
                );
            };
            // The contact as the estimator learns of it: at once, or at the next sample.
            let t_sensed = if sampled_contact { t_sample + h } else { t_i };
            let xhat_minus = match &mut self.feedback {
                Feedback::TrueState => x_minus,
                Feedback::Observer(o) => match o.impact(&torque, t_sensed - t_sample) {
                    Ok(e) => e,
                    Err(e) => {
                        return finish(
                            Outcome::ObserverFault {
                                t: t_i,
                                cause: e.cause,
                            },
                            index - 1,
                            &x_minus,
                            &o.estimate(),
                        );
                    }
                },
            };
            let pose = self.robot.pose(&x_minus, &mut R::Cache::default());
            let (xs, xhs) = (x_minus.as_slice(), xhat_minus.as_slice());
            let record = StepRecord {
                index,
                t_start: t_step,
                t_impact: t_i,
                duration: t_i - t_step,
                thetadot1_minus: self.robot.stance_leg_rate(&x_minus),
                x_minus,
                x_hat_minus: xhat_minus,
                thetadot1_hat_minus: self.robot.stance_leg_rate(&xhat_minus),
                output_norm_at_impact: self.controller.outputs(&x_minus).norm2(),
                max_abs_torque: max_torque,
                saturated_samples: saturated,
                step_length: pose.step_length,
                swing_foot_height_at_impact: pose.swing_foot_height,
                min_swing_foot_height: min_foot,
                impulse: imp.impulse,
                friction_ratio: imp.friction_ratio(),
                impact_feasible: imp.is_feasible(),
                psi_error_at_impact: angle_diff(xs[io], xhs[io]),
                dpsi_error_at_impact: xs[iv] - xhs[iv],
                observer_converged_at: obs_since.0,
                controller_converged_at: ctl_since.0,
                switched_at,
            };
            hooks.step(&record);
            sensor.relabel(&self.robot);
            x = imp.x_plus;
            t = t_i;
            t_step = t_i;
            if sampled_contact && t_sensed > t_i {
                // The plant walks on, under the torque held since the last sample, until the
                // sample at which the switch is read; the next step's samples start there.
                match self.integrate(
                    &mut ig,
                    (t_i, t_sensed),
                    &x,
                    &torque,
                    &mut min_foot,
                    &mut cache,
                ) {
                    Integration::Reached(x1) => {
                        x = x1;
                        t = t_sensed;
                    }
                    Integration::Impact { t: ti, .. } => {
                        let xh = self.current_estimate(&x);
                        return finish(Outcome::ImpactFault { t: ti }, index, &x, &xh);
                    }
                    Integration::Failed(o) => {
                        let xh = self.current_estimate(&x);
                        return finish(o, index, &x, &xh);
                    }
                }
            }
        }
        let xh = self.current_estimate(&x);
        finish(Outcome::Walking, steps, &x, &xh)
    }

    /// The controller's current input: the observer's estimate, or the true state `x`.
    fn current_estimate(&self, x: &R::State) -> R::State {
        match &self.feedback {
            Feedback::TrueState => *x,
            Feedback::Observer(o) => o.estimate(),
        }
    }
}
