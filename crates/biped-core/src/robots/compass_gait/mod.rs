//! The passive compass gait: two rigid legs joined at a frictionless hip, walking down a ramp
//! (Goswami, Thuilot & Espiau, *A study of the passive gait of a compass-like biped robot:
//! symmetry and chaos*, IJRR 17(12), 1998; the model of Drake's `examples/compass_gait`, whose
//! physics this module follows exactly so the numbers can be compared; see
//! `docs/compass-gait.md`).
//!
//! # Conventions
//!
//! * World frame: `x` horizontal, pointing in the walking direction, which is the direction in
//!   which the ramp descends (forward is downhill for `slope > 0`); `z` vertical, up; the stance
//!   foot at the origin. Positions are `Vector2 = [x, z]`. The ramp through the stance foot is
//!   `z = -x tan γ`; its downhill tangent is `t = (cos γ, -sin γ)` and its outward normal
//!   `n = (sin γ, cos γ)`.
//! * `q = [θ_st, θ_sw]`, Drake's `[stance, swing]`: each is the angle of a leg's foot-to-hip
//!   direction from the world's upward vertical, positive when the hip is ahead (`+x`, downhill)
//!   of that leg's foot, i.e. clockwise when `x` points right and `z` up (positive about
//!   `y = z × x`, which points into the page). So `hip = l (sin θ_st, cos θ_st)` and
//!   `swing foot = hip - l (sin θ_sw, cos θ_sw)`; the swing foot is in front of the stance foot
//!   when `θ_sw < θ_st`, and it touches the ramp, legs apart, when `θ_st + θ_sw = 2γ` (the legs
//!   form an isosceles triangle with the ramp).
//! * State `x = [q̇; q] = [θ̇_st, θ̇_sw, θ_st, θ_sw]` (velocities first, as for the project's
//!   three-link robot; Drake orders `[stance, swing, stancedot, swingdot]`).
//! * `tau` is a generalised force on `q` (N·m, virtual work `tauᵀ δq`); Drake's hip torque `u`
//!   enters as `tau = [-u, u]` ([`CompassGait::hip_torque`]). The passive walker has `tau = 0`.
//!
//! # Model
//!
//! Swing phase, stance foot pinned (Drake's `MassMatrix`, `DynamicsBiasTerm`):
//! `D(q) q̈ + C(q, q̇) q̇ + G(q) = tau` with, for `a = l - b`,
//! `D = [[m_h l² + m (l² + a²), -m l b cos(θ_st - θ_sw)], [·, m b²]]`,
//! `C q̇ = m l b sin(θ_st - θ_sw) [-θ̇_sw², θ̇_st²]`,
//! `G = [-(m_h l + m (a + l)) g sin θ_st, m b g sin θ_sw]`.
//! The impact ([`CompassGait::impact`]) is Drake's `CollisionDynamics`: rigid, perfectly
//! inelastic, no slip, the old stance foot released, then the legs are relabelled.

pub mod analysis;
mod impact;
mod params;
mod robot;
mod step;

pub use impact::CompassImpact;
pub use params::{CompassGaitError, CompassGaitParams};
pub use robot::CompassCache;
pub use step::{MAX_STEP_DURATION, PassiveStep};

use crate::ad::Scalar;
use nalgebra::{Matrix2, SVector, Vector2};

/// Compass-gait state `x = [θ̇_st, θ̇_sw, θ_st, θ_sw]` (rad/s, rad/s, rad, rad).
pub type CompassState<T = f64> = SVector<T, 4>;

/// The compass-gait model: validated parameters plus the constant combinations that appear in
/// `D`, `C` and `G` (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct CompassGait {
    params: CompassGaitParams,
    /// `a = l - b`, foot to leg mass (m).
    a: f64,
    /// `D11 = m_h l² + m (l² + a²)`.
    d11: f64,
    /// `D22 = m b²`.
    d22: f64,
    /// `m l b`, the amplitude of `D12` and of the Coriolis terms.
    mlb: f64,
    /// `(m_h l + m (a + l)) g`, the stance-leg gravity torque amplitude.
    g_st: f64,
    /// `m b g`, the swing-leg gravity torque amplitude.
    g_sw: f64,
    /// `(sin γ, cos γ)` of the slope.
    slope_sin_cos: (f64, f64),
}

