//! RABBIT's swing-phase Lagrangian model, kinematics and impact map, derived from first
//! principles (see the module documentation of [`super`] for the coordinates).
//!
//! # The derivation
//!
//! Every point of the robot is a constant combination of the links' unit vectors: with the
//! stance foot at `p0` and `u(a) = (-sin a, cos a)` the direction of a link at absolute angle `a`,
//! a point `p = p0 + Σ_k w_k u(a_k)` (e.g. the hip: `w = (0, -l_f, 0, -l_t, 0)`). Because
//! `u'(a_j) · u'(a_k) = cos(a_j - a_k)`, the kinetic energy in the absolute angles `a = T q` is
//! `½ ȧᵀ M(a) ȧ` with
//!
//! `M_jk = μ_jk cos(a_j - a_k)`, `μ_jk = Σ_i m_i w_ij w_ik + δ_jk I_j`,
//!
//! (`w_i` the combination of body `i`'s centre of mass, `I_j` the inertia of link `j` about its
//! centre of mass, link `j` turning at `ȧ_j`), and the potential is `V = g Σ_k ν_k cos a_k` with
//! `ν_k = Σ_i m_i w_ik`. Lagrange's equations in `a` give the Coriolis and centrifugal vector
//! `h_j = Σ_k μ_jk sin(a_j - a_k) ȧ_k²` and the gravity vector `∂V/∂a_k = -g ν_k sin a_k`;
//! since `T` is constant, in `q`
//!
//! `D(q) = Tᵀ M T + N² J diag(1, 1, 1, 1, 0)`, `C(q, q̇) q̇ = Tᵀ h(a, T q̇)`, `G(q) = Tᵀ ∂V/∂a`,
//! `B = [I₄; 0]`
//!
//! (the rotors' reflected inertia `N² J` on the four joint coordinates: `docs/decisions.md`
//! §23). The joint torques enter as `B Γ` by virtual work: the motor of a joint between a
//! parent and a child link turns the child relative to the parent by that joint's coordinate.
//!
//! The impact map adds the stance foot's position `p0` to the coordinates,
//! `q_e = [q; p0]`, with `D_e = [[D, Tᵀ W], [Wᵀ T, m I₂]]`, `W_k = ν_k u'(a_k)ᵀ`, `m` the total
//! mass; the swing foot's Jacobian `E2 = [∂p_sw/∂q, I₂]`; and the rigid, perfectly inelastic
//! impact `[[D_e, -E2ᵀ], [E2, 0]] [q̇_e⁺; F] = [D_e q̇_e⁻; 0]` with `q̇_e⁻ = [q̇⁻; 0]` (Westervelt,
//! Grizzle & Koditschek 2003, eq. (9); the same construction as the three-link impact, eq. 49 of
//! the paper). The old stance foot's velocity after the impact is `ṗ0⁺`, the last two entries
//! of `q̇_e⁺`.

use super::{RabbitParams, RabbitState};
use crate::ad::{Scalar, solve};
use crate::robots::ModelError;
use nalgebra::{SMatrix, SVector, Vector2};

/// `T`, the absolute angles of the links from `q = [δ1, δ2, κ1, κ2, ψ]`: torso `ψ`, thighs
/// `ψ + δi`, shins `ψ + δi + κi` (rows in the link order torso, stance thigh, swing thigh,
/// stance shin, swing shin).
pub const ABSOLUTE_FROM_JOINTS: [[f64; 5]; 5] = [
    [0.0, 0.0, 0.0, 0.0, 1.0],
    [1.0, 0.0, 0.0, 0.0, 1.0],
    [0.0, 1.0, 0.0, 0.0, 1.0],
    [1.0, 0.0, 1.0, 0.0, 1.0],
    [0.0, 1.0, 0.0, 1.0, 1.0],
];

/// The links' names in the order of [`ABSOLUTE_FROM_JOINTS`] and of
/// [`RabbitKinematics::coms`].
pub const LINK_NAMES: [&str; 5] = [
    "torso",
    "stance thigh",
    "swing thigh",
    "stance shin",
    "swing shin",
];

/// A point as its combination `w` of the links' unit vectors, `p = p0 + Σ_k w_k u(a_k)`.
type Combination = [f64; 5];

/// The combinations of the points the model needs.
#[derive(Clone, Debug, PartialEq)]
struct Points {
    hip: Combination,
    stance_knee: Combination,
    swing_knee: Combination,
    swing_foot: Combination,
    head: Combination,
    /// Each link's centre of mass, in link order.
    coms: [Combination; 5],
}

