//! Swing-phase Lagrangian dynamics `D(q) q̈ + C(q, q̇) q̇ + G(q) = B Γ` (eq. 2, appendix A),
//! derived from first principles with the stance foot pinned; see `docs/paper-errata.md` for
//! the comparison with the paper's appendix, and `docs/derivation/` for the symbolic check.

use super::{BipedParams, ModelError, StateVector};
use crate::ad::{Scalar, spd3_inverse};
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};

/// The biped model: parameters plus the constant combinations that appear in `D` and `G`.
///
/// Writing `φ1 = ψ + δ1`, `φ2 = ψ + δ2`, the kinetic energy in the absolute angles is
/// `½ φ̇ᵀ M φ̇` with
/// `M11 = m1 (l1 - s1)² + I1 + (m2 + m3) l1²`, `M22 = m2 s2² + I2`, `M33 = m3 s3² + I3`,
/// `M12 = -m2 l1 s2 cos(δ1 - δ2)`, `M13 = -m3 l1 s3 cos δ1`, `M23 = 0`, plus the rotors
/// `½ N² I (δ̇1² + δ̇2²)`; `D` is its expression in `q = [δ1, δ2, ψ]`.
#[derive(Clone, Debug, PartialEq)]
pub struct BipedModel {
    /// The physical parameters this model was built from (validated by [`BipedModel::new`];
    /// the constants below are derived from them).
    params: BipedParams,
    m11: f64,
    m22: f64,
    m33: f64,
    /// `a = m2 l1 s2`.
    a: f64,
    /// `b = m3 l1 s3`.
    b: f64,
    /// Reflected rotor inertia `N² I`.
    rotor: f64,
    /// `g (m1 (l1 - s1) + (m2 + m3) l1)`.
    ga: f64,
    /// `g m2 s2`.
    gb: f64,
    /// `g m3 s3`.
    gc: f64,
}

/// The torque-independent terms of the swing dynamics at one state (see
/// [`BipedModel::flow_terms`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlowTerms {
    /// `D⁻¹`, `None` if `D` is not positive definite (never for valid parameters).
    pub dinv: Option<Matrix3<f64>>,
    /// `C(q, q̇) q̇`.
    pub cq: Vector3<f64>,
    /// `G(q)`.
    pub g: Vector3<f64>,
}

/// Positions (m) in the world frame, x forward, z up, stance foot at the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics<T: Scalar = f64> {
    /// The hip joint.
    pub hip: Vector2<T>,
    /// The swing foot (leg 2's tip).
    pub swing_foot: Vector2<T>,
    /// Stance leg's centre of mass.
    pub com1: Vector2<T>,
    /// Swing leg's centre of mass.
    pub com2: Vector2<T>,
    /// Torso's centre of mass.
    pub com3: Vector2<T>,
    /// Top of the torso (for drawing).
    pub head: Vector2<T>,
}

/// Unit vector of a link at absolute angle `a` from the upward vertical: `(-sin a, cos a)`.
#[inline]
pub(crate) fn unit<T: Scalar>(a: T) -> Vector2<T> {
    Vector2::new(-a.sin(), a.cos())
}

/// Derivative of [`unit()`] with respect to its angle: `(-cos a, -sin a)`.
#[inline]
pub(crate) fn unit_prime<T: Scalar>(a: T) -> Vector2<T> {
    Vector2::new(-a.cos(), -a.sin())
}

impl BipedModel {
    /// Builds the model after validating the parameters.
    pub fn new(params: BipedParams) -> Result<Self, ModelError> {
        params.validate()?;
        let p = &params;
        Ok(Self {
            m11: p.m1 * (p.l1 - p.s1).powi(2) + p.i1 + (p.m2 + p.m3) * p.l1 * p.l1,
            m22: p.m2 * p.s2 * p.s2 + p.i2,
            m33: p.m3 * p.s3 * p.s3 + p.i3,
            a: p.m2 * p.l1 * p.s2,
            b: p.m3 * p.l1 * p.s3,
            rotor: p.gear_ratio * p.gear_ratio * p.rotor_inertia,
            ga: p.g * (p.m1 * (p.l1 - p.s1) + (p.m2 + p.m3) * p.l1),
            gb: p.g * p.m2 * p.s2,
            gc: p.g * p.m3 * p.s3,
            params,
        })
    }

