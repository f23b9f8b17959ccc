//! Dormand-Prince 5(4) with error control and its fourth-order dense output (Hairer, Nørsett &
//! Wanner, *Solving ODEs I*, section II.6; the `DOPRI5` coefficients).
//!
//! Fixed-size, allocation-free: one accepted step is a [`DenseStep`] that can be evaluated
//! anywhere inside it, which is what event location needs.

use crate::robots::OdeState;

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Tolerances and limits of the integrator.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Smallest step allowed before the integration is declared failed (s).
    pub h_min: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            rtol: 1e-10,
            atol: 1e-12,
            h_min: 1e-14,
        }
    }
}

impl Tolerances {
    /// `rtol = atol = 1e-12`, `h_min = 1e-14`: the reference accuracy of the physics checks and
    /// of the compass gait's comparison with Drake (whose own accuracy setting is 1e-12).
    pub fn tight() -> Self {
        Self {
            rtol: 1e-12,
            atol: 1e-12,
            h_min: 1e-14,
        }
    }
}

/// One accepted step, with what its dense-output polynomial is built from.
///
/// The polynomial's coefficients are formed only when the step is evaluated inside
/// ([`Self::eval`], [`Self::polynomial`]): the sampled loop evaluates about one step in four
/// thousand (those where the guard changes sign), and forming them at every step was about 4 %
/// of the true-state loop's instructions. The coefficients are computed by the same formulas
/// in the same order as when they were formed eagerly, so every value is bit for bit the same.
#[derive(Clone, Copy, Debug)]
pub struct DenseStep<S: OdeState> {
    /// Start time.
    pub t0: f64,
    /// Step size.
    pub h: f64,
    y0: S,
    y1: S,
    k: [S; 6],
}

/// The fourth-order dense-output polynomial of one [`DenseStep`] (Hairer, Nørsett & Wanner,
/// II.6, the `DOPRI5` continuous extension).
#[derive(Clone, Copy, Debug)]
pub struct DensePolynomial<S: OdeState> {
    t0: f64,
    h: f64,
    r1: S,
    r2: S,
    r3: S,
    r4: S,
    r5: S,
}

impl<S: OdeState> DensePolynomial<S> {
    /// The state at time `t` in `[t0, t0 + h]` (fourth-order accurate).
    pub fn eval(&self, t: f64) -> S {
        let s = (t - self.t0) / self.h;
        let s1 = 1.0 - s;
        self.r1 + (self.r2 + (self.r3 + (self.r4 + self.r5 * s1) * s) * s1) * s
    }
}

impl<S: OdeState> DenseStep<S> {
    /// Its dense-output polynomial (form it once to evaluate the step at many times).
    pub fn polynomial(&self) -> DensePolynomial<S> {
        let h = self.h;
        let [k1, k3, k4, k5, k6, k7] = self.k;
        let r2 = self.y1 - self.y0;
        let r3 = k1 * h - r2;
        let r4 = r2 - k7 * h - r3;
        let r5 = (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * h;
        DensePolynomial {
            t0: self.t0,
            h,
            r1: self.y0,
            r2,
            r3,
            r4,
            r5,
        }
    }

    /// The state at time `t` in `[t0, t0 + h]` (fourth-order accurate).
    pub fn eval(&self, t: f64) -> S {
        self.polynomial().eval(t)
    }

    /// End time.
    pub fn t1(&self) -> f64 {
        self.t0 + self.h
    }

    /// State at the end of the step: the polynomial at `s = 1`, `y0 + (y1 - y0)` (which can
    /// differ from the stage value `y1` in the last bit; kept so as to change no result).
    pub fn y1(&self) -> S {
        self.y0 + (self.y1 - self.y0)
    }
}

/// Why an integration failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IntegrationFailure {
    /// The step size fell below `h_min` (stiffness or a singularity).
    StepSizeCollapse {
        /// Time of the failure (s).
        t: f64,
        /// The step size that was refused (s).
        h: f64,
    },
    /// The vector field returned a non-finite value.
    NonFinite {
        /// Time of the failure (s).
        t: f64,
    },
}

impl std::fmt::Display for IntegrationFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IntegrationFailure::StepSizeCollapse { t, h } => write!(
                f,
                "step size collapse at t = {t:.6} s: the error control asked for h = {h:.3e} s, below h_min"
            ),
            IntegrationFailure::NonFinite { t } => {
                write!(f, "the vector field is not finite at t = {t:.6} s")
            }
        }
    }
}

