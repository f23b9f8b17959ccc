//! Robots: the seam between a planar walking robot with point feet and everything that runs it
//! (the hybrid simulator, controllers, observers, the Poincaré and basin analyses).
//!
//! A robot is described twice, at two levels:
//!
//! * [`SwingDynamics`]: the Lagrangian swing-phase model `D(q) q̈ + C(q, q̇) q̇ + G(q) = B Γ`
//!   over any [`Scalar`], with its configuration size `N` and number of actuators
//!   `U` as const generics, so dual numbers give exact derivatives and a shared test harness
//!   (`tests/robots.rs`) checks every robot's physics the same way (D symmetric positive definite,
//!   `G = ∂V/∂q`, `C q̇` against the Christoffel symbols of `D`, the potential against the centres
//!   of mass of its kinematics, energy conserved by the passive flow);
//! * [`Robot`]: what the simulator needs at `f64`: the flow with its fast path, the guard, the
//!   impact map with relabelling and its impulse, the robot's pose above the ground, physical
//!   fall criteria, what its encoders read. Its state and torque types are associated types, so
//!   the closed loop, controllers and observers are generic over one parameter `R: Robot`.
//!
//! Three robots implement them: [`three_link`] (the paper's biped), [`compass_gait`] (the
//! passive compass gait of Goswami et al. and Drake) and [`rabbit`] (the five-link RABBIT, the
//! paper's future work; model, impact map, an optimised gait and its feedback controller). A new robot is one module here plus an
//! entry in [`ROBOTS`].
//!
//! Angles have no chart: every angle may take any finite value, and nothing in the seam
//! compares an angle with ±π. A robot judges a state physically ([`Robot::fall`]).

pub mod compass_gait;
pub mod rabbit;
pub mod three_link;

use crate::Scalar;
use nalgebra::{SMatrix, SVector};
use std::fmt::Debug;
use std::ops::{Add, Mul, Sub};
use thiserror::Error;

/// Errors of the model layer: a physically impossible parameter or an unusable state.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// A parameter is out of its physical range.
    #[error("invalid parameter `{field}` = {value}: {reason}")]
    InvalidParameter {
        /// The field's name as written in a configuration file.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is refused.
        reason: String,
    },
    /// A state component is not usable (not finite, or physically impossible).
    #[error("invalid {what} state component `{field}` = {value}: {reason}")]
    InvalidState {
        /// Which state (e.g. "initial true").
        what: String,
        /// The component's name.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is refused.
        reason: String,
    },
}

/// A fixed-size real vector the integrator, the sensor and the records can work on: the
/// robots' states, torques and measured joints (`nalgebra::SVector<f64, K>` for any `K`).
pub trait OdeState:
    Copy
    + Debug
    + PartialEq
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<f64, Output = Self>
    + serde::Serialize
    + 'static
{
    /// The zero vector.
    fn zeros() -> Self;
    /// The components.
    fn as_slice(&self) -> &[f64];
    /// The components, mutably.
    fn as_mut_slice(&mut self) -> &mut [f64];
    /// Largest absolute component (0 for an empty vector).
    fn max_abs(&self) -> f64 {
        self.as_slice().iter().fold(0.0, |m, v| m.max(v.abs()))
    }
    /// Euclidean norm.
    fn norm2(&self) -> f64 {
        self.as_slice().iter().map(|v| v * v).sum::<f64>().sqrt()
    }
    /// Whether every component is finite.
    fn is_finite(&self) -> bool {
        self.as_slice().iter().all(|v| v.is_finite())
    }
    /// From a slice of the right length (`None` otherwise).
    fn from_slice(s: &[f64]) -> Option<Self> {
        let mut v = Self::zeros();
        if s.len() != v.as_slice().len() {
            return None;
        }
        v.as_mut_slice().copy_from_slice(s);
        Some(v)
    }
}

impl<const K: usize> OdeState for SVector<f64, K> {
    fn zeros() -> Self {
        SVector::zeros()
    }
    fn as_slice(&self) -> &[f64] {
        nalgebra::Matrix::as_slice(self)
    }
    fn as_mut_slice(&mut self) -> &mut [f64] {
        nalgebra::Matrix::as_mut_slice(self)
    }
}

