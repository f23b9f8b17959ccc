//! One physics harness for every robot behind the seam: the same checks on the three-link
//! biped, the compass gait and RABBIT, written once over `SwingDynamics<N, U>` and `Robot`.
//!
//! * `D(q)` symmetric positive definite;
//! * `G = ∂V/∂q` (dual numbers through the potential);
//! * `C(q, q̇) q̇` equal to the Christoffel form built from `∂D/∂q` (dual numbers through `D`);
//! * the kinematics consistent with the potential (`ΔV = g Σ m Δz`) and with rigid links;
//! * the fast flow of `Robot` equal to `D⁻¹ (B Γ - C q̇ - G)` from the slow reference;
//! * energy conserved by the unactuated, frictionless flow;
//! * no chart: flow, guard, pose and energy unchanged when an angle moves by 2π.

use biped_core::robots::compass_gait::{CompassGait, CompassState};
use biped_core::robots::rabbit::{Rabbit, RabbitModel, RabbitState};
use biped_core::robots::three_link::{BipedModel, Gait, StateVector, ThreeLinkBiped};
use biped_core::robots::{Friction, OdeState, Robot, SwingDynamics};
use biped_core::simulate::{Dopri5, Tolerances};
use nalgebra::{SMatrix, SVector};
use num_dual::Dual64;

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

/// `∂D/∂q_i` by a dual number along `q_i`.
fn mass_matrix_partial<R: SwingDynamics<N, U>, const N: usize, const U: usize>(
    r: &R,
    q: &SVector<f64, N>,
    i: usize,
) -> SMatrix<f64, N, N> {
    let qd: SVector<Dual64, N> =
        SVector::from_fn(|k, _| Dual64::new(q[k], if k == i { 1.0 } else { 0.0 }));
    r.mass_matrix(&qd).map(|v| v.eps)
}

fn check_swing_dynamics<R, const N: usize, const U: usize>(
    name: &str,
    r: &R,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    link_lengths: &dyn Fn(&SVector<f64, N>) -> Vec<f64>,
) where
    R: SwingDynamics<N, U>,
{
    let d = r.mass_matrix(q);
    assert!(
        (d - d.transpose()).amax() < 1e-12,
        "{name}: D not symmetric"
    );
    let eig = nalgebra::DMatrix::from_column_slice(N, N, d.as_slice())
        .symmetric_eigen()
        .eigenvalues;
    assert!(eig.min() > 0.0, "{name}: D not positive definite: {eig}");
    // G = ∂V/∂q.
    for i in 0..N {
        let qv: SVector<Dual64, N> =
            SVector::from_fn(|k, _| Dual64::new(q[k], if k == i { 1.0 } else { 0.0 }));
        let dv = r.potential_energy(&qv).eps;
        let g = r.gravity(q)[i];
        assert!(
            (dv - g).abs() < 1e-10 * (1.0 + g.abs()),
            "{name}: G[{i}] {g} vs dV {dv}"
        );
    }
    // C q̇ from the Christoffel symbols of the first kind.
    let dd: Vec<SMatrix<f64, N, N>> = (0..N).map(|i| mass_matrix_partial(r, q, i)).collect();
    let mut cq = SVector::<f64, N>::zeros();
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                cq[k] += 0.5 * (dd[i][(k, j)] + dd[j][(k, i)] - dd[k][(i, j)]) * qd[i] * qd[j];
            }
        }
    }
    let c = r.coriolis_vector(q, qd);
    assert!(
        (c - cq).amax() < 1e-10 * (1.0 + cq.amax()),
        "{name}: C qdot {c} vs {cq}"
    );
    // The kinematics and the potential agree: V(q) - V(q') = g Σ m (z - z'), and the hip and
    // swing foot sit a leg length from the stance foot and from the hip.
    let l = r.landmarks(q);
    let q0 = SVector::<f64, N>::zeros();
    let l0 = r.landmarks(&q0);
    let g = r.gravity_acceleration();
    let height =
        |l: &biped_core::robots::Landmarks| l.masses.iter().map(|(m, p)| m * p[1]).sum::<f64>();
    let dv = r.potential_energy(q) - r.potential_energy(&q0);
    let dz = g * (height(&l) - height(&l0));
    assert!(
        (dv - dz).abs() < 1e-9 * (1.0 + dv.abs()),
        "{name}: dV {dv} vs g dz {dz}"
    );
    // Rigid links: every link length the robot's kinematics gives is the same at q and at 0.
    for (k, (a, b)) in link_lengths(q).iter().zip(link_lengths(&q0)).enumerate() {
        assert!(
            (a - b).abs() < 1e-12,
            "{name}: link {k} changed length ({a} m vs {b} m)"
        );
    }
    // Kinetic energy ½ q̇ᵀ D q̇.
    let t = r.kinetic_energy(q, qd);
    assert!(
        (t - 0.5 * qd.dot(&(d * qd))).abs() < 1e-10 * (1.0 + t.abs()),
        "{name}"
    );
}