    /// The paper's model (section IV.2.1 parameters).
    pub fn paper() -> Self {
        Self::new(BipedParams::default()).expect("paper parameters are valid")
    }

    /// The physical parameters this model was built from.
    pub fn params(&self) -> &BipedParams {
        &self.params
    }

    /// Inertia matrix `D(δ1, δ2)` (3×3, symmetric positive definite, independent of `ψ`).
    pub fn mass_matrix<T: Scalar>(&self, q: &Vector3<T>) -> Matrix3<T> {
        self.mass_matrix_trig((q[0] - q[1]).cos(), q[0].cos())
    }

    /// `D` from `cos(δ1 - δ2)` and `cos δ1`.
    pub(crate) fn mass_matrix_trig<T: Scalar>(&self, c12: T, c1: T) -> Matrix3<T> {
        let a = T::c(self.a);
        let b = T::c(self.b);
        let (m11, m22, m33) = (T::c(self.m11), T::c(self.m22), T::c(self.m33));
        let r = T::c(self.rotor);
        let d12 = -a * c12;
        let d13 = m11 - a * c12 - b * c1;
        let d23 = m22 - a * c12;
        let d33 = m11 + m22 + m33 - (a * c12 + b * c1) * 2.0;
        Matrix3::new(m11 + r, d12, d13, d12, m22 + r, d23, d13, d23, d33)
    }

    /// Partial derivatives `∂D/∂δ1` and `∂D/∂δ2` (`∂D/∂ψ = 0`).
    pub fn mass_matrix_partials<T: Scalar>(&self, q: &Vector3<T>) -> [Matrix3<T>; 2] {
        self.mass_matrix_partials_trig((q[0] - q[1]).sin(), q[0].sin())
    }

    /// `∂D/∂δ1`, `∂D/∂δ2` from `sin(δ1 - δ2)` and `sin δ1`.
    fn mass_matrix_partials_trig<T: Scalar>(&self, s12: T, s1: T) -> [Matrix3<T>; 2] {
        let a = T::c(self.a);
        let b = T::c(self.b);
        let z = T::zero();
        let e12 = a * s12;
        let e13 = a * s12 + b * s1;
        let d1 = Matrix3::new(z, e12, e13, e12, z, e12, e13, e12, e13 * 2.0);
        let d2 = Matrix3::new(z, -e12, -e12, -e12, z, -e12, -e12, -e12, -e12 * 2.0);
        [d1, d2]
    }

    /// Coriolis and centrifugal matrix `C(q, q̇)` by the Christoffel symbols of the first kind,
    /// `C_kj = Σ_i ½ (∂D_kj/∂q_i + ∂D_ki/∂q_j - ∂D_ij/∂q_k) q̇_i`, which makes `Ḋ - 2C`
    /// skew-symmetric (the paper's `H`, up to the non-uniqueness of the matrix; only `C q̇` is
    /// unique).
    pub fn coriolis_matrix<T: Scalar>(&self, q: &Vector3<T>, qd: &Vector3<T>) -> Matrix3<T> {
        let dd = self.mass_matrix_partials(q);
        let partial =
            |m: usize, r: usize, c: usize| -> T { if m < 2 { dd[m][(r, c)] } else { T::zero() } };
        let mut c = Matrix3::zeros();
        for k in 0..3 {
            for j in 0..3 {
                let mut s = T::zero();
                for i in 0..3 {
                    s += (partial(i, k, j) + partial(j, k, i) - partial(k, i, j)) * qd[i] * 0.5;
                }
                c[(k, j)] = s;
            }
        }
        c
    }

    /// The Coriolis vector `C(q, q̇) q̇ = Ḋ q̇ - ½ ∂(q̇ᵀ D q̇)/∂q`.
    ///
    /// With `σ = m2 l1 s2 sin(δ1 - δ2)` and `β = m3 l1 s3 sin δ1`, `∂D/∂δ1 = σ M + β N` and
    /// `∂D/∂δ2 = -σ M` for the constant matrices `M = [[0,1,1],[1,0,1],[1,1,2]]`,
    /// `N = [[0,0,1],[0,0,0],[1,0,2]]`, so
    /// `C q̇ = σ (δ̇1 - δ̇2) M q̇ + β δ̇1 N q̇ - [σ μ + β ν, -σ μ, 0]` with
    /// `μ = ½ q̇ᵀ M q̇`, `ν = ½ q̇ᵀ N q̇`: a few scalar products (the matrix form is
    /// [`Self::coriolis_matrix`], and a test checks `C(q, q̇) q̇` against it).
    pub fn coriolis_vector<T: Scalar>(&self, q: &Vector3<T>, qd: &Vector3<T>) -> Vector3<T> {
        self.coriolis_vector_trig((q[0] - q[1]).sin(), q[0].sin(), qd)
    }