impl Points {
    fn of(p: &RabbitParams) -> Self {
        let (lf, lt, lh) = (p.thigh_length, p.shin_length, p.torso_length);
        let (sf, st, sh) = (p.thigh_com, p.shin_com, p.torso_com);
        Self {
            hip: [0.0, -lf, 0.0, -lt, 0.0],
            stance_knee: [0.0, 0.0, 0.0, -lt, 0.0],
            swing_knee: [0.0, -lf, lf, -lt, 0.0],
            swing_foot: [0.0, -lf, lf, -lt, lt],
            head: [lh, -lf, 0.0, -lt, 0.0],
            coms: [
                [sh, -lf, 0.0, -lt, 0.0],
                [0.0, -(lf - sf), 0.0, -lt, 0.0],
                [0.0, -lf, sf, -lt, 0.0],
                [0.0, 0.0, 0.0, -(lt - st), 0.0],
                [0.0, -lf, lf, -lt, st],
            ],
        }
    }
}

/// Positions (m) in the world frame (`x` forward, `z` up, the stance foot at the origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RabbitKinematics<T: Scalar = f64> {
    /// The hip joint.
    pub hip: Vector2<T>,
    /// The stance leg's knee.
    pub stance_knee: Vector2<T>,
    /// The swing leg's knee.
    pub swing_knee: Vector2<T>,
    /// The swing foot.
    pub swing_foot: Vector2<T>,
    /// The top of the torso.
    pub head: Vector2<T>,
    /// Each link's centre of mass, in the order of [`LINK_NAMES`].
    pub coms: [Vector2<T>; 5],
}

/// What the impact map returns: the post-impact state, relabelled, and what judges the impact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RabbitImpact<T: Scalar = f64> {
    /// The post-impact state after relabelling (the new stance leg is leg 1).
    pub x_plus: RabbitState<T>,
    /// The post-impact velocities `q̇⁺` before relabelling.
    pub qdot_plus_unlabelled: SVector<T, 5>,
    /// Impulse on the swing foot (the new stance foot) `[tangential (x), normal (z)]` (N·s).
    pub impulse: Vector2<T>,
    /// Velocity of the swing foot just before the impact (m/s).
    pub foot_velocity_minus: Vector2<T>,
    /// Velocity of the old stance foot just after the impact (m/s); its vertical component must
    /// be positive for it to lift off.
    pub liftoff_velocity: Vector2<T>,
}

impl<T: Scalar> RabbitImpact<T> {
    /// `|F_t| / F_n`, the friction coefficient the impact needs.
    pub fn friction_ratio(&self) -> f64 {
        (self.impulse[0].value() / self.impulse[1].value()).abs()
    }
    /// Positive normal impulse and the old stance foot lifting off.
    pub fn is_feasible(&self) -> bool {
        self.impulse[1].value() > 0.0 && self.liftoff_velocity[1].value() > 0.0
    }
}

/// The five-link model: validated parameters and the constants of `D`, `C q̇` and `G`.
#[derive(Clone, Debug, PartialEq)]
pub struct RabbitModel {
    params: RabbitParams,
    points: Points,
    /// `μ_jk = Σ_i m_i w_ij w_ik + δ_jk I_j`.
    mu: [[f64; 5]; 5],
    /// `ν_k = Σ_i m_i w_ik` (kg·m).
    nu: [f64; 5],
    /// The links' masses, in link order.
    masses: [f64; 5],
    /// The links' inertias about their centres of mass, in link order.
    inertias: [f64; 5],
    /// Reflected rotor inertia `N² J` (kg·m²).
    rotor: f64,
}

/// `(sin a_k, cos a_k)` of the links' absolute angles `a = T q`.
#[inline]
fn link_trig<T: Scalar>(q: &SVector<T, 5>) -> ([T; 5], [T; 5]) {
    let [d1, d2, k1, k2, psi] = [q[0], q[1], q[2], q[3], q[4]];
    let a = [psi, psi + d1, psi + d2, psi + d1 + k1, psi + d2 + k2];
    let mut s = [T::zero(); 5];
    let mut c = [T::zero(); 5];
    for k in 0..5 {
        (s[k], c[k]) = a[k].sin_cos();
    }
    (s, c)
}