/// An adaptive Dormand-Prince integrator for `ẏ = f(t, y)`, keeping its step-size memory
/// between calls (first-same-as-last derivative reused).
#[derive(Clone, Debug)]
pub struct Dopri5<S: OdeState> {
    /// Tolerances.
    tol: Tolerances,
    h: f64,
    /// Number of right-hand side evaluations so far.
    evaluations: u64,
    _state: std::marker::PhantomData<S>,
}

impl<S: OdeState> Dopri5<S> {
    /// A new integrator with a first trial step `h0`.
    pub fn new(tol: Tolerances, h0: f64) -> Self {
        Self {
            tol,
            h: h0,
            evaluations: 0,
            _state: std::marker::PhantomData,
        }
    }

    /// The tolerances and limits it was built with.
    pub fn tol(&self) -> &Tolerances {
        &self.tol
    }

    /// Number of right-hand side evaluations so far.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// The step size the next step will try.
    pub fn next_step(&self) -> f64 {
        self.h
    }

    /// Sets the next trial step.
    pub fn set_step(&mut self, h: f64) {
        self.h = h;
    }

    /// Takes one accepted step from `(t, y)` with derivative `k1 = f(t, y)`, not going past
    /// `t_end`. Returns the dense step and the derivative at its end.
    pub fn step<F>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &S,
        k1: &S,
        t_end: f64,
    ) -> Result<(DenseStep<S>, S), IntegrationFailure>
    where
        F: FnMut(f64, &S) -> S,
    {
        let (y, k1) = (*y, *k1);
        loop {
            let mut h = self.h.min(t_end - t);
            // Land exactly on t_end rather than leaving a sliver.
            if t + h * 1.0001 >= t_end {
                h = t_end - t;
            }
            if h < self.tol.h_min && t_end - t > self.tol.h_min {
                return Err(IntegrationFailure::StepSizeCollapse { t, h });
            }
            let k2 = f(t + C2 * h, &(y + k1 * (A21 * h)));
            let k3 = f(t + C3 * h, &(y + (k1 * A31 + k2 * A32) * h));
            let k4 = f(t + C4 * h, &(y + (k1 * A41 + k2 * A42 + k3 * A43) * h));
            let k5 = f(
                t + C5 * h,
                &(y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h),
            );
            let k6 = f(
                t + h,
                &(y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h),
            );
            let y1 = y + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * h;
            let k7 = f(t + h, &y1);
            self.evaluations += 6;
            let err_vec = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;
            let mut err = 0.0f64;
            let (ys, y1s, es) = (y.as_slice(), y1.as_slice(), err_vec.as_slice());
            for i in 0..ys.len() {
                let sc = self.tol.atol + self.tol.rtol * ys[i].abs().max(y1s[i].abs());
                err += (es[i] / sc).powi(2);
            }
            let err = (err / ys.len().max(1) as f64).sqrt();
            if !err.is_finite() || !y1.is_finite() {
                if h <= self.tol.h_min {
                    return Err(IntegrationFailure::NonFinite { t });
                }
                self.h = h * 0.1;
                continue;
            }
            let factor = growth_factor(err);
            if err <= 1.0 {
                // Keep the step the controller wants, not the one clipped by t_end.
                if h >= self.h * 0.999 || factor < 1.0 {
                    self.h = h * factor;
                }
                return Ok((
                    DenseStep {
                        t0: t,
                        h,
                        y0: y,
                        y1,
                        k: [k1, k3, k4, k5, k6, k7],
                    },
                    k7,
                ));
            }
            self.h = h * factor.min(1.0);
        }
    }
}

