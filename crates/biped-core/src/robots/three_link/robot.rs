//! The three-link biped behind the robot seam: [`ThreeLinkBiped`] is the model of
//! [`BipedModel`] with its gait's guard, seen by the simulator through [`Robot`] and by the
//! shared physics harness through [`SwingDynamics`].

use super::trig::{AngleTrig, TrigCache};
use super::{BipedModel, FlowTerms, Gait, STATE_NAMES, StateVector};
use crate::Scalar;
use crate::robots::{Friction, Impact, Landmarks, Pose, Robot, SwingDynamics, wrap_angle};
use nalgebra::{Matrix3, SMatrix, Vector2, Vector3};

/// The paper's biped as a [`Robot`]: its model, and the gait whose step angle defines the guard
/// `δ2 + ψ = δ2f + ψ_d` (the paper's impact condition, see `docs/paper-errata.md`).
#[derive(Clone, Debug, PartialEq)]
pub struct ThreeLinkBiped {
    model: BipedModel,
    gait: Gait,
}

impl ThreeLinkBiped {
    /// The robot of `model` walking the gait `gait` (its guard).
    pub fn new(model: BipedModel, gait: Gait) -> Self {
        Self { model, gait }
    }

    /// The model.
    pub fn model(&self) -> &BipedModel {
        &self.model
    }

    /// The gait: the guard's step angle and the torso set point the controller holds.
    pub fn gait(&self) -> &Gait {
        &self.gait
    }
}

/// What the plant keeps between evaluations of its vector field: the `sin_cos` cache and the
/// torque-independent terms of the last evaluation with its state.
///
/// The flow is affine in the torques, `f(x) + g(x) Γ` (eq. 3). In the sampled loop the last
/// stage of one Dormand-Prince step and the first derivative of the next sample are taken at
/// the same state with different torques; with `D⁻¹`, `C q̇` and `G` kept, the second costs a
/// 3×3 matrix-vector product instead of a model evaluation, and the step's pose reuses the
/// stage's `sin_cos`. The state is compared bit for bit, and the reused terms are the ones a
/// new evaluation at that state returns (the same cache anchor: nothing between the two
/// calls moves it), so every result is the same to the bit (the closed loop's outputs are
/// compared byte for byte in the tests).
#[derive(Clone, Debug, Default)]
pub struct PlantCache {
    trig: TrigCache,
    /// Whether `last` holds an evaluation (a plain flag and fields written in place: an
    /// `Option` of the struct was moved by `memcpy` at every evaluation, which cost more than
    /// the reuse saved).
    valid: bool,
    last: LastFlow,
}

#[derive(Clone, Copy, Debug)]
struct LastFlow {
    x: StateVector,
    trig: AngleTrig,
    terms: FlowTerms,
}

impl Default for LastFlow {
    fn default() -> Self {
        Self {
            x: StateVector::zeros(),
            trig: AngleTrig {
                s: [0.0; 3],
                c: [0.0; 3],
            },
            terms: FlowTerms {
                dinv: None,
                cq: nalgebra::Vector3::zeros(),
                g: nalgebra::Vector3::zeros(),
            },
        }
    }
}

/// `a` and `b` equal bit for bit (`-0.0` differs from `0.0`, a `NaN` from nothing).
#[inline]
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(u, v)| u.to_bits() == v.to_bits())
}

impl PlantCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// `D⁻¹`, `C q̇`, `G` at `x` (kept for the next call at the same state).
    #[inline]
    fn terms(&mut self, model: &BipedModel, x: &StateVector) -> &FlowTerms {
        if !(self.valid && same_bits(self.last.x.as_slice(), x.as_slice())) {
            let t = self.trig.get(&[x[3], x[4], x[5]]);
            self.last.terms = model.flow_terms(x, &t);
            self.last.trig = t;
            self.last.x = *x;
            self.valid = true;
        }
        &self.last.terms
    }

    /// `sin` and `cos` of the angles of `x`.
    #[inline]
    fn trig(&mut self, x: &StateVector) -> AngleTrig {
        if self.valid && same_bits(&self.last.x.as_slice()[3..6], &x.as_slice()[3..6]) {
            return self.last.trig;
        }
        self.trig.get(&[x[3], x[4], x[5]])
    }
}