/// `Tᵀ v`: a covector on the absolute angles as one on `q`.
#[inline]
fn joints_from_absolute<T: Scalar>(v: &[T; 5]) -> SVector<T, 5> {
    SVector::from_column_slice(&[
        v[1] + v[3],
        v[2] + v[4],
        v[3],
        v[4],
        v[0] + v[1] + v[2] + v[3] + v[4],
    ])
}

/// `T q̇`: the links' absolute angular velocities.
#[inline]
fn absolute_rates<T: Scalar>(qd: &SVector<T, 5>) -> [T; 5] {
    let [d1, d2, k1, k2, psi] = [qd[0], qd[1], qd[2], qd[3], qd[4]];
    [psi, psi + d1, psi + d2, psi + d1 + k1, psi + d2 + k2]
}

impl RabbitModel {
    /// Builds the model after validating the parameters.
    pub fn new(params: RabbitParams) -> Result<Self, ModelError> {
        params.validate()?;
        let p = &params;
        let points = Points::of(p);
        let masses = [
            p.torso_mass,
            p.thigh_mass,
            p.thigh_mass,
            p.shin_mass,
            p.shin_mass,
        ];
        let inertias = [
            p.torso_inertia,
            p.thigh_inertia,
            p.thigh_inertia,
            p.shin_inertia,
            p.shin_inertia,
        ];
        let mut mu = [[0.0; 5]; 5];
        let mut nu = [0.0; 5];
        for (i, w) in points.coms.iter().enumerate() {
            for j in 0..5 {
                nu[j] += masses[i] * w[j];
                for k in 0..5 {
                    mu[j][k] += masses[i] * w[j] * w[k];
                }
            }
        }
        for (j, row) in mu.iter_mut().enumerate() {
            row[j] += inertias[j];
        }
        Ok(Self {
            rotor: p.gear_ratio * p.gear_ratio * p.rotor_inertia,
            params,
            points,
            mu,
            nu,
            masses,
            inertias,
        })
    }

