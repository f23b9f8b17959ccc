//! RABBIT behind the robot seam: [`Rabbit`] is the model of [`RabbitModel`], seen by the
//! simulator through [`Robot`] and by the shared physics harness through [`SwingDynamics`].

use super::{RabbitModel, RabbitState, STATE_NAMES};
use crate::Scalar;
use crate::robots::{Friction, Impact, Landmarks, Pose, Robot, SwingDynamics};
use nalgebra::{SMatrix, SVector, Vector4};

/// RABBIT as a [`Robot`]: its model; the guard is the swing foot's height.
#[derive(Clone, Debug, PartialEq)]
pub struct Rabbit {
    model: RabbitModel,
}

impl Rabbit {
    /// The robot of `model`.
    pub fn new(model: RabbitModel) -> Self {
        Self { model }
    }

    /// The model.
    pub fn model(&self) -> &RabbitModel {
        &self.model
    }

    /// `q̈ = D⁻¹ (τ - C q̇ - G)` at `f64` for the generalised forces `tau` (Cholesky: `D` is
    /// symmetric positive definite); `None` if `D` is not (non-finite state).
    pub fn acceleration(
        &self,
        q: &SVector<f64, 5>,
        qd: &SVector<f64, 5>,
        tau: &SVector<f64, 5>,
    ) -> Option<SVector<f64, 5>> {
        let d = self.model.mass_matrix(q);
        let rhs = tau - self.model.coriolis_vector(q, qd) - self.model.gravity(q);
        Some(d.cholesky()?.solve(&rhs))
    }
}

/// `(q, q̇)` of a state `[q̇; q]`.
#[inline]
fn split(x: &RabbitState) -> (SVector<f64, 5>, SVector<f64, 5>) {
    (
        SVector::from_fn(|i, _| x[5 + i]),
        SVector::from_fn(|i, _| x[i]),
    )
}

impl SwingDynamics<5, 4> for Rabbit {
    fn mass_matrix<T: Scalar>(&self, q: &SVector<T, 5>) -> SMatrix<T, 5, 5> {
        self.model.mass_matrix(q)
    }
    fn coriolis_vector<T: Scalar>(&self, q: &SVector<T, 5>, qd: &SVector<T, 5>) -> SVector<T, 5> {
        self.model.coriolis_vector(q, qd)
    }
    fn gravity<T: Scalar>(&self, q: &SVector<T, 5>) -> SVector<T, 5> {
        self.model.gravity(q)
    }
    /// `B = [I₄; 0]`: each motor turns its joint's coordinate; `ψ` is unactuated.
    fn input_matrix(&self) -> SMatrix<f64, 5, 4> {
        SMatrix::from_fn(|r, c| if r == c { 1.0 } else { 0.0 })
    }
    fn potential_energy<T: Scalar>(&self, q: &SVector<T, 5>) -> T {
        self.model.potential_energy(q)
    }
    fn kinetic_energy<T: Scalar>(&self, q: &SVector<T, 5>, qd: &SVector<T, 5>) -> T {
        self.model.kinetic_energy(q, qd)
    }
    fn landmarks<T: Scalar>(&self, q: &SVector<T, 5>) -> Landmarks<T> {
        let k = self.model.kinematics(q);
        let m = self.model.link_masses();
        Landmarks {
            hip: k.hip,
            swing_foot: k.swing_foot,
            masses: (0..5).map(|i| (m[i], k.coms[i])).collect(),
        }
    }
    fn gravity_acceleration(&self) -> f64 {
        self.model.params().g
    }
}

impl Robot for Rabbit {
    type State = RabbitState;
    type Torque = Vector4<f64>;
    type Cache = ();

