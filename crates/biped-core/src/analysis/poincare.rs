//! The restricted Poincaré map λ of section IV.2.2 (Proposition 4, Fig. 7) and the full return
//! map on the impact surface.
//!
//! λ: start on the estimated zero-dynamics-and-impact manifold `Ŝ ∩ Ẑ` at `p(θ̂̇1)` (eq. 30),
//! with the real state carrying the scenario's initial errors on `ψ` and `ψ̇`; apply the impact
//! map to both; walk two steps of the observer-based loop; each step must end with
//! `T_O ≤ T_C < T_I`. Then `λ(θ̂̇1(T_I¹)) = θ̂̇1(T_I²)`.

use super::MakeLoop;
use crate::observer::registry::FeedbackPath;
use crate::prepared::RobotScenario;
use crate::robots::three_link::{Gait, State, StateVector};
use crate::robots::{OdeState, Robot};
use crate::scenario::{FeedbackKind, Scenario, ScenarioError};
use crate::simulate::{ClosedLoop, Outcome, Recorder, StepRecord};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// `p(θ̇1)` of eq. (30) for the three-link biped's gait (see
/// [`crate::control::zero_dynamics_point`]).
pub fn manifold_point(gait: &Gait, thetadot1: f64) -> State {
    crate::control::zero_dynamics_point(gait, thetadot1)
}

/// One evaluation of λ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LambdaPoint {
    /// `θ̂̇1(T_I⁰)`: the grid value, estimated stance-leg velocity before the initial impact.
    pub thetadot1_initial: f64,
    /// `θ̂̇1(T_I¹)`: the argument of λ (rad/s), `None` if undefined.
    pub thetadot1: Option<f64>,
    /// `λ = θ̂̇1(T_I²)` (rad/s), `None` if undefined.
    pub lambda: Option<f64>,
    /// Why λ is undefined here, `None` if it is defined.
    pub reason: Option<String>,
}

fn check_step<S: OdeState>(r: &StepRecord<S>) -> Option<String> {
    // On the true state there is no estimate: the loop's state is known from the start.
    let observer = match r.psi_error_at_impact.zip(r.dpsi_error_at_impact) {
        Some(errors) => r.observer_converged_at.ok_or(errors),
        None => Ok(0.0),
    };
    match (observer, r.controller_converged_at) {
        (Err((e_psi, e_dpsi)), _) => Some(format!(
            "observer not converged before impact {} (|e_psi| = {:.1e} rad, |e_dpsi| = {:.1e} rad/s)",
            r.index,
            e_psi.abs(),
            e_dpsi.abs()
        )),
        (_, None) => Some(format!(
            "controller not converged before impact {} (|v| = {:.1e} rad{})",
            r.index,
            r.output_norm_at_impact,
            if r.saturated_samples > 0 {
                format!(", torque saturated for {} samples", r.saturated_samples)
            } else {
                String::new()
            }
        )),
        (Ok(to), Some(tc)) if to > tc => Some(format!(
            "observer converged after the controller in step {} (T_O = {to:.4} s > T_C = {tc:.4} s)",
            r.index
        )),
        _ => None,
    }
}

/// The scenario's initial estimation errors on `ψ` and `ψ̇` (true minus estimated).
pub fn scenario_errors(sc: &Scenario) -> (f64, f64) {
    let t = sc.initial.true_state;
    let e = sc.initial.estimate;
    (t[5] - e[5], t[2] - e[2])
}

/// A robot's scenario whose λ (section IV.2.2) can be computed: the estimate starts at
/// `p(θ̂̇1)` on the controller's zero-dynamics manifold, the real state off it by errors
/// `(e_ψ, e_ψ̇)` on the orientation. Implemented in each robot's folder, beside its basin.
pub trait LambdaScenario: RobotScenario {
    /// The real state's offset from the estimate for errors `(e_ψ, e_ψ̇)` on the torso's
    /// absolute angle and rate (the other links' absolute angles and rates unchanged).
    fn orientation_offset(errors: (f64, f64)) -> <Self::Robot as Robot>::State;
    /// The errors a `poincare` run uses when none are given.
    fn default_orientation_errors(&self) -> (f64, f64);
}