/// The legs of a kneeless robot: stance foot to hip, hip to swing foot.
fn leg_lengths<R: SwingDynamics<N, U>, const N: usize, const U: usize>(
    r: &R,
) -> impl Fn(&SVector<f64, N>) -> Vec<f64> + '_ {
    move |q| {
        let l = r.landmarks(q);
        vec![l.hip.norm(), (l.swing_foot - l.hip).norm()]
    }
}

/// The reference flow `[D⁻¹ (B Γ - C q̇ - G); q̇]` with `x = [q̇; q]`.
fn reference_flow<R: SwingDynamics<N, U>, const N: usize, const U: usize>(
    r: &R,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    torque: &SVector<f64, U>,
) -> (SVector<f64, N>, SVector<f64, N>) {
    let rhs = r.input_matrix() * torque - r.coriolis_vector(q, qd) - r.gravity(q);
    let qdd = biped_core::ad::solve(&r.mass_matrix(q), &rhs).expect("D invertible");
    (qdd, *qd)
}

fn split<const N: usize>(x: &[f64]) -> (SVector<f64, N>, SVector<f64, N>) {
    (
        SVector::from_column_slice(&x[N..2 * N]),
        SVector::from_column_slice(&x[..N]),
    )
}

fn check_robot<R, const N: usize, const U: usize>(
    name: &str,
    r: &R,
    x: &R::State,
    torque: &R::Torque,
    link_lengths: &dyn Fn(&SVector<f64, N>) -> Vec<f64>,
) where
    R: Robot + SwingDynamics<N, U>,
{
    let (q, qd) = split::<N>(x.as_slice());
    check_swing_dynamics::<R, N, U>(name, r, &q, &qd, link_lengths);
    // The fast flow against the slow reference.
    let f = r.flow(x, torque, Friction::NONE, &mut R::Cache::default());
    let tq = SVector::<f64, U>::from_column_slice(torque.as_slice());
    let (qdd, v) = reference_flow::<R, N, U>(r, &q, &qd, &tq);
    let fs = f.as_slice();
    for i in 0..N {
        assert!(
            (fs[i] - qdd[i]).abs() < 1e-9 * (1.0 + qdd[i].abs()),
            "{name}: qdd[{i}]"
        );
        assert!((fs[N + i] - v[i]).abs() < 1e-15, "{name}: qdot[{i}]");
    }
    // No chart: moving any angle by 2π changes nothing physical.
    for i in r.angle_indices() {
        let mut y = *x;
        y.as_mut_slice()[i] += std::f64::consts::TAU;
        let fy = r.flow(&y, torque, Friction::NONE, &mut R::Cache::default());
        assert!(
            (fy - f).max_abs() < 1e-9 * (1.0 + f.max_abs()),
            "{name}: flow, angle {i}"
        );
        assert!(
            (r.energy(&y) - r.energy(x)).abs() < 1e-9,
            "{name}: energy, angle {i}"
        );
        assert!(
            (r.guard(&y) - r.guard(x)).abs() < 1e-12,
            "{name}: guard, angle {i}"
        );
        let (p, py) = (
            r.pose(x, &mut R::Cache::default()),
            r.pose(&y, &mut R::Cache::default()),
        );
        assert!(
            (p.hip_height - py.hip_height).abs() < 1e-12,
            "{name}: pose, angle {i}"
        );
        assert!(
            (p.swing_foot_height - py.swing_foot_height).abs() < 1e-12,
            "{name}"
        );
    }
}

