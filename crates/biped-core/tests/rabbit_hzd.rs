//! RABBIT's hybrid-zero-dynamics virtual constraints (`robots::rabbit::hzd`): the Bézier curve
//! against its definition, the phase variable, the zero dynamics manifold, and its invariance
//! under the impact map (WGK 2003, Theorem 4), with the test seeing a broken invariance.

use biped_core::robots::Robot;
use biped_core::robots::rabbit::hzd::{
    Bezier, HzdError, impact_invariant, stance_leg_angle, stance_leg_angle_gradient,
    touchdown_configuration,
};
use biped_core::robots::rabbit::{Rabbit, RabbitModel, RabbitState};
use nalgebra::{SVector, Vector4};

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// Free coefficients `α_2, α_3, α_4` (degree 4) of a plausible step: the stance hip sweeping
/// from behind to ahead, the swing leg swinging through with its knee bent at mid-step, the
/// posture at impact that of the model tests (`tests/rabbit.rs`).
fn free_coefficients() -> Vec<SVector<f64, 4>> {
    vec![
        Vector4::new(3.10, 3.30, -0.05, -0.70),
        Vector4::new(3.00, 3.55, -0.03, -0.25),
        Vector4::new(2.9416, 3.5916, -0.02, -0.0854),
    ]
}

fn split(x: &RabbitState) -> (SVector<f64, 5>, SVector<f64, 5>) {
    (
        SVector::from_fn(|i, _| x[5 + i]),
        SVector::from_fn(|i, _| x[i]),
    )
}

#[test]
fn the_bezier_curve_is_its_bernstein_sum_and_its_derivative_is_exact() {
    let c = Bezier::new(vec![
        Vector4::new(1.0, -2.0, 0.5, 3.0),
        Vector4::new(0.3, 1.0, -1.0, 2.0),
        Vector4::new(-0.7, 0.2, 2.0, 1.0),
        Vector4::new(2.0, 0.0, 0.1, -1.0),
        Vector4::new(0.4, 0.9, -0.3, 0.0),
    ]);
    let m = c.degree();
    assert_eq!(m, 4);
    for k in 0..=20 {
        let s = k as f64 / 20.0;
        let sum = c
            .coefficients()
            .iter()
            .enumerate()
            .fold(Vector4::zeros(), |acc, (i, a)| {
                acc + a * (binomial(m, i) * s.powi(i as i32) * (1.0 - s).powi((m - i) as i32))
            });
        assert!((c.eval(s) - sum).amax() < 1e-14, "s = {s}");
        let h = 1e-6;
        let fd = (c.eval(s + h) - c.eval(s - h)) / (2.0 * h);
        assert!((c.derivative().eval(s) - fd).amax() < 1e-8, "s = {s}");
        let fd2 = (c.derivative().eval(s + h) - c.derivative().eval(s - h)) / (2.0 * h);
        assert!((c.derivative().derivative().eval(s) - fd2).amax() < 1e-7);
        // Dual numbers through de Casteljau give the same derivative.
        let d = c.eval(num_dual::Dual64::new(s, 1.0)).map(|v| v.eps);
        assert!((d - c.derivative().eval(s)).amax() < 1e-12);
    }
    let a = c.coefficients();
    assert_eq!(c.eval(0.0), a[0]);
    assert_eq!(c.eval(1.0), a[4]);
    assert!((c.derivative().eval(0.0) - (a[1] - a[0]) * 4.0).amax() < 1e-14);
    assert!((c.derivative().eval(1.0) - (a[4] - a[3]) * 4.0).amax() < 1e-14);
}

#[test]
fn the_phase_variable_is_the_stance_leg_angle_and_psi_enters_with_slope_one() {
    let m = RabbitModel::rabbit();
    let r = Rabbit::new(m.clone());
    let q = SVector::<f64, 5>::from_column_slice(&[2.9, 3.4, -0.1, -0.3, -0.05]);
    let g = stance_leg_angle_gradient(&m, &q);
    assert!((g[4] - 1.0).abs() < 1e-12, "∂θ/∂ψ = {}", g[4]);
    let h = 1e-6;
    for i in 0..5 {
        let mut e = SVector::<f64, 5>::zeros();
        e[i] = h;
        let fd = (stance_leg_angle(&m, &(q + e)) - stance_leg_angle(&m, &(q - e))) / (2.0 * h);
        assert!((fd - g[i]).abs() < 1e-8, "∂θ/∂q{i}: {} vs {fd}", g[i]);
    }
    // θ̇ = ∇θ · q̇ is the robot's stance-leg rate, and 2π anywhere changes nothing.
    let qd = SVector::<f64, 5>::from_column_slice(&[-1.0, 2.0, 0.5, -0.3, 0.2]);
    let mut x = RabbitState::zeros();
    for i in 0..5 {
        x[i] = qd[i];
        x[5 + i] = q[i];
    }
    assert!((g.dot(&qd) - r.stance_leg_rate(&x)).abs() < 1e-12);
    for i in 0..5 {
        let mut y = q;
        y[i] += std::f64::consts::TAU;
        assert!((stance_leg_angle(&m, &y) - stance_leg_angle(&m, &q)).abs() < 1e-12);
    }
}