    /// RABBIT with the parameters of FROST's `five_link_walker.urdf` ([`RabbitParams::default`]).
    pub fn rabbit() -> Self {
        match Self::new(RabbitParams::default()) {
            Ok(m) => m,
            Err(e) => unreachable!("the default parameters are valid: {e}"),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &RabbitParams {
        &self.params
    }

    /// The links' masses (kg), in the order of [`LINK_NAMES`].
    pub fn link_masses(&self) -> [f64; 5] {
        self.masses
    }

    /// The links' inertias about their centres of mass (kg·m²), in the order of [`LINK_NAMES`].
    pub fn link_inertias(&self) -> [f64; 5] {
        self.inertias
    }

    /// Inertia matrix `D(q) = Tᵀ M(a) T + N² J diag(1, 1, 1, 1, 0)` (module documentation).
    pub fn mass_matrix<T: Scalar>(&self, q: &SVector<T, 5>) -> SMatrix<T, 5, 5> {
        let (s, c) = link_trig(q);
        let m = SMatrix::<T, 5, 5>::from_fn(|j, k| {
            if j == k {
                T::c(self.mu[j][j])
            } else {
                (c[j] * c[k] + s[j] * s[k]) * T::c(self.mu[j][k])
            }
        });
        let t = SMatrix::<T, 5, 5>::from_fn(|i, j| T::c(ABSOLUTE_FROM_JOINTS[i][j]));
        let mut d = t.transpose() * m * t;
        for i in 0..4 {
            d[(i, i)] += T::c(self.rotor);
        }
        d
    }

    /// `C(q, q̇) q̇ = Tᵀ h`, `h_j = Σ_k μ_jk sin(a_j - a_k) ȧ_k²`.
    pub fn coriolis_vector<T: Scalar>(
        &self,
        q: &SVector<T, 5>,
        qd: &SVector<T, 5>,
    ) -> SVector<T, 5> {
        let (s, c) = link_trig(q);
        let w = absolute_rates(qd);
        let mut h = [T::zero(); 5];
        for (j, hj) in h.iter_mut().enumerate() {
            for k in 0..5 {
                if k != j {
                    *hj += (s[j] * c[k] - c[j] * s[k]) * w[k] * w[k] * T::c(self.mu[j][k]);
                }
            }
        }
        joints_from_absolute(&h)
    }

    /// `G(q) = Tᵀ ∂V/∂a`, `∂V/∂a_k = -g ν_k sin a_k`.
    pub fn gravity<T: Scalar>(&self, q: &SVector<T, 5>) -> SVector<T, 5> {
        let (s, _) = link_trig(q);
        let g = self.params.g;
        let dv: [T; 5] = std::array::from_fn(|k| s[k] * T::c(-g * self.nu[k]));
        joints_from_absolute(&dv)
    }

    /// Potential energy `V = g Σ_k ν_k cos a_k` (J), zero with every centre of mass at the
    /// stance foot's height.
    pub fn potential_energy<T: Scalar>(&self, q: &SVector<T, 5>) -> T {
        let (_, c) = link_trig(q);
        (0..5).fold(T::zero(), |acc, k| {
            acc + c[k] * T::c(self.params.g * self.nu[k])
        })
    }

    /// Kinetic energy `½ q̇ᵀ D(q) q̇` (J).
    pub fn kinetic_energy<T: Scalar>(&self, q: &SVector<T, 5>, qd: &SVector<T, 5>) -> T {
        qd.dot(&(self.mass_matrix(q) * qd)) * T::c(0.5)
    }

    /// Total mechanical energy (J).
    pub fn energy(&self, q: &SVector<f64, 5>, qd: &SVector<f64, 5>) -> f64 {
        self.kinetic_energy(q, qd) + self.potential_energy(q)
    }

    /// Hip, knees, swing foot, top of the torso and every centre of mass.
    pub fn kinematics<T: Scalar>(&self, q: &SVector<T, 5>) -> RabbitKinematics<T> {
        let (s, c) = link_trig(q);
        let at = |w: &Combination| {
            let mut p = Vector2::<T>::zeros();
            for k in 0..5 {
                if w[k] != 0.0 {
                    p[0] -= s[k] * T::c(w[k]);
                    p[1] += c[k] * T::c(w[k]);
                }
            }
            p
        };
        let pts = &self.points;
        RabbitKinematics {
            hip: at(&pts.hip),
            stance_knee: at(&pts.stance_knee),
            swing_knee: at(&pts.swing_knee),
            swing_foot: at(&pts.swing_foot),
            head: at(&pts.head),
            coms: std::array::from_fn(|i| at(&pts.coms[i])),
        }
    }

    /// `∂p/∂q` (2×5) of the point with combination `w`: `Σ_k w_k u'(a_k) T_k`, with
    /// `u'(a) = (-cos a, -sin a)`.
    fn point_jacobian<T: Scalar>(w: &Combination, s: &[T; 5], c: &[T; 5]) -> SMatrix<T, 2, 5> {
        let mut j = SMatrix::<T, 2, 5>::zeros();
        for k in 0..5 {
            if w[k] == 0.0 {
                continue;
            }
            for (col, &t) in ABSOLUTE_FROM_JOINTS[k].iter().enumerate() {
                if t != 0.0 {
                    j[(0, col)] -= c[k] * T::c(w[k]);
                    j[(1, col)] -= s[k] * T::c(w[k]);
                }
            }
        }
        j
    }

    /// Jacobian (2×5) of the swing foot's position with respect to `q`, stance foot pinned.
    pub fn swing_foot_jacobian<T: Scalar>(&self, q: &SVector<T, 5>) -> SMatrix<T, 2, 5> {
        let (s, c) = link_trig(q);
        Self::point_jacobian(&self.points.swing_foot, &s, &c)
    }

    /// Jacobian (2×5) of the hip's position with respect to `q`, stance foot pinned.
    pub fn hip_jacobian<T: Scalar>(&self, q: &SVector<T, 5>) -> SMatrix<T, 2, 5> {
        let (s, c) = link_trig(q);
        Self::point_jacobian(&self.points.hip, &s, &c)
    }

    /// Jacobians (2×5) of the links' centres of mass with respect to `q`, in link order.
    pub fn com_jacobians<T: Scalar>(&self, q: &SVector<T, 5>) -> [SMatrix<T, 2, 5>; 5] {
        let (s, c) = link_trig(q);
        std::array::from_fn(|i| Self::point_jacobian(&self.points.coms[i], &s, &c))
    }

    /// Extended inertia matrix `D_e(q)` (7×7) for `q_e = [q; p0]`, the stance foot free:
    /// `[[D, Tᵀ W], [Wᵀ T, m I₂]]` with `W_k = ν_k u'(a_k)ᵀ` (module documentation).
    pub fn extended_mass_matrix<T: Scalar>(&self, q: &SVector<T, 5>) -> SMatrix<T, 7, 7> {
        let (s, c) = link_trig(q);
        let d = self.mass_matrix(q);
        // Tᵀ W: the linear momentum's dependence on q̇, Σ_i m_i ∂p_i/∂q = Σ_k ν_k u'(a_k) T_k.
        let coupling = Self::point_jacobian(&self.nu, &s, &c);
        let m = T::c(self.params.total_mass());
        let mut de = SMatrix::<T, 7, 7>::zeros();
        for r in 0..5 {
            for col in 0..5 {
                de[(r, col)] = d[(r, col)];
            }
            for a in 0..2 {
                de[(r, 5 + a)] = coupling[(a, r)];
                de[(5 + a, r)] = coupling[(a, r)];
            }
        }
        de[(5, 5)] = m;
        de[(6, 6)] = m;
        de
    }

    /// The leg relabelling of the impact: `δ1 ↔ δ2`, `κ1 ↔ κ2` (and their rates), `ψ`
    /// unchanged. An involution.
    pub fn relabel<T: Scalar>(x: &RabbitState<T>) -> RabbitState<T> {
        let mut y = *x;
        for base in [0, 5] {
            y.swap_rows(base, base + 1);
            y.swap_rows(base + 2, base + 3);
        }
        y
    }

    /// The impact map `Δ` (module documentation) followed by the relabelling, over any scalar
    /// so its Jacobian is exact. `None` if the constrained system is singular.
    pub fn impact<T: Scalar>(&self, x_minus: &RabbitState<T>) -> Option<RabbitImpact<T>> {
        let qd = SVector::<T, 5>::from_fn(|i, _| x_minus[i]);
        let q = SVector::<T, 5>::from_fn(|i, _| x_minus[5 + i]);
        let mut qe_minus = SVector::<T, 7>::zeros();
        for i in 0..5 {
            qe_minus[i] = qd[i];
        }
        let de = self.extended_mass_matrix(&q);
        let j2 = self.swing_foot_jacobian(&q);
        let mut e2 = SMatrix::<T, 2, 7>::zeros();
        for a in 0..2 {
            for col in 0..5 {
                e2[(a, col)] = j2[(a, col)];
            }
            e2[(a, 5 + a)] = T::one();
        }
        let p_minus = de * qe_minus;
        let mut a = SMatrix::<T, 9, 9>::zeros();
        let mut rhs = SVector::<T, 9>::zeros();
        for r in 0..7 {
            for col in 0..7 {
                a[(r, col)] = de[(r, col)];
            }
            for k in 0..2 {
                a[(r, 7 + k)] = -e2[(k, r)];
                a[(7 + k, r)] = e2[(k, r)];
            }
            rhs[r] = p_minus[r];
        }
        let sol = solve::<T, 9, 1>(&a, &rhs)?;
        let qdot_plus = SVector::<T, 5>::from_fn(|i, _| sol[i]);
        let mut unlabelled = RabbitState::<T>::zeros();
        for i in 0..5 {
            unlabelled[i] = qdot_plus[i];
            unlabelled[5 + i] = q[i];
        }
        Some(RabbitImpact {
            x_plus: Self::relabel(&unlabelled),
            qdot_plus_unlabelled: qdot_plus,
            impulse: Vector2::new(sol[7], sol[8]),
            foot_velocity_minus: e2 * qe_minus,
            liftoff_velocity: Vector2::new(sol[5], sol[6]),
        })
    }

    /// Angular momentum of the whole robot about a point `o` (kg·m²/s), for the extended
    /// velocity `q̇_e = [q̇; ṗ0]` with the stance foot at the origin, body by body
    /// (`Σ m_i (r_i - o) × v_i + I_i ω_i`, counter-clockwise positive); conserved through the
    /// impact about the impact point. The rotors' spin is not included (their kinetic energy is
    /// modelled, their angular momentum is internal to the links they turn: §23).
    pub fn angular_momentum_about(
        &self,
        q: &SVector<f64, 5>,
        qe_dot: &SVector<f64, 7>,
        o: &Vector2<f64>,
    ) -> f64 {
        let k = self.kinematics(q);
        let jac = self.com_jacobians(q);
        let qd = SVector::<f64, 5>::from_fn(|i, _| qe_dot[i]);
        let base = Vector2::new(qe_dot[5], qe_dot[6]);
        let w = absolute_rates(&qd);
        let mut h = 0.0;
        for i in 0..5 {
            let r = k.coms[i] - o;
            let v = base + jac[i] * qd;
            h += self.masses[i] * (r[0] * v[1] - r[1] * v[0]) + self.inertias[i] * w[i];
        }
        h
    }
}