/// Positions (m) in the world frame (`x` forward and horizontal, `z` up, stance foot at the
/// origin), each `[x, z]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompassKinematics<T: Scalar = f64> {
    /// The hip (and the hip's point mass).
    pub hip: Vector2<T>,
    /// The swing foot.
    pub swing_foot: Vector2<T>,
    /// The stance leg's point mass, at `a = l - b` from the stance foot.
    pub stance_com: Vector2<T>,
    /// The swing leg's point mass, at `b` from the hip.
    pub swing_com: Vector2<T>,
}

/// `(sin θ, cos θ)`: the unit foot-to-hip direction of a leg at angle `θ`.
#[inline]
fn leg_dir<T: Scalar>(theta: T) -> Vector2<T> {
    let (s, c) = theta.sin_cos();
    Vector2::new(s, c)
}

/// `d/dθ (sin θ, cos θ) = (cos θ, -sin θ)`.
#[inline]
fn leg_dir_prime<T: Scalar>(theta: T) -> Vector2<T> {
    let (s, c) = theta.sin_cos();
    Vector2::new(c, -s)
}

/// The out-of-plane (`y = z × x`) component of the planar cross product `u × v` for `[x, z]`
/// vectors: `u_z v_x - u_x v_z` (positive for rotations that increase the leg angles).
#[inline]
fn cross_y<T: Scalar>(u: &Vector2<T>, v: &Vector2<T>) -> T {
    u[1] * v[0] - u[0] * v[1]
}

/// `(q, q̇)` of a state `[q̇; q]`.
#[inline]
fn split<T: Scalar>(x: &CompassState<T>) -> (Vector2<T>, Vector2<T>) {
    (Vector2::new(x[2], x[3]), Vector2::new(x[0], x[1]))
}

/// Names of the state components, in order.
const STATE_NAMES: [&str; 4] = [
    "thetadot_stance",
    "thetadot_swing",
    "theta_stance",
    "theta_swing",
];

impl CompassGait {
    /// Builds the model after validating the parameters ([`CompassGaitParams::validate`]).
    pub fn new(params: CompassGaitParams) -> Result<Self, CompassGaitError> {
        params.validate()?;
        let p = &params;
        let (m, mh, l, b, g) = (
            p.mass_leg,
            p.mass_hip,
            p.length_leg,
            p.center_of_mass_leg,
            p.gravity,
        );
        let a = l - b;
        Ok(Self {
            a,
            d11: mh * l * l + m * (l * l + a * a),
            d22: m * b * b,
            mlb: m * l * b,
            g_st: (mh * l + m * (a + l)) * g,
            g_sw: m * b * g,
            slope_sin_cos: p.slope.sin_cos(),
            params,
        })
    }

    /// The model with Drake's default parameters.
    pub fn drake() -> Self {
        Self::new(CompassGaitParams::default()).expect("Drake's defaults are valid")
    }

    /// The parameters this model was built from.
    pub fn params(&self) -> &CompassGaitParams {
        &self.params
    }

    /// Mass matrix `D(q)` (Drake's `MassMatrix`): symmetric positive definite, depending on
    /// `θ_st - θ_sw` only.
    pub fn mass_matrix<T: Scalar>(&self, q: &Vector2<T>) -> Matrix2<T> {
        let d12 = -(q[0] - q[1]).cos() * self.mlb;
        Matrix2::new(T::c(self.d11), d12, d12, T::c(self.d22))
    }

    /// Coriolis and centrifugal matrix by the Christoffel symbols of the first kind,
    /// `C_kj = Σ_i ½ (∂D_kj/∂q_i + ∂D_ki/∂q_j - ∂D_ij/∂q_k) q̇_i`; with `D12 = -m l b cos(θ_st -
    /// θ_sw)` this is `m l b sin(θ_st - θ_sw) [[0, -θ̇_sw], [θ̇_st, 0]]`, and `Ḋ - 2C` is
    /// skew-symmetric.
    pub fn coriolis_matrix<T: Scalar>(&self, q: &Vector2<T>, qd: &Vector2<T>) -> Matrix2<T> {
        let s = (q[0] - q[1]).sin() * self.mlb;
        Matrix2::new(T::zero(), -s * qd[1], s * qd[0], T::zero())
    }

    /// The Coriolis vector `C(q, q̇) q̇ = m l b sin(θ_st - θ_sw) [-θ̇_sw², θ̇_st²]` (the velocity
    /// part of Drake's `DynamicsBiasTerm`).
    pub fn coriolis_vector<T: Scalar>(&self, q: &Vector2<T>, qd: &Vector2<T>) -> Vector2<T> {
        let s = (q[0] - q[1]).sin() * self.mlb;
        Vector2::new(-s * qd[1] * qd[1], s * qd[0] * qd[0])
    }

