//! Scalar abstraction for automatic differentiation and small generic linear algebra.
//!
//! Every physical formula of the crate is written once over [`Scalar`], which `f64` and every
//! `num-dual` number type (including nested ones such as `Dual3<DualSVec64<6>>`) implement, so
//! Jacobians and Lie derivatives come out exact. `nalgebra` only provides `RealField` (and thus
//! `lu()`) for first-level dual numbers, so the solves needed inside generic code are done here by
//! Gaussian elimination with partial pivoting on the real part.

use nalgebra::{Matrix3, SMatrix, SVector};
use num_dual::DualNum;

/// A real scalar type the model can be evaluated on: `f64` or a (nested) dual number over `f64`.
pub trait Scalar: DualNum<Primitive = f64> + Copy + nalgebra::Scalar {
    /// The `f64` value (real part of a dual number).
    fn value(&self) -> f64 {
        self.re()
    }
    /// A constant.
    fn c(x: f64) -> Self {
        Self::from(x)
    }
}

impl<T> Scalar for T where T: DualNum<Primitive = f64> + Copy + nalgebra::Scalar {}

/// Solves `A X = B` by Gaussian elimination with partial pivoting (pivot chosen on the real
/// part). Returns `None` if a pivot is exactly zero or not finite.
pub fn solve<T: Scalar, const N: usize, const M: usize>(
    a: &SMatrix<T, N, N>,
    b: &SMatrix<T, N, M>,
) -> Option<SMatrix<T, N, M>> {
    let mut a = *a;
    let mut b = *b;
    for col in 0..N {
        let mut piv = col;
        let mut best = a[(col, col)].value().abs();
        for r in (col + 1)..N {
            let v = a[(r, col)].value().abs();
            if v > best {
                best = v;
                piv = r;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return None;
        }
        if piv != col {
            a.swap_rows(col, piv);
            b.swap_rows(col, piv);
        }
        let inv = a[(col, col)].recip();
        for r in (col + 1)..N {
            let factor = a[(r, col)] * inv;
            if factor.value() == 0.0 {
                continue;
            }
            for c in col..N {
                let v = a[(col, c)];
                a[(r, c)] -= factor * v;
            }
            for c in 0..M {
                let v = b[(col, c)];
                b[(r, c)] -= factor * v;
            }
        }
    }
    for col in (0..N).rev() {
        let inv = a[(col, col)].recip();
        for c in 0..M {
            let mut s = b[(col, c)];
            for k in (col + 1)..N {
                s -= a[(col, k)] * b[(k, c)];
            }
            b[(col, c)] = s * inv;
        }
    }
    Some(b)
}

/// Solves `A x = b` for a vector right-hand side.
pub fn solve_vec<T: Scalar, const N: usize>(
    a: &SMatrix<T, N, N>,
    b: &SVector<T, N>,
) -> Option<SVector<T, N>> {
    solve::<T, N, 1>(a, b)
}

/// Inverse of a symmetric positive definite 3×3 matrix (the inertia matrix `D`) by its
/// adjugate: fifteen products instead of an elimination with pivoting, exact for dual numbers.
/// Only the upper triangle is read. `None` unless the determinant is positive and finite (a
/// symmetric matrix with a non-positive determinant is not positive definite).
///
/// For a positive definite matrix the adjugate formula is as accurate as LU: its error is
/// bounded by the condition number times the rounding unit (a test compares it with nalgebra's
/// LU on the model's `D`).
pub fn spd3_inverse<T: Scalar>(m: &Matrix3<T>) -> Option<Matrix3<T>> {
    let (a, b, c) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
    let (d, e, f) = (m[(1, 1)], m[(1, 2)], m[(2, 2)]);
    let c11 = d * f - e * e;
    let c12 = c * e - b * f;
    let c13 = b * e - c * d;
    let det = a * c11 + b * c12 + c * c13;
    let dv = det.value();
    if !(dv > 0.0 && dv.is_finite()) {
        return None;
    }
    let r = det.recip();
    let c22 = (a * f - c * c) * r;
    let c23 = (b * c - a * e) * r;
    let c33 = (a * d - b * b) * r;
    let (c11, c12, c13) = (c11 * r, c12 * r, c13 * r);
    Some(Matrix3::new(c11, c12, c13, c12, c22, c23, c13, c23, c33))
}

/// Determinant by Gaussian elimination with partial pivoting (generic, so its derivative is exact).
pub fn determinant<T: Scalar, const N: usize>(a: &SMatrix<T, N, N>) -> T {
    let mut a = *a;
    let mut det = T::one();
    for col in 0..N {
        let mut piv = col;
        let mut best = a[(col, col)].value().abs();
        for r in (col + 1)..N {
            let v = a[(r, col)].value().abs();
            if v > best {
                best = v;
                piv = r;
            }
        }
        if best == 0.0 {
            return T::zero();
        }
        if piv != col {
            a.swap_rows(col, piv);
            det = -det;
        }
        let p = a[(col, col)];
        det *= p;
        let inv = p.recip();
        for r in (col + 1)..N {
            let factor = a[(r, col)] * inv;
            for c in col..N {
                let v = a[(col, c)];
                a[(r, c)] -= factor * v;
            }
        }
    }
    det
}

/// Real parts of a vector of scalars.
pub fn values<T: Scalar, const N: usize>(v: &SVector<T, N>) -> SVector<f64, N> {
    v.map(|x| x.value())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    #[test]
    fn solve_matches_nalgebra_lu() {
        let a = Matrix3::new(0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.5, 4.0);
        let b = Vector3::new(1.0, -2.0, 0.5);
        let x = solve_vec(&a, &b).unwrap();
        let y = a.lu().solve(&b).unwrap();
        assert!((x - y).norm() < 1e-14);
        let d: f64 = determinant(&a);
        assert!((d - a.determinant()).abs() < 1e-13);
    }

    #[test]
    fn spd3_inverse_matches_lu() {
        let a = Matrix3::new(4.0, 1.0, -0.5, 1.0, 3.0, 0.25, -0.5, 0.25, 2.0);
        let inv = spd3_inverse(&a).unwrap();
        assert!((inv - a.try_inverse().unwrap()).norm() < 1e-15);
        assert!((inv * a - Matrix3::identity()).norm() < 1e-15);
        // Not positive definite: determinant <= 0.
        let b = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(spd3_inverse(&b).is_none());
        assert!(spd3_inverse(&Matrix3::repeat(f64::NAN)).is_none());
    }

    #[test]
    fn singular_matrix_gives_none() {
        let a = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0);
        assert!(solve_vec(&a, &Vector3::new(1.0, 1.0, 1.0)).is_none());
    }
}
