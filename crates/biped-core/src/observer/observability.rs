//! Observability maps `z = Φ(x)` built from the drift `f(x)` by Lie derivatives (eq. 14,
//! Proposition 1, sections IV.2 and IV.3), with exact Jacobians from nested dual numbers.
//!
//! With `x = [δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]`:
//! * observer 1, outputs `y = [δ̇1, δ̇2, δ1, δ2]`, indices {2,2,1,1}:
//!   `Φ = [δ̇1, δ̈1, δ̇2, δ̈2, δ1, δ2]`;
//! * observer 2, outputs `y = [δ1, δ2]`, indices {3,3}: `Φ33 = [δ1, δ̇1, δ̈1, δ2, δ̇2, δ̈2]`,
//!   indices {4,2}: `Φ42 = [δ1, δ̇1, δ̈1, δ1⁽³⁾, δ2, δ̇2]`,
//!
//! where the derivatives are those of the unforced system (12): `δ̈i = f_i(x)` and
//! `δ1⁽³⁾ = L_f f_1 = ∇f_1 · f`.

use crate::model::{BipedModel, StateVector};
use nalgebra::{SMatrix, SVector};
use num_dual::{Derivative, Dual, DualSVec64};
use serde::{Deserialize, Serialize};

/// Which observability map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObservabilityMap {
    /// Observer 1: `[δ̇1, δ̈1, δ̇2, δ̈2, δ1, δ2]`, indices {2,2,1,1}.
    Phi2211,
    /// Observer 2 before the switch: `[δ1, δ̇1, δ̈1, δ2, δ̇2, δ̈2]`, indices {3,3}.
    Phi33,
    /// Observer 2 after the switch: `[δ1, δ̇1, δ̈1, δ1⁽³⁾, δ2, δ̇2]`, indices {4,2}.
    Phi42,
}

impl ObservabilityMap {
    /// All three maps.
    pub const ALL: [ObservabilityMap; 3] = [Self::Phi2211, Self::Phi33, Self::Phi42];

    /// Short name (`"phi"`, `"phi33"`, `"phi42"`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Phi2211 => "phi",
            Self::Phi33 => "phi33",
            Self::Phi42 => "phi42",
        }
    }
}

/// A map's value and Jacobian at a state, with the Jacobian's LU factorisation (computed once:
/// the observers need both its determinant and a solve).
#[derive(Clone, Debug)]
pub struct MapEval {
    /// `z = Φ(x)`.
    pub z: SVector<f64, 6>,
    /// `dΦ/dx`.
    pub jacobian: SMatrix<f64, 6, 6>,
    lu: nalgebra::LU<f64, nalgebra::U6, nalgebra::U6>,
}

impl MapEval {
    fn new(z: SVector<f64, 6>, jacobian: SMatrix<f64, 6, 6>) -> Self {
        Self {
            z,
            jacobian,
            lu: jacobian.lu(),
        }
    }

    /// `det dΦ/dx`.
    pub fn det(&self) -> f64 {
        self.lu.determinant()
    }

    /// `[dΦ/dx]⁻¹ dz`, `None` if the Jacobian is singular.
    pub fn solve(&self, dz: &SVector<f64, 6>) -> Option<SVector<f64, 6>> {
        self.lu.solve(dz)
    }
}

type D6 = DualSVec64<6>;

fn grad(d: &D6) -> SVector<f64, 6> {
    match &d.eps {
        Derivative(Some(m)) => SVector::from_fn(|i, _| m[i]),
        Derivative(None) => SVector::zeros(),
    }
}

fn unit_row(i: usize) -> SVector<f64, 6> {
    let mut r = SVector::zeros();
    r[i] = 1.0;
    r
}

