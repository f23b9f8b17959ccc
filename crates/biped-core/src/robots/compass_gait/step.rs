//! One passive step: the swing flow from a post-impact state to the next foot collision, the
//! event located on the integrator's dense output, then the impact map. This is the
//! step-to-step (Poincaré) map of the passive walker on the section just after the impacts.

use super::{CompassGait, CompassGaitError, CompassImpact, CompassState, STATE_NAMES};
use crate::simulate::dopri::{Dopri5, Tolerances, find_root};

/// Longest passive step searched for a collision (s). The default walker's steps last about
/// 0.73 s; a walker that neither steps nor falls within this time (e.g. balanced on its stance
/// leg) is reported as [`CompassGaitError::NoImpact`].
pub const MAX_STEP_DURATION: f64 = 10.0;

/// Absolute time tolerance of the event location on the dense output (s).
const EVENT_TIME_TOL: f64 = 1e-14;

/// First trial step of the integrator (s); the error control adapts it at once.
const FIRST_STEP: f64 = 1e-3;

/// The result of [`CompassGait::passive_step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassiveStep {
    /// The state just before the collision, `[θ̇_st, θ̇_sw, θ_st, θ_sw]`, on the guard.
    pub x_minus: CompassState,
    /// Duration of the step, from the initial state to the collision (s).
    pub period: f64,
    /// Distance along the ramp from the stance foot to the swing foot at the collision (m).
    pub step_length: f64,
    /// The impact map at `x_minus`; `impact.x_plus` starts the next step.
    pub impact: CompassImpact<f64>,
    /// Right-hand-side evaluations the integrator used.
    pub evaluations: u64,
}

