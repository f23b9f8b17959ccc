//! A user's own observer, defined here outside the crate with only the public API, goes through
//! `simulate` (the closed loop), `poincare` (λ and its fixed point) and `basin` (the parallel
//! sweep): the analyses accept any observer, not only the registered ones.

use biped_core::analysis::MakeLoop;
use biped_core::analysis::basin::walk_points;
use biped_core::analysis::poincare::{lambda_map, lambda_map_with, orientation_error};
use biped_core::control::DecouplingController;
use biped_core::observer::{Measurement, ObserverDiagnostics, ObserverFault, StateObserver};
use biped_core::robots::three_link::{BipedModel, StateVector, ThreeLinkBiped};
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{ClosedLoop, Feedback, Outcome, Recorder, StartAt};
use nalgebra::{Vector2, Vector3};

/// The simplest encoder-based estimator: the measured joint angles and velocities, and ψ, ψ̇
/// predicted by the model (RK4) with no correction. Exact from an exact initial estimate;
/// keeps an initial orientation error forever.
struct Predictor {
    model: BipedModel,
    x0: StateVector,
    x: StateVector,
}

impl Predictor {
    fn predict(&self, x: &StateVector, torque: &Vector2<f64>, dt: f64) -> StateVector {
        let tau = Vector3::new(torque[0], torque[1], 0.0);
        let f = |x: &StateVector| self.model.flow(x, &tau);
        let k1 = f(x);
        let k2 = f(&(x + k1 * (dt / 2.0)));
        let k3 = f(&(x + k2 * (dt / 2.0)));
        let k4 = f(&(x + k3 * dt));
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
    }
}

impl StateObserver for Predictor {
    fn name(&self) -> &'static str {
        "predictor"
    }
    fn uses_velocities(&self) -> bool {
        true
    }
    fn estimate(&self) -> StateVector {
        self.x
    }
    fn initial_estimate(&self) -> StateVector {
        self.x0
    }
    fn update(
        &mut self,
        m: &Measurement,
        torque: &Vector2<f64>,
        dt: f64,
    ) -> Result<(), ObserverFault> {
        let mut x = self.predict(&self.x, torque, dt);
        let (q, qd) = (m.q_rel(), m.qdot_rel().expect("asked for velocities"));
        x[0] = qd[0];
        x[1] = qd[1];
        x[3] = q[0];
        x[4] = q[1];
        self.x = x;
        Ok(())
    }
    fn impact(&mut self, torque: &Vector2<f64>, dt: f64) -> Result<StateVector, ObserverFault> {
        let pre = self.predict(&self.x, torque, dt);
        let r = self.model.impact(&pre).ok_or_else(|| ObserverFault {
            cause: "singular impact map".into(),
        })?;
        self.x = r.x_plus;
        Ok(pre)
    }
    fn diagnostics(&self) -> ObserverDiagnostics {
        ObserverDiagnostics::NONE
    }
    fn reset(&mut self, x_hat0: &StateVector) {
        self.x = *x_hat0;
    }
}

fn user_loop(sc: &Scenario) -> ClosedLoop<ThreeLinkBiped> {
    let robot = sc.robot().unwrap();
    let controller = DecouplingController::for_robot(&robot, sc.controller).unwrap();
    let x0 = sc.initial_estimate().to_vector();
    ClosedLoop {
        feedback: Feedback::Observer(Box::new(Predictor {
            model: robot.model().clone(),
            x0,
            x: x0,
        })),
        robot,
        controller: Box::new(controller),
        config: sc.simulation,
    }
}

#[test]
fn a_users_observer_walks_the_closed_loop() {
    // From an exact initial estimate the predictor tracks the robot to integration accuracy.
    let mut sc = Scenario::paper_smo();
    sc.initial.estimate = sc.initial.true_state;
    let mut lp = user_loop(&sc);
    let mut rec = Recorder::new(0);
    let s = lp.run(&sc.initial_true().to_vector(), 10, &mut rec);
    assert_eq!(s.outcome, Outcome::Walking);
    for r in &rec.steps {
        assert!(
            r.psi_error_at_impact.unwrap().abs() < 1e-8,
            "step {}: {}",
            r.index,
            r.psi_error_at_impact.unwrap()
        );
    }
    // With the paper's initial error (ψ - ψ̂ = -0.1047 rad) it cannot correct ψ: the error is
    // still there at every sample of the first step, however that step ends.
    let sc = Scenario::paper_smo();
    let mut lp = user_loop(&sc);
    let mut rec = Recorder::new(1);
    lp.run(&sc.initial_true().to_vector(), 1, &mut rec);
    assert!(rec.samples.len() > 100, "{} samples", rec.samples.len());
    for s in &rec.samples {
        let e = biped_core::robots::angle_diff(s.x[5], s.x_hat[5]);
        assert!(e.abs() > 1e-2, "t = {}: psi error {e}", s.t);
    }
}

#[test]
fn a_users_observer_goes_through_poincare_and_basin() {
    let sc = Scenario::paper_smo();
    let make: &MakeLoop<ThreeLinkBiped> = &|| user_loop(&sc);
    // λ with no initial orientation error: the predictor is then exact, so λ's fixed point is
    // the true-state loop's.
    let ours = lambda_map_with(
        make,
        -2.0,
        -1.2,
        9,
        &orientation_error((0.0, 0.0)),
        [0.0, 0.0],
    );
    let truth = lambda_map(&sc, FeedbackKind::TrueState, -2.0, -1.2, 9, (0.0, 0.0)).unwrap();
    let (a, b) = (ours.fixed_point.unwrap(), truth.fixed_point.unwrap());
    assert!((a - b).abs() < 1e-6, "user observer {a} vs true state {b}");
    // A small basin sweep on the user's loop, in parallel: on the manifold with no error the
    // walk approaches the true-state cycle (slowly: |λ'| is about 0.76 here); results come in
    // index order. (Walked longer, the uncorrected prediction of ψ drifts and the robot falls
    // after about 45 steps: an estimator needs a correction, which is the paper's point.)
    let cycle = b;
    let start = |i: usize| {
        let est =
            biped_core::control::zero_dynamics_point(&sc.gait, -1.6 + 0.1 * i as f64).to_vector();
        (est, est)
    };
    let walked = walk_points(make, StartAt::BeforeImpact, start, 0..3, 20, &|| {});
    assert_eq!(walked.len(), 3);
    for (o, rates) in &walked {
        assert_eq!(*o, Outcome::Walking);
        let gap = |r: &f64| (r - cycle).abs();
        assert!(gap(rates.last().unwrap()) < 1e-3, "{rates:?} vs {cycle}");
        assert!(
            gap(rates.last().unwrap()) < gap(&rates[0]),
            "{rates:?} vs {cycle}"
        );
    }
}
