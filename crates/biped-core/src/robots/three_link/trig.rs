//! Sines and cosines of the three joint angles, reused between nearby evaluations.
//!
//! An integrator step evaluates the model at several states a fraction of a sample apart (RK4:
//! 4, Dormand-Prince: 7), and `sin_cos` was the largest single cost of the closed loop (41 % of
//! the instructions of the true-state walk, `crates/biped-core/benches/README.md`). Near an
//! anchor angle `q0` whose `sin_cos` is known, `sin(q0 + d) = sin q0 + sin q0 (cos d - 1) +
//! cos q0 sin d` with the Taylor series of `sin d` and `cos d - 1`, which for `|d| ≤ 1/64`
//! are exact to far below the rounding unit once truncated after `d⁷` and `d⁶` (the first
//! omitted terms are below `4e-23` and `6e-20`). The result differs from the library's
//! `sin_cos` by rounding only (a test bounds the difference by 2 units of `f64::EPSILON`); which anchor is used depends only on
//! the sequence of angles asked for, so results stay deterministic.

/// `sin` and `cos` of `N` angles (`[δ1, δ2, ψ]` for the three-link biped, `[θ_st, θ_sw]`
/// for the compass gait).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AngleTrig<const N: usize = 3> {
    /// The sines (`[sin δ1, sin δ2, sin ψ]`).
    pub s: [f64; N],
    /// The cosines (`[cos δ1, cos δ2, cos ψ]`).
    pub c: [f64; N],
}

impl<const N: usize> AngleTrig<N> {
    /// Exactly (the library's `sin_cos`).
    pub fn of(q: &[f64; N]) -> Self {
        let mut t = Self {
            s: [0.0; N],
            c: [0.0; N],
        };
        for i in 0..N {
            (t.s[i], t.c[i]) = q[i].sin_cos();
        }
        t
    }
}

/// Largest offset from the anchor served by the series.
const REACH: f64 = 1.0 / 64.0;

/// `sin_cos` of `N` joint angles, served from the last exactly evaluated anchor while every
/// angle is within `1/64` rad of it (re-anchored otherwise). Start a new cache for each run.
#[derive(Clone, Debug)]
pub struct TrigCache<const N: usize = 3> {
    anchor: Option<([f64; N], AngleTrig<N>)>,
}

impl<const N: usize> Default for TrigCache<N> {
    fn default() -> Self {
        Self { anchor: None }
    }
}

impl<const N: usize> TrigCache<N> {
    /// An empty cache (the first request is evaluated exactly).
    pub fn new() -> Self {
        Self::default()
    }

    /// `sin` and `cos` of `q`.
    pub fn get(&mut self, q: &[f64; N]) -> AngleTrig<N> {
        if let Some((q0, t0)) = &self.anchor {
            let d: [f64; N] = std::array::from_fn(|i| q[i] - q0[i]);
            if d.iter().all(|v| v.abs() <= REACH) {
                let mut t = *t0;
                for i in 0..N {
                    let (sd, cm1) = small_sin_cos_m1(d[i]);
                    t.s[i] = t0.s[i] + (t0.s[i] * cm1 + t0.c[i] * sd);
                    t.c[i] = t0.c[i] + (t0.c[i] * cm1 - t0.s[i] * sd);
                }
                return t;
            }
        }
        let t = AngleTrig::of(q);
        if q.iter().all(|v| v.is_finite()) {
            self.anchor = Some((*q, t));
        }
        t
    }
}

/// `(sin d, cos d - 1)` for `|d| ≤ 1/64` by their Taylor series (Horner form, coefficients as
/// products: a division would cost more than the whole series).
#[inline]
fn small_sin_cos_m1(d: f64) -> (f64, f64) {
    const S3: f64 = -1.0 / 6.0;
    const S5: f64 = 1.0 / 120.0;
    const S7: f64 = -1.0 / 5040.0;
    const C2: f64 = -0.5;
    const C4: f64 = 1.0 / 24.0;
    const C6: f64 = -1.0 / 720.0;
    let d2 = d * d;
    let s = d + d * d2 * (S3 + d2 * (S5 + d2 * S7));
    let cm1 = d2 * (C2 + d2 * (C4 + d2 * C6));
    (s, cm1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Absolute difference in units of the rounding unit of 1 (sines and cosines are ≤ 1).
    fn ulps(a: f64, b: f64) -> f64 {
        (a - b).abs() / f64::EPSILON
    }

    #[test]
    fn series_matches_the_library_within_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for k in 0..2000 {
            let q0 = [
                -3.1 + 0.0031 * k as f64,
                -2.4 + 0.001 * k as f64,
                0.7 - 0.0007 * k as f64,
            ];
            let mut cache = TrigCache::new();
            cache.get(&q0);
            for j in -8..=8 {
                let d = REACH * j as f64 / 8.0;
                let q = [q0[0] + d, q0[1] - d * 0.5, q0[2] + d * 0.25];
                let t = cache.get(&q);
                let e = AngleTrig::of(&q);
                for i in 0..3 {
                    worst = worst.max(ulps(t.s[i], e.s[i])).max(ulps(t.c[i], e.c[i]));
                }
            }
        }
        assert!(worst <= 2.0, "{worst} ulp");
    }

    #[test]
    fn far_angles_re_anchor_and_non_finite_angles_are_not_cached() {
        let mut cache = TrigCache::new();
        cache.get(&[0.0, 0.0, 0.0]);
        let q = [1.0, -2.0, 0.5];
        assert_eq!(cache.get(&q), AngleTrig::of(&q));
        let t = cache.get(&[f64::NAN, 0.0, 0.0]);
        assert!(t.s[0].is_nan());
        // The anchor is still the last finite one.
        assert_eq!(cache.get(&q), AngleTrig::of(&q));
    }
}
