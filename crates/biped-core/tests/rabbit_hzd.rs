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

/// The full model held on the constraints: the torques that make `ÿ = 0`, with `q̈`, from
/// `[[D, -B], [H0 - h_d'(s) ∇θ / Δ, 0]] [q̈; Γ] = [-C q̇ - G; h_d''(s) ṡ² + h_d'(s) q̇ᵀ∇²θ q̇ / Δ]`
/// (the ideal HZD controller, written here from the constraint's second derivative, not from
/// the zero dynamics). Returns `ẋ` and `Γ`.
fn held_on_constraints(
    m: &RabbitModel,
    vc: &biped_core::robots::rabbit::hzd::VirtualConstraints,
    x: &RabbitState,
) -> (RabbitState, Vector4<f64>) {
    use num_dual::Dual2_64;
    let (q, qd) = split(x);
    let span = vc.theta_minus() - vc.theta_plus();
    let s = vc.phase(&q);
    let grad = stance_leg_angle_gradient(m, &q);
    let along = SVector::<Dual2_64, 5>::from_fn(|i, _| Dual2_64::new(q[i], qd[i], 0.0));
    let curvature = stance_leg_angle(m, &along).v2;
    let sdot = grad.dot(&qd) / span;
    let d1 = vc.curve().derivative().eval(s);
    let d2 = vc.curve().derivative().derivative().eval(s);
    let mut a = nalgebra::SMatrix::<f64, 9, 9>::zeros();
    let mut rhs = SVector::<f64, 9>::zeros();
    let d = m.mass_matrix(&q);
    let bias = m.coriolis_vector(&q, &qd) + m.gravity(&q);
    for r in 0..5 {
        for c in 0..5 {
            a[(r, c)] = d[(r, c)];
        }
        if r < 4 {
            a[(r, 5 + r)] = -1.0;
        }
        rhs[r] = -bias[r];
    }
    for r in 0..4 {
        for c in 0..5 {
            a[(5 + r, c)] = if r == c { 1.0 } else { 0.0 } - d1[r] * grad[c] / span;
        }
        rhs[5 + r] = d2[r] * sdot * sdot + d1[r] * curvature / span;
    }
    let sol = a.lu().solve(&rhs).expect("regular");
    let mut f = RabbitState::zeros();
    for i in 0..5 {
        f[i] = sol[i];
        f[5 + i] = qd[i];
    }
    (f, Vector4::new(sol[5], sol[6], sol[7], sol[8]))
}