/// The three-link biped's state offset for errors `(e_psi, e_dpsi)` on `ψ` and `ψ̇`.
pub fn orientation_error(errors: (f64, f64)) -> StateVector {
    StateVector::from_column_slice(&[0.0, 0.0, errors.1, 0.0, 0.0, errors.0])
}

/// Runs `lp` from `p(θ̂̇1)` (the estimate, on the controller's zero-dynamics manifold) with the
/// real state `p(θ̂̇1) + error`, for `steps` steps. `None` if the controller has no zero
/// dynamics.
pub fn run_from_zero_dynamics<R: Robot>(
    lp: &mut ClosedLoop<R>,
    thetadot1: f64,
    error: &R::State,
    steps: usize,
) -> Option<(Outcome, Vec<StepRecord<R::State>>)> {
    let est = lp.controller.zero_dynamics_point(thetadot1)?;
    let truth = est + *error;
    let mut rec = Recorder::<R::State, R::Torque>::new(0);
    let out = lp.run_from(&truth, &est, steps, &mut rec);
    Some((out.outcome, rec.steps))
}

/// Runs the scenario's closed loop from `p(θ̂̇1)` (eq. 30, the decoupling controller's
/// zero-dynamics manifold) with errors `(e_psi, e_dpsi)` on the real state for `steps` steps.
pub fn run_from_manifold(
    sc: &Scenario,
    kind: FeedbackKind,
    thetadot1: f64,
    errors: (f64, f64),
    steps: usize,
) -> Result<(Outcome, Vec<StepRecord<StateVector>>), ScenarioError> {
    let p = sc.prepare(kind)?;
    let mut lp = p.closed_loop();
    let est =
        p.controller()
            .zero_dynamics_point(thetadot1)
            .ok_or(ScenarioError::NoZeroDynamics {
                controller: p.controller().name(),
            })?;
    let truth = est + orientation_error(errors);
    let mut rec = Recorder::new(0);
    let out = lp.run_from(&truth, &est, steps, &mut rec);
    Ok((out.outcome, rec.steps))
}

/// λ at one point, on the loop `lp`, the real state off the estimate by `error`.
pub fn lambda_on<R: Robot>(
    lp: &mut ClosedLoop<R>,
    thetadot1_initial: f64,
    error: &R::State,
) -> LambdaPoint {
    let undefined = |reason: String| LambdaPoint {
        thetadot1_initial,
        thetadot1: None,
        lambda: None,
        reason: Some(reason),
    };
    let Some((outcome, steps)) = run_from_zero_dynamics(lp, thetadot1_initial, error, 2) else {
        return undefined(format!(
            "the controller `{}` defines no zero dynamics",
            lp.controller.name()
        ));
    };
    if steps.len() < 2 {
        return undefined(format!(
            "no impact in step {}: {}",
            steps.len() + 1,
            outcome.describe()
        ));
    }
    for r in &steps {
        if let Some(why) = check_step(r) {
            return undefined(why);
        }
    }
    LambdaPoint {
        thetadot1_initial,
        thetadot1: Some(steps[0].thetadot1_hat_minus),
        lambda: Some(steps[1].thetadot1_hat_minus),
        reason: None,
    }
}

/// λ at one grid point of the scenario's loop.
pub fn lambda_at(
    sc: &Scenario,
    kind: FeedbackKind,
    thetadot1_initial: f64,
    errors: (f64, f64),
) -> Result<LambdaPoint, ScenarioError> {
    let mut lp = sc.closed_loop(kind)?;
    Ok(lambda_on(
        &mut lp,
        thetadot1_initial,
        &orientation_error(errors),
    ))
}

/// λ sampled on a grid, with its fixed point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LambdaMap {
    /// The samples, in grid order.
    pub points: Vec<LambdaPoint>,
    /// The fixed point `θ̂̇1* = λ(θ̂̇1*)` (rad/s), if one was bracketed.
    pub fixed_point: Option<f64>,
    /// `dλ/dθ̂̇1` at the fixed point.
    pub slope: Option<f64>,
    /// `|slope| < 1`.
    pub stable: Option<bool>,
    /// Range of `θ̂̇1(T_I¹)` over which λ is defined (rad/s).
    pub domain: Option<[f64; 2]>,
    /// Range of the grid variable `θ̂̇1(T_I⁰)` over which λ is defined (rad/s).
    pub initial_domain: Option<[f64; 2]>,
    /// Errors on `ψ` (rad) and `ψ̇` (rad/s) of the real state at `T_I⁰`.
    pub errors: [f64; 2],
}

