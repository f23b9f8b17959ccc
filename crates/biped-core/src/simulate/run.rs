//! One run of the closed loop, in phases: [`Run::start`] (the impact map on the initial state,
//! the controller and the observer restarted), then for each step [`Run::sample`] (measure,
//! estimate, control, record) and [`Run::hold`] (the plant under the held torque for one
//! period) until the foot strike, and [`Run::impact`] (the plant's impact map, the observer's,
//! the step's record). Every phase returns `Result<_, Stop>`: the run ends at the first
//! [`Stop`], and [`Run::finish`] alone turns it into the [`RunSummary`].

use super::hold::Integration;
use super::{
    ClosedLoop, ContactSensing, Dopri5, Feedback, Outcome, RunSummary, Sample, Sensor, SimHooks,
    StartAt, StepRecord,
};
use crate::observer::ObserverDiagnostics;
use crate::robots::{Impact, OdeState, Robot, angle_diff};

/// How a run ended, with the true state and the estimate its summary reports.
pub(super) struct Stop<S> {
    outcome: Outcome,
    x: S,
    x_hat: S,
}

/// A foot strike: its time and the true state just before it.
struct Strike<S> {
    t: f64,
    x_minus: S,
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

/// What a step tallies as it goes, for its [`StepRecord`].
struct Tally {
    /// Step number, from 1.
    index: usize,
    /// Time of the step's first sample (s): its impact, or with a sampled contact switch the
    /// first sample after it. The sampling clock and the convergence times count from here.
    t_start: f64,
    /// The current sample's number in the step, from 0 (the sample at its start).
    k: usize,
    /// Time of the last sample (s).
    t_sample: f64,
    /// Since when the orientation's estimation errors have been within the thresholds (`T_O`).
    obs_since: Since,
    /// Since when the controller's outputs have been within theirs (`T_C`).
    ctl_since: Since,
    /// The observer's first switch of observability indices in the step, after `t_start`.
    switched_at: Option<f64>,
    /// Largest applied torque magnitude (N·m) and the number of saturated samples.
    max_torque: f64,
    saturated: usize,
    /// Lowest swing-foot height (m).
    min_foot: f64,
}

impl Tally {
    fn new(index: usize, t_start: f64) -> Self {
        Self {
            index,
            t_start,
            k: 0,
            t_sample: t_start,
            obs_since: Since::default(),
            ctl_since: Since::default(),
            switched_at: None,
            max_torque: 0.0,
            saturated: 0,
            min_foot: f64::INFINITY,
        }
    }
}

/// A run in progress: the loop it runs, the hooks it feeds, and the plant's time, state and
/// held torque.
pub(super) struct Run<'a, R: Robot> {
    lp: &'a mut ClosedLoop<R>,
    hooks: &'a mut dyn SimHooks<R::State, R::Torque>,
    sensor: Sensor,
    ig: Dopri5<R::State>,
    /// The plant's fast-path memory for the whole run (the integrator's stages, the samples'
    /// poses).
    cache: R::Cache,
    /// Sample period (s).
    h: f64,
    /// Whether the sensor gives the observer the joint velocities.
    uses_vel: bool,
    /// Where the orientation's angle and its velocity sit in the state.
    io: usize,
    iv: usize,
    t: f64,
    x: R::State,
    torque: R::Torque,
    /// The physical start of the current step (its previous impact); with a sampled contact
    /// switch the step's samples start at the first sample after it.
    t_step: f64,
    /// Steps walked: their records were handed to the hooks.
    done: usize,
}

impl<'a, R: Robot> Run<'a, R> {
    pub(super) fn new(
        lp: &'a mut ClosedLoop<R>,
        hooks: &'a mut dyn SimHooks<R::State, R::Torque>,
    ) -> Self {
        let h = 1.0 / lp.config.sample_rate;
        let io = lp.robot.orientation_index();
        Self {
            sensor: Sensor::new(lp.config.sensor, lp.robot.gear_ratio()),
            ig: Dopri5::new(lp.config.tolerances, h),
            cache: R::Cache::default(),
            h,
            uses_vel: lp.feedback.uses_velocities(),
            io,
            // x = [q̇; q]: the orientation's velocity sits N places before its angle.
            iv: io - lp.robot.angle_indices().len(),
            t: 0.0,
            x: R::State::zeros(),
            torque: R::Torque::zeros(),
            t_step: 0.0,
            done: 0,
            lp,
            hooks,
        }
    }