impl SwingDynamics<3, 2> for ThreeLinkBiped {
    fn mass_matrix<T: Scalar>(&self, q: &Vector3<T>) -> Matrix3<T> {
        self.model.mass_matrix(q)
    }
    fn coriolis_vector<T: Scalar>(&self, q: &Vector3<T>, qd: &Vector3<T>) -> Vector3<T> {
        self.model.coriolis_vector(q, qd)
    }
    fn gravity<T: Scalar>(&self, q: &Vector3<T>) -> Vector3<T> {
        self.model.gravity(q)
    }
    fn input_matrix(&self) -> SMatrix<f64, 3, 2> {
        BipedModel::input_matrix()
    }
    fn potential_energy<T: Scalar>(&self, q: &Vector3<T>) -> T {
        self.model.potential_energy(q)
    }
    fn kinetic_energy<T: Scalar>(&self, q: &Vector3<T>, qd: &Vector3<T>) -> T {
        self.model.kinetic_energy(q, qd)
    }
    fn landmarks<T: Scalar>(&self, q: &Vector3<T>) -> Landmarks<T> {
        let k = self.model.kinematics(q);
        let p = self.model.params();
        Landmarks {
            hip: k.hip,
            swing_foot: k.swing_foot,
            masses: vec![(p.m1, k.com1), (p.m2, k.com2), (p.m3, k.com3)],
        }
    }
    fn gravity_acceleration(&self) -> f64 {
        self.model.params().g
    }
    fn coriolis_matrix(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Matrix3<f64> {
        self.model.coriolis_matrix(q, qd)
    }
}

impl Robot for ThreeLinkBiped {
    type State = StateVector;
    type Torque = Vector2<f64>;
    type Cache = PlantCache;