/// A root of `g` in the bracket `[a, b]` (`g(a)`, `g(b)` of opposite signs, or one zero), to an
/// absolute tolerance `tol` on the argument, with two evaluations per round run in parallel.
///
/// Each round evaluates `g` at `c ± w`, where `c` is the secant (regula falsi) estimate, and
/// keeps the sub-interval of `[a, c - w, c + w, b]` where the sign changes. `w` starts at a
/// fiftieth of the bracket; after a round whose pair enclosed the root, the next secant's error
/// is predicted from this one's (the secant error of a smooth function scales with the square
/// of the bracket) and `w` is sixteen times that: λ comes from a sampled-data loop and is only
/// piecewise smooth at small scales, where a factor of four missed the root in half the rounds.
/// On paper-smo's λ four rounds take the grid's spacing below 1e-9, against six serial
/// Illinois iterations. A pair that misses the root still
/// shrinks the bracket; a round that fails to halve it is followed by a bisection round. Points
/// where `g` is not finite (λ undefined) are skipped when looking for the sign change. The
/// sequence of evaluations does not depend on the number of threads, so neither does the
/// result. Returns the evaluated point with the smaller `|g|` of the final bracket.
fn bracket_root_pairs<G: Fn(f64) -> f64 + Sync>(
    g: &G,
    (mut a, mut ga): (f64, f64),
    (mut b, mut gb): (f64, f64),
    tol: f64,
) -> f64 {
    if ga == 0.0 {
        return a;
    }
    if gb == 0.0 {
        return b;
    }
    if a > b {
        std::mem::swap(&mut a, &mut b);
        std::mem::swap(&mut ga, &mut gb);
    }
    let secant = |a: f64, ga: f64, b: f64, gb: f64| {
        let c = (a * gb - b * ga) / (gb - ga);
        (c.is_finite() && c > a && c < b).then_some(c)
    };
    let mut bisect = false;
    let mut w = (b - a) / 50.0;
    for _ in 0..100 {
        let width = b - a;
        if width < tol {
            break;
        }
        let c = match secant(a, ga, b, gb) {
            Some(c) if !bisect => c,
            _ => 0.5 * (a + b),
        };
        let w_round = w.clamp(0.25 * tol, 0.25 * width);
        let p1 = (c - w_round).max(a + 0.125 * w_round);
        let p2 = (c + w_round).min(b - 0.125 * w_round);
        let (g1, g2) = rayon::join(|| g(p1), || g(p2));
        for (p, gp) in [(p1, g1), (p2, g2)] {
            if gp == 0.0 {
                return p;
            }
        }
        // The first sign change among the finite values, left to right.
        let pts = [(a, ga), (p1, g1), (p2, g2), (b, gb)];
        let finite: Vec<(f64, f64)> = pts.into_iter().filter(|(_, v)| v.is_finite()).collect();
        let Some(k) =
            (0..finite.len() - 1).find(|&k| (finite[k].1 > 0.0) != (finite[k + 1].1 > 0.0))
        else {
            break;
        };
        (a, ga) = finite[k];
        (b, gb) = finite[k + 1];
        let enclosed = a == p1 && b == p2;
        w = match (enclosed, secant(a, ga, b, gb)) {
            (true, Some(c_next)) => 16.0 * (c_next - c).abs() * ((b - a) / width).powi(2),
            _ => (b - a) / 50.0,
        };
        bisect = b - a > 0.5 * width;
    }
    if ga.abs() <= gb.abs() { a } else { b }
}

/// The grid value `θ̂̇1(T_I⁰)` of point `i` of `points` evenly spaced values in `[from, to]`.
pub fn lambda_grid_value(from: f64, to: f64, points: usize, i: usize) -> f64 {
    if points == 1 {
        from
    } else {
        from + (to - from) * i as f64 / (points - 1) as f64
    }
}

