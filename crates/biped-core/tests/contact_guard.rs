//! The contact guard (issue 13, item 2): a step ends when the swing foot reaches the ground
//! after the step angle, as a robot meets it, not when the paper's angle condition on the true
//! orientation holds.

use biped_core::control::{ControlError, ControlOutput, Controller, DecouplingController};
use biped_core::robots::three_link::{StateVector, ThreeLinkBiped};
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{ClosedLoop, Guard, Recorder, Sample, StepRecord};
use nalgebra::Vector2;

/// The decoupling controller reading ψ off by an error that starts at `bias` and decays
/// linearly to zero over `decay` samples (an estimation error the controller cannot see, as
/// an observer that converges late in the step): it tilts the true `θ1 + θ2` by about twice
/// the error, so the swing foot is off the ground at the step angle and comes down as the
/// error vanishes. A constant error would keep the tilt, and the foot, held off the ground by
/// the mirror gait's outputs, would only rise as the stance leg turns: the robot falls.
struct Biased {
    inner: DecouplingController,
    bias: f64,
    decay: f64,
    samples: f64,
}

impl Controller<ThreeLinkBiped> for Biased {
    fn name(&self) -> &'static str {
        "biased"
    }
    fn torque(&mut self, x_hat: &StateVector) -> Result<ControlOutput<Vector2<f64>>, ControlError> {
        let mut x = *x_hat;
        x[5] += self.bias * (1.0 - self.samples / self.decay).max(0.0);
        self.samples += 1.0;
        self.inner.torque(&x)
    }
    fn outputs(&self, x: &StateVector) -> Vector2<f64> {
        self.inner.outputs(x)
    }
}

/// A walk's samples and step records.
type Walk = (
    Vec<Sample<StateVector, Vector2<f64>>>,
    Vec<StepRecord<StateVector>>,
);

fn run(guard: Guard, kind: FeedbackKind, bias: f64) -> Walk {
    let mut sc = Scenario::paper_smo();
    sc.simulation.guard = guard;
    let base = sc.closed_loop(kind).unwrap();
    let inner = DecouplingController::for_robot(&base.robot, sc.controller).unwrap();
    let mut lp = ClosedLoop {
        controller: Box::new(Biased {
            inner,
            bias,
            decay: 3000.0,
            samples: 0.0,
        }),
        ..base
    };
    let mut rec = Recorder::new(1);
    let s = lp.run(&sc.initial_true().to_vector(), 2, &mut rec);
    if rec.steps.is_empty() {
        eprintln!("{guard:?} {bias}: {}", s.outcome.describe());
    }
    (rec.samples, rec.steps)
}

#[test]
fn on_the_nominal_gait_the_contact_guard_is_the_angle_guard() {
    // The mirror gait has the swing foot at the ground at the step angle: the same impacts.
    let (_, a) = run(Guard::Angle, FeedbackKind::TrueState, 0.0);
    let (_, c) = run(Guard::Contact, FeedbackKind::TrueState, 0.0);
    assert_eq!(a.len(), 2);
    for (a, c) in a.iter().zip(&c) {
        assert!(
            (a.t_impact - c.t_impact).abs() < 1e-12,
            "{} vs {}",
            a.t_impact,
            c.t_impact
        );
    }
}