/// `a - b` wrapped into `[-π, π)`: the distance between two angles, whatever chart each was
/// written in.
pub fn angle_diff(a: f64, b: f64) -> f64 {
    wrap_angle(a - b)
}

/// `a` wrapped into `[-π, π)` (angles are 2π-periodic; only their differences are physical).
/// Inside the range `a` is returned unchanged, bit for bit.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if (-PI..PI).contains(&a) || !a.is_finite() {
        return a;
    }
    let r = (a + PI).rem_euclid(TAU) - PI;
    // Rounding can land on π itself: keep the half-open range.
    if r >= PI { r - TAU } else { r }
}

/// [`wrap_angle`] over any scalar: `v` shifted by a multiple of 2π into `[-π, π)`. The shift
/// is a constant, so derivatives carried by a dual number are untouched; inside the range `v`
/// is returned as it is, bit for bit.
pub fn wrap_angle_scalar<T: Scalar>(v: T) -> T {
    let r = v.value();
    let w = wrap_angle(r);
    if w == r { v } else { v - T::c(r - w) }
}

/// The swing-phase Lagrangian model `D(q) q̈ + C(q, q̇) q̇ + G(q) = B Γ` of a planar robot with
/// `N` generalised coordinates and `U` actuators, over any scalar (f64 or dual numbers).
pub trait SwingDynamics<const N: usize, const U: usize> {
    /// Inertia matrix `D(q)`, symmetric positive definite.
    fn mass_matrix<T: Scalar>(&self, q: &SVector<T, N>) -> SMatrix<T, N, N>;
    /// Coriolis and centrifugal vector `C(q, q̇) q̇`.
    fn coriolis_vector<T: Scalar>(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N>;
    /// Gravity vector `G(q) = ∂V/∂q`.
    fn gravity<T: Scalar>(&self, q: &SVector<T, N>) -> SVector<T, N>;
    /// Input matrix `B` (`N × U`): generalised forces `B Γ` from actuator torques `Γ`.
    fn input_matrix(&self) -> SMatrix<f64, N, U>;
    /// Potential energy `V(q)` (J).
    fn potential_energy<T: Scalar>(&self, q: &SVector<T, N>) -> T;
    /// Kinetic energy `½ q̇ᵀ D(q) q̇` (J).
    fn kinetic_energy<T: Scalar>(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> T {
        qd.dot(&(self.mass_matrix(q) * qd)) * T::c(0.5)
    }
    /// The kinematics: hip, swing foot and every body's centre of mass in the world frame
    /// (`x` forward, `z` up, the stance foot at the origin), over any scalar.
    fn landmarks<T: Scalar>(&self, q: &SVector<T, N>) -> Landmarks<T>;
    /// Gravitational acceleration `g` (m/s²), with which `V = g Σ m z_com`.
    fn gravity_acceleration(&self) -> f64;
    /// A Coriolis matrix `C(q, q̇)` with `C q̇` the Coriolis vector and `Ḋ - 2C` skew: the
    /// Christoffel symbols of the first kind, `C_kj = Σ_i ½ (∂D_kj/∂q_i + ∂D_ki/∂q_j -
    /// ∂D_ij/∂q_k) q̇_i`, here from `∂D/∂q` by dual numbers (robots override it with a closed
    /// form).
    fn coriolis_matrix(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        use num_dual::Dual64;
        let dd: Vec<SMatrix<f64, N, N>> = (0..N)
            .map(|i| {
                let qe = SVector::<Dual64, N>::from_fn(|k, _| {
                    Dual64::new(q[k], if k == i { 1.0 } else { 0.0 })
                });
                self.mass_matrix(&qe).map(|v| v.eps)
            })
            .collect();
        SMatrix::from_fn(|k, j| {
            (0..N)
                .map(|i| 0.5 * (dd[i][(k, j)] + dd[j][(k, i)] - dd[k][(i, j)]) * qd[i])
                .sum()
        })
    }
}

/// Where a robot's points are (m), in the world frame of [`SwingDynamics::landmarks`].
#[derive(Clone, Debug, PartialEq)]
pub struct Landmarks<T: Scalar = f64> {
    /// The hip joint.
    pub hip: nalgebra::Vector2<T>,
    /// The swing foot.
    pub swing_foot: nalgebra::Vector2<T>,
    /// Every body's mass (kg) and the position of its centre of mass.
    pub masses: Vec<(f64, nalgebra::Vector2<T>)>,
}

/// Coulomb friction in a joint (eq. 47), regularised near zero speed.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Friction {
    /// `Γ_rot`, the friction torque's magnitude (N·m).
    pub torque: f64,
    /// `v_s` (rad/s): below this speed the torque is `Γ_rot v / v_s` (viscous), above it
    /// `Γ_rot sign(v)` exactly.
    pub velocity: f64,
}

impl Friction {
    /// No friction.
    pub const NONE: Friction = Friction {
        torque: 0.0,
        velocity: 1.0,
    };

