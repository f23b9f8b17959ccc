//! The hybrid, sampled-data closed loop (eq. 7 with the controller of section III and an
//! observer of section IV), with outcomes reported as values.
//!
//! The plant is integrated by an error-controlled Dormand-Prince 5(4) method with dense output;
//! the impact is the upward zero crossing of the guard `δ2 + ψ - (δ2f + ψ_d)` with the swing
//! foot ahead of the stance foot, located by root finding on the dense output. The observer
//! and controller run at a fixed sample rate with zero-order hold; the foot contact is sensed
//! at once (a contact switch), so the sampling clock restarts at each impact.

pub mod dopri;
mod sensor;

pub use dopri::{DenseStep, Dopri5, IntegrationFailure, Tolerances};
pub use sensor::{Sensor, SensorConfig};

use crate::control::{ControlError, DecouplingController, generalised};
use crate::impact::Gait;
use crate::model::trig::TrigCache;
use crate::model::{BipedModel, ModelError, State, StateVector};
use crate::observer::{ObserverDiagnostics, StateObserver};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Settings of a closed-loop run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Rate of the observer/controller loop (Hz).
    pub sample_rate: f64,
    /// A step that lasts longer than this without an impact ends the run (s).
    pub max_step_duration: f64,
    /// Coulomb friction `Γ_rot` in the hip joints of the plant (eq. 47), N·m.
    #[serde(default)]
    pub friction: f64,
    /// Integrator tolerances.
    #[serde(default)]
    pub tolerances: Tolerances,
    /// Sensor imperfections.
    #[serde(default)]
    pub sensor: SensorConfig,
    /// Convergence threshold on `|ψ - ψ̂|` (rad), the paper's `T_O` criterion.
    #[serde(default = "default_psi_tol")]
    pub psi_tolerance: f64,
    /// Convergence threshold on `|ψ̇ - ψ̂̇|` (rad/s).
    #[serde(default = "default_dpsi_tol")]
    pub dpsi_tolerance: f64,
    /// Convergence threshold on the outputs `|v_i|` (rad), the paper's `T_C` criterion.
    #[serde(default = "default_psi_tol")]
    pub output_tolerance: f64,
}

/// Largest accepted `sample_rate` (Hz).
const MAX_SAMPLE_RATE: f64 = 1e7;
/// Largest accepted `max_step_duration` (s).
const MAX_STEP_DURATION: f64 = 100.0;

fn default_psi_tol() -> f64 {
    1e-3
}
fn default_dpsi_tol() -> f64 {
    1e-2
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            sample_rate: 10_000.0,
            max_step_duration: 3.0,
            friction: 0.0,
            tolerances: Tolerances::default(),
            sensor: SensorConfig::default(),
            psi_tolerance: 1e-3,
            dpsi_tolerance: 1e-2,
            output_tolerance: 1e-3,
        }
    }
}

impl SimConfig {
    /// Refuses impossible settings, naming the field.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |field: &'static str, value: f64, reason: &str| {
            Err(ModelError::InvalidParameter {
                field,
                value,
                reason: reason.to_string(),
            })
        };
        if !(self.sample_rate > 0.0 && self.sample_rate.is_finite()) {
            return bad("sample_rate", self.sample_rate, "must be > 0 Hz and finite");
        }
        // Upper bounds that keep a run finite: a faster loop or a longer step would take hours.
        if self.sample_rate > MAX_SAMPLE_RATE {
            return bad(
                "sample_rate",
                self.sample_rate,
                "must be at most 1e7 Hz (1000 times the paper's 10 kHz)",
            );
        }
        if !(self.max_step_duration > 0.0 && self.max_step_duration.is_finite()) {
            return bad(
                "max_step_duration",
                self.max_step_duration,
                "must be > 0 s and finite",
            );
        }
        if self.max_step_duration > MAX_STEP_DURATION {
            return bad(
                "max_step_duration",
                self.max_step_duration,
                "must be at most 100 s (the paper's steps last about 0.5 s)",
            );
        }
        if !(self.friction >= 0.0 && self.friction.is_finite()) {
            return bad("friction", self.friction, "must be >= 0 N.m and finite");
        }
        let t = &self.tolerances;
        for (f, v) in [
            ("tolerances.rtol", t.rtol),
            ("tolerances.atol", t.atol),
            ("tolerances.h_min", t.h_min),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(f, v, "must be > 0 and finite");
            }
        }
        for (f, v) in [
            ("psi_tolerance", self.psi_tolerance),
            ("dpsi_tolerance", self.dpsi_tolerance),
            ("output_tolerance", self.output_tolerance),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(f, v, "must be > 0 and finite");
            }
        }
        self.sensor.validate()
    }
}

