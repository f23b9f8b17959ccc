//! RABBIT's observability map for observer 1 and its determinant along the gait (issue 16
//! item 4).
//!
//! The encoders read the four joints `y = [δ1, δ2, κ1, κ2]` and (observer 1) their rates; the
//! torso's `ψ` and `ψ̇` are not measured. With `x = [q̇; q]` (`q = [δ1, δ2, κ1, κ2, ψ]`) and the
//! paper's Proposition 1 generalised, two joints `a`, `b` get observability index 2 (their rate
//! and acceleration are rows) and every other measured coordinate index 1:
//!
//! `Φ_ab(x) = [δ̇1, δ̇2, κ̇1, κ̇2, q̈_a(x), δ1, δ2, κ1, κ2, q̈_b(x)]`,
//!
//! the accelerations those of the model under the held torque (`B Γ` adds no dependence on
//! `ψ`, `ψ̇`: `D` does not depend on `ψ` and `B` is constant, so the determinant below is that
//! of the unforced map of the paper, eq. 14). Eight rows are state components, in the places
//! of their own columns, and `q̈_a`, `q̈_b` sit in the places of `ψ̇` and `ψ`; so by Laplace
//! expansion along the unit rows
//!
//! `det dΦ_ab/dx = det [[∂q̈_a/∂ψ̇, ∂q̈_a/∂ψ], [∂q̈_b/∂ψ̇, ∂q̈_b/∂ψ]]`
//!
//! exactly (no sign: the permutation is the identity), and `[dΦ/dx]⁻¹` is back-substitution of
//! the unit rows and Cramer's rule on that 2×2 block, as for the three-link robot's maps
//! (`observer::observability::MapEval`). A test checks the determinant against the general
//! Lie map ([`crate::observer::lie::lie_map`], a 10×10 LU).
//!
//! `∂q̈/∂ψ̇` is the Coriolis coupling (`∝ ψ̇`-weighted rates), `∂q̈/∂ψ` the gravity coupling:
//! the determinant vanishes where the two accelerations see `ψ` and `ψ̇` alike.
//! [`determinant_along_gait`] evaluates it on the optimised gait's orbit and
//! [`best_pair`] picks the pair whose smallest `|det|` over the step is largest
//! (`docs/decisions.md`, RABBIT's estimators, gives the numbers).

use crate::observer::ObserverFault;
use crate::observer::generic::{fault_at, flow_with_jacobian};
use crate::robots::rabbit::hzd::ZeroDynamics;
use crate::robots::rabbit::{Rabbit, RabbitState};
use nalgebra::{SMatrix, SVector, Vector4};

/// The state index of `ψ̇`.
pub const DPSI: usize = 4;
/// The state index of `ψ`.
pub const PSI: usize = 9;
/// The measured state components: the four joint rates and the four joint angles.
pub const MEASURED: [usize; 8] = [0, 1, 2, 3, 5, 6, 7, 8];

/// The six pairs of joints `(a, b)`, `a < b` (0 = δ1, 1 = δ2, 2 = κ1, 3 = κ2).
pub const PAIRS: [[usize; 2]; 6] = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]];

/// Names of the joints, for reports.
pub const JOINT_NAMES: [&str; 4] = ["delta1", "delta2", "kappa1", "kappa2"];

/// The map `Φ_ab` evaluated at a state: the flow, its exact Jacobian (dual numbers through
/// the generic swing model) and the determinant of the `ψ̇, ψ` block.
#[derive(Clone, Debug)]
pub struct RabbitMapEval {
    /// The joints whose accelerations are rows.
    pub pair: [usize; 2],
    /// `f(x)`, the flow under the held torque (its first four entries are the joints'
    /// accelerations).
    pub flow: RabbitState,
    /// `∂f/∂x`.
    pub jacobian: SMatrix<f64, 10, 10>,
    det: f64,
}