#[test]
fn a_foot_above_the_ground_at_the_step_angle_lands_later() {
    let mut lifted = false;
    for bias in [0.1, -0.1] {
        let (_, a) = run(Guard::Angle, FeedbackKind::TrueState, bias);
        let (_, c) = run(Guard::Contact, FeedbackKind::TrueState, bias);
        // The swing foot's height when the step angle is reached (the angle guard's impact).
        let h = a[0].swing_foot_height_at_impact;
        eprintln!(
            "bias {bias}: foot {h:+.2e} m at the step angle (t = {:.4} s); contact impact at t = {:.4} s, foot {:+.2e} m",
            a[0].t_impact, c[0].t_impact, c[0].swing_foot_height_at_impact
        );
        if h > 1e-3 {
            lifted = true;
            assert!(
                c[0].t_impact > a[0].t_impact + 1e-4,
                "bias {bias}: foot {h} m above the ground at the step angle, yet the contact impact at {} is not after the angle impact at {}",
                c[0].t_impact,
                a[0].t_impact
            );
            // It lands when it reaches the ground tolerance (1 mm), to the root finder's accuracy.
            let hc = c[0].swing_foot_height_at_impact;
            assert!(
                (hc - 1e-3).abs() < 1e-9,
                "bias {bias}: foot {hc} m up at the contact impact"
            );
        } else {
            // Foot at or below the ground: the step angle ends the step (scuffing).
            assert_eq!(c[0].t_impact, a[0].t_impact, "bias {bias}, foot {h}");
        }
    }
    // One of the two tilts lifts the foot: the late landing is exercised.
    assert!(
        lifted,
        "neither tilt lifts the swing foot at the step angle"
    );
}

#[test]
fn no_estimator_reads_the_guard_the_estimate_before_the_impact_is_the_same() {
    // Under the contact guard with a foot that lands late, every sample before the angle
    // guard's impact is identical bit for bit: the estimators see the sensors, not the guard.
    for entry in biped_core::scenario::OBSERVERS {
        let kind = FeedbackKind::Observer(entry);
        for bias in [0.1, -0.1] {
            let (sa, a) = run(Guard::Angle, kind, bias);
            let (sc, _) = run(Guard::Contact, kind, bias);
            let Some(t) = a.first().map(|r| r.t_impact) else {
                continue;
            };
            let before: Vec<_> = sa.iter().filter(|p| p.t < t).collect();
            assert!(!before.is_empty());
            for (p, q) in before.iter().zip(&sc) {
                assert_eq!(p.t, q.t, "{}", entry.name);
                assert_eq!(p.x_hat, q.x_hat, "{} at t = {}", entry.name, p.t);
            }
        }
    }
}

#[test]
fn a_sampled_contact_switch_keeps_one_sample_clock_and_every_observer_walks() {
    // Sensed at the first sample after the impact, the contact no longer restarts the sample
    // clock at the impact instant: every sample is on the one grid k/f of the controller.
    use biped_core::simulate::ContactSensing;
    for entry in biped_core::scenario::OBSERVERS {
        let kind = FeedbackKind::Observer(entry);
        let mut sc = Scenario::builtin(entry.scenario).unwrap();
        sc.simulation.sensor.contact = ContactSensing::Sampled;
        let mut lp = sc.closed_loop(kind).unwrap();
        let mut rec = Recorder::new(1);
        let s = lp.run(&sc.initial_true().to_vector(), 10, &mut rec);
        assert_eq!(
            s.steps_completed,
            10,
            "{}: {}",
            entry.name,
            s.outcome.describe()
        );
        let f = sc.simulation.sample_rate;
        for p in &rec.samples {
            let k = p.t * f;
            assert!(
                (k - k.round()).abs() < 1e-6,
                "{}: sample at t = {} off the grid",
                entry.name,
                p.t
            );
        }
        // The impacts fall between samples, and each step's record is physical: it lasts from
        // impact to impact.
        let off_grid = rec.steps.iter().filter(|r| {
            let k = r.t_impact * f;
            (k - k.round()).abs() > 1e-6
        });
        assert!(off_grid.count() > 5, "{}", entry.name);
        for w in rec.steps.windows(2) {
            assert!((w[1].duration - (w[1].t_impact - w[0].t_impact)).abs() < 1e-12);
        }
        let last = rec.steps.last().unwrap();
        assert!(
            last.psi_error_at_impact.unwrap().abs() < 1e-2,
            "{}: e_psi {}",
            entry.name,
            last.psi_error_at_impact.unwrap()
        );
        eprintln!(
            "{}: sampled contact, e_psi at the 10th impact {:+.2e} rad",
            entry.name,
            last.psi_error_at_impact.unwrap()
        );
    }
}
