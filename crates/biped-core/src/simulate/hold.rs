//! The plant between two samples: integrated under the held torque by [`Dopri5`], the step's
//! event located on the dense output, the swing foot and the fall criteria watched at every
//! integrator step, the run's work budget kept.

use super::dopri::{self, Dopri5};
use super::{ClosedLoop, Guard, Outcome};
use crate::robots::Robot;

/// How an integration over one hold ended.
pub(super) enum Integration<S> {
    /// The end of the hold, with the state there.
    Reached(S),
    /// A foot strike before it, at `t`, with the state just before it.
    Impact {
        /// Time of the strike (s).
        t: f64,
        /// The true state just before it.
        x_minus: S,
    },
    /// The run ends here: an integration failure or a fall.
    Failed(Outcome),
}

/// The step's event function: the robot's guard, or with the contact guard `min(guard, tol -
/// swing foot height)`, which becomes >= 0 at the first instant both the step angle is reached
/// and the foot is within `tol` of the ground. Its own cache, so locating an event does not
/// disturb the flow's.
struct StepEvent<'r, R: Robot> {
    robot: &'r R,
    contact: bool,
    tol: f64,
    cache: R::Cache,
}

impl<'r, R: Robot> StepEvent<'r, R> {
    fn new(lp: &'r ClosedLoop<R>) -> Self {
        Self {
            robot: &lp.robot,
            contact: lp.config.guard == Guard::Contact,
            tol: lp.config.ground_tolerance,
            cache: R::Cache::default(),
        }
    }

    /// `(guard, event)` at `x`: the event is the guard itself with the angle guard.
    fn at(&mut self, x: &R::State) -> (f64, f64) {
        let a = self.robot.guard(x);
        if self.contact {
            let h = self.robot.pose(x, &mut self.cache).swing_foot_height;
            (a, a.min(self.tol - h))
        } else {
            (a, a)
        }
    }
}

impl<R: Robot> ClosedLoop<R> {
    /// Integrates the plant from `x0` at `t0` to `t1` under a held torque, stopping at an impact.
    /// `min_foot` keeps the lowest swing-foot height seen.
    pub(super) fn integrate(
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
        let mut event = StepEvent::new(self);
        let (mut a0, mut g0) = event.at(&x);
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
            if let Some(over) = self.over_budget(ig, ds.t1(), (t0, t1)) {
                return Integration::Failed(over);
            }
            let x1 = ds.y1();
            let (a1, g1) = event.at(&x1);
            // A guard on angles is 2π-periodic (wrapped): its jump of about 2π at the wrap is
            // not a crossing; one integrator step moves it far less than π.
            if g0 < 0.0 && g1 >= 0.0 && (a1 - a0).abs() < std::f64::consts::PI {
                let poly = ds.polynomial();
                let ti = dopri::find_root(|s| event.at(&poly.eval(s)).1, ds.t0, ds.t1(), 1e-13);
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

    /// The work budget, counted from the run's start, exceeded by an integrator step ending at
    /// `t_end` of the hold `(t0, t1)`: a joint chattering in friction or a stiff state would
    /// otherwise crawl without reaching `h_min`.
    fn over_budget(
        &self,
        ig: &Dopri5<R::State>,
        t_end: f64,
        (t0, t1): (f64, f64),
    ) -> Option<Outcome> {
        let used = ig.evaluations() as f64;
        let allowed = self.config.max_evaluations_per_second * (t_end + t1 - t0);
        (used > allowed).then(|| Outcome::IntegrationFailed {
            t: t_end,
            cause: format!(
                "work budget exceeded: {used:.0} integrator evaluations by t = {t_end:.4} s, more than {:.0e} per simulated second (a stiff or chattering state; simulation.max_evaluations_per_second raises the budget)",
                self.config.max_evaluations_per_second
            ),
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
}