/// Evaluates `map` and its exact Jacobian at `x`.
pub fn evaluate(model: &BipedModel, map: ObservabilityMap, x: &StateVector) -> MapEval {
    if map != ObservabilityMap::Phi42
        && let Some((f, jf)) = model.drift_jacobian(x)
    {
        // Rows of Φ and Φ33 are state components or components of f: pick them.
        let rows: [(bool, usize); 6] = match map {
            ObservabilityMap::Phi2211 => [
                (false, 0),
                (true, 0),
                (false, 1),
                (true, 1),
                (false, 3),
                (false, 4),
            ],
            _ => [
                (false, 3),
                (false, 0),
                (true, 0),
                (false, 4),
                (false, 1),
                (true, 1),
            ],
        };
        let mut z = SVector::zeros();
        let mut jacobian = SMatrix::<f64, 6, 6>::zeros();
        for (r, &(from_f, i)) in rows.iter().enumerate() {
            if from_f {
                z[r] = f[i];
                jacobian.set_row(r, &jf.row(i));
            } else {
                z[r] = x[i];
                jacobian[(r, i)] = 1.0;
            }
        }
        return MapEval::new(z, jacobian);
    }
    let xs: SVector<D6, 6> = SVector::from_fn(|i, _| D6::from_re(x[i]).derivative(i));
    let f = model.drift(&xs);
    // Rows as (value, gradient).
    let state = |i: usize| (x[i], unit_row(i));
    let fi = |i: usize| (f[i].re, grad(&f[i]));
    let rows: [(f64, SVector<f64, 6>); 6] = match map {
        ObservabilityMap::Phi2211 => [state(0), fi(0), state(1), fi(1), state(3), state(4)],
        ObservabilityMap::Phi33 => [state(3), state(0), fi(0), state(4), state(1), fi(1)],
        ObservabilityMap::Phi42 => {
            // δ1⁽³⁾ = ∇f1 · f: evaluate f along the direction f itself.
            let xt: SVector<Dual<D6>, 6> = SVector::from_fn(|i, _| Dual::new(xs[i], f[i]));
            let ft = model.drift(&xt);
            let jerk = ft[0].eps;
            [
                state(3),
                state(0),
                fi(0),
                (jerk.re, grad(&jerk)),
                state(4),
                state(1),
            ]
        }
    };
    let mut z = SVector::zeros();
    let mut jacobian = SMatrix::<f64, 6, 6>::zeros();
    for (r, (v, g)) in rows.iter().enumerate() {
        z[r] = *v;
        jacobian.set_row(r, &g.transpose());
    }
    MapEval::new(z, jacobian)
}

/// Only the value `Φ(x)` (no derivatives), for residual checks.
pub fn value(model: &BipedModel, map: ObservabilityMap, x: &StateVector) -> SVector<f64, 6> {
    evaluate(model, map, x).z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_central_differences() {
        let model = BipedModel::paper();
        let x = StateVector::from_column_slice(&[-1.4, 1.3, 0.1, -2.7, -2.4, -0.45]);
        for map in ObservabilityMap::ALL {
            let j = evaluate(&model, map, &x).jacobian;
            for c in 0..6 {
                let h = 1e-6;
                let mut xp = x;
                let mut xm = x;
                xp[c] += h;
                xm[c] -= h;
                let fd = (value(&model, map, &xp) - value(&model, map, &xm)) / (2.0 * h);
                for r in 0..6 {
                    let tol = 1e-6 * (1.0 + j[(r, c)].abs());
                    assert!(
                        (fd[r] - j[(r, c)]).abs() < tol,
                        "{map:?} ({r},{c}): fd {} vs ad {}",
                        fd[r],
                        j[(r, c)]
                    );
                }
            }
        }
    }

    #[test]
    fn jerk_row_is_lie_derivative_of_acceleration() {
        // δ1⁽³⁾ = d/dt f1(x(t)) along the unforced flow, checked by a centred difference in time.
        let model = BipedModel::paper();
        let x = StateVector::from_column_slice(&[-1.4, 1.3, 0.1, -2.7, -2.4, -0.45]);
        let z = value(&model, ObservabilityMap::Phi42, &x);
        let h = 1e-6;
        let f = model.drift(&x);
        let fp = model.drift(&(x + f * h))[0];
        let fm = model.drift(&(x - f * h))[0];
        assert!(((fp - fm) / (2.0 * h) - z[3]).abs() < 1e-5);
    }
}
