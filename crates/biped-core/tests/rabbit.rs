//! RABBIT's model beyond the shared physics harness (`tests/robots.rs`): an independent
//! Newton-Euler computation of the same dynamics, the impact map's invariants, the source
//! parameters' consistency with the paper's three-link model, and every Jacobian against
//! central finite differences.

use biped_core::robots::rabbit::{Rabbit, RabbitModel, RabbitParams, RabbitState};
use biped_core::robots::{Robot, SwingDynamics};
use nalgebra::{SMatrix, SVector, Vector2};
use num_dual::Dual64;
use std::f64::consts::PI;

/// Deterministic pseudo-random numbers in [-1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

fn rabbit() -> Rabbit {
    Rabbit::new(RabbitModel::rabbit())
}

/// `(q, q̇)` of `x = [q̇; q]`.
fn split(x: &RabbitState) -> (SVector<f64, 5>, SVector<f64, 5>) {
    (
        SVector::from_fn(|i, _| x[5 + i]),
        SVector::from_fn(|i, _| x[i]),
    )
}

/// Pre-impact states: swing foot on the ground ahead and coming down, stance leg leaning
/// forward, knees slightly bent, from the stance leg's and swing leg's absolute angles and
/// rates (three written out, then random ones around them).
fn pre_impact_states(r: &Rabbit) -> Vec<RabbitState> {
    let psi = -0.1;
    let mut out = Vec::new();
    let mut cases = vec![
        (PI - 0.30, PI - 0.32, PI + 0.35, -1.2, 0.8, 0.3),
        (PI - 0.30, PI - 0.30, PI + 0.30, -1.5, 0.5, -0.5),
        (PI - 0.25, PI - 0.28, PI + 0.32, -1.0, 1.0, 1.0),
    ];
    let mut rng = Lcg(5);
    for _ in 0..12 {
        cases.push((
            PI - 0.28 + 0.05 * rng.next(),
            PI - 0.30 + 0.05 * rng.next(),
            PI + 0.32 + 0.05 * rng.next(),
            -1.2 + 0.4 * rng.next(),
            0.8 + 0.4 * rng.next(),
            0.5 * rng.next(),
        ));
    }
    for (a1, a3, a2, rate, swing, knee) in cases {
        let z = [
            rate,
            swing,
            0.0,
            knee,
            0.2 * rng.next(),
            a1 - psi,
            a2 - psi,
            a3 - a1,
            psi,
        ];
        let x = r.state_on_section(&z);
        // An impact only where the swing foot comes down.
        let (q, qd) = split(&x);
        if (r.model().swing_foot_jacobian(&q) * qd)[1] < 0.0 {
            out.push(x);
        }
    }
    assert!(out.len() >= 10, "only {} pre-impact states", out.len());
    out
}

/// `u(a) = (-sin a, cos a)`.
fn u(a: f64) -> Vector2<f64> {
    Vector2::new(-a.sin(), a.cos())
}

/// The planar cross product `r × f` (counter-clockwise positive).
fn cross(r: Vector2<f64>, f: Vector2<f64>) -> f64 {
    r[0] * f[1] - r[1] * f[0]
}