    /// Walks `steps` steps from `x0` and `x_hat0` taken where `start` says, and summarises.
    pub(super) fn run(
        mut self,
        start: StartAt,
        x0: &R::State,
        x_hat0: &R::State,
        steps: usize,
    ) -> RunSummary<R::State> {
        let walked = self.walk(start, x0, x_hat0, steps);
        let stop = walked.err().unwrap_or_else(|| self.stop(Outcome::Walking));
        self.finish(stop)
    }

    fn walk(
        &mut self,
        start: StartAt,
        x0: &R::State,
        x_hat0: &R::State,
        steps: usize,
    ) -> Result<(), Stop<R::State>> {
        self.start(start, x0, x_hat0)?;
        for index in 1..=steps {
            let mut tally = Tally::new(index, self.t);
            let strike = loop {
                self.sample(&mut tally)?;
                if let Some(strike) = self.hold(&mut tally)? {
                    break strike;
                }
            };
            self.impact(&tally, &strike)?;
        }
        Ok(())
    }

    /// The summary of a run that ended at `stop`.
    fn finish(self, stop: Stop<R::State>) -> RunSummary<R::State> {
        RunSummary {
            outcome: stop.outcome,
            steps_completed: self.done,
            final_state: stop.x,
            final_estimate: stop.x_hat,
        }
    }

    /// A stop at the current state and the controller's current input (the observer's
    /// estimate as it stands: after a failed update, the one the observer kept).
    fn stop(&self, outcome: Outcome) -> Stop<R::State> {
        Stop {
            outcome,
            x: self.x,
            x_hat: self.lp.feedback.estimate(&self.x),
        }
    }

    /// The run's start: the true state through the impact map (unless it starts inside a
    /// step), the controller restarted, the observer restarted from `x_hat0` (whatever an
    /// earlier run left) and, before an impact, through its own impact map.
    fn start(
        &mut self,
        start: StartAt,
        x0: &R::State,
        x_hat0: &R::State,
    ) -> Result<(), Stop<R::State>> {
        self.x = match start {
            StartAt::Swing => *x0,
            StartAt::BeforeImpact => match self.lp.robot.impact(x0) {
                Some(r) => r.x_plus,
                None => {
                    return Err(Stop {
                        outcome: Outcome::ImpactFault { t: self.t },
                        x: *x0,
                        x_hat: *x0,
                    });
                }
            },
        };
        self.lp.controller.reset();
        if let Feedback::Observer(o) = &mut self.lp.feedback {
            o.reset(x_hat0);
            if start == StartAt::BeforeImpact
                && let Err(e) = o.impact(&self.torque, 0.0)
            {
                let (t, cause) = (self.t, e.cause);
                return Err(self.stop(Outcome::ObserverFault { t, cause }));
            }
        }
        Ok(())
    }