/// Step-size factor `0.9 err^(-1/5)`, clamped to `[0.2, 5]`.
///
/// The formula reaches the cap 5 below `err = (0.9/5)^5 ≈ 1.89e-4`; in the sampled loop the
/// steps are cut to the sample period and `err` is far below that, so the `powf` (15 % of the
/// true-state loop's time) is skipped there. The margin keeps the result identical to the
/// clamped formula (tested).
#[inline]
fn growth_factor(err: f64) -> f64 {
    const CAPPED_BELOW: f64 = 0.18 * 0.18 * 0.18 * 0.18 * 0.18 * (1.0 - 1e-9);
    if err < CAPPED_BELOW {
        5.0
    } else {
        (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
    }
}

/// Finds `s` in `[a, b]` with `g(s) = 0` given `g(a) < 0 <= g(b)` (or opposite signs) by the
/// Illinois variant of regula falsi, to an absolute time tolerance `tol`.
pub fn find_root<G: FnMut(f64) -> f64>(mut g: G, mut a: f64, mut b: f64, tol: f64) -> f64 {
    let mut ga = g(a);
    let mut gb = g(b);
    if ga == 0.0 {
        return a;
    }
    if gb == 0.0 {
        return b;
    }
    let mut side = 0i8;
    for _ in 0..200 {
        let c = (a * gb - b * ga) / (gb - ga);
        let c = if c.is_finite() && c > a && c < b {
            c
        } else {
            0.5 * (a + b)
        };
        let gc = g(c);
        if gc == 0.0 || (b - a).abs() < tol {
            return c;
        }
        if (gc > 0.0) == (gb > 0.0) {
            b = c;
            gb = gc;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        } else {
            a = c;
            ga = gc;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        }
        if (b - a).abs() < tol {
            return if ga.abs() < gb.abs() { a } else { b };
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn growth_factor_shortcut_equals_the_clamped_formula() {
        let formula = |e: f64| {
            if e == 0.0 {
                5.0
            } else {
                (0.9 * f64::powf(e, -0.2)).clamp(0.2, 5.0)
            }
        };
        let mut e = 1e-300;
        while e < 1e6 {
            assert_eq!(growth_factor(e), formula(e), "{e:e}");
            e *= 1.001;
        }
        let edge = 0.18f64.powi(5);
        for k in -1000..=1000 {
            let e = edge * (1.0 + k as f64 * 1e-12);
            assert_eq!(growth_factor(e), formula(e), "{e:e}");
        }
        assert_eq!(growth_factor(0.0), 5.0);
    }

    #[test]
    fn harmonic_oscillator_and_dense_output() {
        let mut f = |_t: f64, y: &Vector2<f64>| Vector2::new(y[1], -y[0]);
        let mut ig = Dopri5::<Vector2<f64>>::new(
            Tolerances {
                rtol: 1e-10,
                atol: 1e-12,
                h_min: 1e-14,
            },
            0.01,
        );
        let mut t = 0.0;
        let mut y = Vector2::new(1.0, 0.0);
        let mut k = f(t, &y);
        let mut worst_dense = 0.0f64;
        while t < 10.0 {
            let (ds, k1) = ig.step(&mut f, t, &y, &k, 10.0).unwrap();
            for i in 1..4 {
                let tm = ds.t0 + ds.h * i as f64 / 4.0;
                worst_dense = worst_dense.max((ds.eval(tm)[0] - tm.cos()).abs());
            }
            t = ds.t1();
            y = ds.y1();
            k = k1;
        }
        assert!((t - 10.0).abs() < 1e-15);
        assert!((y[0] - 10f64.cos()).abs() < 1e-8, "{}", y[0] - 10f64.cos());
        assert!(worst_dense < 1e-7, "dense output error {worst_dense}");
    }

    #[test]
    fn dense_polynomial_starts_at_the_step_start_and_ends_at_its_end() {
        let mut f = |_t: f64, y: &Vector2<f64>| Vector2::new(y[1], -y[0] * (1.0 + y[0] * y[0]));
        let mut ig = Dopri5::<Vector2<f64>>::new(Tolerances::default(), 0.05);
        let (mut t, mut y) = (0.0, Vector2::new(0.3, 1.1));
        let mut k = f(t, &y);
        for _ in 0..50 {
            let (ds, k1) = ig.step(&mut f, t, &y, &k, 10.0).unwrap();
            let p = ds.polynomial();
            // (t1 - t0) / h is 1 up to rounding.
            assert!((p.eval(ds.t1()) - ds.y1()).norm() <= 1e-15 * ds.y1().norm());
            assert_eq!(ds.eval(ds.t1()), p.eval(ds.t1()));
            assert_eq!(p.eval(ds.t0), y);
            (t, y, k) = (ds.t1(), ds.y1(), k1);
        }
    }

    #[test]
    fn illinois_finds_root() {
        let r = find_root(|x| x * x - 2.0, 0.0, 2.0, 1e-14);
        assert!((r - 2f64.sqrt()).abs() < 1e-12);
    }
}