    /// The friction torque on a joint turning at `v` (rad/s): `-Γ_rot sat(v / v_s)`. The
    /// discontinuous `-Γ_rot sign(v)` of eq. (47) makes the integrator chatter forever around a
    /// joint held at rest (issue 12); the saturation lets a held joint creep at a speed below
    /// `v_s` instead (`docs/decisions.md` §12).
    #[inline]
    pub fn torque_at(&self, v: f64) -> f64 {
        if self.torque == 0.0 {
            return 0.0;
        }
        -self.torque * (v / self.velocity).clamp(-1.0, 1.0)
    }
}

/// What an impact does, as the simulator needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impact<S> {
    /// The post-impact state, the legs already relabelled (the new stance leg is leg 1).
    pub x_plus: S,
    /// Impulse on the new stance foot `[tangential, normal]` to the ground (N·s).
    pub impulse: [f64; 2],
    /// Velocity of the old stance foot just after the impact, `[tangential, normal]` (m/s).
    pub liftoff_velocity: [f64; 2],
}

impl<S> Impact<S> {
    /// `|F_t| / F_n`, the friction coefficient the impact needs.
    pub fn friction_ratio(&self) -> f64 {
        (self.impulse[0] / self.impulse[1]).abs()
    }
    /// Positive normal impulse and the old stance foot lifting off (hypothesis H3).
    pub fn is_feasible(&self) -> bool {
        self.impulse[1] > 0.0 && self.liftoff_velocity[1] > 0.0
    }
}

/// Where the robot is relative to the ground, as the simulator records it.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Pose {
    /// Height of the hip above the ground (m).
    pub hip_height: f64,
    /// Height of the swing foot above the ground (m).
    pub swing_foot_height: f64,
    /// Distance from the stance foot to the swing foot along the ground (m), positive ahead.
    pub step_length: f64,
}