/// Integrates the zero-torque, frictionless flow for 0.3 s and returns the worst relative
/// energy change.
fn energy_drift<R: Robot>(r: &R, x0: &R::State) -> f64 {
    let tol = Tolerances::tight();
    let torque = R::Torque::zeros();
    let mut cache = R::Cache::default();
    let mut f = |_t: f64, x: &R::State| r.flow(x, &torque, Friction::NONE, &mut cache);
    let mut ig = Dopri5::<R::State>::new(tol, 1e-3);
    let (mut t, mut x) = (0.0, *x0);
    let mut k = f(t, &x);
    let e0 = r.energy(x0);
    let mut worst = 0.0f64;
    while t < 0.3 {
        let (ds, k1) = ig.step(&mut f, t, &x, &k, 0.3).expect("integrates");
        (t, x, k) = (ds.t1(), ds.y1(), k1);
        worst = worst.max(((r.energy(&x) - e0) / e0).abs());
    }
    worst
}

#[test]
fn the_three_link_biped_passes_the_physics_harness() {
    let r = ThreeLinkBiped::new(BipedModel::paper(), Gait::default());
    let mut rng = Lcg(7);
    for _ in 0..40 {
        // Any finite angles: the harness samples well outside (-π, π).
        let x = StateVector::from_fn(|i, _| {
            if i < 3 {
                2.0 * rng.next()
            } else {
                6.0 * rng.next()
            }
        });
        let torque = nalgebra::Vector2::new(30.0 * rng.next(), 30.0 * rng.next());
        check_robot::<_, 3, 2>("three-link", &r, &x, &torque, &leg_lengths(&r));
    }
    let x0 = StateVector::from_column_slice(&[-1.4, 1.3, 0.1, -2.7, -2.4, -0.45]);
    let drift = energy_drift(&r, &x0);
    assert!(drift < 1e-9, "three-link energy drift {drift:e}");
}

#[test]
fn the_compass_gait_passes_the_physics_harness() {
    let r = CompassGait::drake();
    let mut rng = Lcg(11);
    for _ in 0..40 {
        let x = CompassState::from_fn(|i, _| {
            if i < 2 {
                2.0 * rng.next()
            } else {
                6.0 * rng.next()
            }
        });
        check_robot::<_, 2, 0>(
            "compass-gait",
            &r,
            &x,
            &SVector::<f64, 0>::zeros(),
            &leg_lengths(&r),
        );
    }
    let x0 = CompassState::new(1.09, 0.38, -0.22, 0.32);
    let drift = energy_drift(&r, &x0);
    assert!(drift < 1e-9, "compass energy drift {drift:e}");
}

#[test]
fn rabbit_passes_the_physics_harness() {
    let r = Rabbit::new(RabbitModel::rabbit());
    let p = r.model().params().clone();
    // RABBIT's links: shin 1, thigh 1, thigh 2, shin 2, torso, from its kinematics.
    let links = |q: &SVector<f64, 5>| {
        let k = r.model().kinematics(q);
        vec![
            k.stance_knee.norm(),
            (k.hip - k.stance_knee).norm(),
            (k.swing_knee - k.hip).norm(),
            (k.swing_foot - k.swing_knee).norm(),
            (k.head - k.hip).norm(),
        ]
    };
    let l0 = links(&SVector::zeros());
    for (got, want) in l0.iter().zip([
        p.shin_length,
        p.thigh_length,
        p.thigh_length,
        p.shin_length,
        p.torso_length,
    ]) {
        assert!(
            (got - want).abs() < 1e-15,
            "rabbit: link {got} m vs {want} m"
        );
    }
    let mut rng = Lcg(13);
    for _ in 0..40 {
        let x = RabbitState::from_fn(|i, _| {
            if i < 5 {
                2.0 * rng.next()
            } else {
                6.0 * rng.next()
            }
        });
        let torque = nalgebra::Vector4::from_fn(|_, _| 40.0 * rng.next());
        check_robot::<_, 5, 4>("rabbit", &r, &x, &torque, &links);
    }
    // A passive fall from a walking-like posture: the knees fold, energy stays.
    let x0 =
        RabbitState::from_column_slice(&[-0.4, 1.1, 0.3, -0.8, -0.9, 2.9, -2.8, 0.25, 0.4, 0.05]);
    let drift = energy_drift(&r, &x0);
    assert!(drift < 1e-9, "rabbit energy drift {drift:e}");
}