    /// Gravity vector `G(q) = ∂V/∂q = [-(m_h l + m (a + l)) g sin θ_st, m b g sin θ_sw]` (minus
    /// Drake's `τ_g`).
    pub fn gravity<T: Scalar>(&self, q: &Vector2<T>) -> Vector2<T> {
        Vector2::new(-q[0].sin() * self.g_st, q[1].sin() * self.g_sw)
    }

    /// Drake's hip torque input `u` (N·m, acting on the swing leg, its reaction on the stance
    /// leg) as the generalised force `tau = B u` with `B = [-1, 1]` (Drake's
    /// `DoCalcTimeDerivatives`).
    pub fn hip_torque<T: Scalar>(u: T) -> Vector2<T> {
        Vector2::new(-u, u)
    }

    /// Accelerations `q̈ = D⁻¹ (tau - C q̇ - G)` for a generalised force `tau` on `q`. `None` if
    /// `D` is not positive definite (never for valid parameters: `det D ≥ m² b² a² > 0`).
    pub fn acceleration<T: Scalar>(
        &self,
        q: &Vector2<T>,
        qd: &Vector2<T>,
        tau: &Vector2<T>,
    ) -> Option<Vector2<T>> {
        let d = self.mass_matrix(q);
        let rhs = tau - self.coriolis_vector(q, qd) - self.gravity(q);
        // The 2×2 inverse by its adjugate: exact for dual numbers, no pivoting needed for an
        // SPD matrix.
        let det = d[(0, 0)] * d[(1, 1)] - d[(0, 1)] * d[(1, 0)];
        let dv = det.value();
        if !(dv > 0.0 && dv.is_finite()) {
            return None;
        }
        let r = det.recip();
        Some(Vector2::new(
            (d[(1, 1)] * rhs[0] - d[(0, 1)] * rhs[1]) * r,
            (d[(0, 0)] * rhs[1] - d[(1, 0)] * rhs[0]) * r,
        ))
    }

    /// The vector field `ẋ = [q̈; q̇]` for the state `x = [q̇; q]` and generalised force `tau`
    /// (Drake's `DoCalcTimeDerivatives`, reordered); NaN if `D` were singular.
    pub fn flow<T: Scalar>(&self, x: &CompassState<T>, tau: &Vector2<T>) -> CompassState<T> {
        let (q, qd) = split(x);
        let qdd = self
            .acceleration(&q, &qd, tau)
            .unwrap_or_else(|| Vector2::repeat(T::c(f64::NAN)));
        CompassState::new(qdd[0], qdd[1], qd[0], qd[1])
    }

    /// The passive vector field [`Self::drift`] from the legs' `sin` and `cos` `t` (of
    /// `[θ_st, θ_sw]`, e.g. from a [`TrigCache`](crate::robots::three_link::trig::TrigCache)):
    /// `sin` and `cos` of `θ_st - θ_sw` by the addition formulas, then the same operations as
    /// [`Self::acceleration`] (equal to it up to rounding; the closed loop's hot path: four
    /// library calls per evaluation were half of the walk's instructions).
    pub fn drift_trig(
        &self,
        x: &CompassState,
        t: &crate::robots::three_link::trig::AngleTrig<2>,
    ) -> CompassState {
        let ([s_st, s_sw], [c_st, c_sw]) = (t.s, t.c);
        let c_d = c_st * c_sw + s_st * s_sw;
        let s_d = s_st * c_sw - c_st * s_sw;
        let d12 = -c_d * self.mlb;
        let s = s_d * self.mlb;
        let rhs = [
            s * x[1] * x[1] + s_st * self.g_st,
            -(s * x[0] * x[0]) - s_sw * self.g_sw,
        ];
        let det = self.d11 * self.d22 - d12 * d12;
        if !(det > 0.0 && det.is_finite()) {
            return CompassState::repeat(f64::NAN);
        }
        let r = det.recip();
        CompassState::new(
            (self.d22 * rhs[0] - d12 * rhs[1]) * r,
            (self.d11 * rhs[1] - d12 * rhs[0]) * r,
            x[0],
            x[1],
        )
    }

    /// Hip height and swing foot height above the ramp (m) from the legs' `sin` and `cos`
    /// ([`Self::hip_height`], [`Self::swing_foot_height`] by the addition formulas).
    pub fn heights_trig(&self, t: &crate::robots::three_link::trig::AngleTrig<2>) -> (f64, f64) {
        let (sg, cg) = self.slope_sin_cos;
        let l = self.params.length_leg;
        let c_st = t.c[0] * cg + t.s[0] * sg;
        let c_sw = t.c[1] * cg + t.s[1] * sg;
        (c_st * l, (c_st - c_sw) * l)
    }