/// Recursive Newton-Euler inverse dynamics of the pinned five-link chain, written from the
/// link lengths alone (no `D`, `C`, `G`): the torques `[τ0, Γ_hip1, Γ_hip2, Γ_knee1, Γ_knee2]`
/// (τ0 the ground's torque on the stance foot, zero for a point foot) that give `q̈`, each
/// motor's also turning its rotor (`N² J q̈_joint`).
fn newton_euler(
    p: &RabbitParams,
    q: &SVector<f64, 5>,
    qd: &SVector<f64, 5>,
    qdd: &SVector<f64, 5>,
) -> [f64; 5] {
    let abs = |v: &SVector<f64, 5>| {
        [
            v[4],
            v[4] + v[0],
            v[4] + v[1],
            v[4] + v[0] + v[2],
            v[4] + v[1] + v[3],
        ]
    };
    let (a, w, al) = (abs(q), abs(qd), abs(qdd));
    let (lf, lt, sf, st, sh) = (
        p.thigh_length,
        p.shin_length,
        p.thigh_com,
        p.shin_com,
        p.torso_com,
    );
    // Positions, from the stance foot up the stance leg and down the swing leg.
    let foot1 = Vector2::zeros();
    let knee1 = foot1 - u(a[3]) * lt;
    let hip = knee1 - u(a[1]) * lf;
    let knee2 = hip + u(a[2]) * lf;
    let c_shin1 = knee1 + u(a[3]) * st;
    let c_thigh1 = hip + u(a[1]) * sf;
    let c_torso = hip + u(a[0]) * sh;
    let c_thigh2 = hip + u(a[2]) * sf;
    let c_shin2 = knee2 + u(a[4]) * st;
    // Accelerations of points of a rigid link turning at w with angular acceleration al:
    // a_P = a_O + al ⊥(P - O) - w² (P - O).
    let acc = |a_o: Vector2<f64>, o: Vector2<f64>, pt: Vector2<f64>, k: usize| {
        let r = pt - o;
        a_o + Vector2::new(-r[1], r[0]) * al[k] - r * (w[k] * w[k])
    };
    let a_knee1 = acc(Vector2::zeros(), foot1, knee1, 3);
    let a_cs1 = acc(Vector2::zeros(), foot1, c_shin1, 3);
    let a_hip = acc(a_knee1, knee1, hip, 1);
    let a_ct1 = acc(a_knee1, knee1, c_thigh1, 1);
    let a_cto = acc(a_hip, hip, c_torso, 0);
    let a_knee2 = acc(a_hip, hip, knee2, 2);
    let a_ct2 = acc(a_hip, hip, c_thigh2, 2);
    let a_cs2 = acc(a_knee2, knee2, c_shin2, 4);
    let g = Vector2::new(0.0, -p.g);
    let (mt, mf, mh) = (p.shin_mass, p.thigh_mass, p.torso_mass);
    let (it, if_, ih) = (p.shin_inertia, p.thigh_inertia, p.torso_inertia);
    // From the swing shin back to the ground: F and τ are the force and torque of a link's
    // parent on it (the parent of the swing shin is the swing thigh, ..., of the stance shin
    // the ground).
    let f_s2 = a_cs2 * mt - g * mt;
    let t_s2 = it * al[4] - cross(knee2 - c_shin2, f_s2);
    let f_t2 = a_ct2 * mf - g * mf + f_s2;
    let t_t2 = if_ * al[2] - cross(hip - c_thigh2, f_t2) + t_s2 + cross(knee2 - c_thigh2, f_s2);
    let f_to = a_cto * mh - g * mh + f_t2;
    let t_to = ih * al[0] - cross(hip - c_torso, f_to) + t_t2 + cross(hip - c_torso, f_t2);
    let f_t1 = a_ct1 * mf - g * mf + f_to;
    let t_t1 = if_ * al[1] - cross(knee1 - c_thigh1, f_t1) + t_to + cross(hip - c_thigh1, f_to);
    let f_s1 = a_cs1 * mt - g * mt + f_t1;
    let t_s1 = it * al[3] - cross(foot1 - c_shin1, f_s1) + t_t1 + cross(knee1 - c_shin1, f_t1);
    // A motor turns its child link relative to its parent (hip: thigh on torso; knee: shin on
    // thigh) and the reaction acts on the other side, so, along the tree's direction:
    let rotor = p.gear_ratio * p.gear_ratio * p.rotor_inertia;
    [
        t_s1,
        -t_to + rotor * qdd[0],
        t_t2 + rotor * qdd[1],
        -t_t1 + rotor * qdd[2],
        t_s2 + rotor * qdd[3],
    ]
}