/// Where the controller's state comes from.
pub enum Feedback {
    /// The controller reads the plant's true state (the reference case).
    TrueState,
    /// The controller reads an observer's estimate; the observer reads only [`Sensor`] output.
    Observer(Box<dyn StateObserver>),
}

/// How a run ended. A fall is a result, not an error.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    /// The requested number of steps was walked.
    Walking,
    /// The robot fell: the hip dropped below half a leg length or the torso passed horizontal.
    Fell {
        /// Time (s).
        t: f64,
        /// What happened.
        reason: String,
    },
    /// No impact within `max_step_duration` (the robot stopped or walked backwards).
    NoImpact {
        /// Time (s).
        t: f64,
    },
    /// The configuration left the model's domain `(-π, π)³`.
    LeftDomain {
        /// Time (s).
        t: f64,
    },
    /// The integrator failed (step-size collapse or a non-finite value).
    IntegrationFailed {
        /// Time (s).
        t: f64,
        /// Cause.
        cause: String,
    },
    /// The controller could not compute a torque (singular decoupling matrix, non-finite
    /// estimate).
    ControlFault {
        /// Time (s).
        t: f64,
        /// Cause.
        cause: String,
    },
    /// The observer failed: singular observability map with no fallback, a non-finite estimate,
    /// or an estimated angle outside the model's domain (`|angle| ≥ π`: a diverged observer).
    ObserverFault {
        /// Time (s).
        t: f64,
        /// Cause.
        cause: String,
    },
    /// The impact map could not be solved.
    ImpactFault {
        /// Time (s).
        t: f64,
    },
}

impl Outcome {
    /// The short name used in JSON (`"walking"`, `"fell"`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::Walking => "walking",
            Outcome::Fell { .. } => "fell",
            Outcome::NoImpact { .. } => "no_impact",
            Outcome::LeftDomain { .. } => "left_domain",
            Outcome::IntegrationFailed { .. } => "integration_failed",
            Outcome::ControlFault { .. } => "control_fault",
            Outcome::ObserverFault { .. } => "observer_fault",
            Outcome::ImpactFault { .. } => "impact_fault",
        }
    }
}

/// Everything measured over one step (from one impact to the next).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepRecord {
    /// Step number, from 1.
    pub index: usize,
    /// Time at the start of the step (s).
    pub t_start: f64,
    /// Time of the impact that ends the step (s).
    pub t_impact: f64,
    /// Duration (s).
    pub duration: f64,
    /// True `θ̇1 = δ̇1 + ψ̇` just before the impact (rad/s), the abscissa of Fig. 7.
    pub thetadot1_minus: f64,
    /// True pre-impact state `[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]`.
    pub x_minus: [f64; 6],
    /// Estimated pre-impact state (the observer's estimate predicted to the contact instant;
    /// equal to `x_minus` for true-state feedback).
    pub x_hat_minus: [f64; 6],
    /// Estimated `θ̂̇1⁻ = δ̂̇1 + ψ̂̇` just before the impact (rad/s), the argument of the
    /// restricted Poincaré map λ (section IV.2.2).
    pub thetadot1_hat_minus: f64,
    /// Norm of the true outputs `h(x)` at the impact (rad).
    pub output_norm_at_impact: f64,
    /// Largest applied torque magnitude during the step (N·m).
    pub max_abs_torque: f64,
    /// Number of samples at which a torque was saturated.
    pub saturated_samples: usize,
    /// Horizontal distance between the feet at impact (m).
    pub step_length: f64,
    /// Height of the swing foot at the impact (m); zero on the mirror gait.
    pub swing_foot_height_at_impact: f64,
    /// Lowest height of the swing foot during the step (m): the scuffing of kneeless legs,
    /// ignored as in the paper.
    pub min_swing_foot_height: f64,
    /// Impulse on the new stance foot `[tangential, normal]` (N·s).
    pub impulse: [f64; 2],
    /// `|F_t| / F_n`, the friction coefficient the impact needs.
    pub friction_ratio: f64,
    /// Normal impulse positive and old stance foot lifting off.
    pub impact_feasible: bool,
    /// `ψ - ψ̂` just before the impact (rad).
    pub psi_error_at_impact: f64,
    /// `ψ̇ - ψ̂̇` just before the impact (rad/s).
    pub dpsi_error_at_impact: f64,
    /// Time after the step's start from which the estimation errors stayed below the
    /// thresholds until the impact (s), the paper's `T_O`; `None` if they never did.
    pub observer_converged_at: Option<f64>,
    /// Same for the outputs, the paper's `T_C`.
    pub controller_converged_at: Option<f64>,
    /// When the step-by-step observer switched from indices {3,3} to {4,2} (s after the start).
    pub switched_at: Option<f64>,
}