    fn name(&self) -> &'static str {
        "three-link"
    }
    fn state_names(&self) -> &'static [&'static str] {
        &STATE_NAMES
    }
    fn torque_names(&self) -> &'static [&'static str] {
        &["torque1", "torque2"]
    }
    fn orientation_index(&self) -> usize {
        5
    }
    fn angle_indices(&self) -> std::ops::Range<usize> {
        3..6
    }

    #[inline]
    fn flow(
        &self,
        x: &StateVector,
        torque: &Vector2<f64>,
        friction: Friction,
        cache: &mut PlantCache,
    ) -> StateVector {
        let mut tau = Vector3::new(torque[0], torque[1], 0.0);
        // Eq. (47): Coulomb friction opposes the relative joint velocities (one test for the
        // frictionless case, the integrator's hot path).
        if friction.torque > 0.0 {
            tau[0] += friction.torque_at(x[0]);
            tau[1] += friction.torque_at(x[1]);
        }
        BipedModel::flow_from_terms(x, &tau, cache.terms(&self.model, x))
    }

    /// `γ = δ2 + ψ - (δ2f + ψ_d)`, wrapped into `[-π, π)`: the swing leg's absolute angle is
    /// 2π-periodic, so the guard is too (the loop tells the wrap's jump from a crossing).
    fn guard(&self, x: &StateVector) -> f64 {
        wrap_angle(self.gait.guard(&Vector3::new(x[3], x[4], x[5])))
    }

    fn is_foot_strike(&self, x: &StateVector) -> bool {
        self.model
            .kinematics(&Vector3::new(x[3], x[4], x[5]))
            .swing_foot[0]
            > 0.0
    }

    fn impact(&self, x_minus: &StateVector) -> Option<Impact<StateVector>> {
        let r = self.model.impact(x_minus)?;
        Some(Impact {
            x_plus: r.x_plus,
            impulse: [r.impulse[0], r.impulse[1]],
            liftoff_velocity: [r.liftoff_velocity[0], r.liftoff_velocity[1]],
        })
    }

    #[inline]
    fn pose(&self, x: &StateVector, cache: &mut PlantCache) -> Pose {
        let k = self.model.kinematics_trig(&cache.trig(x));
        Pose {
            hip_height: k.hip[1],
            swing_foot_height: k.swing_foot[1],
            step_length: k.swing_foot[0],
        }
    }

    /// A fall, physically: the hip below half a leg length (which includes the stance leg past
    /// horizontal, hip below the stance foot), or the torso past horizontal (`cos ψ ≤ 0`, its
    /// top at or below the hip). The loop adds a swing foot driven into the ground.
    fn fall(&self, x: &StateVector, pose: &Pose) -> Option<String> {
        let l = self.model.params().l1;
        if pose.hip_height < 0.5 * l {
            return Some(format!(
                "hip height {:.3} m below half a leg length ({:.3} m)",
                pose.hip_height,
                0.5 * l
            ));
        }
        // cos ψ ≤ 0, written without the cosine: |ψ| taken into [-π, π) is at least π/2.
        let psi = wrap_angle(x[5]);
        if psi.abs() >= std::f64::consts::FRAC_PI_2 {
            return Some(format!(
                "torso angle {psi:.3} rad (modulo 2 pi) past horizontal"
            ));
        }
        None
    }

    fn energy(&self, x: &StateVector) -> f64 {
        self.model.energy(
            &Vector3::new(x[3], x[4], x[5]),
            &Vector3::new(x[0], x[1], x[2]),
        )
    }

    fn stance_leg_rate(&self, x: &StateVector) -> f64 {
        x[0] + x[2]
    }
    fn joint_angles(&self, x: &StateVector) -> Vector2<f64> {
        Vector2::new(x[3], x[4])
    }
    fn joint_velocities(&self, x: &StateVector) -> Vector2<f64> {
        Vector2::new(x[0], x[1])
    }
    /// The impact swaps the legs' labels (`δ1 ↔ δ2`, eqs. 4-6).
    fn relabel_joints(&self, v: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(v[1], v[0])
    }
    fn gear_ratio(&self) -> f64 {
        self.model.params().gear_ratio
    }

    /// `[δ̇1, δ̇2, ψ̇, δ1, ψ]`: on the impact surface `δ2 = δ2f + ψ_d - ψ`.
    fn section_coordinates(&self, x: &StateVector) -> Vec<f64> {
        vec![x[0], x[1], x[2], x[3], x[5]]
    }
    fn state_on_section(&self, z: &[f64]) -> StateVector {
        let g = &self.gait;
        StateVector::from_column_slice(&[z[0], z[1], z[2], z[3], g.delta2f + g.psi_d - z[4], z[4]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> ThreeLinkBiped {
        ThreeLinkBiped::new(BipedModel::paper(), Gait::default())
    }

    fn state(k: usize) -> StateVector {
        let u = k as f64 * 1e-4;
        StateVector::from_column_slice(&[
            -1.5 + u,
            1.4 - 2.0 * u,
            0.1 * u,
            -2.88 + 1.5 * u,
            -2.36 - 1.5 * u,
            -0.52 + 0.01 * u,
        ])
    }

    /// The reused terms give the bits a new evaluation gives: a cache fed the same sequence
    /// with its memory forgotten before each call is the slow reference.
    #[test]
    fn reused_flow_terms_and_trig_equal_a_new_evaluation_bit_for_bit() {
        let r = robot();
        let bits = |v: &StateVector| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for friction in [
            Friction::NONE,
            Friction {
                torque: 0.5,
                velocity: 1e-3,
            },
        ] {
            let (mut fast, mut slow) = (PlantCache::new(), PlantCache::new());
            let mut hits = 0;
            for k in 0..300 {
                let x = state(k / 3);
                let torque = Vector2::new(10.0 - k as f64, 0.3 * k as f64);
                if fast.valid && same_bits(fast.last.x.as_slice(), x.as_slice()) {
                    hits += 1;
                }
                let a = r.flow(&x, &torque, friction, &mut fast);
                slow.valid = false;
                let b = r.flow(&x, &torque, friction, &mut slow);
                assert_eq!(bits(&a), bits(&b), "{k}");
                // The library's evaluation agrees to rounding.
                let exact = r.model.flow(&x, &Vector3::new(torque[0], torque[1], 0.0));
                if friction.torque == 0.0 {
                    assert!((a - exact).norm() < 1e-12 * exact.norm(), "{k}");
                }
                let pa = r.pose(&x, &mut fast);
                slow.valid = false;
                let pb = r.pose(&x, &mut slow);
                assert_eq!(pa, pb, "{k}");
            }
            assert_eq!(hits, 200, "two of every three calls reuse the terms");
        }
    }
}