    /// The passive vector field, [`Self::flow`] with `tau = 0`.
    pub fn drift<T: Scalar>(&self, x: &CompassState<T>) -> CompassState<T> {
        self.flow(x, &Vector2::zeros())
    }

    /// Positions of the hip, the swing foot and the two leg masses in the world frame, stance
    /// foot at the origin (Drake's `FloatingBaseStateOut` and the potential energy's heights).
    pub fn kinematics<T: Scalar>(&self, q: &Vector2<T>) -> CompassKinematics<T> {
        let p = &self.params;
        let (e_st, e_sw) = (leg_dir(q[0]), leg_dir(q[1]));
        let hip = e_st * T::c(p.length_leg);
        CompassKinematics {
            hip,
            swing_foot: hip - e_sw * T::c(p.length_leg),
            stance_com: e_st * T::c(self.a),
            swing_com: hip - e_sw * T::c(p.center_of_mass_leg),
        }
    }

    /// A world vector `[x, z]` in the ramp's frame: `[along the ramp, downhill; along the ramp's
    /// outward normal]`, i.e. `[p·t, p·n]` with `t = (cos γ, -sin γ)`, `n = (sin γ, cos γ)`.
    pub fn to_slope_frame<T: Scalar>(&self, p: &Vector2<T>) -> Vector2<T> {
        let (s, c) = self.params.slope.sin_cos();
        Vector2::new(p[0] * c - p[1] * s, p[0] * s + p[1] * c)
    }

    /// Height of the swing foot above the ramp, along its normal (m):
    /// `l (cos(θ_st - γ) - cos(θ_sw - γ)) = -2 l sin((θ_st + θ_sw)/2 - γ) sin((θ_st - θ_sw)/2)`
    /// (the product form is the one Drake's witness function reasons with).
    pub fn swing_foot_height<T: Scalar>(&self, q: &Vector2<T>) -> T {
        let g = self.params.slope;
        ((q[0] - g).cos() - (q[1] - g).cos()) * self.params.length_leg
    }

    /// Height of the hip above the ramp, along its normal: `l cos(θ_st - γ)` (m).
    pub fn hip_height<T: Scalar>(&self, q: &Vector2<T>) -> T {
        (q[0] - self.params.slope).cos() * self.params.length_leg
    }

    /// Distance along the ramp from the stance foot to the swing foot when both are on the ramp,
    /// `2 l sin((θ_st - θ_sw)/2)` (m): the chord of the isosceles triangle the legs make with the
    /// ramp, which is Drake's stance-toe increment at a collision.
    pub fn step_length<T: Scalar>(&self, q: &Vector2<T>) -> T {
        ((q[0] - q[1]) * 0.5).sin() * (2.0 * self.params.length_leg)
    }

    /// Kinetic energy `½ q̇ᵀ D q̇` (J), equal to Drake's `DoCalcKineticEnergy`.
    pub fn kinetic_energy<T: Scalar>(&self, q: &Vector2<T>, qd: &Vector2<T>) -> T {
        qd.dot(&(self.mass_matrix(q) * qd)) * 0.5
    }

    /// Potential energy `Σ m_i g z_i` of the three point masses (J), zero at the stance foot's
    /// height (Drake's `DoCalcPotentialEnergy` with the stance toe at the origin).
    pub fn potential_energy<T: Scalar>(&self, q: &Vector2<T>) -> T {
        let k = self.kinematics(q);
        let p = &self.params;
        ((k.stance_com[1] + k.swing_com[1]) * p.mass_leg + k.hip[1] * p.mass_hip) * p.gravity
    }

    /// Total mechanical energy `T + V` (J); constant along the passive swing flow.
    pub fn energy<T: Scalar>(&self, q: &Vector2<T>, qd: &Vector2<T>) -> T {
        self.kinetic_energy(q, qd) + self.potential_energy(q)
    }

    /// Velocities `[x, z]` (m/s) of the hip, the swing foot and the two leg masses, stance foot
    /// pinned.
    pub fn velocities<T: Scalar>(&self, x: &CompassState<T>) -> CompassKinematics<T> {
        let (q, qd) = split(x);
        let p = &self.params;
        let (v_st, v_sw) = (leg_dir_prime(q[0]) * qd[0], leg_dir_prime(q[1]) * qd[1]);
        let hip = v_st * T::c(p.length_leg);
        CompassKinematics {
            hip,
            swing_foot: hip - v_sw * T::c(p.length_leg),
            stance_com: v_st * T::c(self.a),
            swing_com: hip - v_sw * T::c(p.center_of_mass_leg),
        }
    }