#[test]
fn the_touchdown_posture_has_the_swing_foot_on_the_ground_ahead() {
    let m = RabbitModel::rabbit();
    let r = Rabbit::new(m.clone());
    let q = touchdown_configuration(&m, &free_coefficients()[2]).unwrap();
    let k = m.kinematics(&q);
    assert!(
        k.swing_foot[1].abs() < 1e-12,
        "foot height {}",
        k.swing_foot[1]
    );
    assert!(k.swing_foot[0] > 0.3, "step {}", k.swing_foot[0]);
    // The model tests' posture: ψ = -0.1 (to the coefficients' 4 digits).
    assert!((q[4] + 0.1).abs() < 1e-3, "psi {}", q[4]);
    let mut x = RabbitState::zeros();
    for i in 0..5 {
        x[5 + i] = q[i];
    }
    assert!(r.is_foot_strike(&x));
    // Legs together and straight: the foot is at the stance foot, no touchdown.
    let e = touchdown_configuration(&m, &Vector4::new(3.1, 3.1, 0.0, 0.0)).unwrap_err();
    assert!(matches!(e, HzdError::NoTouchdown { .. }), "{e}");
}

#[test]
fn the_zero_dynamics_manifold_is_invariant_under_the_impact() {
    let m = RabbitModel::rabbit();
    let r = Rabbit::new(m.clone());
    let (vc, imp) = impact_invariant(&m, &free_coefficients()).unwrap();
    assert_eq!(vc.curve().degree(), 4);
    assert!(vc.theta_minus() < vc.theta_plus(), "a forward step");
    // The impact at θ̇⁻ = -1 rad/s is feasible: the foot pushes on the ground, the old stance
    // foot lifts off.
    assert!(imp.is_feasible(), "{imp:?}");
    // On Z, every phase: y = 0, ẏ = 0, s(q) = s.
    for k in 0..=10 {
        let s = k as f64 / 10.0;
        let x = vc.state_on_zero_dynamics(s, -1.3);
        let (q, qd) = split(&x);
        assert!(
            (vc.phase(&q) - s).abs() < 1e-12,
            "phase {} vs {s}",
            vc.phase(&q)
        );
        assert!(vc.output(&q).amax() < 1e-12, "y = {}", vc.output(&q));
        assert!(vc.output_rate(&q, &qd).amax() < 1e-12);
        assert!((r.stance_leg_rate(&x) + 1.3).abs() < 1e-12);
    }
    // At the end of the step the swing foot is on the ground; through the impact, for any
    // stance-leg rate, the state lands on Z at s = 0.
    for theta_dot in [-0.5, -1.0, -1.7, -2.5] {
        let x_minus = vc.state_on_zero_dynamics(1.0, theta_dot);
        assert!(r.guard(&x_minus).abs() < 1e-12);
        let x_plus = r.impact(&x_minus).unwrap().x_plus;
        let (q, qd) = split(&x_plus);
        assert!(vc.phase(&q).abs() < 1e-12);
        assert!(vc.output(&q).amax() < 1e-12, "y+ = {}", vc.output(&q));
        let ydot = vc.output_rate(&q, &qd);
        assert!(ydot.amax() < 1e-10 * theta_dot.abs(), "ẏ+ = {ydot}");
        // And the post-impact state is the zero-dynamics state at s = 0 with its own rate.
        let back = vc.state_on_zero_dynamics(0.0, r.stance_leg_rate(&x_plus));
        assert!((back - x_plus).amax() < 1e-10, "{back} vs {x_plus}");
    }
}

#[test]
fn a_broken_invariance_is_seen() {
    // α_1 off by 0.01 rad: the post-impact output rate is no longer zero; α_0 off: the output.
    let m = RabbitModel::rabbit();
    let r = Rabbit::new(m.clone());
    let (vc, _) = impact_invariant(&m, &free_coefficients()).unwrap();
    let mut a = vc.curve().coefficients().to_vec();
    a[1][2] += 0.01;
    let x_minus = vc.state_on_zero_dynamics(1.0, -1.0);
    let x_plus = r.impact(&x_minus).unwrap().x_plus;
    let (q, qd) = split(&x_plus);
    // The same curve but α_1 moved: ẏ⁺ = -4 · 0.01 · ṡ⁺ in the stance knee.
    let moved = Bezier::new(a.clone());
    let sdot = stance_leg_angle_gradient(&m, &q).dot(&qd) / (vc.theta_minus() - vc.theta_plus());
    let d = moved.derivative().eval(0.0);
    let ydot_knee = qd[2] - d[2] * sdot;
    assert!((ydot_knee + 0.04 * sdot).abs() < 1e-10);
    assert!(ydot_knee.abs() > 1e-3, "ẏ+ {ydot_knee}");
    assert!(vc.output(&q).amax() < 1e-12);
}

#[test]
fn bad_coefficients_are_refused_by_name() {
    let m = RabbitModel::rabbit();
    let f = free_coefficients();
    assert_eq!(
        impact_invariant(&m, &f[2..]).unwrap_err(),
        HzdError::DegreeTooLow { degree: 2 }
    );
    let mut bad = f.clone();
    bad[0][3] = f64::NAN;
    let e = impact_invariant(&m, &bad).unwrap_err().to_string();
    assert!(e.contains("alpha_2[3]"), "{e}");
    // A step that ends with the swing leg behind the stance leg, mirrored: backwards.
    let mut back = f.clone();
    back[2] = Vector4::new(3.5916, 2.9416, -0.0854, -0.02);
    let e = impact_invariant(&m, &back).unwrap_err();
    assert!(
        matches!(
            e,
            HzdError::NotMonotone { .. } | HzdError::NoTouchdown { .. }
        ),
        "{e}"
    );
}