/// One recorded sample of the loop.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Step number, from 1.
    pub step: usize,
    /// True state.
    pub x: [f64; 6],
    /// Estimated state (equal to `x` for true-state feedback).
    pub x_hat: [f64; 6],
    /// Applied torques (N·m).
    pub torque: [f64; 2],
    /// True outputs `h(x)` (rad).
    pub v: [f64; 2],
    /// Observer diagnostics.
    pub det: f64,
    /// Swing foot height (m).
    pub swing_foot_height: f64,
}

/// Receives the run's data as it is produced; the default keeps nothing.
pub trait SimHooks {
    /// Whether [`SimHooks::sample`] wants to be called (building a `Sample` costs a little).
    fn wants_samples(&self) -> bool {
        true
    }
    /// Called at each sample (after the controller ran).
    fn sample(&mut self, _s: &Sample) {}
    /// Called at each impact.
    fn step(&mut self, _r: &StepRecord) {}
}

/// Hooks that keep nothing.
pub struct NoHooks;
impl SimHooks for NoHooks {
    fn wants_samples(&self) -> bool {
        false
    }
}

/// Hooks that keep every step and every `every`-th sample.
#[derive(Default)]
pub struct Recorder {
    /// Keep one sample in `every` (0: keep none).
    pub every: usize,
    /// Kept samples.
    pub samples: Vec<Sample>,
    /// All steps.
    pub steps: Vec<StepRecord>,
    count: usize,
}

impl Recorder {
    /// Keeps every step and one sample in `every` (0 for none).
    pub fn new(every: usize) -> Self {
        Self {
            every,
            ..Default::default()
        }
    }
}

impl SimHooks for Recorder {
    fn wants_samples(&self) -> bool {
        self.every > 0
    }
    fn sample(&mut self, s: &Sample) {
        if self.every > 0 && self.count.is_multiple_of(self.every) {
            self.samples.push(*s);
        }
        self.count += 1;
    }
    fn step(&mut self, r: &StepRecord) {
        self.steps.push(r.clone());
    }
}

/// The summary of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSummary {
    /// How it ended.
    pub outcome: Outcome,
    /// Steps completed.
    pub steps_completed: usize,
    /// True state at the end of the run (post-impact if it ended on an impact).
    pub final_state: [f64; 6],
    /// Estimated state at the end.
    pub final_estimate: [f64; 6],
}

/// The period-one limit cycle read off the last two steps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LimitCycle {
    /// `θ̇1⁻` on the cycle (rad/s).
    pub thetadot1_minus: f64,
    /// Step period (s).
    pub period: f64,
    /// Step length (m).
    pub step_length: f64,
    /// Mean walking speed (m/s).
    pub speed: f64,
}