    /// One sample: measure, estimate, control; the step's tallies and the hooks' sample.
    fn sample(&mut self, tally: &mut Tally) -> Result<(), Stop<R::State>> {
        let (xhat, diag) = self.observe(tally.k)?;
        if diag.switched && tally.switched_at.is_none() {
            tally.switched_at = Some(self.t - tally.t_start);
        }
        let out = match self.lp.controller.torque(&xhat) {
            Ok(out) => out,
            Err(e) => {
                let (t, cause) = (self.t, e.to_string());
                return Err(self.stop(Outcome::ControlFault { t, cause }));
            }
        };
        self.torque = out.torque;
        tally.max_torque = tally.max_torque.max(self.torque.max_abs());
        tally.saturated += out.saturated as usize;
        let cfg = &self.lp.config;
        let tl = self.t - tally.t_start;
        let (xs, xhs) = (self.x.as_slice(), xhat.as_slice());
        let (io, iv) = (self.io, self.iv);
        tally.obs_since.update(
            angle_diff(xs[io], xhs[io]).abs() < cfg.psi_tolerance
                && (xs[iv] - xhs[iv]).abs() < cfg.dpsi_tolerance,
            tl,
        );
        let v_true = self.lp.controller.outputs(&self.x);
        tally
            .ctl_since
            .update(v_true.max_abs() < cfg.output_tolerance, tl);
        if self.hooks.wants_samples() {
            let pose = self.lp.robot.pose(&self.x, &mut self.cache);
            self.hooks.sample(&Sample {
                t: self.t,
                step: tally.index,
                x: self.x,
                x_hat: xhat,
                torque: self.torque,
                v: v_true,
                diagnostics: diag,
                swing_foot_height: pose.swing_foot_height,
            });
        }
        Ok(())
    }

    /// The controller's input at sample `k` of the step and the observer's diagnostics: the
    /// true state, or the observer's estimate once it has read the sensor (from the step's
    /// second sample: at the first the observer has just applied the impact map), refused if
    /// it has diverged ([`ClosedLoop::estimate_fault`]).
    fn observe(&mut self, k: usize) -> Result<(R::State, ObserverDiagnostics), Stop<R::State>> {
        let Feedback::Observer(o) = &mut self.lp.feedback else {
            return Ok((self.x, ObserverDiagnostics::NONE));
        };
        if k > 0 {
            let m = self
                .sensor
                .measure(self.t, &self.lp.robot, &self.x, self.uses_vel);
            if let Err(e) = o.update(&m, &self.torque, self.h) {
                let (t, cause) = (self.t, e.cause);
                return Err(self.stop(Outcome::ObserverFault { t, cause }));
            }
        }
        let (diag, xhat) = (o.diagnostics(), o.estimate());
        match self.lp.estimate_fault(&self.x, &xhat) {
            None => Ok((xhat, diag)),
            Some(cause) => Err(self.stop(Outcome::ObserverFault { t: self.t, cause })),
        }
    }

    /// The plant under the held torque until the next sample, or a foot strike before it; a
    /// stop if the integration fails, the robot falls, or the step outlasts
    /// `max_step_duration`.
    fn hold(&mut self, tally: &mut Tally) -> Result<Option<Strike<R::State>>, Stop<R::State>> {
        tally.t_sample = self.t;
        // From the step's first sample, so that rounding does not accumulate over a step.
        let t_next = tally.t_start + (tally.k + 1) as f64 * self.h;
        let span = (self.t, t_next);
        let held = self.lp.integrate(
            &mut self.ig,
            span,
            &self.x,
            &self.torque,
            &mut tally.min_foot,
            &mut self.cache,
        );
        match held {
            Integration::Reached(x1) => {
                self.x = x1;
                self.t = t_next;
            }
            Integration::Impact { t, x_minus } => return Ok(Some(Strike { t, x_minus })),
            Integration::Failed(outcome) => return Err(self.stop(outcome)),
        }
        tally.k += 1;
        if self.t - tally.t_start > self.lp.config.max_step_duration {
            return Err(self.stop(Outcome::NoImpact { t: self.t }));
        }
        Ok(None)
    }