impl RabbitMapEval {
    /// `Φ_ab` and its Jacobian at `x` under the held `torque`; `None` if `D` is singular.
    pub fn new(
        robot: &Rabbit,
        pair: [usize; 2],
        x: &RabbitState,
        torque: &Vector4<f64>,
    ) -> Option<Self> {
        let (flow, jacobian) = flow_with_jacobian::<_, 5, 4, 10>(robot, x, torque)?;
        let [a, b] = pair;
        let det =
            jacobian[(a, DPSI)] * jacobian[(b, PSI)] - jacobian[(a, PSI)] * jacobian[(b, DPSI)];
        Some(Self {
            pair,
            flow,
            jacobian,
            det,
        })
    }

    /// `det dΦ_ab/dx`.
    pub fn det(&self) -> f64 {
        self.det
    }

    /// The Gram determinant `det(Aᵀ A)` of the 4×2 block `A = ∂q̈/∂(ψ̇, ψ)` of all four joint
    /// accelerations: zero exactly where no pair is observable.
    pub fn gram_determinant(&self) -> f64 {
        let a = SMatrix::<f64, 4, 2>::from_fn(|r, c| {
            self.jacobian[(r, if c == 0 { DPSI } else { PSI })]
        });
        (a.transpose() * a).determinant()
    }

    /// `[dΦ/dx]⁻¹ dz` written out: `dx_measured` are the changes of the eight measured
    /// components ([`MEASURED`] order), `dz_acc` those of `q̈_a`, `q̈_b`; returns `dx` with the
    /// free components `ψ̇`, `ψ` from Cramer's rule on the block. `None` if the block is
    /// singular.
    pub fn solve(&self, dx_measured: &[f64; 8], dz_acc: [f64; 2]) -> Option<RabbitState> {
        if self.det == 0.0 || !self.det.is_finite() {
            return None;
        }
        let mut dx = RabbitState::zeros();
        for (k, &c) in MEASURED.iter().enumerate() {
            dx[c] = dx_measured[k];
        }
        let j = &self.jacobian;
        let [a, b] = self.pair;
        // The acceleration rows with the measured components' changes moved to the right.
        let moved = |r: usize| MEASURED.iter().map(|&c| j[(r, c)] * dx[c]).sum::<f64>();
        let rhs = [dz_acc[0] - moved(a), dz_acc[1] - moved(b)];
        let (b11, b12, b21, b22) = (j[(a, DPSI)], j[(a, PSI)], j[(b, DPSI)], j[(b, PSI)]);
        dx[DPSI] = (rhs[0] * b22 - b12 * rhs[1]) / self.det;
        dx[PSI] = (b11 * rhs[1] - b21 * rhs[0]) / self.det;
        Some(dx)
    }

    /// The corrected estimate of RABBIT's observers on `Φ_ab` (observer 1 and the high-gain
    /// observer): `pred + c [dΦ/dx]⁻¹ dz` ([`Self::solve`]) with the correction's scale `c`
    /// (`min(1, |det|/D_min)`, Proposition 3); `pred` itself when `c = 0`. A singular block
    /// with a non-zero correction is a fault.
    pub fn corrected(
        &self,
        pred: &RabbitState,
        dx_measured: &[f64; 8],
        dz_acc: [f64; 2],
        c: f64,
    ) -> Result<RabbitState, ObserverFault> {
        if c == 0.0 {
            return Ok(*pred);
        }
        let dx = self.solve(dx_measured, dz_acc).ok_or_else(|| {
            fault_at(
                "observability Jacobian singular with a non-zero correction",
                pred,
            )
        })?;
        Ok(pred + dx * c)
    }
}

/// The fault of an estimate that is not finite, with the map's determinant `det` there.
pub fn finite_or_fault(x_hat: &RabbitState, det: f64) -> Result<(), ObserverFault> {
    if x_hat.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ObserverFault {
            cause: format!("non-finite estimate (det dPhi/dx = {det:e})"),
        })
    }
}