impl LimitCycle {
    /// A period-one cycle if the last two steps' `θ̇1⁻` differ by less than `tol` (rad/s).
    pub fn detect(steps: &[StepRecord], tol: f64) -> Option<Self> {
        let n = steps.len();
        if n < 2 {
            return None;
        }
        let (a, b) = (&steps[n - 2], &steps[n - 1]);
        ((a.thetadot1_minus - b.thetadot1_minus).abs() < tol).then(|| LimitCycle {
            thetadot1_minus: b.thetadot1_minus,
            period: b.duration,
            step_length: b.step_length,
            speed: b.step_length / b.duration,
        })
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

/// The closed loop: plant, sensor, observer (or true-state feedback) and controller.
pub struct ClosedLoop {
    /// The plant's model (also the observer's and controller's: no model mismatch except the
    /// friction, which only the plant has).
    pub model: BipedModel,
    /// The gait's set points and guard.
    pub gait: Gait,
    /// The controller.
    pub controller: DecouplingController,
    /// The feedback path.
    pub feedback: Feedback,
    /// Run settings.
    pub config: SimConfig,
}

/// The index (3, 4 or 5) of the first angle of `x` outside the model's domain `|angle| < π`.
fn angle_outside_domain(x: &StateVector) -> Option<usize> {
    (3..6).find(|&i| x[i].abs() >= std::f64::consts::PI)
}

/// Why an estimate cannot be used, if it cannot: not finite, or an angle outside the model's
/// domain `|δ̂1|, |δ̂2|, |ψ̂| < π` (the same domain as the plant's). A diverged observer (its
/// estimate tens of radians off, e.g. Proposition 2 with a threshold so small that the inverse
/// Jacobian blows up near the singularity) is reported as such rather than fed to the
/// controller, whose trigonometry would silently wrap it.
fn estimate_fault(e: &StateVector) -> Option<String> {
    if !e.iter().all(|v| v.is_finite()) {
        return Some("non-finite estimate".into());
    }
    let names = ["delta1", "delta2", "psi"];
    angle_outside_domain(e).map(|i| {
        format!(
            "estimate left the model's domain: {}_hat = {:.3} rad (|angle| must stay below pi)",
            names[i - 3],
            e[i]
        )
    })
}

enum Integration {
    Reached(StateVector),
    Impact { t: f64, x_minus: StateVector },
    Failed(Outcome),
}

impl ClosedLoop {
    fn plant_flow(
        &self,
        x: &StateVector,
        torque: &Vector2<f64>,
        trig: &mut TrigCache,
    ) -> StateVector {
        let mut tau = generalised(torque);
        let f = self.config.friction;
        if f > 0.0 {
            // Eq. (47): Coulomb friction opposes the relative joint velocities.
            tau[0] -= f * sign0(x[0]);
            tau[1] -= f * sign0(x[1]);
        }
        self.model.flow_cached(x, &tau, trig)
    }

    /// Checks for a fall at `x`; `k` are its kinematics (shared with the foot-height record).
    fn fall_check(&self, x: &StateVector, k: &crate::model::Kinematics, t: f64) -> Option<Outcome> {
        if angle_outside_domain(x).is_some() {
            return Some(Outcome::LeftDomain { t });
        }
        if k.hip[1] < 0.5 * self.model.params.l1 {
            return Some(Outcome::Fell {
                t,
                reason: format!("hip height {:.3} m below half a leg length", k.hip[1]),
            });
        }
        if x[5].abs() >= std::f64::consts::FRAC_PI_2 {
            return Some(Outcome::Fell {
                t,
                reason: format!("torso angle {:.3} rad past horizontal", x[5]),
            });
        }
        None
    }

    /// Integrates the plant from `x0` at `t0` to `t1` under a held torque, stopping at an impact.
    fn integrate(
        &self,
        ig: &mut Dopri5<6>,
        (t0, t1): (f64, f64),
        x0: &StateVector,
        torque: &Vector2<f64>,
        min_foot: &mut f64,
        trig: &mut TrigCache,
    ) -> Integration {
        // One cache serves the stages, the step-end kinematics and the next samples: the anchor
        // moves only when an angle has moved 1/64 rad from it (about 50 samples of walking).
        let guard = |x: &StateVector| self.gait.guard(&Vector3::new(x[3], x[4], x[5]));
        let mut t = t0;
        let mut x = *x0;
        let mut k = self.plant_flow(&x, torque, trig);
        let mut g0 = guard(&x);
        while t < t1 {
            let mut f = |_t: f64, x: &StateVector| self.plant_flow(x, torque, trig);
            let (ds, k1) = match ig.step(&mut f, t, &x, &k, t1) {
                Ok(r) => r,
                Err(e) => {
                    return Integration::Failed(Outcome::IntegrationFailed {
                        t,
                        cause: format!("{e:?}"),
                    });
                }
            };
            let x1 = ds.y1();
            let g1 = guard(&x1);
            if g0 < 0.0 && g1 >= 0.0 {
                let ti = dopri::find_root(|s| guard(&ds.eval(s)), ds.t0, ds.t1(), 1e-13);
                let xm = ds.eval(ti);
                let ahead = self
                    .model
                    .kinematics(&Vector3::new(xm[3], xm[4], xm[5]))
                    .swing_foot[0]
                    > 0.0;
                if ahead {
                    return Integration::Impact { t: ti, x_minus: xm };
                }
            }
            let kin = self
                .model
                .kinematics_cached(&Vector3::new(x1[3], x1[4], x1[5]), trig);
            *min_foot = min_foot.min(kin.swing_foot[1]);
            if let Some(o) = self.fall_check(&x1, &kin, ds.t1()) {
                return Integration::Failed(o);
            }
            t = ds.t1();
            x = x1;
            k = k1;
            g0 = g1;
        }
        Integration::Reached(x)
    }

    /// Runs the loop from the paper's kind of initial condition: the true and estimated states
    /// just *before* an impact (section IV.2.2, Fig. 6; see `docs/conventions.md`). The impact
    /// map is applied to both (the observer holds its initial estimate), then `steps` steps are
    /// walked.
    pub fn run(&mut self, x0_minus: &State, steps: usize, hooks: &mut dyn SimHooks) -> RunSummary {
        let h = 1.0 / self.config.sample_rate;
        let mut sensor = Sensor::new(self.config.sensor, self.model.params.gear_ratio);
        let mut ig = Dopri5::<6>::new(self.config.tolerances, h);
        let mut trig = TrigCache::new();
        let mut ctl_trig = TrigCache::new();
        let uses_vel = match &self.feedback {
            Feedback::Observer(o) => o.uses_velocities(),
            Feedback::TrueState => true,
        };
        let mut t = 0.0;
        let finish =
            |outcome: Outcome, done: usize, x: &StateVector, xh: &StateVector| RunSummary {
                outcome,
                steps_completed: done,
                final_state: State::from_vector(x).to_paper(),
                final_estimate: State::from_vector(xh).to_paper(),
            };
        let mut x = match self.model.impact(&x0_minus.to_vector()) {
            Some(r) => r.x_plus,
            None => {
                let xv = x0_minus.to_vector();
                return finish(Outcome::ImpactFault { t }, 0, &xv, &xv);
            }
        };
        let mut torque = Vector2::zeros();
        // A run starts from the observer's initial estimate, whatever an earlier run left.
        if let Feedback::Observer(o) = &mut self.feedback {
            o.reset();
        }
        if let Feedback::Observer(o) = &mut self.feedback
            && let Err(e) = o.impact(&torque, 0.0)
        {
            return finish(
                Outcome::ObserverFault { t, cause: e.cause },
                0,
                &x,
                &o.estimate(),
            );
        }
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
                            let m = sensor.measure(t, &x, uses_vel);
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
                        let e = o.estimate();
                        if let Some(cause) = estimate_fault(&e) {
                            return finish(Outcome::ObserverFault { t, cause }, index - 1, &x, &e);
                        }
                        e
                    }
                };
                if let Some(prev) = last_indices
                    && prev != diag.indices
                    && switched_at.is_none()
                {
                    switched_at = Some(t - t_start);
                }
                last_indices = Some(diag.indices);
                let out = match self.controller.torque_cached(&xhat, &mut ctl_trig) {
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
                max_torque = max_torque.max(torque.amax());
                saturated += out.saturated as usize;
                let tl = t - t_start;
                obs_since.update(
                    (x[5] - xhat[5]).abs() < self.config.psi_tolerance
                        && (x[2] - xhat[2]).abs() < self.config.dpsi_tolerance,
                    tl,
                );
                let v_true = self.controller.output(&x);
                ctl_since.update(v_true.amax() < self.config.output_tolerance, tl);
                if hooks.wants_samples() {
                    let qv = Vector3::new(x[3], x[4], x[5]);
                    hooks.sample(&Sample {
                        t,
                        step: index,
                        x: State::from_vector(&x).to_paper(),
                        x_hat: State::from_vector(&xhat).to_paper(),
                        torque: [torque[0], torque[1]],
                        v: [v_true[0], v_true[1]],
                        det: diag.det,
                        swing_foot_height: self.model.swing_foot_height(&qv),
                    });
                }
                // Hold the torque over one period.
                t_sample = t;
                let t_next = t_start + (k + 1) as f64 * h;
                match self.integrate(&mut ig, (t, t_next), &x, &torque, &mut min_foot, &mut trig) {
                    Integration::Reached(x1) => {
                        x = x1;
                        t = t_next;
                    }
                    Integration::Impact { t: ti, x_minus } => break (ti, x_minus),
                    Integration::Failed(o) => {
                        let xh = match &self.feedback {
                            Feedback::TrueState => x,
                            Feedback::Observer(o) => o.estimate(),
                        };
                        return finish(o, index - 1, &x, &xh);
                    }
                }
                k += 1;
                if t - t_start > self.config.max_step_duration {
                    let xh = match &self.feedback {
                        Feedback::TrueState => x,
                        Feedback::Observer(o) => o.estimate(),
                    };
                    return finish(Outcome::NoImpact { t }, index - 1, &x, &xh);
                }
            };
            // Impact: the plant's, then the observer's (it senses the contact at once).
            let Some(imp) = self.model.impact(&x_minus) else {
                return finish(
                    Outcome::ImpactFault { t: t_i },
                    index - 1,
                    &x_minus,
                    &x_minus,
                );
            };
            let xhat_minus = match &mut self.feedback {
                Feedback::TrueState => x_minus,
                Feedback::Observer(o) => match o.impact(&torque, t_i - t_sample) {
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
            let qm = Vector3::new(x_minus[3], x_minus[4], x_minus[5]);
            let kin = self.model.kinematics(&qm);
            let sm = State::from_vector(&x_minus);
            let shm = State::from_vector(&xhat_minus);
            let record = StepRecord {
                index,
                t_start,
                t_impact: t_i,
                duration: t_i - t_start,
                thetadot1_minus: sm.theta1_dot(),
                x_minus: sm.to_paper(),
                x_hat_minus: shm.to_paper(),
                thetadot1_hat_minus: shm.theta1_dot(),
                output_norm_at_impact: self.controller.output(&x_minus).norm(),
                max_abs_torque: max_torque,
                saturated_samples: saturated,
                step_length: kin.swing_foot[0],
                swing_foot_height_at_impact: kin.swing_foot[1],
                min_swing_foot_height: min_foot,
                impulse: [imp.impulse[0], imp.impulse[1]],
                friction_ratio: imp.friction_ratio(),
                impact_feasible: imp.is_feasible(),
                psi_error_at_impact: x_minus[5] - xhat_minus[5],
                dpsi_error_at_impact: x_minus[2] - xhat_minus[2],
                observer_converged_at: obs_since.0,
                controller_converged_at: ctl_since.0,
                switched_at,
            };
            hooks.step(&record);
            x = imp.x_plus;
            t = t_i;
        }
        let xh = match &self.feedback {
            Feedback::TrueState => x,
            Feedback::Observer(o) => o.estimate(),
        };
        finish(Outcome::Walking, steps, &x, &xh)
    }
}

/// `sign` with `sign(0) = 0`.
fn sign0(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}