    /// The foot strike: the plant's impact map, then the observer's (when it senses
    /// the contact), the step's record, and with a sampled contact switch the plant on to the
    /// sample that reads it.
    fn impact(&mut self, tally: &Tally, strike: &Strike<R::State>) -> Result<(), Stop<R::State>> {
        let (t_i, x_minus) = (strike.t, &strike.x_minus);
        let Some(imp) = self.lp.robot.impact(x_minus) else {
            return Err(Stop {
                outcome: Outcome::ImpactFault { t: t_i },
                x: *x_minus,
                x_hat: *x_minus,
            });
        };
        let sampled_contact = self.lp.config.sensor.contact == ContactSensing::Sampled;
        // The contact as the estimator learns of it: at once, or at the next sample.
        let t_sensed = if sampled_contact {
            tally.t_sample + self.h
        } else {
            t_i
        };
        let xhat_minus = match &mut self.lp.feedback {
            Feedback::TrueState => *x_minus,
            Feedback::Observer(o) => match o.impact(&self.torque, t_sensed - tally.t_sample) {
                Ok(e) => e,
                Err(e) => {
                    return Err(Stop {
                        outcome: Outcome::ObserverFault {
                            t: t_i,
                            cause: e.cause,
                        },
                        x: *x_minus,
                        x_hat: o.estimate(),
                    });
                }
            },
        };
        let record = self.record(tally, t_i, x_minus, &xhat_minus, &imp);
        self.hooks.step(&record);
        self.done = tally.index;
        self.sensor.relabel(&self.lp.robot);
        self.x = imp.x_plus;
        self.t = t_i;
        self.t_step = t_i;
        if sampled_contact && t_sensed > t_i {
            self.until_sensed(tally.min_foot, t_sensed)?;
        }
        Ok(())
    }

    /// With a sampled contact switch, the plant walks on from the impact under the torque held
    /// since the last sample, until the sample at which the switch is read (`t_sensed`); the
    /// next step's samples start there.
    fn until_sensed(&mut self, mut min_foot: f64, t_sensed: f64) -> Result<(), Stop<R::State>> {
        let held = self.lp.integrate(
            &mut self.ig,
            (self.t, t_sensed),
            &self.x,
            &self.torque,
            &mut min_foot,
            &mut self.cache,
        );
        match held {
            Integration::Reached(x1) => {
                self.x = x1;
                self.t = t_sensed;
                Ok(())
            }
            Integration::Impact { t, .. } => Err(self.stop(Outcome::ImpactFault { t })),
            Integration::Failed(outcome) => Err(self.stop(outcome)),
        }
    }

    /// The record of the step that ended at `t_i` with `x⁻`, `x̂⁻` and the impact `imp`.
    fn record(
        &self,
        tally: &Tally,
        t_i: f64,
        x_minus: &R::State,
        xhat_minus: &R::State,
        imp: &Impact<R::State>,
    ) -> StepRecord<R::State> {
        let robot = &self.lp.robot;
        let pose = robot.pose(x_minus, &mut R::Cache::default());
        let (xs, xhs) = (x_minus.as_slice(), xhat_minus.as_slice());
        let (io, iv) = (self.io, self.iv);
        // What does not apply is `None`, not a number: no estimate on the true state, no
        // torque on a robot without actuators.
        let estimated = matches!(self.lp.feedback, Feedback::Observer(_));
        let actuated = !self.torque.as_slice().is_empty();
        StepRecord {
            index: tally.index,
            t_start: self.t_step,
            t_impact: t_i,
            duration: t_i - self.t_step,
            thetadot1_minus: robot.stance_leg_rate(x_minus),
            x_minus: *x_minus,
            x_hat_minus: *xhat_minus,
            thetadot1_hat_minus: robot.stance_leg_rate(xhat_minus),
            output_norm_at_impact: self.lp.controller.outputs(x_minus).norm2(),
            max_abs_torque: actuated.then_some(tally.max_torque),
            saturated_samples: tally.saturated,
            step_length: pose.step_length,
            swing_foot_height_at_impact: pose.swing_foot_height,
            min_swing_foot_height: tally.min_foot,
            impulse: imp.impulse,
            friction_ratio: imp.friction_ratio(),
            impact_feasible: imp.is_feasible(),
            psi_error_at_impact: estimated.then(|| angle_diff(xs[io], xhs[io])),
            dpsi_error_at_impact: estimated.then(|| xs[iv] - xhs[iv]),
            observer_converged_at: tally.obs_since.0.filter(|_| estimated),
            controller_converged_at: tally.ctl_since.0,
            switched_at: tally.switched_at,
        }
    }
}
