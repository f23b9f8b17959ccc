//! The compass gait behind the robot seam: the generic closed loop walks it with the
//! [`Passive`](crate::control::Passive) controller, and the shared physics harness checks it
//! through [`SwingDynamics`].

use super::{CompassGait, CompassState, STATE_NAMES};
use crate::Scalar;
use crate::robots::three_link::trig::TrigCache;
use crate::robots::{Friction, Impact, Landmarks, Pose, Robot, SwingDynamics, wrap_angle};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

impl SwingDynamics<2, 0> for CompassGait {
    fn mass_matrix<T: Scalar>(&self, q: &Vector2<T>) -> Matrix2<T> {
        CompassGait::mass_matrix(self, q)
    }
    fn coriolis_vector<T: Scalar>(&self, q: &Vector2<T>, qd: &Vector2<T>) -> Vector2<T> {
        CompassGait::coriolis_vector(self, q, qd)
    }
    fn gravity<T: Scalar>(&self, q: &Vector2<T>) -> Vector2<T> {
        CompassGait::gravity(self, q)
    }
    /// No actuator: the passive walker (Drake's hip torque input is not part of the seam).
    fn input_matrix(&self) -> SMatrix<f64, 2, 0> {
        SMatrix::zeros()
    }
    fn potential_energy<T: Scalar>(&self, q: &Vector2<T>) -> T {
        CompassGait::potential_energy(self, q)
    }
    fn kinetic_energy<T: Scalar>(&self, q: &Vector2<T>, qd: &Vector2<T>) -> T {
        CompassGait::kinetic_energy(self, q, qd)
    }
    fn landmarks<T: Scalar>(&self, q: &Vector2<T>) -> Landmarks<T> {
        let k = self.kinematics(q);
        let p = self.params();
        Landmarks {
            hip: k.hip,
            swing_foot: k.swing_foot,
            masses: vec![
                (p.mass_leg, k.stance_com),
                (p.mass_leg, k.swing_com),
                (p.mass_hip, k.hip),
            ],
        }
    }
    fn gravity_acceleration(&self) -> f64 {
        self.params().gravity
    }
    fn coriolis_matrix(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        CompassGait::coriolis_matrix(self, q, qd)
    }
}

/// What the compass gait keeps between evaluations: a `sin_cos` cache of the two leg angles
/// (the stages of an integrator step are a fraction of a millisecond apart) and the last
/// evaluation of its passive vector field with its state (the last stage of one step and the
/// first derivative of the next sample are taken at the same state; compared bit for bit).
#[derive(Clone, Debug, Default)]
pub struct CompassCache {
    trig: TrigCache<2>,
    last: Option<(CompassState, CompassState)>,
}

impl Robot for CompassGait {
    type State = CompassState;
    type Torque = SVector<f64, 0>;
    type Cache = CompassCache;