    /// Angular momentum of the three point masses about the point `o` (world frame, `[x, z]`
    /// relative to the stance foot), stance foot pinned: `Σ m_i (r_i - o) × v_i`, its `y = z × x`
    /// component (kg·m²/s; positive for rotations that increase the leg angles, the sign of
    /// Drake's `compass_gait_test.cc`). Conserved through the impact about the new stance foot.
    pub fn angular_momentum<T: Scalar>(&self, x: &CompassState<T>, o: &Vector2<T>) -> T {
        let (q, _) = split(x);
        let k = self.kinematics(&q);
        let v = self.velocities(x);
        let p = &self.params;
        (cross_y(&(k.stance_com - o), &v.stance_com) + cross_y(&(k.swing_com - o), &v.swing_com))
            * p.mass_leg
            + cross_y(&(k.hip - o), &v.hip) * p.mass_hip
    }

    /// The guard, negative during a step; a foot collision is its upward zero crossing. It is
    /// minus Drake's witness function `FootCollision`:
    /// `guard = min(θ_st + θ_sw - 2γ, θ_st - θ_sw)` (rad).
    ///
    /// With the legs apart and the swing foot in front (`θ_sw < θ_st`) the first term has the
    /// sign of minus the swing foot's height above the ramp ([`Self::swing_foot_height`] =
    /// `-2 l sin((θ_st + θ_sw)/2 - γ) sin((θ_st - θ_sw)/2)`), so the guard reaches zero from below
    /// exactly when the foot reaches the ramp. The second term keeps the guard negative while
    /// the swing foot is behind the stance foot (`θ_sw > θ_st`): as in Drake, the foot's
    /// unavoidable grazing of the ramp at mid-stance (equal legs) is not an impact while the
    /// swing leg comes forward. A collision with the foot exactly beside the stance foot is
    /// still detected (the guard then crosses zero through its second term) when the legs pass
    /// each other with the foot below the ramp, `θ_st = θ_sw > γ`, as Drake's witness does.
    ///
    /// Both terms are angles, taken into `[-π, π)` (unchanged inside it) so that a state written
    /// with a leg angle 2π away has the same guard.
    pub fn guard<T: Scalar>(&self, x: &CompassState<T>) -> T {
        let apart = crate::robots::wrap_angle_scalar(x[2] + x[3] - 2.0 * self.params.slope);
        let behind = crate::robots::wrap_angle_scalar(x[2] - x[3]);
        if apart.value() <= behind.value() {
            apart
        } else {
            behind
        }
    }

    /// A physical fall test: `Some(reason)`, with the number, if a state component is not
    /// finite, if the hip is less than half a leg length above the ramp, or if the stance leg is
    /// at or past horizontal (`|θ_st| ≥ π/2`).
    pub fn fall(&self, x: &CompassState) -> Option<String> {
        for (name, v) in STATE_NAMES.iter().zip(x.iter()) {
            if !v.is_finite() {
                return Some(format!("state component {name} = {v} is not finite"));
            }
        }
        let l = self.params.length_leg;
        let h = self.hip_height(&Vector2::new(x[2], x[3]));
        if h < 0.5 * l {
            return Some(format!(
                "hip {h:.4} m above the ramp, below half a leg length ({:.4} m)",
                0.5 * l
            ));
        }
        // Angles have no chart: the leg is past horizontal when its foot-to-hip direction
        // points downward, whatever multiple of 2π the angle is written with.
        if x[2].cos() <= 0.0 {
            return Some(format!(
                "stance leg angle {:.4} rad (modulo 2 pi) at or past horizontal",
                crate::robots::wrap_angle(x[2])
            ));
        }
        None
    }
}