/// λ at the grid points `indices` of `points` values in `[from, to]`, in parallel (one loop
/// per worker, built by `make`), calling `done(i, point)` with each as it completes (in
/// completion order, from the worker threads); the results come in the order of `indices`.
/// A point's value does not depend on the loop that computed it, so a sweep resumed from a
/// checkpoint gives the points of an uninterrupted one.
pub fn lambda_points_with<R: Robot>(
    make: &MakeLoop<'_, R>,
    (from, to, points): (f64, f64, usize),
    error: &R::State,
    indices: &[usize],
    done: &(dyn Fn(usize, &LambdaPoint) + Sync),
) -> Vec<LambdaPoint> {
    indices
        .par_iter()
        .map_init(make, |lp, &i| {
            let p = lambda_on(lp, lambda_grid_value(from, to, points, i), error);
            done(i, &p);
            p
        })
        .collect()
}

/// Samples λ on `points` values of `θ̂̇1(T_I⁰)` in `[from, to]` (in parallel), then locates
/// its fixed point by bracketing and root finding on `λ(x(a)) - x(a)`.
///
/// `make` builds the closed loop (any robot, controller and observer: a user's own too); each
/// worker thread reuses one. The real state is the estimate plus `error` at `T_I⁰`; `errors`
/// is what the result reports of it (`[e_psi, e_dpsi]` for the three-link biped).
pub fn lambda_map_with<R: Robot>(
    make: &MakeLoop<'_, R>,
    from: f64,
    to: f64,
    points: usize,
    error: &R::State,
    errors: [f64; 2],
) -> LambdaMap {
    let indices: Vec<usize> = (0..points).collect();
    let pts = lambda_points_with(make, (from, to, points), error, &indices, &|_, _| {});
    lambda_map_of_points_with(make, pts, error, errors)
}

/// The λ map of the grid samples `pts` (in grid order, as [`lambda_points_with`] gives them):
/// the domain, and the fixed point located by bracketing and root finding between the
/// neighbouring samples where `λ(x(a)) - x(a)` changes sign (evaluating λ at a few more
/// points on the loops `make` builds).
pub fn lambda_map_of_points_with<R: Robot>(
    make: &MakeLoop<'_, R>,
    pts: Vec<LambdaPoint>,
    error: &R::State,
    errors: [f64; 2],
) -> LambdaMap {
    let lambda_at = |a: f64| lambda_on(&mut make(), a, error);
    let defined: Vec<&LambdaPoint> = pts.iter().filter(|p| p.lambda.is_some()).collect();
    let range = |v: Vec<f64>| -> Option<[f64; 2]> {
        if v.is_empty() {
            None
        } else {
            Some([
                v.iter().cloned().fold(f64::INFINITY, f64::min),
                v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            ])
        }
    };
    let domain = range(defined.iter().filter_map(|p| p.thetadot1).collect());
    let initial_domain = range(defined.iter().map(|p| p.thetadot1_initial).collect());
    // Bracket a sign change of g(a) = λ - x between neighbouring defined grid points.
    let g_of = |p: &LambdaPoint| p.lambda.zip(p.thetadot1).map(|(l, x)| l - x);
    let mut fixed_point = None;
    let mut slope = None;
    for w in pts.windows(2) {
        let (Some(g0), Some(g1)) = (g_of(&w[0]), g_of(&w[1])) else {
            continue;
        };
        if g0 == 0.0 || g0 * g1 < 0.0 {
            // Every evaluation is kept, so the root's own point is not computed twice.
            let memo = std::sync::Mutex::new(Vec::<LambdaPoint>::new());
            let eval = |a: f64| {
                let p = lambda_at(a);
                let g = g_of(&p).unwrap_or(f64::NAN);
                if let Ok(mut m) = memo.lock() {
                    m.push(p);
                }
                g
            };
            let (a0, a1) = (w[0].thetadot1_initial, w[1].thetadot1_initial);
            let a_star = bracket_root_pairs(&eval, (a0, g0), (a1, g1), 1e-9);
            let h = 1e-4;
            let known = memo
                .into_inner()
                .unwrap_or_default()
                .into_iter()
                .chain([w[0].clone(), w[1].clone()])
                .find(|p| p.thetadot1_initial == a_star);
            let ((pp, pm), pc) = rayon::join(
                || rayon::join(|| lambda_at(a_star + h), || lambda_at(a_star - h)),
                || match known {
                    Some(p) => p,
                    None => lambda_at(a_star),
                },
            );
            if let (Some(lp), Some(xp), Some(lm), Some(xm), Some(xc)) = (
                pp.lambda,
                pp.thetadot1,
                pm.lambda,
                pm.thetadot1,
                pc.thetadot1,
            ) {
                fixed_point = Some(xc);
                slope = Some((lp - lm) / (xp - xm));
            }
            break;
        }
    }
    LambdaMap {
        points: pts,
        fixed_point,
        slope,
        stable: slope.map(|s| s.abs() < 1.0),
        domain,
        initial_domain,
        errors,
    }
}