/// One RK4 step of the held full model.
fn rk4(
    m: &RabbitModel,
    vc: &biped_core::robots::rabbit::hzd::VirtualConstraints,
    x: &RabbitState,
    h: f64,
) -> RabbitState {
    let f = |x: &RabbitState| held_on_constraints(m, vc, x).0;
    let k1 = f(x);
    let k2 = f(&(x + k1 * (0.5 * h)));
    let k3 = f(&(x + k2 * (0.5 * h)));
    let k4 = f(&(x + k3 * h));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

/// Integrates the held full model from `x` until the phase reaches 1: the state there, the
/// time taken, the worst `|y|` and `|ẏ|` on the way, `∫ Γᵀ Γ dt` (Simpson on each step: the
/// torques at its ends and middle) and the largest `|Γ_i|` met (checked against the library's
/// `hold` on the way).
fn walk_one_step(
    m: &RabbitModel,
    vc: &biped_core::robots::rabbit::hzd::VirtualConstraints,
    x0: &RabbitState,
) -> (RabbitState, f64, f64, f64, f64) {
    let h = 1e-3;
    let (mut x, mut t, mut worst) = (*x0, 0.0, 0.0f64);
    let (mut work, mut max_torque) = (0.0, 0.0f64);
    let torque = |x: &RabbitState| {
        let g = held_on_constraints(m, vc, x).1;
        let (qdd, lib) = vc.hold(x).expect("regular");
        let f = held_on_constraints(m, vc, x).0;
        assert!(
            (lib - g).amax() < 1e-9 * (1.0 + g.amax()),
            "hold {lib} vs {g}"
        );
        assert!((0..5).all(|i| (qdd[i] - f[i]).abs() < 1e-9 * (1.0 + f[i].abs())));
        g
    };
    let step_work = |x: &RabbitState, len: f64| {
        let mid = rk4(m, vc, x, 0.5 * len);
        let end = rk4(m, vc, x, len);
        let (a, b, c) = (torque(x), torque(&mid), torque(&end));
        (
            len / 6.0 * (a.norm_squared() + 4.0 * b.norm_squared() + c.norm_squared()),
            a.amax().max(b.amax()).max(c.amax()),
        )
    };
    let phase = |x: &RabbitState| vc.phase(&split(x).0);
    loop {
        let y = rk4(m, vc, &x, h);
        if phase(&y) >= 1.0 {
            // The crossing inside this step, by bisection on the step's length.
            let (mut lo, mut hi) = (0.0, h);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if phase(&rk4(m, vc, &x, mid)) >= 1.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let (w, g) = step_work(&x, hi);
            return (
                rk4(m, vc, &x, hi),
                t + hi,
                worst,
                work + w,
                max_torque.max(g),
            );
        }
        let (w, g) = step_work(&x, h);
        work += w;
        max_torque = max_torque.max(g);
        x = y;
        t += h;
        let (q, qd) = split(&x);
        worst = worst
            .max(vc.output(&q).amax())
            .max(vc.output_rate(&q, &qd).amax());
        assert!(t < 5.0, "no end of step within 5 s");
    }
}

/// `σ = (D q̇)_ψ`, the angular momentum about the stance foot.
fn sigma(m: &RabbitModel, x: &RabbitState) -> f64 {
    let (q, qd) = split(x);
    (m.mass_matrix(&q) * qd)[4]
}

#[test]
fn the_zero_dynamics_predict_the_full_model_held_on_the_constraints() {
    let m = RabbitModel::rabbit();
    let r = Rabbit::new(m.clone());
    let (vc, _) = impact_invariant(&m, &free_coefficients()).unwrap();
    let zd = vc.zero_dynamics(200).unwrap();
    // V converged in the number of nodes.
    let coarse = vc.zero_dynamics(100).unwrap();
    assert!((coarse.v_end() - zd.v_end()).abs() < 1e-6 * zd.v_end().abs());
    // From the end of a step with θ̇⁻ = -1.6 rad/s: the impact, then one step of the full
    // model (10 states, the torques solved at every stage) against the restricted Poincaré
    // map (one number, a quadrature).
    let x_minus = vc.state_on_zero_dynamics(1.0, -1.6);
    let zeta0 = 0.5 * sigma(&m, &x_minus).powi(2);
    let x_plus = r.impact(&x_minus).unwrap().x_plus;
    assert!(
        (sigma(&m, &x_plus) / sigma(&m, &x_minus) - zd.delta()).abs() < 1e-12,
        "delta"
    );
    let zeta_plus = 0.5 * sigma(&m, &x_plus).powi(2);
    let (x_end, t, worst, work, max_torque) = walk_one_step(&m, &vc, &x_plus);
    let zeta1 = 0.5 * sigma(&m, &x_end).powi(2);
    let predicted = zd.step(zeta0).expect("this step completes");
    assert!(
        (zeta1 - predicted).abs() < 1e-8 * predicted,
        "full model zeta- {zeta1} vs zero dynamics {predicted}"
    );
    let duration = zd.duration(zeta_plus);
    assert!(
        (t - duration).abs() < 1e-8 * duration,
        "full model {t} s vs zero dynamics {duration} s"
    );
    // The full model stayed on Z (integration error only), and ended at the touchdown posture.
    assert!(worst < 1e-8, "|y|, |ydot| up to {worst:e}");
    assert!(r.guard(&x_end).abs() < 1e-8, "guard {}", r.guard(&x_end));
    assert!(sigma(&m, &x_end) < 0.0, "still walking forward");
    // The step judged as an optimiser would (torque integral by quadrature in the phase on the
    // zero dynamics' states) against the time integral along the full model.
    let e = zd.evaluate_step(zeta_plus).expect("the step completes");
    assert!(
        (e.torque_integral - work).abs() < 1e-6 * work,
        "zero dynamics {} vs full model {work}",
        e.torque_integral
    );
    assert!((e.duration - duration).abs() < 1e-15);
    assert!((e.cost - work / e.step_length).abs() < 1e-6 * e.cost);
    // The largest torque at 201 nodes is within 1 % of the one met at 1 ms along the step.
    assert!(
        (e.max_torque - max_torque).abs() < 1e-2 * max_torque,
        "{} vs {max_torque}",
        e.max_torque
    );
    let k = m.kinematics(&split(&x_end).0);
    assert!((e.step_length - k.swing_foot[0]).abs() < 1e-8);
    let imp = r.impact(&x_end).unwrap();
    assert!((e.impact.impulse - nalgebra::Vector2::from(imp.impulse)).amax() < 1e-6);
    assert_eq!(e.swing_foot_heights.len(), 201);
    assert!(e.swing_foot_heights[0].abs() < 1e-12 && e.swing_foot_heights[200].abs() < 1e-12);
}

#[test]
fn the_hand_written_coefficients_have_no_periodic_orbit_and_the_map_says_why() {
    // These coefficients are a plausible posture sequence, not an optimised gait: the zero
    // dynamics gain kinetic energy over the step (V(θ⁻) < 0) but lose 1 - δ² of it at impact,
    // and the fixed point's ζ⁺* does not carry the robot over mid-stance (max V). Finding
    // coefficients that do is the optimiser's job (issue 16 item 2, not built).
    let m = RabbitModel::rabbit();
    let (vc, _) = impact_invariant(&m, &free_coefficients()).unwrap();
    let zd = vc.zero_dynamics(200).unwrap();
    let slope = zd.delta().powi(2);
    assert!(slope < 1.0 && zd.v_end() < 0.0);
    let zeta_star = -zd.v_end() / (1.0 - slope);
    assert!(slope * zeta_star <= zd.v_max());
    assert!(zd.orbit().is_none());
    assert_eq!(zd.step(zeta_star), None);
    // With enough momentum a step completes, and the map contracts towards ζ* until a step
    // fails at mid-stance.
    let z1 = zd.step(10.0 * zd.v_max()).unwrap();
    assert!(z1 < 10.0 * zd.v_max());
    let mut z = z1;
    let mut steps = 1;
    while let Some(next) = zd.step(z) {
        assert!(next < z, "the map contracts towards zeta* below the hump");
        z = next;
        steps += 1;
        assert!(steps < 100);
    }
    // From θ̇⁻ = -1.6 rad/s (ζ⁻ = 576.5): three more steps, the fourth fails at mid-stance.
    let mut z = 576.536_080_756;
    let mut completed = 0;
    while let Some(next) = zd.step(z) {
        z = next;
        completed += 1;
    }
    assert_eq!(completed, 3, "last zeta- {z}");
}

/// Coefficients with a periodic orbit on the zero dynamics: a point of a coarse grid over
/// impact postures (step spread, knees, torso lean) and mid-step knee bends, taken to test the
/// orbit, not proposed as a gait (its swing foot grazes the ground and it needs a friction
/// coefficient of 0.73 at impact; `docs/decisions.md` §24).
fn coefficients_with_an_orbit() -> Vec<SVector<f64, 4>> {
    use std::f64::consts::PI;
    vec![
        Vector4::new(PI + 0.25, PI + 0.15, 0.0, -0.4),
        Vector4::new(PI + 0.05, PI + 0.35, 0.0, -0.17),
        Vector4::new(PI, PI + 0.4, 0.0, -0.1),
    ]
}

#[test]
fn the_zero_dynamics_orbit_is_a_periodic_orbit_of_the_full_model() {
    let m = RabbitModel::rabbit();
    let r = Rabbit::new(m.clone());
    let (vc, _) = impact_invariant(&m, &coefficients_with_an_orbit()).unwrap();
    let zd = vc.zero_dynamics(200).unwrap();
    let (orbit, step) = zd.evaluate().expect("an orbit");
    assert!(orbit.slope < 1.0 && orbit.slope > 0.0);
    assert!(orbit.sigma_minus < 0.0 && orbit.sigma_plus < 0.0);
    assert!((orbit.speed - orbit.step_length / orbit.period).abs() < 1e-15);
    assert!((step.duration - orbit.period).abs() < 1e-15);
    assert!(
        step.max_torque < m.params().torque_limit,
        "{}",
        step.max_torque
    );
    assert!(step.impact.is_feasible());
    // The pre-impact state of the orbit, through the impact and one step of the full model
    // held on the constraints, comes back to itself.
    let inertia_end = sigma(&m, &vc.state_on_zero_dynamics(1.0, 1.0));
    let x_star = vc.state_on_zero_dynamics(1.0, orbit.sigma_minus / inertia_end);
    let x_plus = r.impact(&x_star).unwrap().x_plus;
    let (x_next, t, worst, _, _) = walk_one_step(&m, &vc, &x_plus);
    assert!(
        (x_next - x_star).amax() < 1e-8,
        "periodic to {:e}: {x_next} vs {x_star}",
        (x_next - x_star).amax()
    );
    assert!((t - orbit.period).abs() < 1e-8, "{t} vs {}", orbit.period);
    assert!(worst < 1e-8);
    // Exponentially stable on Z: a 1 % larger ζ⁻ returns closer by the factor δ².
    let zeta_star = orbit.zeta_minus;
    let x_off = vc.state_on_zero_dynamics(1.0, orbit.sigma_minus * 1.01_f64.sqrt() / inertia_end);
    let x_plus = r.impact(&x_off).unwrap().x_plus;
    let (x_next, _, _, _, _) = walk_one_step(&m, &vc, &x_plus);
    let zeta_next = 0.5 * sigma(&m, &x_next).powi(2);
    let ratio = (zeta_next - zeta_star) / (0.01 * zeta_star);
    assert!(
        (ratio - orbit.slope).abs() < 1e-6,
        "contraction {ratio} vs slope {}",
        orbit.slope
    );
}

#[test]
fn an_optimised_gait_at_0_7_m_per_s_meets_its_constraints_and_is_periodic() {
    use biped_core::robots::rabbit::gait::{GaitSpec, optimise};
    let m = RabbitModel::rabbit();
    let r = Rabbit::new(m.clone());
    let spec = GaitSpec::default();
    let g = optimise(&m, &spec, &coefficients_with_an_orbit()).expect("a gait");
    assert!(
        (g.orbit.speed - 0.7).abs() <= 1e-3 + 1e-9,
        "speed {}",
        g.orbit.speed
    );
    for (name, v) in &g.constraint_values {
        assert!(*v >= -1e-9, "{name}: {v}");
    }
    assert!(g.step.impact.is_feasible());
    assert!(g.step.impact.friction_ratio() <= spec.friction + 1e-9);
    assert!(g.step.max_torque <= m.params().torque_limit * (1.0 + 1e-9));
    assert!(g.orbit.slope < 1.0);
    // Periodic in the full model held on the constraints, to the 1e-8.
    let vc = &g.constraints;
    let inertia_end = sigma(&m, &vc.state_on_zero_dynamics(1.0, 1.0));
    let x_star = vc.state_on_zero_dynamics(1.0, g.orbit.sigma_minus / inertia_end);
    let x_plus = r.impact(&x_star).unwrap().x_plus;
    let (x_next, t, worst, work, _) = walk_one_step(&m, vc, &x_plus);
    assert!(
        (x_next - x_star).amax() < 1e-8,
        "{:e}",
        (x_next - x_star).amax()
    );
    assert!((t - g.orbit.period).abs() < 1e-6 * g.orbit.period);
    assert!(worst < 1e-8);
    assert!((work / g.orbit.step_length - g.step.cost).abs() < 1e-3 * g.step.cost);
}