impl CompassGait {
    /// Integrates one passive step (`tau = 0`) from `x_plus` (normally a post-impact state)
    /// until the guard [`Self::guard`] crosses zero upward, as Drake's witness function
    /// `FootCollision` does (positive then non-positive), then applies [`Self::impact`].
    ///
    /// The integrator is [`Dopri5`] with the given tolerances; the crossing is detected on
    /// accepted steps and located by [`find_root`] (Illinois) on that step's dense output, to
    /// 1e-14 s. After each accepted step without a collision the fall test [`Self::fall`] is
    /// applied.
    ///
    /// Errors: a non-finite initial state, a fall, an integration failure, no collision within
    /// [`MAX_STEP_DURATION`], or a singular impact.
    pub fn passive_step(
        &self,
        x_plus: &CompassState,
        tolerances: &Tolerances,
    ) -> Result<PassiveStep, CompassGaitError> {
        for (field, v) in STATE_NAMES.iter().zip(x_plus.iter()) {
            if !v.is_finite() {
                return Err(CompassGaitError::InvalidState {
                    field,
                    value: *v,
                    reason: "must be finite".into(),
                });
            }
        }
        if let Some(reason) = self.fall(x_plus) {
            return Err(CompassGaitError::Fell { t: 0.0, reason });
        }
        let mut f = |_t: f64, x: &CompassState| self.drift(x);
        let mut ig = Dopri5::<CompassState>::new(*tolerances, FIRST_STEP);
        let mut t = 0.0;
        let mut x = *x_plus;
        let mut k = f(t, &x);
        let mut g0 = self.guard(&x);
        while t < MAX_STEP_DURATION {
            let (ds, k1) = ig.step(&mut f, t, &x, &k, MAX_STEP_DURATION).map_err(|e| {
                CompassGaitError::IntegrationFailed {
                    t,
                    cause: e.to_string(),
                }
            })?;
            let x1 = ds.y1();
            let g1 = self.guard(&x1);
            if g0 < 0.0 && g1 >= 0.0 {
                let poly = ds.polynomial();
                let ti = find_root(
                    |s| self.guard(&poly.eval(s)),
                    ds.t0,
                    ds.t1(),
                    EVENT_TIME_TOL,
                );
                let x_minus = poly.eval(ti);
                let impact = self
                    .impact(&x_minus)
                    .ok_or(CompassGaitError::SingularImpact { t: ti })?;
                return Ok(PassiveStep {
                    x_minus,
                    period: ti,
                    step_length: impact.step_length,
                    impact,
                    evaluations: ig.evaluations() + 1,
                });
            }
            if let Some(reason) = self.fall(&x1) {
                return Err(CompassGaitError::Fell { t: ds.t1(), reason });
            }
            t = ds.t1();
            x = x1;
            k = k1;
            g0 = g1;
        }
        Err(CompassGaitError::NoImpact {
            duration: MAX_STEP_DURATION,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::CompassGaitParams;
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn a_step_from_drakes_initial_condition_ends_on_the_guard() {
        let m = CompassGait::drake();
        // Drake's examples/compass_gait/simulate.cc: stance 0, swing 0, 0.4, -2.0 rad/s.
        let x0 = CompassState::new(0.4, -2.0, 0.0, 0.0);
        let s = m.passive_step(&x0, &Tolerances::tight()).unwrap();
        assert!(m.guard(&s.x_minus).abs() < 1e-12, "{}", m.guard(&s.x_minus));
        let q = Vector2::new(s.x_minus[2], s.x_minus[3]);
        assert!(m.swing_foot_height(&q).abs() < 1e-12);
        assert!(s.x_minus[3] < s.x_minus[2], "swing foot in front");
        assert!(s.period > 0.1 && s.period < 2.0, "{}", s.period);
        assert!(s.step_length > 0.1);
        // Energy is conserved during the swing, lost in the impact.
        let e = |x: &CompassState| m.energy(&Vector2::new(x[2], x[3]), &Vector2::new(x[0], x[1]));
        assert!((e(&s.x_minus) - e(&x0)).abs() < 1e-9 * e(&x0));
        // The same state relabelled starts a second step.
        let s2 = m
            .passive_step(&s.impact.x_plus, &Tolerances::tight())
            .unwrap();
        assert!(s2.period > 0.1);
    }

    #[test]
    fn tolerances_converge() {
        // The step's end state changes little when the tolerances are tightened.
        let m = CompassGait::drake();
        let x0 = CompassState::new(1.09, 0.38, -0.22, 0.325);
        let loose = Tolerances {
            rtol: 1e-9,
            atol: 1e-9,
            h_min: 1e-14,
        };
        let a = m.passive_step(&x0, &loose).unwrap();
        let b = m.passive_step(&x0, &Tolerances::tight()).unwrap();
        assert!((a.x_minus - b.x_minus).amax() < 1e-7);
        assert!((a.period - b.period).abs() < 1e-7);
        assert!(b.evaluations > a.evaluations);
    }

    #[test]
    fn falls_and_bad_states_are_errors() {
        let m = CompassGait::drake();
        // Falling backwards: the stance leg rotates uphill and the hip drops.
        let back = m
            .passive_step(
                &CompassState::new(-1.5, 0.0, -0.1, 0.2),
                &Tolerances::tight(),
            )
            .unwrap_err();
        assert!(
            matches!(&back, CompassGaitError::Fell { reason, .. } if reason.contains("half a leg length")),
            "{back}"
        );
        let nan = m
            .passive_step(
                &CompassState::new(f64::NAN, 0.0, 0.0, 0.0),
                &Tolerances::tight(),
            )
            .unwrap_err();
        assert_eq!(
            nan.to_string(),
            "invalid compass-gait state component `thetadot_stance` = NaN: must be finite"
        );
        let low = m
            .passive_step(&CompassState::new(0.0, 0.0, 1.3, 0.0), &Tolerances::tight())
            .unwrap_err();
        assert!(matches!(low, CompassGaitError::Fell { t, .. } if t == 0.0));
    }

    #[test]
    fn flat_ground_steps_lose_energy() {
        // With no slope the walker cannot regain what the impacts dissipate: successive
        // steps from the same kind of state get slower until it falls or stops stepping.
        let m = CompassGait::new(CompassGaitParams {
            slope: 0.0,
            ..Default::default()
        })
        .unwrap();
        let mut x = CompassState::new(1.2, 0.4, -0.25, 0.25);
        let e = |x: &CompassState| m.energy(&Vector2::new(x[2], x[3]), &Vector2::new(x[0], x[1]));
        let mut last = e(&x);
        let mut steps = 0;
        while let Ok(s) = m.passive_step(&x, &Tolerances::tight()) {
            x = s.impact.x_plus;
            let now = e(&x);
            assert!(now < last, "step {steps}: {now} >= {last}");
            last = now;
            steps += 1;
            if steps > 30 {
                break;
            }
        }
        assert!((1..=30).contains(&steps), "{steps}");
    }
}