/// [`lambda_map_with`] on the scenario's closed loop, with errors `(e_psi, e_dpsi)` on the real
/// state's `ψ` and `ψ̇`.
pub fn lambda_map(
    sc: &Scenario,
    kind: FeedbackKind,
    from: f64,
    to: f64,
    points: usize,
    errors: (f64, f64),
) -> Result<LambdaMap, ScenarioError> {
    let make = super::loop_maker(sc, kind)?;
    Ok(lambda_map_with(
        &make,
        from,
        to,
        points,
        &orientation_error(errors),
        [errors.0, errors.1],
    ))
}

/// [`lambda_points_with`] on the scenario's closed loop (the grid points `indices` of `points`
/// values in `[from, to]`), with errors `(e_psi, e_dpsi)` on the real state.
pub fn lambda_points(
    sc: &Scenario,
    kind: FeedbackKind,
    grid: (f64, f64, usize),
    errors: (f64, f64),
    indices: &[usize],
    done: &(dyn Fn(usize, &LambdaPoint) + Sync),
) -> Result<Vec<LambdaPoint>, ScenarioError> {
    let make = super::loop_maker(sc, kind)?;
    Ok(lambda_points_with(
        &make,
        grid,
        &orientation_error(errors),
        indices,
        done,
    ))
}

/// [`lambda_map_of_points_with`] on the scenario's closed loop: the λ map of samples `pts` in
/// grid order, with errors `(e_psi, e_dpsi)` on the real state.
pub fn lambda_map_of_points(
    sc: &Scenario,
    kind: FeedbackKind,
    pts: Vec<LambdaPoint>,
    errors: (f64, f64),
) -> Result<LambdaMap, ScenarioError> {
    let make = super::loop_maker(sc, kind)?;
    Ok(lambda_map_of_points_with(
        &make,
        pts,
        &orientation_error(errors),
        [errors.0, errors.1],
    ))
}

/// The full return map's linearisation at its fixed point.
///
/// Its JSON form states the outcome first (`"outcome": "fixed-point"` or `"no-fixed-point"`
/// with a `"message"`); without a fixed point, `fixed_point` and `spectral_radius` are `null`
/// and the last Newton iterate is given as `last_iterate`, so no number of a failed search is
/// dressed as a result; a residual that is not finite is the text `"inf"`.
#[derive(Clone, Debug, PartialEq)]
pub struct ReturnMap {
    /// The fixed pre-impact state (`[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]` for the three-link biped).
    pub fixed_point: Vec<f64>,
    /// Newton iterations used.
    pub iterations: usize,
    /// `|R(x*) - x*|` at the end.
    pub residual: f64,
    /// Eigenvalues of the Jacobian `dR/dz` in the section's coordinates.
    pub eigenvalues: Vec<Complex>,
    /// Largest eigenvalue modulus.
    pub spectral_radius: f64,
    /// Dimension of the section coordinates (the robot's state on the impact surface, 5 for
    /// the three-link biped, plus the estimation error's directions, 6, with an observer).
    pub dimension: usize,
    /// Finite-difference step used, and the spectral radius obtained with steps 10 times
    /// larger and smaller (a step study).
    pub step_study: Vec<[f64; 2]>,
    /// Whether a fixed point was found: Newton's residual below [`FIXED_POINT_TOLERANCE`] and a
    /// finite spectrum. Otherwise the other numbers are the last iterate's and describe no
    /// cycle.
    pub converged: bool,
    /// What a reader must know before trusting the numbers: no fixed point, or a spectral
    /// radius that depends on the difference step by more than 1 % (a map that is not smooth at
    /// the steps' scale, e.g. observer 2's, `docs/results.md`).
    pub warnings: Vec<String>,
}