    fn name(&self) -> &'static str {
        "rabbit"
    }
    fn state_names(&self) -> &'static [&'static str] {
        &STATE_NAMES
    }
    fn torque_names(&self) -> &'static [&'static str] {
        &["torque_hip1", "torque_hip2", "torque_knee1", "torque_knee2"]
    }
    /// `ψ`, the torso's absolute angle.
    fn orientation_index(&self) -> usize {
        9
    }
    fn angle_indices(&self) -> std::ops::Range<usize> {
        5..10
    }

    fn flow(
        &self,
        x: &RabbitState,
        torque: &Vector4<f64>,
        friction: Friction,
        _cache: &mut (),
    ) -> RabbitState {
        let (q, qd) = split(x);
        let mut tau = SVector::<f64, 5>::zeros();
        for i in 0..4 {
            tau[i] = torque[i] + friction.torque_at(qd[i]);
        }
        // A non-finite state has no positive definite D: its derivative is NaN, which the
        // integrator refuses (as for the other robots' non-finite states).
        let qdd = self
            .acceleration(&q, &qd, &tau)
            .unwrap_or_else(|| SVector::repeat(f64::NAN));
        let mut f = RabbitState::zeros();
        for i in 0..5 {
            f[i] = qdd[i];
            f[5 + i] = qd[i];
        }
        f
    }

    /// Minus the swing foot's height: negative while the foot is above the ground.
    fn guard(&self, x: &RabbitState) -> f64 {
        let (q, _) = split(x);
        -self.model.kinematics(&q).swing_foot[1]
    }

    /// The swing foot ahead of the stance foot (a foot touching down behind it, or scuffing at
    /// mid-stance, is not the end of a step).
    fn is_foot_strike(&self, x: &RabbitState) -> bool {
        let (q, _) = split(x);
        self.model.kinematics(&q).swing_foot[0] > 0.0
    }

    fn impact(&self, x_minus: &RabbitState) -> Option<Impact<RabbitState>> {
        let r = self.model.impact(x_minus)?;
        Some(Impact {
            x_plus: r.x_plus,
            impulse: [r.impulse[0], r.impulse[1]],
            liftoff_velocity: [r.liftoff_velocity[0], r.liftoff_velocity[1]],
        })
    }

    fn pose(&self, x: &RabbitState, _cache: &mut ()) -> Pose {
        let (q, _) = split(x);
        let k = self.model.kinematics(&q);
        Pose {
            hip_height: k.hip[1],
            swing_foot_height: k.swing_foot[1],
            step_length: k.swing_foot[0],
        }
    }

    /// A fall, physically: the hip below half a straight leg, a knee on or under the ground, or
    /// the torso past horizontal (its top not above the hip). The loop adds a swing foot driven
    /// into the ground.
    fn fall(&self, x: &RabbitState, pose: &Pose) -> Option<String> {
        let p = self.model.params();
        let half = 0.5 * p.leg_length();
        if pose.hip_height < half {
            return Some(format!(
                "hip height {:.3} m below half a leg length ({half:.3} m)",
                pose.hip_height
            ));
        }
        let (q, _) = split(x);
        let k = self.model.kinematics(&q);
        for (name, knee) in [("stance", k.stance_knee), ("swing", k.swing_knee)] {
            if knee[1] <= 0.0 {
                return Some(format!(
                    "{name} knee at height {:.3} m, on or under the ground",
                    knee[1]
                ));
            }
        }
        let rise = k.head[1] - k.hip[1];
        if rise <= 0.0 {
            return Some(format!(
                "torso past horizontal: its top {rise:.3} m above the hip"
            ));
        }
        None
    }

    fn energy(&self, x: &RabbitState) -> f64 {
        let (q, qd) = split(x);
        self.model.energy(&q, &qd)
    }

    /// The rate of the virtual stance leg, the line from the stance foot to the hip:
    /// `d/dt atan2(-x_h, z_h) = (x_h ż_h - z_h ẋ_h) / |p_h|²` (rad/s, counter-clockwise
    /// positive, negative when walking forward).
    fn stance_leg_rate(&self, x: &RabbitState) -> f64 {
        let (q, qd) = split(x);
        let h = self.model.kinematics(&q).hip;
        let v = self.model.hip_jacobian(&q) * qd;
        (h[0] * v[1] - h[1] * v[0]) / h.norm_squared()
    }
    fn joint_angles(&self, x: &RabbitState) -> Vector4<f64> {
        Vector4::new(x[5], x[6], x[7], x[8])
    }
    fn joint_velocities(&self, x: &RabbitState) -> Vector4<f64> {
        Vector4::new(x[0], x[1], x[2], x[3])
    }
    /// The impact swaps the legs' labels: hips `δ1 ↔ δ2`, knees `κ1 ↔ κ2`.
    fn relabel_joints(&self, v: &Vector4<f64>) -> Vector4<f64> {
        Vector4::new(v[1], v[0], v[3], v[2])
    }
    fn gear_ratio(&self) -> f64 {
        self.model.params().gear_ratio
    }

    /// Every component but the swing knee `κ2`, which the guard fixes:
    /// `[δ̇1, δ̇2, κ̇1, κ̇2, ψ̇, δ1, δ2, κ1, ψ]`.
    fn section_coordinates(&self, x: &RabbitState) -> Vec<f64> {
        let mut z: Vec<f64> = x.as_slice()[..8].to_vec();
        z.push(x[9]);
        z
    }

    /// The state with section coordinates `z` and the swing foot on the ground, the swing shin
    /// pointing down and forward (`a_shin2 = π + acos(z_knee / l_t)`, the foot ahead of its
    /// knee, as at the end of a step). A swing knee higher than a shin above the ground has no
    /// such pose; the shin then hangs straight down (the foot as low as it gets).
    fn state_on_section(&self, z: &[f64]) -> RabbitState {
        let mut x = RabbitState::zeros();
        x.as_mut_slice()[..8].copy_from_slice(&z[..8]);
        x[9] = z[8];
        let (q, _) = split(&x);
        let knee = self.model.kinematics(&q).swing_knee;
        let lt = self.model.params().shin_length;
        let shin = std::f64::consts::PI + (knee[1] / lt).clamp(-1.0, 1.0).acos();
        x[8] = shin - x[9] - x[6];
        x
    }
}