#[test]
fn newton_euler_agrees_with_the_lagrangian_model() {
    let r = rabbit();
    let p = r.model().params().clone();
    let mut rng = Lcg(3);
    for _ in 0..50 {
        let q = SVector::<f64, 5>::from_fn(|_, _| 4.0 * rng.next());
        let qd = SVector::<f64, 5>::from_fn(|_, _| 3.0 * rng.next());
        let qdd = SVector::<f64, 5>::from_fn(|_, _| 10.0 * rng.next());
        let lagrange = r.mass_matrix(&q) * qdd + r.coriolis_vector(&q, &qd) + r.gravity(&q);
        let [t0, h1, h2, k1, k2] = newton_euler(&p, &q, &qd, &qdd);
        // Power: τ0 ȧ_shin1 + Γ_h1 δ̇1 + Γ_h2 δ̇2 + Γ_k1 κ̇1 + Γ_k2 κ̇2, so the generalised forces
        // on [δ1, δ2, κ1, κ2, ψ] are:
        let ne = SVector::<f64, 5>::from_column_slice(&[h1 + t0, h2, k1 + t0, k2, t0]);
        assert!(
            (lagrange - ne).amax() < 1e-9 * (1.0 + ne.amax()),
            "Lagrange {lagrange} vs Newton-Euler {ne}"
        );
    }
}