    fn coriolis_vector_trig<T: Scalar>(&self, s12: T, s1: T, qd: &Vector3<T>) -> Vector3<T> {
        let (pp, nn) = Self::coriolis_parts(qd);
        pp * (s12 * self.a) + nn * (s1 * self.b)
    }

    /// `C q̇ = σ P(q̇) + β N(q̇)` with `σ = m2 l1 s2 sin(δ1 - δ2)`, `β = m3 l1 s3 sin δ1` and the
    /// quadratic forms `P = (δ̇1 - δ̇2) M q̇ + [-μ, μ, 0]`, `N = δ̇1 N q̇ - [ν, 0, 0]` (notation of
    /// [`Self::coriolis_vector`]): the angles enter only through `σ` and `β`, which is what lets
    /// [`Self::drift_jacobian`] differentiate them by the chain rule.
    fn coriolis_parts<T: Scalar>(qd: &Vector3<T>) -> (Vector3<T>, Vector3<T>) {
        let (d1, d2, p) = (qd[0], qd[1], qd[2]);
        let mq = [d2 + p, d1 + p, d1 + d2 + p * 2.0];
        let nq2 = d1 + p * 2.0;
        let mu = d1 * d2 + d1 * p + d2 * p + p * p;
        let nu = d1 * p + p * p;
        let w = d1 - d2;
        (
            Vector3::new(w * mq[0] - mu, w * mq[1] + mu, w * mq[2]),
            Vector3::new(d1 * p - nu, T::zero(), d1 * nq2),
        )
    }

    /// Gravity vector `G(q) = ∂V/∂q`.
    pub fn gravity<T: Scalar>(&self, q: &Vector3<T>) -> Vector3<T> {
        let s1 = (q[2] + q[0]).sin();
        let s2 = (q[2] + q[1]).sin();
        let s3 = q[2].sin();
        let g1 = s1 * self.ga;
        let g2 = -s2 * self.gb;
        Vector3::new(g1, g2, g1 + g2 - s3 * self.gc)
    }

    /// `D`, `C q̇` and `G` together, each trigonometric function evaluated once (the hot path of
    /// the simulator and the observers).
    pub fn terms<T: Scalar>(
        &self,
        q: &Vector3<T>,
        qd: &Vector3<T>,
    ) -> (Matrix3<T>, Vector3<T>, Vector3<T>) {
        // Three sincos calls give every angle the model needs, by the addition formulas.
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (sp, cp) = q[2].sin_cos();
        self.terms_trig([s1, s2, sp], [c1, c2, cp], qd)
    }

    /// [`Self::terms`] at the state `x` with the angles' `sin_cos` from `trig`.
    pub fn terms_cached(
        &self,
        x: &StateVector,
        trig: &mut super::trig::TrigCache,
    ) -> (Matrix3<f64>, Vector3<f64>, Vector3<f64>) {
        let t = trig.get(&[x[3], x[4], x[5]]);
        self.terms_trig(t.s, t.c, &Vector3::new(x[0], x[1], x[2]))
    }

    /// [`Self::terms`] from `sin` and `cos` of `[δ1, δ2, ψ]`.
    fn terms_trig<T: Scalar>(
        &self,
        [s1, s2, sp]: [T; 3],
        [c1, c2, cp]: [T; 3],
        qd: &Vector3<T>,
    ) -> (Matrix3<T>, Vector3<T>, Vector3<T>) {
        let s12 = s1 * c2 - c1 * s2;
        let c12 = c1 * c2 + s1 * s2;
        let d = self.mass_matrix_trig(c12, c1);
        let cq = self.coriolis_vector_trig(s12, s1, qd);
        let g1 = (sp * c1 + cp * s1) * self.ga;
        let g2 = -(sp * c2 + cp * s2) * self.gb;
        (d, cq, Vector3::new(g1, g2, g1 + g2 - sp * self.gc))
    }