impl ReturnMap {
    /// `"fixed-point"` when one was found, `"no-fixed-point"` otherwise.
    pub fn outcome(&self) -> &'static str {
        if self.converged {
            "fixed-point"
        } else {
            "no-fixed-point"
        }
    }

    /// One sentence on the outcome with its numbers.
    pub fn describe(&self) -> String {
        if self.converged {
            format!(
                "fixed point found: Newton residual {:.1e} after {} iteration(s), spectral radius {:.6} ({})",
                self.residual,
                self.iterations,
                self.spectral_radius,
                if self.spectral_radius < 1.0 {
                    "stable"
                } else {
                    "unstable"
                }
            )
        } else {
            match self.warnings.first() {
                Some(w) => w.clone(),
                None => "no fixed point of the return map was found".into(),
            }
        }
    }
}

impl Serialize for ReturnMap {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Json<'a> {
            outcome: &'static str,
            message: String,
            converged: bool,
            fixed_point: Option<&'a [f64]>,
            #[serde(skip_serializing_if = "Option::is_none")]
            last_iterate: Option<&'a [f64]>,
            iterations: usize,
            #[serde(serialize_with = "crate::json::f64_or_text")]
            residual: f64,
            eigenvalues: &'a [Complex],
            spectral_radius: Option<f64>,
            dimension: usize,
            step_study: &'a [[f64; 2]],
            warnings: &'a [String],
        }
        let found = self.converged;
        Json {
            outcome: self.outcome(),
            message: self.describe(),
            converged: found,
            fixed_point: found.then_some(&self.fixed_point[..]),
            last_iterate: (!found && self.fixed_point.iter().all(|v| v.is_finite()))
                .then_some(&self.fixed_point[..]),
            iterations: self.iterations,
            residual: self.residual,
            eigenvalues: &self.eigenvalues,
            spectral_radius: found.then_some(self.spectral_radius),
            dimension: self.dimension,
            step_study: &self.step_study,
            warnings: &self.warnings,
        }
        .serialize(s)
    }
}

/// Newton's residual `|R(z) - z|` below which the return map's fixed point counts as found.
pub const FIXED_POINT_TOLERANCE: f64 = 1e-8;

/// The warnings of a return map: no fixed point, or a step study that disagrees with itself.
fn return_map_warnings(residual: f64, radius: f64, study: &[[f64; 2]]) -> Vec<String> {
    let mut w = Vec::new();
    // NaN residuals count as not converged.
    if residual.is_nan() || residual >= FIXED_POINT_TOLERANCE {
        w.push(format!(
            "no fixed point: Newton's residual |R(z) - z| = {residual:.1e} is not below {FIXED_POINT_TOLERANCE:.0e} (the loop has no period-one cycle near its walk, or the map is not smooth)"
        ));
    }
    if !radius.is_finite() {
        w.push(
            "the Jacobian could not be evaluated (a perturbed step did not end in an impact)"
                .into(),
        );
    }
    let radii: Vec<f64> = study
        .iter()
        .map(|p| p[1])
        .filter(|r| r.is_finite())
        .collect();
    if let (Some(lo), Some(hi)) = (
        radii.iter().cloned().reduce(f64::min),
        radii.iter().cloned().reduce(f64::max),
    ) && hi > lo * 1.01
    {
        let listed: Vec<String> = study
            .iter()
            .map(|[h, r]| format!("{r:.4} at h = {h:.0e}"))
            .collect();
        w.push(format!(
            "the spectral radius depends on the difference step ({}): the map is not smooth at these scales, so the eigenvalues are not reliable",
            listed.join(", ")
        ));
    }
    w
}

/// A complex number for JSON.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