#[test]
fn the_flow_with_a_torque_is_d_inverse_b_gamma_by_newton_euler() {
    // The flow's acceleration, fed to Newton-Euler, needs exactly the applied torques and no
    // torque at the point foot.
    let r = rabbit();
    let p = r.model().params().clone();
    let x = pre_impact_states(&r)[0];
    let torque = nalgebra::Vector4::new(12.0, -7.0, 30.0, -4.0);
    let f = r.flow(&x, &torque, Default::default(), &mut ());
    let (q, qd) = split(&x);
    let qdd = SVector::<f64, 5>::from_fn(|i, _| f[i]);
    let [t0, h1, h2, k1, k2] = newton_euler(&p, &q, &qd, &qdd);
    assert!(t0.abs() < 1e-10, "ankle torque {t0}");
    for (got, want) in [h1, h2, k1, k2].iter().zip(torque.iter()) {
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
}

#[test]
fn the_impact_conserves_angular_momentum_about_the_impact_point() {
    let r = rabbit();
    let m = r.model();
    for x in pre_impact_states(&r) {
        let (q, qd) = split(&x);
        let imp = m.impact(&x).expect("regular");
        let o = m.kinematics(&q).swing_foot;
        let mut before = SVector::<f64, 7>::zeros();
        let mut after = SVector::<f64, 7>::zeros();
        for i in 0..5 {
            before[i] = qd[i];
            after[i] = imp.qdot_plus_unlabelled[i];
        }
        after[5] = imp.liftoff_velocity[0];
        after[6] = imp.liftoff_velocity[1];
        let (h0, h1) = (
            m.angular_momentum_about(&q, &before, &o),
            m.angular_momentum_about(&q, &after, &o),
        );
        assert!((h0 - h1).abs() < 1e-10 * (1.0 + h0.abs()), "H {h0} -> {h1}");
        // About another point it is not conserved: the impulse has a moment there.
        let h_stance = m.angular_momentum_about(&q, &before, &Vector2::zeros())
            - m.angular_momentum_about(&q, &after, &Vector2::zeros());
        assert!(
            h_stance.abs() > 1e-3,
            "the test would not see a wrong point"
        );
    }
}

#[test]
fn the_impulse_is_the_change_of_linear_momentum_and_energy_is_lost() {
    let r = rabbit();
    let m = r.model();
    let masses = m.link_masses();
    for x in pre_impact_states(&r) {
        let (q, qd) = split(&x);
        let imp = m.impact(&x).expect("regular");
        let jac = m.com_jacobians(&q);
        let momentum = |qdot: &SVector<f64, 5>, base: Vector2<f64>| {
            (0..5).fold(Vector2::zeros(), |acc, i| {
                acc + (base + jac[i] * qdot) * masses[i]
            })
        };
        let dp = momentum(&imp.qdot_plus_unlabelled, imp.liftoff_velocity)
            - momentum(&qd, Vector2::zeros());
        assert!(
            (dp - imp.impulse).amax() < 1e-10 * (1.0 + imp.impulse.amax()),
            "Δp {dp} vs F {}",
            imp.impulse
        );
        // A plastic impact loses kinetic energy (the rotors' included).
        let (q2, qd2) = split(&imp.x_plus);
        let (t0, t1) = (r.kinetic_energy(&q, &qd), r.kinetic_energy(&q2, &qd2));
        // x⁺ is pinned at the new stance foot, which is at rest: its kinetic energy is the
        // whole robot's.
        assert!(t1 < t0, "kinetic energy {t0} -> {t1}");
        // These impacts are feasible: the normal impulse pushes up, the old foot lifts off,
        // with the friction they need reported.
        assert!(imp.is_feasible(), "{imp:?}");
        assert!(imp.friction_ratio().is_finite());
        // The potential energy is unchanged: relabelling at double support keeps every
        // centre of mass in place relative to the ground, shifted by the step.
        let dv = r.potential_energy(&q2) - r.potential_energy(&q);
        assert!(dv.abs() < 1e-10, "ΔV {dv}");
    }
}

#[test]
fn after_the_impact_the_new_stance_foot_is_at_rest_and_the_old_one_lifts_off() {
    let r = rabbit();
    let m = r.model();
    for x in pre_impact_states(&r) {
        let (q, _) = split(&x);
        let imp = m.impact(&x).expect("regular");
        // Unlabelled: the swing foot's world velocity after the impact is zero.
        let v = m.swing_foot_jacobian(&q) * imp.qdot_plus_unlabelled + imp.liftoff_velocity;
        assert!(v.amax() < 1e-10, "swing foot velocity after impact {v}");
        // Relabelled: pinned at the new stance foot, the new swing foot (the old stance foot)
        // is where the old one was, a step behind, and moves at the lift-off velocity.
        let (q2, qd2) = split(&imp.x_plus);
        let k_before = m.kinematics(&q);
        let k_after = m.kinematics(&q2);
        assert!((k_after.swing_foot + k_before.swing_foot).amax() < 1e-12);
        assert!((k_after.hip - (k_before.hip - k_before.swing_foot)).amax() < 1e-12);
        let v_swing = m.swing_foot_jacobian(&q2) * qd2;
        assert!(
            (v_swing - imp.liftoff_velocity).amax() < 1e-10,
            "{v_swing} vs {}",
            imp.liftoff_velocity
        );
        // The pre-impact swing foot comes down.
        assert!(imp.foot_velocity_minus[1] < 0.0);
    }
}

#[test]
fn relabelling_is_an_involution_and_matches_the_joints_relabelling() {
    let r = rabbit();
    let mut rng = Lcg(17);
    for _ in 0..10 {
        let x = RabbitState::from_fn(|_, _| 3.0 * rng.next());
        let y = RabbitModel::relabel(&x);
        assert_eq!(RabbitModel::relabel(&y), x);
        assert_eq!(r.relabel_joints(&r.joint_angles(&x)), r.joint_angles(&y));
        assert_eq!(
            r.relabel_joints(&r.joint_velocities(&x)),
            r.joint_velocities(&y)
        );
        assert_eq!(y[4], x[4]);
        assert_eq!(y[9], x[9]);
    }
}

#[test]
fn the_guard_and_the_section_agree() {
    let r = rabbit();
    for x in pre_impact_states(&r) {
        assert!(r.guard(&x).abs() < 1e-12, "guard {}", r.guard(&x));
        assert!(r.is_foot_strike(&x));
        assert!(r.fall(&x, &r.pose(&x, &mut ())).is_none());
        let z = r.section_coordinates(&x);
        assert_eq!(z.len(), 9);
        let y = r.state_on_section(&z);
        assert!((y - x).amax() < 1e-12, "{y} vs {x}");
        // Just before: the foot above the ground, the guard negative.
        let mut above = x;
        // (the swing shin turned further forward, away from hanging straight down)
        above[8] += 0.05;
        assert!(r.guard(&above) < 0.0);
        // The mirror pose with the swing foot behind is no foot strike.
        let (q, _) = split(&x);
        let foot = r.model().kinematics(&q).swing_foot;
        assert!(foot[0] > 0.0);
    }
    // Legs together, straight and vertical: the foot is on the ground under the hip, not
    // ahead: not a foot strike.
    let together =
        RabbitState::from_column_slice(&[0.0, 0.0, 0.0, 0.0, 0.0, PI, PI, 0.0, 0.0, 0.0]);
    assert!(r.guard(&together).abs() < 1e-12);
    assert!(!r.is_foot_strike(&together));
}

#[test]
fn falls_are_judged_physically() {
    let r = rabbit();
    let fall = |x: RabbitState| r.fall(&x, &r.pose(&x, &mut ()));
    let standing =
        RabbitState::from_column_slice(&[0.0, 0.0, 0.0, 0.0, 0.0, PI, PI, 0.0, 0.0, 0.0]);
    assert!(fall(standing).is_none());
    // Deep squat: the hip below half a leg.
    let squat = RabbitState::from_column_slice(&[
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        PI + 1.3,
        PI + 1.3,
        -2.6,
        -2.6,
        0.0,
    ]);
    assert!(
        fall(squat).unwrap().contains("hip height"),
        "{:?}",
        fall(squat)
    );
    // Torso leaning 100° forward, whatever the chart of ψ.
    for turns in [-1.0, 0.0, 2.0] {
        let psi = -1.75 + turns * 2.0 * PI;
        let lean = RabbitState::from_column_slice(&[
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            PI - psi,
            PI - psi,
            0.0,
            0.0,
            psi,
        ]);
        assert!(fall(lean).unwrap().contains("torso"), "{:?}", fall(lean));
    }
    // A knee on the ground (kneeling on the stance leg): the stance shin flat.
    let kneel = RabbitState::from_column_slice(&[
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        PI / 2.0 + PI / 2.0,
        PI,
        -PI / 2.0 - 0.1,
        0.0,
        0.0,
    ]);
    let why = fall(kneel).unwrap();
    assert!(why.contains("hip") || why.contains("knee"), "{why}");
}

#[test]
fn the_stance_leg_rate_is_the_rate_of_the_foot_to_hip_line() {
    let r = rabbit();
    for x in pre_impact_states(&r) {
        let (q, qd) = split(&x);
        let angle = |q: &SVector<f64, 5>| {
            let h = r.model().kinematics(q).hip;
            (-h[0]).atan2(h[1])
        };
        let h = 1e-6;
        let fd = (angle(&(q + qd * h)) - angle(&(q - qd * h))) / (2.0 * h);
        let rate = r.stance_leg_rate(&x);
        assert!((fd - rate).abs() < 1e-7, "{rate} vs {fd}");
        assert!(
            rate < 0.0,
            "walking forward, the stance leg turns clockwise"
        );
    }
}

/// The model's source values agree with the paper's three-link model, whose legs are RABBIT's
/// thigh and shin (section IV.2.1: `m1 = 10 kg`, `l1 = 0.8 m`, `s1 = 0.279 m`).
#[test]
fn rabbit_legs_are_the_three_link_legs() {
    let p = RabbitParams::default();
    let paper = biped_core::BipedParams::default();
    let leg_mass = p.thigh_mass + p.shin_mass;
    let leg_com =
        (p.thigh_mass * p.thigh_com + p.shin_mass * (p.thigh_length + p.shin_com)) / leg_mass;
    assert!((leg_mass - paper.m1).abs() < 1e-12);
    assert!((p.leg_length() - paper.l1).abs() < 1e-12);
    assert!(
        (leg_com - paper.s1).abs() < 1e-3,
        "{leg_com} vs {}",
        paper.s1
    );
    assert_eq!(p.gear_ratio, paper.gear_ratio);
    assert_eq!(p.rotor_inertia, paper.rotor_inertia);
}

/// `∂f/∂x` of a map `f` by dual numbers against central differences.
fn check_jacobian<const N: usize, const M: usize>(
    what: &str,
    x: &SVector<f64, N>,
    f64_map: &dyn Fn(&SVector<f64, N>) -> SVector<f64, M>,
    dual_map: &dyn Fn(&SVector<Dual64, N>) -> SVector<Dual64, M>,
) {
    let h = 1e-6;
    for j in 0..N {
        let xd =
            SVector::<Dual64, N>::from_fn(|i, _| Dual64::new(x[i], if i == j { 1.0 } else { 0.0 }));
        let exact = dual_map(&xd).map(|v| v.eps);
        let mut e = SVector::<f64, N>::zeros();
        e[j] = h;
        let fd = (f64_map(&(x + e)) - f64_map(&(x - e))) / (2.0 * h);
        assert!(
            (exact - fd).amax() < 1e-6 * (1.0 + exact.amax()),
            "{what}, column {j}: exact {exact} vs fd {fd}"
        );
    }
}

#[test]
fn every_jacobian_matches_finite_differences() {
    let r = rabbit();
    let m = r.model();
    for x in pre_impact_states(&r).into_iter().take(4) {
        // The impact map with its impulse and lift-off velocity, as one vector.
        let impact_f64 = |x: &RabbitState| -> SVector<f64, 14> {
            let i = m.impact(x).expect("regular");
            let mut v = SVector::<f64, 14>::zeros();
            v.fixed_rows_mut::<10>(0).copy_from(&i.x_plus);
            v.fixed_rows_mut::<2>(10).copy_from(&i.impulse);
            v.fixed_rows_mut::<2>(12).copy_from(&i.liftoff_velocity);
            v
        };
        let impact_dual = |x: &RabbitState<Dual64>| -> SVector<Dual64, 14> {
            let i = m.impact(x).expect("regular");
            let mut v = SVector::<Dual64, 14>::zeros();
            v.fixed_rows_mut::<10>(0).copy_from(&i.x_plus);
            v.fixed_rows_mut::<2>(10).copy_from(&i.impulse);
            v.fixed_rows_mut::<2>(12).copy_from(&i.liftoff_velocity);
            v
        };
        check_jacobian("impact map", &x, &impact_f64, &impact_dual);
        let (q, _) = split(&x);
        // The kinematics: hip, swing foot, every centre of mass.
        let points = |k: &biped_core::robots::rabbit::RabbitKinematics<f64>| {
            let mut v = SVector::<f64, 14>::zeros();
            for (i, p) in [k.hip, k.swing_foot]
                .iter()
                .chain(k.coms.iter())
                .enumerate()
            {
                v[2 * i] = p[0];
                v[2 * i + 1] = p[1];
            }
            v
        };
        let points_dual = |q: &SVector<Dual64, 5>| {
            let k = m.kinematics(q);
            let mut v = SVector::<Dual64, 14>::zeros();
            for (i, p) in [k.hip, k.swing_foot]
                .iter()
                .chain(k.coms.iter())
                .enumerate()
            {
                v[2 * i] = p[0];
                v[2 * i + 1] = p[1];
            }
            v
        };
        check_jacobian(
            "kinematics",
            &q,
            &|q| points(&m.kinematics(q)),
            &points_dual,
        );
        // The closed-form point Jacobians against the kinematics' finite differences.
        let h = 1e-6;
        for j in 0..5 {
            let mut e = SVector::<f64, 5>::zeros();
            e[j] = h;
            let (kp, km) = (m.kinematics(&(q + e)), m.kinematics(&(q - e)));
            let fd_foot = (kp.swing_foot - km.swing_foot) / (2.0 * h);
            let fd_hip = (kp.hip - km.hip) / (2.0 * h);
            assert!((m.swing_foot_jacobian(&q).column(j) - fd_foot).amax() < 1e-8);
            assert!((m.hip_jacobian(&q).column(j) - fd_hip).amax() < 1e-8);
            let jc = m.com_jacobians(&q);
            for i in 0..5 {
                let fd = (kp.coms[i] - km.coms[i]) / (2.0 * h);
                assert!((jc[i].column(j) - fd).amax() < 1e-8, "com {i}");
            }
        }
        // D(q), row-major, against finite differences.
        let d_f64 = |q: &SVector<f64, 5>| -> SVector<f64, 25> {
            SVector::from_column_slice(m.mass_matrix(q).as_slice())
        };
        let d_dual = |q: &SVector<Dual64, 5>| -> SVector<Dual64, 25> {
            SVector::from_column_slice(m.mass_matrix(q).as_slice())
        };
        check_jacobian("D", &q, &d_f64, &d_dual);
        // The flow (at the generic model with the elimination of `ad::solve`) against the
        // robot's fast flow's finite differences: the Jacobian an EKF would use.
        let torque = nalgebra::Vector4::new(5.0, -3.0, 8.0, 1.0);
        let flow_f64 = |x: &RabbitState| r.flow(x, &torque, Default::default(), &mut ());
        let flow_dual = |x: &RabbitState<Dual64>| -> RabbitState<Dual64> {
            let q = SVector::<Dual64, 5>::from_fn(|i, _| x[5 + i]);
            let qd = SVector::<Dual64, 5>::from_fn(|i, _| x[i]);
            let b = r.input_matrix().map(Dual64::from);
            let tq = torque.map(Dual64::from);
            let rhs = b * tq - m.coriolis_vector(&q, &qd) - m.gravity(&q);
            let qdd = biped_core::ad::solve(&m.mass_matrix(&q), &rhs).expect("D invertible");
            let mut f = RabbitState::<Dual64>::zeros();
            for i in 0..5 {
                f[i] = qdd[i];
                f[5 + i] = qd[i];
            }
            f
        };
        check_jacobian("flow", &x, &flow_f64, &flow_dual);
    }
}

#[test]
fn the_mass_matrix_is_the_kinetic_energy_of_the_bodies() {
    // ½ q̇ᵀ D q̇ against Σ ½ m v² + ½ I ω² + ½ N² J q̇_joint², body by body from the Jacobians.
    let r = rabbit();
    let m = r.model();
    let p = m.params();
    let mut rng = Lcg(23);
    for _ in 0..20 {
        let q = SVector::<f64, 5>::from_fn(|_, _| 4.0 * rng.next());
        let qd = SVector::<f64, 5>::from_fn(|_, _| 2.0 * rng.next());
        let jac = m.com_jacobians(&q);
        let w = [
            qd[4],
            qd[4] + qd[0],
            qd[4] + qd[1],
            qd[4] + qd[0] + qd[2],
            qd[4] + qd[1] + qd[3],
        ];
        let (ms, is) = (m.link_masses(), m.link_inertias());
        let mut t = 0.0;
        for i in 0..5 {
            t += 0.5 * ms[i] * (jac[i] * qd).norm_squared() + 0.5 * is[i] * w[i] * w[i];
        }
        let rotor = p.gear_ratio * p.gear_ratio * p.rotor_inertia;
        t += 0.5 * rotor * (0..4).map(|i| qd[i] * qd[i]).sum::<f64>();
        let td = m.kinetic_energy(&q, &qd);
        assert!((t - td).abs() < 1e-10 * (1.0 + t), "{t} vs {td}");
        // And the extended matrix restricted to q is D.
        let de = m.extended_mass_matrix(&q);
        let d = m.mass_matrix(&q);
        let block: SMatrix<f64, 5, 5> = de.fixed_view::<5, 5>(0, 0).into();
        assert!((block - d).amax() < 1e-12);
    }
}