/// The passive compass gait has no estimator: nothing is fed back.
impl crate::observer::registry::EstimatorSettings
    for crate::observer::registry::NoEstimators<CompassGait>
{
    type Robot = CompassGait;
    const ROBOT: &'static str = "compass-gait";

    fn estimators()
    -> &'static [&'static crate::observer::registry::EstimatorEntry<CompassGait, Self>] {
        &[]
    }

    fn validate(&self, _dt: f64) -> Result<(), crate::observer::GainError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cached_trig_flow_and_heights_equal_the_library_ones_to_rounding() {
        use crate::robots::three_link::trig::TrigCache;
        for m in [
            CompassGait::drake(),
            CompassGait::new(CompassGaitParams {
                mass_hip: 8.0,
                mass_leg: 4.0,
                length_leg: 0.9,
                center_of_mass_leg: 0.35,
                gravity: 9.81,
                slope: 0.04,
            })
            .unwrap(),
        ] {
            let mut cache = TrigCache::<2>::new();
            for k in 0..400 {
                let u = k as f64 * 0.01;
                let x =
                    CompassState::new(1.5 * u.sin(), -2.0 * u.cos(), 0.3 * u.sin(), -0.3 * u.cos());
                let exact = m.drift(&x);
                let t = cache.get(&[x[2], x[3]]);
                let fast = m.drift_trig(&x, &t);
                for i in 0..4 {
                    let scale = exact[i].abs().max(1.0);
                    assert!(
                        (fast[i] - exact[i]).abs() <= 1e-14 * scale,
                        "{k} {i}: {fast} {exact}"
                    );
                }
                let q = Vector2::new(x[2], x[3]);
                let (hip, foot) = m.heights_trig(&t);
                assert!((hip - m.hip_height(&q)).abs() < 1e-15);
                assert!((foot - m.swing_foot_height(&q)).abs() < 1e-15);
            }
        }
    }
    use crate::simulate::{Dopri5, Tolerances};
    use num_dual::{Dual64, DualSVec64, jacobian};

    /// A few states with angles and velocities of both signs.
    fn states() -> Vec<CompassState> {
        vec![
            CompassState::new(1.5, 1.8, 0.3, -0.2),
            CompassState::new(1.1, 0.4, -0.2, 0.3),
            CompassState::new(-0.8, 2.5, 0.7, -1.1),
            CompassState::new(3.0, -4.0, -1.2, 2.0),
        ]
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        let m = CompassGait::drake();
        for x in states() {
            let (q, _) = split(&x);
            let d = m.mass_matrix(&q);
            assert_eq!(d[(0, 1)], d[(1, 0)]);
            let eig = d.symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "{eig}");
        }
        // Positive definite even for parallel legs with a massless hip.
        let light = CompassGait::new(CompassGaitParams {
            mass_hip: 0.0,
            ..Default::default()
        })
        .unwrap();
        let d = light.mass_matrix(&Vector2::new(0.3, 0.3));
        assert!(d.symmetric_eigenvalues().min() > 0.0);
    }

    #[test]
    fn gravity_is_the_gradient_of_the_potential() {
        let m = CompassGait::drake();
        for x in states() {
            let (q, _) = split(&x);
            let (_, jac) = jacobian(
                |q: Vector2<DualSVec64<2>>| SVector::<_, 1>::new(m.potential_energy(&q)),
                &q,
            );
            let g = m.gravity(&q);
            for i in 0..2 {
                assert!(
                    (jac[(0, i)] - g[i]).abs() < 1e-12,
                    "{i}: {}",
                    jac[(0, i)] - g[i]
                );
            }
        }
    }

    #[test]
    fn kinetic_energy_is_half_the_sum_of_m_v_squared() {
        let m = CompassGait::drake();
        let p = m.params().clone();
        for x in states() {
            let (q, qd) = split(&x);
            let v = m.velocities(&x);
            let t = 0.5
                * (p.mass_leg * (v.stance_com.norm_squared() + v.swing_com.norm_squared())
                    + p.mass_hip * v.hip.norm_squared());
            assert!((m.kinetic_energy(&q, &qd) - t).abs() < 1e-12 * t.max(1.0));
        }
    }

    #[test]
    fn velocities_are_the_time_derivatives_of_the_positions() {
        let m = CompassGait::drake();
        for x in states() {
            // Positions along q + ε q̇: the ε parts are the velocities.
            let qe = Vector2::new(Dual64::new(x[2], x[0]), Dual64::new(x[3], x[1]));
            let k = m.kinematics(&qe);
            let v = m.velocities(&x);
            for (p, w) in [
                (k.hip, v.hip),
                (k.swing_foot, v.swing_foot),
                (k.stance_com, v.stance_com),
                (k.swing_com, v.swing_com),
            ] {
                assert!((p.map(|c| c.eps) - w).norm() < 1e-13);
            }
        }
    }

    #[test]
    fn coriolis_vector_matches_the_lagrangian_identity_by_ad() {
        // C q̇ = Ḋ q̇ - ½ ∂(q̇ᵀ D q̇)/∂q, with Ḋ the directional derivative of D along q̇ (dual
        // numbers) and the gradient from num_dual::jacobian.
        let m = CompassGait::drake();
        for x in states() {
            let (q, qd) = split(&x);
            let qe = Vector2::new(Dual64::new(q[0], qd[0]), Dual64::new(q[1], qd[1]));
            let d_dot = m.mass_matrix(&qe).map(|c| c.eps);
            let (_, grad) = jacobian(
                |q: Vector2<DualSVec64<2>>| {
                    let qd = qd.map(DualSVec64::<2>::from);
                    SVector::<_, 1>::new(qd.dot(&(m.mass_matrix(&q) * qd)))
                },
                &q,
            );
            let expected = d_dot * qd - grad.transpose() * 0.5;
            let cq = m.coriolis_vector(&q, &qd);
            assert!((cq - expected).norm() < 1e-12, "{cq} vs {expected}");
            // The Christoffel matrix gives the same vector, and Ḋ - 2C is skew-symmetric.
            let c = m.coriolis_matrix(&q, &qd);
            assert!((c * qd - cq).norm() < 1e-12);
            let n = d_dot - c * 2.0;
            assert!((n + n.transpose()).norm() < 1e-12);
        }
    }

    #[test]
    fn drakes_hip_torque_fixed_point() {
        // Drake's TestHipTorque: swing leg horizontal forward, centre of mass over the stance
        // foot, hip torque m g b holding the swing leg: a fixed point of the flow.
        let m = CompassGait::drake();
        let p = m.params();
        let (ml, mh, l, b) = (p.mass_leg, p.mass_hip, p.length_leg, p.center_of_mass_leg);
        let stance = (ml * b / (ml * b + (ml + mh) * l)).asin();
        let x = CompassState::new(0.0, 0.0, stance, std::f64::consts::FRAC_PI_2);
        let tau = CompassGait::hip_torque(ml * p.gravity * b);
        let f = m.flow(&x, &tau);
        assert!(f.amax() < 1e-14, "{f}");
        // Without the torque the swing leg falls.
        assert!(m.drift(&x)[1].abs() > 1.0);
    }

    #[test]
    fn energy_rate_vanishes_on_the_passive_flow() {
        // Drake's TestEnergyConservedInSwing, at its states (i + 1, i + 2, i + 3, i + 4):
        // dE/dt = ∇E · f(x), with the gradient by dual numbers.
        let m = CompassGait::drake();
        for i in 0..4 {
            let fi = i as f64;
            let x = CompassState::new(fi + 3.0, fi + 4.0, fi + 1.0, fi + 2.0);
            let (_, grad) = jacobian(
                |x: SVector<DualSVec64<4>, 4>| {
                    let (q, qd) = split(&x);
                    SVector::<_, 1>::new(m.energy(&q, &qd))
                },
                &x,
            );
            let rate = (grad * m.drift(&x))[0];
            assert!(rate.abs() < 1e-11, "{i}: {rate}");
        }
    }

    #[test]
    fn energy_is_conserved_along_the_integrated_swing() {
        let m = CompassGait::drake();
        let tol = Tolerances::tight();
        let mut ig = Dopri5::<CompassState>::new(tol, 1e-3);
        let mut f = |_t: f64, x: &CompassState| m.drift(x);
        // Mid-stride: legs nearly together, swing leg coming forward fast.
        let mut x = CompassState::new(1.2, -1.7, 0.05, 0.02);
        let energy = |x: &CompassState| {
            let (q, qd) = split(x);
            m.energy(&q, &qd)
        };
        let e0 = energy(&x);
        let mut t = 0.0;
        let mut k = f(t, &x);
        let mut worst = 0.0f64;
        while t < 0.3 {
            let (ds, k1) = ig.step(&mut f, t, &x, &k, 0.3).unwrap();
            t = ds.t1();
            x = ds.y1();
            k = k1;
            worst = worst.max(((energy(&x) - e0) / e0).abs());
        }
        assert!((t - 0.3).abs() < 1e-15);
        assert!(worst < 1e-9, "relative energy drift {worst:e}");
        // The state really moved: the swing leg passed the stance leg.
        assert!(x[3] < x[2] - 0.2, "{x}");
    }

    #[test]
    fn kinematics_and_heights() {
        let m = CompassGait::drake();
        let p = m.params().clone();
        let g = p.slope;
        // Legs symmetric about the ramp's normal: swing foot on the ramp, a step length ahead.
        let q = Vector2::new(g + 0.2, g - 0.2);
        let k = m.kinematics(&q);
        let foot = m.to_slope_frame(&k.swing_foot);
        assert!(foot[1].abs() < 1e-15, "{foot}");
        assert!(m.swing_foot_height(&q).abs() < 1e-15);
        assert!((foot[0] - m.step_length(&q)).abs() < 1e-15);
        assert!((m.step_length(&q) - 2.0 * p.length_leg * 0.2f64.sin()).abs() < 1e-15);
        assert!(
            k.swing_foot[0] > 0.0 && k.swing_foot[1] < 0.0,
            "downhill and ahead"
        );
        // The hip over the stance foot.
        let up = m.kinematics(&Vector2::new(0.0, 0.4));
        assert_eq!(up.hip, Vector2::new(0.0, p.length_leg));
        assert!((up.stance_com[1] - (p.length_leg - p.center_of_mass_leg)).abs() < 1e-15);
        assert!((m.hip_height(&Vector2::new(g, 0.0)) - p.length_leg).abs() < 1e-15);
        // The swing foot's height above the ramp equals its world position projected on n.
        for x in states() {
            let (q, _) = split(&x);
            let n = m.to_slope_frame(&m.kinematics(&q).swing_foot)[1];
            assert!((n - m.swing_foot_height(&q)).abs() < 1e-14);
        }
    }

    #[test]
    fn guard_is_minus_drakes_witness() {
        let m = CompassGait::drake();
        let g = m.params().slope;
        let x = |st: f64, sw: f64| CompassState::new(0.0, 0.0, st, sw);
        // Drake's TestCollisionGuard, signs reversed.
        assert!(m.guard(&x(0.1, -0.1)) < 0.0, "foot above the ramp");
        assert!(m.guard(&x(-0.1, 0.1)) < 0.0, "foot below but behind");
        assert!(m.guard(&x(0.1 + g, -0.1 + g)).abs() < 1e-16, "touching");
        // Foot below the ramp and in front: past the collision.
        assert!(m.guard(&x(0.35, -0.2)) > 0.0);
        assert!(m.swing_foot_height(&Vector2::new(0.35, -0.2)) < 0.0);
        // Guard and foot height have opposite signs with the swing foot in front.
        for (st, sw) in [(0.3, -0.1), (0.25, -0.15), (0.4, -0.3), (0.1, 0.05)] {
            let q = Vector2::new(st, sw);
            assert!(m.guard(&x(st, sw)) * m.swing_foot_height(&q) < 0.0);
        }
    }

    #[test]
    fn fall_messages_carry_the_number() {
        let m = CompassGait::drake();
        assert_eq!(m.fall(&CompassState::new(1.0, -1.0, 0.2, -0.1)), None);
        let low = m.fall(&CompassState::new(0.0, 0.0, 1.2, 0.0)).unwrap();
        assert!(low.contains("hip 0.4"), "{low}");
        assert!(low.contains("half a leg length (0.5000 m)"), "{low}");
        let nan = m.fall(&CompassState::new(0.0, f64::NAN, 0.0, 0.0)).unwrap();
        assert!(nan.contains("thetadot_swing = NaN"), "{nan}");
        // A steep ramp lets the stance leg pass horizontal with the hip still high above the
        // ramp (uphill lean).
        let steep = CompassGait::new(CompassGaitParams {
            slope: -0.7,
            ..Default::default()
        })
        .unwrap();
        let past = steep.fall(&CompassState::new(0.0, 0.0, -1.6, 0.0)).unwrap();
        assert!(past.contains("stance leg angle -1.6000 rad"), "{past}");
    }

    #[test]
    fn params_serde_refuses_unknown_fields() {
        let p: CompassGaitParams = serde_json::from_str(r#"{"slope": 0.04}"#).unwrap();
        assert_eq!(p.slope, 0.04);
        assert_eq!(p.mass_hip, 10.0);
        let e = serde_json::from_str::<CompassGaitParams>(r#"{"slop": 0.04}"#).unwrap_err();
        assert!(e.to_string().contains("unknown field `slop`"), "{e}");
        let back: CompassGaitParams =
            serde_json::from_str(&serde_json::to_string(&CompassGaitParams::default()).unwrap())
                .unwrap();
        assert_eq!(back, CompassGaitParams::default());
    }

    #[test]
    fn new_refuses_invalid_parameters() {
        let e = CompassGait::new(CompassGaitParams {
            mass_leg: 0.0,
            ..Default::default()
        })
        .unwrap_err();
        assert!(matches!(
            e,
            CompassGaitError::InvalidParameter {
                field: "mass_leg",
                ..
            }
        ));
    }
}