/// The determinant of `Φ_ab` at each phase node of the step from `ζ⁺` on the zero dynamics
/// `zd` (the states on `Z`, under the torques that hold the constraints,
/// [`crate::robots::rabbit::hzd::VirtualConstraints::hold`]; the torque does not change the
/// determinant, module documentation): `(s_k, det)`.
pub fn determinant_along_gait(
    robot: &Rabbit,
    zd: &ZeroDynamics,
    zeta_plus: f64,
    pair: [usize; 2],
) -> Vec<(f64, f64)> {
    gait_states(zd, zeta_plus)
        .into_iter()
        .filter_map(|(s, x)| {
            RabbitMapEval::new(robot, pair, &x, &Vector4::zeros()).map(|m| (s, m.det()))
        })
        .collect()
}

/// The states of the step from `ζ⁺` at the zero dynamics' phase nodes, `(s_k, x_k)` with `x_k`
/// on `Z` ([`ZeroDynamics::state_at_node`]).
pub fn gait_states(zd: &ZeroDynamics, zeta_plus: f64) -> Vec<(f64, RabbitState)> {
    let n = zd.intervals();
    (0..=n)
        .map(|k| (k as f64 / n as f64, zd.state_at_node(zeta_plus, k)))
        .collect()
}

/// The smallest `|det|` of a pair along a step and the phase where it is reached.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct DeterminantMinimum {
    /// The pair `(a, b)`.
    pub pair: [usize; 2],
    /// `min |det dΦ_ab/dx|` over the phase nodes.
    pub min_abs: f64,
    /// The phase `s ∈ [0, 1]` where it is reached.
    pub at_phase: f64,
    /// `max |det|` over the nodes.
    pub max_abs: f64,
    /// Whether the determinant changes sign along the step (it then crosses zero between
    /// nodes: the map is singular somewhere on the gait).
    pub changes_sign: bool,
}

/// [`DeterminantMinimum`] of every pair along the step from `ζ⁺`, in [`PAIRS`] order.
pub fn minima_along_gait(
    robot: &Rabbit,
    zd: &ZeroDynamics,
    zeta_plus: f64,
) -> Vec<DeterminantMinimum> {
    PAIRS
        .iter()
        .map(|&pair| {
            let d = determinant_along_gait(robot, zd, zeta_plus, pair);
            let (at_phase, min_abs) = d
                .iter()
                .map(|&(s, v)| (s, v.abs()))
                .fold((0.0, f64::INFINITY), |m, p| if p.1 < m.1 { p } else { m });
            let max_abs = d.iter().fold(0.0f64, |m, &(_, v)| m.max(v.abs()));
            let changes_sign = d.windows(2).any(|w| w[0].1 * w[1].1 <= 0.0);
            DeterminantMinimum {
                pair,
                min_abs,
                at_phase,
                max_abs,
                changes_sign,
            }
        })
        .collect()
}

/// The pair whose determinant stays farthest from zero along the step (largest smallest
/// `|det|`, a pair whose determinant changes sign never chosen while another does not).
pub fn best_pair(robot: &Rabbit, zd: &ZeroDynamics, zeta_plus: f64) -> Option<DeterminantMinimum> {
    minima_along_gait(robot, zd, zeta_plus)
        .into_iter()
        .filter(|m| m.min_abs.is_finite())
        .max_by(|a, b| {
            (!a.changes_sign, a.min_abs)
                .partial_cmp(&(!b.changes_sign, b.min_abs))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
}

/// The measured part of a state in [`MEASURED`] order.
pub fn measured_part(x: &RabbitState) -> [f64; 8] {
    MEASURED.map(|c| x[c])
}

/// `x` as `(q, q̇)`.
pub fn split(x: &RabbitState) -> (SVector<f64, 5>, SVector<f64, 5>) {
    (
        SVector::from_fn(|i, _| x[5 + i]),
        SVector::from_fn(|i, _| x[i]),
    )
}