/// One step of the loop from the pre-impact true state `x` and estimate `x + err`; returns the
/// next pre-impact true state and estimation error.
fn one_step<R: Robot>(
    lp: &mut ClosedLoop<R>,
    x: &R::State,
    err: &R::State,
) -> Option<(R::State, R::State)> {
    let mut rec = Recorder::<R::State, R::Torque>::new(0);
    lp.run_from(x, &(*x + *err), 1, &mut rec);
    let r = rec.steps.first()?;
    Some((r.x_minus, r.x_hat_minus - r.x_minus))
}

/// The full return map of any closed loop: its fixed point by Newton iteration from
/// `x_start_minus` (a pre-impact state near the cycle), the Jacobian by central differences in
/// the section coordinates of [`Robot::section_coordinates`] (plus the estimation error's coordinates
/// if the loop has an observer), with a step study, and its eigenvalues.
pub fn return_map_with<R: Robot>(make: &MakeLoop<'_, R>, x_start_minus: &R::State) -> ReturnMap {
    let probe = make();
    let robot = probe.robot.clone();
    let with_obs = matches!(probe.feedback, crate::simulate::Feedback::Observer(_));
    drop(probe);
    let ns = robot.section_coordinates(x_start_minus).len();
    let nx = x_start_minus.as_slice().len();
    let n = if with_obs { ns + nx } else { ns };
    let map = |lp: &mut ClosedLoop<R>, z: &[f64]| -> Option<Vec<f64>> {
        let x = robot.state_on_section(&z[..ns]);
        let err = if with_obs {
            R::State::from_slice(&z[ns..])?
        } else {
            R::State::zeros()
        };
        let (x1, e1) = one_step(lp, &x, &err)?;
        let mut out = robot.section_coordinates(&x1);
        if with_obs {
            out.extend_from_slice(e1.as_slice());
        }
        Some(out)
    };
    let mut main_loop = make();
    let jacobian = |z: &[f64], h: f64| -> Option<DMatrix<f64>> {
        let cols: Vec<Option<Vec<f64>>> = (0..n)
            .into_par_iter()
            .map_init(make, |lp, j| {
                let mut zp = z.to_vec();
                let mut zm = z.to_vec();
                zp[j] += h;
                zm[j] -= h;
                let (fp, fm) = (map(lp, &zp)?, map(lp, &zm)?);
                Some(
                    fp.iter()
                        .zip(&fm)
                        .map(|(a, b)| (a - b) / (2.0 * h))
                        .collect(),
                )
            })
            .collect();
        let mut jm = DMatrix::zeros(n, n);
        for (j, c) in cols.into_iter().enumerate() {
            let c = c?;
            for i in 0..n {
                jm[(i, j)] = c[i];
            }
        }
        Some(jm)
    };
    let mut z = robot.section_coordinates(x_start_minus);
    z.extend(std::iter::repeat_n(0.0, n - ns));
    let h = 1e-6;
    let mut iterations = 0;
    let mut residual = f64::INFINITY;
    // Newton on the robot's coordinates only (the error directions are contracted to zero in
    // finite time, so their fixed point is zero).
    for it in 0..8 {
        let Some(fz) = map(&mut main_loop, &z) else {
            break;
        };
        let r: Vec<f64> = fz.iter().zip(&z).map(|(a, b)| a - b).collect();
        residual = r[..ns].iter().map(|v| v * v).sum::<f64>().sqrt();
        iterations = it;
        if residual < 1e-11 {
            break;
        }
        let Some(j) = jacobian(&z, h) else { break };
        let a = j.view((0, 0), (ns, ns)).into_owned() - DMatrix::identity(ns, ns);
        let rhs = DMatrix::from_column_slice(ns, 1, &r[..ns]);
        let Some(dz) = a.lu().solve(&rhs) else { break };
        for i in 0..ns {
            z[i] -= dz[i];
        }
    }
    let spectrum = |h: f64| -> Option<(Vec<Complex>, f64)> {
        let j = jacobian(&z, h)?;
        let ev = j.complex_eigenvalues();
        let mut v: Vec<Complex> = ev.iter().map(|c| Complex { re: c.re, im: c.im }).collect();
        v.sort_by(|a, b| {
            (b.re.hypot(b.im))
                .partial_cmp(&a.re.hypot(a.im))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let r = v.iter().map(|c| c.re.hypot(c.im)).fold(0.0, f64::max);
        Some((v, r))
    };
    let hs = [1e-7, 1e-6, 1e-5];
    let study: Vec<[f64; 2]> = hs
        .iter()
        .filter_map(|&hh| spectrum(hh).map(|(_, r)| [hh, r]))
        .collect();
    let (eigenvalues, spectral_radius) = spectrum(h).unwrap_or((vec![], f64::NAN));
    let warnings = return_map_warnings(residual, spectral_radius, &study);
    ReturnMap {
        fixed_point: robot.state_on_section(&z[..ns]).as_slice().to_vec(),
        iterations,
        residual,
        eigenvalues,
        spectral_radius,
        dimension: n,
        step_study: study,
        converged: residual < FIXED_POINT_TOLERANCE && spectral_radius.is_finite(),
        warnings,
    }
}

/// Steps of the true-state walk from the scenario's initial state that a return map starts
/// from the end of (the paper's loop contracts by about 0.25 a step, RABBIT's by about `δ²
/// ≈ 0.62`: 40 steps bring their initial pushes to rounding).
pub const RETURN_MAP_WARMUP: usize = 40;

/// The full return map of the three-link scenario's loop ([`return_map_of`] after
/// [`RETURN_MAP_WARMUP`] steps).
pub fn return_map(sc: &Scenario, kind: FeedbackKind) -> Result<ReturnMap, ScenarioError> {
    return_map_of(sc, kind, RETURN_MAP_WARMUP)
}

/// The full return map of any robot's scenario on the feedback path `kind`
/// ([`return_map_with`]), from the last pre-impact state of a `warmup`-step walk on the true
/// state from the scenario's initial state. A walk that ends before its first impact is a
/// reported outcome: no fixed point, with the reason among the warnings.
pub fn return_map_of<S: RobotScenario>(
    sc: &S,
    kind: FeedbackPath<S::Estimators>,
    warmup: usize,
) -> Result<ReturnMap, ScenarioError> {
    let truth = sc.prepare(FeedbackPath::TrueState)?;
    let mut rec = Recorder::<<S::Robot as Robot>::State, <S::Robot as Robot>::Torque>::new(0);
    truth.run(warmup, &mut rec);
    let Some(last) = rec.steps.last() else {
        return Ok(ReturnMap {
            fixed_point: vec![f64::NAN; truth.x0.as_slice().len()],
            iterations: 0,
            residual: f64::INFINITY,
            eigenvalues: vec![],
            spectral_radius: f64::NAN,
            dimension: 0,
            step_study: vec![],
            converged: false,
            warnings: vec!["no fixed point: the true-state walk from the scenario's initial state ends before its first impact".into()],
        });
    };
    let make = super::loop_maker(sc, kind)?;
    Ok(return_map_with(&make, &last.x_minus))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn paired_bracketing_converges_in_few_rounds_on_a_smooth_function() {
        // Like λ(a) - x(a) near the fixed point: smooth, slope about -0.24, mild curvature.
        let calls = AtomicUsize::new(0);
        let g = |a: f64| {
            calls.fetch_add(1, Ordering::Relaxed);
            -0.24 * (a + 1.6) + 0.05 * (a + 1.6).powi(2)
        };
        let root = bracket_root_pairs(&g, (-1.64, g(-1.64)), (-1.56, g(-1.56)), 1e-9);
        assert!((root + 1.6).abs() < 1e-9, "{root}");
        // Two bracket ends + at most three rounds of two.
        assert!(calls.load(Ordering::Relaxed) <= 2 + 6, "{calls:?}");
    }

    #[test]
    fn paired_bracketing_is_robust_to_holes_and_bad_estimates() {
        // Undefined (NaN) on part of the bracket, and a steep kink that defeats the secant.
        let g = |a: f64| {
            if (0.1..0.3).contains(&a) {
                f64::NAN
            } else if a < 0.7 {
                -1.0
            } else {
                (a - 0.7) * 1e6 - 1e-3
            }
        };
        let root = bracket_root_pairs(&g, (1.0, g(1.0)), (0.0, g(0.0)), 1e-12);
        let exact = 0.7 + 1e-9;
        assert!((root - exact).abs() < 1e-11, "{root} vs {exact}");
    }
}