    /// Input matrix `B` (3×2): the hip torques act on the relative angles `δ1`, `δ2`.
    pub fn input_matrix() -> SMatrix<f64, 3, 2> {
        SMatrix::<f64, 3, 2>::new(1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    }

    /// Joint accelerations `q̈ = D⁻¹ (B τ - C q̇ - G)` for generalised torques `tau` acting on
    /// `[δ1, δ2, ψ]` (`tau = B Γ`, plus any friction). `None` if `D` is not positive definite (never for valid
    /// parameters).
    pub fn acceleration<T: Scalar>(
        &self,
        q: &Vector3<T>,
        qd: &Vector3<T>,
        tau: &Vector3<T>,
    ) -> Option<Vector3<T>> {
        let (d, cq, g) = self.terms(q, qd);
        Some(spd3_inverse(&d)? * (tau - cq - g))
    }

    /// The drift `f(x)` of eq. (3): `[D⁻¹(-C q̇ - G); q̇]`.
    pub fn drift<T: Scalar>(&self, x: &StateVector<T>) -> StateVector<T> {
        self.flow(x, &Vector3::zeros())
    }

    /// [`Self::flow`] with the angles' `sin_cos` taken from `trig` (the integrators' hot path:
    /// the stages of one step reuse one anchor, see [`super::trig`]).
    pub fn flow_cached(
        &self,
        x: &StateVector,
        tau: &Vector3<f64>,
        trig: &mut super::trig::TrigCache,
    ) -> StateVector {
        let t = trig.get(&[x[3], x[4], x[5]]);
        Self::flow_from_terms(x, tau, &self.flow_terms(x, &t))
    }

    /// What the vector field needs at `x` besides the torques, `D⁻¹`, `C q̇` and `G`, from the
    /// angles' `sin` and `cos` `t`: the flow is affine in the torques (eq. 3, `f(x) + g(x) Γ`),
    /// so these terms serve any torque at the same state ([`Self::flow_from_terms`]).
    #[inline]
    pub fn flow_terms(&self, x: &StateVector, t: &super::trig::AngleTrig) -> FlowTerms {
        let (d, cq, g) = self.terms_trig(t.s, t.c, &Vector3::new(x[0], x[1], x[2]));
        FlowTerms {
            dinv: spd3_inverse(&d),
            cq,
            g,
        }
    }

    /// The vector field `[D⁻¹ (τ - C q̇ - G); q̇]` at `x` for the generalised torques `tau`,
    /// from the terms [`Self::flow_terms`] gave at `x`: the same operations in the same order
    /// as [`Self::flow_cached`], so the same bits; `NaN` if `D` was not positive definite.
    #[inline]
    pub fn flow_from_terms(x: &StateVector, tau: &Vector3<f64>, terms: &FlowTerms) -> StateVector {
        let qdd = terms
            .dinv
            .map(|dinv| dinv * (tau - terms.cq - terms.g))
            .unwrap_or_else(|| Vector3::repeat(f64::NAN));
        StateVector::from_column_slice(&[qdd[0], qdd[1], qdd[2], x[0], x[1], x[2]])
    }

    /// The vector field `f(x) + g(x) Γ` with generalised torques `tau = [Γ1, Γ2, 0]` (plus
    /// disturbances such as friction).
    pub fn flow<T: Scalar>(&self, x: &StateVector<T>, tau: &Vector3<T>) -> StateVector<T> {
        let qd = Vector3::new(x[0], x[1], x[2]);
        let q = Vector3::new(x[3], x[4], x[5]);
        let qdd = self
            .acceleration(&q, &qd, tau)
            .unwrap_or_else(|| Vector3::repeat(T::c(f64::NAN)));
        StateVector::from_column_slice(&[qdd[0], qdd[1], qdd[2], qd[0], qd[1], qd[2]])
    }

    /// The drift `f(x)` and its exact Jacobian `∂f/∂x` (6×6), over any scalar (`f64` for the
    /// observers' maps; a dual number `x + ε v` for a directional derivative of the Jacobian,
    /// which gives Φ42's exact Jacobian in [`crate::observer::observability`]).
    ///
    /// `∂q̈/∂x_j = D⁻¹ (∂r/∂x_j - ∂D/∂x_j q̈)` for the right-hand side `r = -C q̇ - G`, with the
    /// closed-form `∂D/∂δi`. In `r`, `C q̇ = σ P(q̇) + β N(q̇)` (see `coriolis_parts`): the
    /// velocity gradients of the quadratic forms `P`, `N` come from dual numbers over the three
    /// velocities, and the angles enter only through the sines in `σ`, `β` and `G`, whose
    /// derivatives are the matching cosines (chain rule), so no trigonometric function is
    /// evaluated on a dual number. A test checks the result against dual numbers pushed through
    /// the whole model and solve (`DualSVec64<6>`), which costs several times more.
    pub fn drift_jacobian<T: Scalar>(
        &self,
        x: &StateVector<T>,
    ) -> Option<(StateVector<T>, SMatrix<T, 6, 6>)> {
        let (s1, c1) = x[3].sin_cos();
        let (s2, c2) = x[4].sin_cos();
        let (sp, cp) = x[5].sin_cos();
        self.drift_jacobian_trig(x, [s1, s2, sp], [c1, c2, cp], None)
    }

    /// [`Self::drift_jacobian`] with the angles' `sin_cos` from `trig` (the observers' hot path).
    pub fn drift_jacobian_cached(
        &self,
        x: &StateVector,
        trig: &mut super::trig::TrigCache,
    ) -> Option<(StateVector, SMatrix<f64, 6, 6>)> {
        let t = trig.get(&[x[3], x[4], x[5]]);
        self.drift_jacobian_trig(x, t.s, t.c, None)
    }

    /// The vector field `f(x) + g(x) Γ` of [`Self::flow`] and its exact Jacobian in `x` for the
    /// generalised torques `tau` held constant, with the angles' `sin_cos` from `trig`: as
    /// [`Self::drift_jacobian`], with `q̈ = D⁻¹ (τ - C q̇ - G)` in the `∂D/∂x q̈` term (the
    /// torque does not depend on `x`). The extended Kalman filter's prediction.
    pub fn flow_jacobian_cached(
        &self,
        x: &StateVector,
        tau: &Vector3<f64>,
        trig: &mut super::trig::TrigCache,
    ) -> Option<(StateVector, SMatrix<f64, 6, 6>)> {
        let t = trig.get(&[x[3], x[4], x[5]]);
        self.drift_jacobian_trig(x, t.s, t.c, Some(tau))
    }

    fn drift_jacobian_trig<T: Scalar>(
        &self,
        x: &StateVector<T>,
        [s1, s2, sp]: [T; 3],
        [c1, c2, cp]: [T; 3],
        tau: Option<&Vector3<T>>,
    ) -> Option<(StateVector<T>, SMatrix<T, 6, 6>)> {
        use num_dual::{Derivative, DualSVec};
        // r = -C q̇ - G. With C q̇ = σ P(q̇) + β N(q̇) the q̇-gradients of the quadratic forms P, N
        // come from dual numbers over the three velocities; σ, β and G depend on the angles
        // through sines whose derivatives are the cosines (chain rule, closed form).
        let var = |i: usize| DualSVec::<T, 3>::from_re(x[i]).derivative(i);
        let (pp, nn) = Self::coriolis_parts(&Vector3::new(var(0), var(1), var(2)));
        let s12 = s1 * c2 - c1 * s2;
        let c12 = c1 * c2 + s1 * s2;
        let (sigma, beta) = (s12 * self.a, s1 * self.b);
        let (dsigma1, dbeta1) = (c12 * self.a, c1 * self.b);
        // sin and cos of ψ + δ1 and ψ + δ2 for the gravity vector.
        let sp1 = sp * c1 + cp * s1;
        let cp1 = cp * c1 - sp * s1;
        let sp2 = sp * c2 + cp * s2;
        let cp2 = cp * c2 - sp * s2;
        let (g1, g2) = (sp1 * self.ga, -sp2 * self.gb);
        let grav = [g1, g2, g1 + g2 - sp * self.gc];
        let (dg1, dg2) = (cp1 * self.ga, -cp2 * self.gb);
        // ∂G/∂(δ1, δ2, ψ), row by row.
        let dgrav = [
            [dg1, T::zero(), dg1],
            [T::zero(), dg2, dg2],
            [dg1, dg2, dg1 + dg2 - cp * self.gc],
        ];
        let mut rhs = SMatrix::<T, 3, 6>::zeros();
        let mut r0 = Vector3::<T>::zeros();
        for i in 0..3 {
            let (pi, ni) = (pp[i].re, nn[i].re);
            r0[i] = -(sigma * pi + beta * ni) - grav[i];
            let gp = match &pp[i].eps {
                Derivative(Some(g)) => *g,
                Derivative(None) => SVector::zeros(),
            };
            let gn = match &nn[i].eps {
                Derivative(Some(g)) => *g,
                Derivative(None) => SVector::zeros(),
            };
            for j in 0..3 {
                rhs[(i, j)] = -(sigma * gp[j] + beta * gn[j]);
            }
            rhs[(i, 3)] = -(dsigma1 * pi + dbeta1 * ni) - dgrav[i][0];
            rhs[(i, 4)] = dsigma1 * pi - dgrav[i][1];
            rhs[(i, 5)] = -dgrav[i][2];
        }
        let d = self.mass_matrix_trig(c12, c1);
        let dinv = spd3_inverse(&d)?;
        if let Some(tau) = tau {
            r0 += tau;
        }
        let qdd = dinv * r0;
        let [d1, d2] = self.mass_matrix_partials_trig(s12, s1);
        let c3 = d1 * qdd;
        let c4 = d2 * qdd;
        for i in 0..3 {
            rhs[(i, 3)] -= c3[i];
            rhs[(i, 4)] -= c4[i];
        }
        let dq = dinv * rhs;
        let mut f = StateVector::zeros();
        let mut jac = SMatrix::<T, 6, 6>::zeros();
        for i in 0..3 {
            f[i] = qdd[i];
            f[3 + i] = x[i];
            jac[(3 + i, i)] = T::one();
            for j in 0..6 {
                jac[(i, j)] = dq[(i, j)];
            }
        }
        Some((f, jac))
    }

    /// The input vector fields `g(x)` (6×2): `[D⁻¹ B; 0]`.
    pub fn input_fields<T: Scalar>(&self, x: &StateVector<T>) -> SMatrix<T, 6, 2> {
        let q = Vector3::new(x[3], x[4], x[5]);
        let dinv =
            spd3_inverse(&self.mass_matrix(&q)).unwrap_or_else(|| Matrix3::repeat(T::c(f64::NAN)));
        let mut g = SMatrix::<T, 6, 2>::zeros();
        for j in 0..2 {
            for i in 0..3 {
                g[(i, j)] = dinv[(i, j)];
            }
        }
        g
    }

    /// Positions of the hip, the swing foot and the centres of mass.
    pub fn kinematics<T: Scalar>(&self, q: &Vector3<T>) -> Kinematics<T> {
        self.kinematics_units(unit(q[2] + q[0]), unit(q[2] + q[1]), unit(q[2]))
    }

    /// [`Self::kinematics`] with the angles' `sin_cos` from `trig` (one per integrator step in the
    /// closed loop).
    pub fn kinematics_cached(
        &self,
        q: &Vector3<f64>,
        trig: &mut super::trig::TrigCache,
    ) -> Kinematics<f64> {
        let t = trig.get(&[q[0], q[1], q[2]]);
        self.kinematics_trig(&t)
    }

    /// [`Self::kinematics`] from the angles' `sin` and `cos`.
    pub fn kinematics_trig(&self, t: &super::trig::AngleTrig) -> Kinematics<f64> {
        let [s1, s2, sp] = t.s;
        let [c1, c2, cp] = t.c;
        // unit(a) = (-sin a, cos a) for a = ψ + δ1, ψ + δ2, ψ by the addition formulas.
        let u1 = Vector2::new(-(sp * c1 + cp * s1), cp * c1 - sp * s1);
        let u2 = Vector2::new(-(sp * c2 + cp * s2), cp * c2 - sp * s2);
        self.kinematics_units(u1, u2, Vector2::new(-sp, cp))
    }

    /// Positions from the unit vectors of the stance leg, the swing leg and the torso.
    fn kinematics_units<T: Scalar>(
        &self,
        u1: Vector2<T>,
        u2: Vector2<T>,
        u3: Vector2<T>,
    ) -> Kinematics<T> {
        let p = &self.params;
        let hip = -u1 * T::c(p.l1);
        Kinematics {
            hip,
            swing_foot: hip + u2 * T::c(p.l2),
            com1: hip + u1 * T::c(p.s1),
            com2: hip + u2 * T::c(p.s2),
            com3: hip + u3 * T::c(p.s3),
            head: hip + u3 * T::c(p.l3),
        }
    }

    /// Height of the swing foot above the ground, `z2(q)` (m).
    pub fn swing_foot_height<T: Scalar>(&self, q: &Vector3<T>) -> T {
        self.kinematics(q).swing_foot[1]
    }

    /// Kinetic energy `½ q̇ᵀ D q̇` (J).
    pub fn kinetic_energy<T: Scalar>(&self, q: &Vector3<T>, qd: &Vector3<T>) -> T {
        qd.dot(&(self.mass_matrix(q) * qd)) * 0.5
    }

    /// Potential energy `Σ m g z_com` (J), zero at the stance foot's height.
    pub fn potential_energy<T: Scalar>(&self, q: &Vector3<T>) -> T {
        let k = self.kinematics(q);
        let p = &self.params;
        (k.com1[1] * p.m1 + k.com2[1] * p.m2 + k.com3[1] * p.m3) * p.g
    }

    /// Total mechanical energy (J).
    pub fn energy<T: Scalar>(&self, q: &Vector3<T>, qd: &Vector3<T>) -> T {
        self.kinetic_energy(q, qd) + self.potential_energy(q)
    }

    /// Horizontal velocity of the hip (m/s).
    pub fn hip_velocity(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector2<f64> {
        let phi1 = q[2] + q[0];
        -unit_prime(phi1) * (self.params.l1 * (qd[0] + qd[2]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::{DualSVec64, jacobian};

    fn q0() -> Vector3<f64> {
        Vector3::new(-2.8798, -2.3562, -0.5236)
    }

    #[test]
    fn gravity_is_gradient_of_potential() {
        let m = BipedModel::paper();
        let q = Vector3::new(-2.7, -2.5, -0.4);
        let (_, jac) = jacobian(
            |q: Vector3<DualSVec64<3>>| nalgebra::SVector::<_, 1>::new(m.potential_energy(&q)),
            &q,
        );
        let g = m.gravity(&q);
        for i in 0..3 {
            assert!((jac[(0, i)] - g[i]).abs() < 1e-12, "{i}");
        }
    }

    #[test]
    fn mass_matrix_partials_match_ad() {
        let m = BipedModel::paper();
        let q = Vector3::new(-2.7, -2.5, -0.4);
        let parts = m.mass_matrix_partials(&q);
        let (_, jac) = jacobian(
            |q: Vector3<DualSVec64<3>>| {
                let d = m.mass_matrix(&q);
                nalgebra::SVector::<_, 9>::from_iterator(d.iter().copied())
            },
            &q,
        );
        for k in 0..2 {
            for idx in 0..9 {
                assert!((jac[(idx, k)] - parts[k].as_slice()[idx]).abs() < 1e-12);
            }
        }
        for idx in 0..9 {
            assert!(jac[(idx, 2)].abs() < 1e-14, "D must not depend on psi");
        }
    }

    #[test]
    fn drift_jacobian_matches_full_automatic_differentiation() {
        let m = BipedModel::paper();
        let x = StateVector::from_column_slice(&[-1.4, 1.3, 0.1, -2.7, -2.4, -0.45]);
        let (f, j) = m.drift_jacobian(&x).unwrap();
        let (f2, j2) = jacobian(|x: nalgebra::SVector<DualSVec64<6>, 6>| m.drift(&x), &x);
        assert!((f - f2).norm() < 1e-12);
        assert!((j - j2).norm() < 1e-10, "{}", (j - j2).norm());
    }

    #[test]
    fn kinematics_of_paper_pre_impact_state() {
        let m = BipedModel::paper();
        let k = m.kinematics(&q0());
        // Mirror configuration, legs at ±15° from the vertical: the swing foot touches the
        // ground 2 l sin 15° ahead of the stance foot.
        assert!(k.swing_foot[1].abs() < 1e-4);
        assert!((k.swing_foot[0] - 2.0 * 0.8 * (15f64.to_radians()).sin()).abs() < 1e-4);
        assert!(k.hip[1] > 0.77);
        assert!(k.com3[0] > k.hip[0], "torso leans forward");
    }
}