/// A planar walking robot with point feet, as the hybrid simulator sees it (at `f64`, with the
/// robot's own fast paths). The swing model behind it is its [`SwingDynamics`].
pub trait Robot: Clone + Debug + Send + Sync + 'static {
    /// The state `x = [q̇; q]`, velocities first (the paper's ordering).
    type State: OdeState;
    /// Actuator torques `Γ` (N·m); also the shape of the measured joints and of a decoupling
    /// controller's outputs (one per actuated joint). Zero-sized for a passive robot.
    type Torque: OdeState;
    /// Whatever the robot keeps between evaluations to speed them up (a `sin_cos` cache).
    /// Every run starts from `Default`, so results do not depend on what ran before.
    type Cache: Default + Clone + Debug + Send;

    /// Short name (`"three-link"`, `"compass-gait"`).
    fn name(&self) -> &'static str;
    /// Names of the state components, in order (CSV headers, error messages).
    fn state_names(&self) -> &'static [&'static str];
    /// Names of the actuator torques, in order.
    fn torque_names(&self) -> &'static [&'static str];
    /// Index in the state of the absolute orientation angle no encoder measures (ψ, the torso
    /// angle, for the three-link biped); its velocity is at `orientation_index() - N`.
    fn orientation_index(&self) -> usize;
    /// Indices in the state of the angles (the configuration `q`).
    fn angle_indices(&self) -> std::ops::Range<usize>;

    /// The swing-phase vector field `ẋ = f(x) + g(x) Γ`, with the Coulomb friction `friction`
    /// opposing the actuated joints' velocities (eq. 47, regularised: [`Friction::torque_at`]).
    fn flow(
        &self,
        x: &Self::State,
        torque: &Self::Torque,
        friction: Friction,
        cache: &mut Self::Cache,
    ) -> Self::State;
    /// The guard: negative during a step; its upward zero crossing is an impact if
    /// [`Self::is_foot_strike`] holds there.
    fn guard(&self, x: &Self::State) -> f64;
    /// Whether the guard's zero crossing at `x` is the swing foot striking the ground ahead of
    /// the stance foot (and not, e.g., a kneeless leg scuffing the ground at mid-stance).
    fn is_foot_strike(&self, x: &Self::State) -> bool;
    /// The rigid, inelastic impact map with relabelling, `x⁺ = Δ(x⁻)`; `None` if singular.
    fn impact(&self, x_minus: &Self::State) -> Option<Impact<Self::State>>;
    /// Heights above the ground and step length.
    fn pose(&self, x: &Self::State, cache: &mut Self::Cache) -> Pose;
    /// Why the robot at `x` has fallen, judged physically (hip, torso, legs, feet relative to
    /// the ground; never an angle compared with ±π), or `None`.
    fn fall(&self, x: &Self::State, pose: &Pose) -> Option<String>;
    /// Total mechanical energy (J).
    fn energy(&self, x: &Self::State) -> f64;
    /// The stance leg's absolute angular velocity (rad/s): the coordinate of the restricted
    /// Poincaré map and of limit-cycle detection.
    fn stance_leg_rate(&self, x: &Self::State) -> f64;
    /// What the encoders read: the actuated joints' angles (rad).
    fn joint_angles(&self, x: &Self::State) -> Self::Torque;
    /// The actuated joints' velocities (rad/s).
    fn joint_velocities(&self, x: &Self::State) -> Self::Torque;
    /// A joint-space vector given in the labels before an impact, in the labels after it (the
    /// impact map's relabelling of the legs): what a sensor's per-joint filters follow.
    /// Default: the labels do not change.
    fn relabel_joints(&self, v: &Self::Torque) -> Self::Torque {
        *v
    }
    /// Gear ratio between the motors (where the encoders are) and the joints.
    fn gear_ratio(&self) -> f64;
    /// Coordinates of a pre-impact state on the impact surface (one fewer than the state: the
    /// guard fixes the last one), for the return map.
    fn section_coordinates(&self, x: &Self::State) -> Vec<f64>;
    /// The pre-impact state on the impact surface with section coordinates `z`.
    fn state_on_section(&self, z: &[f64]) -> Self::State;
    /// Checks a state a user gave: every component finite (any angle is accepted).
    fn validate_state(&self, x: &Self::State, what: &str) -> Result<(), ModelError> {
        for (v, name) in x.as_slice().iter().zip(self.state_names()) {
            if !v.is_finite() {
                return Err(ModelError::InvalidState {
                    what: what.to_string(),
                    field: name,
                    value: *v,
                    reason: "must be finite".into(),
                });
            }
        }
        Ok(())
    }
}

/// A registered robot: what the CLI's `--scenario` names and `inspect` prints.
#[derive(Clone, Copy, Debug)]
pub struct RobotEntry {
    /// The name used in scenario files (`robot = "..."`).
    pub name: &'static str,
    /// One line on what it is.
    pub description: &'static str,
    /// Configuration size `N`.
    pub dof: usize,
    /// Number of actuators `U`.
    pub actuators: usize,
}

/// Every robot of the crate.
pub const ROBOTS: &[RobotEntry] = &[
    RobotEntry {
        name: "three-link",
        description: "the paper's planar biped: torso and two kneeless legs, two hip motors, point feet (RABBIT-derived parameters)",
        dof: 3,
        actuators: 2,
    },
    RobotEntry {
        name: "compass-gait",
        description: "the passive compass gait walking down a slope (Goswami, Thuilot & Espiau 1998; Drake's examples/compass_gait)",
        dof: 2,
        actuators: 0,
    },
    RobotEntry {
        name: "rabbit",
        description: "RABBIT, the five-link planar biped: torso, two thighs, two shins, point feet, four motors (hips and knees); model, impact map, an optimised HZD gait held by the finite-time decoupling feedback (Chevallereau et al. 2003; FROST's five_link_walker.urdf)",
        dof: 5,
        actuators: 4,
    },
];