    fn name(&self) -> &'static str {
        "compass-gait"
    }
    fn state_names(&self) -> &'static [&'static str] {
        &STATE_NAMES
    }
    fn torque_names(&self) -> &'static [&'static str] {
        &[]
    }
    /// The stance leg's absolute angle `θ_st`.
    fn orientation_index(&self) -> usize {
        2
    }
    fn angle_indices(&self) -> std::ops::Range<usize> {
        2..4
    }

    /// The passive flow. `friction` acts on actuated joints, and the compass gait has none
    /// (its hip is frictionless, as Drake's); scenarios refuse a non-zero friction for it.
    fn flow(
        &self,
        x: &CompassState,
        _torque: &SVector<f64, 0>,
        _friction: Friction,
        cache: &mut CompassCache,
    ) -> CompassState {
        if let Some((x0, f0)) = &cache.last
            && x0
                .iter()
                .zip(x.iter())
                .all(|(a, b)| a.to_bits() == b.to_bits())
        {
            return *f0;
        }
        let f = self.drift_trig(x, &cache.trig.get(&[x[2], x[3]]));
        cache.last = Some((*x, f));
        f
    }

    fn guard(&self, x: &CompassState) -> f64 {
        CompassGait::guard(self, x)
    }

    /// The swing foot in front of the stance foot: the legs apart, `θ_sw < θ_st` (modulo 2π).
    fn is_foot_strike(&self, x: &CompassState) -> bool {
        wrap_angle(x[2] - x[3]) > 0.0
    }

    fn impact(&self, x_minus: &CompassState) -> Option<Impact<CompassState>> {
        let r = CompassGait::impact(self, x_minus)?;
        Some(Impact {
            x_plus: r.x_plus,
            impulse: [r.impulse[0], r.impulse[1]],
            liftoff_velocity: [r.liftoff_velocity[0], r.liftoff_velocity[1]],
        })
    }

    /// Heights above the ramp and the step length along it.
    fn pose(&self, x: &CompassState, cache: &mut CompassCache) -> Pose {
        let q = Vector2::new(x[2], x[3]);
        let (hip_height, swing_foot_height) = self.heights_trig(&cache.trig.get(&[x[2], x[3]]));
        Pose {
            hip_height,
            swing_foot_height,
            step_length: self.step_length(&q),
        }
    }

    /// [`CompassGait::fall`] with the hip height of `pose`, and the stance leg past horizontal
    /// written as `|wrap(θ_st)| ≥ π/2` (no cosine).
    fn fall(&self, x: &CompassState, pose: &Pose) -> Option<String> {
        if !x.iter().all(|v| v.is_finite()) || pose.hip_height < 0.5 * self.params().length_leg {
            return CompassGait::fall(self, x);
        }
        if wrap_angle(x[2]).abs() >= std::f64::consts::FRAC_PI_2 {
            return Some(format!(
                "stance leg angle {:.4} rad (modulo 2 pi) at or past horizontal",
                wrap_angle(x[2])
            ));
        }
        None
    }

    fn energy(&self, x: &CompassState) -> f64 {
        CompassGait::energy(self, &Vector2::new(x[2], x[3]), &Vector2::new(x[0], x[1]))
    }

    fn stance_leg_rate(&self, x: &CompassState) -> f64 {
        x[0]
    }
    fn joint_angles(&self, _x: &CompassState) -> SVector<f64, 0> {
        SVector::zeros()
    }
    fn joint_velocities(&self, _x: &CompassState) -> SVector<f64, 0> {
        SVector::zeros()
    }
    fn gear_ratio(&self) -> f64 {
        1.0
    }

    /// `[θ̇_st, θ̇_sw, θ_st]`: on the impact surface `θ_sw = 2γ - θ_st`.
    fn section_coordinates(&self, x: &CompassState) -> Vec<f64> {
        vec![x[0], x[1], x[2]]
    }
    fn state_on_section(&self, z: &[f64]) -> CompassState {
        CompassState::new(z[0], z[1], z[2], 2.0 * self.params().slope - z[2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The loop's fall test (hip height from the cached pose, no cosine) against
    /// [`CompassGait::fall`], and the cached flow (kept for the same state) against the
    /// library's drift, over states on both sides of every criterion.
    #[test]
    fn cached_flow_pose_and_fall_agree_with_the_library_forms() {
        let m = CompassGait::drake();
        let mut cache = CompassCache::default();
        for i in 0..60 {
            for j in 0..60 {
                let (st, sw) = (-3.0 + 0.1 * i as f64, -3.0 + 0.1 * j as f64);
                let x = CompassState::new(0.4 - 0.01 * i as f64, -2.0 + 0.05 * j as f64, st, sw);
                let none = SVector::<f64, 0>::zeros();
                let a = Robot::flow(&m, &x, &none, Friction::NONE, &mut cache);
                let b = Robot::flow(&m, &x, &none, Friction::NONE, &mut cache);
                assert_eq!(a, b, "kept evaluation");
                let exact = m.drift(&x);
                assert!(
                    (a - exact).norm() <= 1e-13 * exact.norm().max(1.0),
                    "{i} {j}"
                );
                let pose = Robot::pose(&m, &x, &mut cache);
                assert_eq!(
                    Robot::fall(&m, &x, &pose).is_some(),
                    CompassGait::fall(&m, &x).is_some(),
                    "{st} {sw}"
                );
            }
        }
    }
}
