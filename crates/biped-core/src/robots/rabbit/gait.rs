//! A periodic gait for RABBIT by optimisation over the free Bézier coefficients of impact-
//! invariant virtual constraints (issue 16 item 2; the problem of Westervelt, Grizzle &
//! Koditschek 2003, section VI, on the hybrid zero dynamics): minimise `∫ ΓᵀΓ dt / step length`
//! on the zero dynamics' periodic orbit subject to
//!
//! * the orbit existing and completing its step (`δ² ζ⁻* > max V`, `δ² < 1`);
//! * its speed within `speed_tolerance` of the target;
//! * the friction cone at impact, `|F_t| ≤ μ F_n` with `F_n > 0`, and the old stance foot lifting
//!   off;
//! * the swing foot above a clearance profile `4 h s (1 - s)` at every interior phase node;
//! * `|Γ_i| ≤ torque_limit` at every node.
//!
//! Solved by COBYLA (the `cobyla` crate, a translation of NLopt's; `docs/decisions.md` §25),
//! derivative-free, each constraint scaled to order one. The orbit is periodic by construction
//! (a fixed point of the restricted Poincaré map, impact invariance making it a periodic orbit
//! of the full model held on the constraints: `tests/rabbit_hzd.rs`).

use super::RabbitModel;
use super::hzd::{StepEvaluation, VirtualConstraints, ZeroDynamicsOrbit, impact_invariant};
use nalgebra::SVector;
use std::cell::RefCell;
use thiserror::Error;

/// What the gait must satisfy, and how hard the solver tries.
#[derive(Clone, Debug, PartialEq)]
pub struct GaitSpec {
    /// Target mean speed (m/s), in the range 0.5-1.0.
    pub speed: f64,
    /// Allowed distance from the target speed (m/s).
    pub speed_tolerance: f64,
    /// Friction coefficient `μ` the impact may use.
    pub friction: f64,
    /// Peak `h` of the swing foot's clearance profile `4 h s (1 - s)` (m).
    pub clearance: f64,
    /// Phase nodes of the zero dynamics' quadratures and of the constraints.
    pub nodes: usize,
    /// Most evaluations the solver may make.
    pub max_evaluations: usize,
}

/// A gait setting refused by [`GaitSpec::validate`].
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidSetting {
    /// The setting's name (`[gait]`'s key).
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// Why it is refused.
    pub reason: String,
}

impl From<InvalidSetting> for GaitError {
    fn from(e: InvalidSetting) -> Self {
        GaitError::InvalidSetting {
            field: e.field,
            value: e.value,
            reason: e.reason,
        }
    }
}

/// The most phase nodes a gait may have (`[gait] nodes`).
pub const MAX_NODES: usize = 10_000;

impl GaitSpec {
    /// Checks the settings, naming the one refused (the optimiser's and every scenario's
    /// `[gait]`, which the zero dynamics are derived from at every run's start).
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let bad = |field: &'static str, value: f64, reason: &str| {
            Err(InvalidSetting {
                field,
                value,
                reason: reason.into(),
            })
        };
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return bad("speed", self.speed, "must be a finite speed > 0 (m/s)");
        }
        if !(self.speed_tolerance.is_finite() && self.speed_tolerance > 0.0) {
            return bad(
                "speed_tolerance",
                self.speed_tolerance,
                "must be finite and > 0",
            );
        }
        if !(self.friction.is_finite() && self.friction > 0.0) {
            return bad("friction", self.friction, "must be finite and > 0");
        }
        if !(self.clearance.is_finite() && self.clearance > 0.0) {
            return bad("clearance", self.clearance, "must be finite and > 0 (m)");
        }
        if !(4..=MAX_NODES).contains(&self.nodes) {
            return bad(
                "nodes",
                self.nodes as f64,
                &format!(
                    "must be in [4, {MAX_NODES}] (the phase nodes of the zero dynamics' quadrature and of the gait's constraints, derived again at every run's start)"
                ),
            );
        }
        Ok(())
    }
}

impl Default for GaitSpec {
    /// 0.7 m/s (RABBIT's walking speed), ±1 mm/s, `μ = 0.6`, 3 cm clearance, 60 nodes, 20000
    /// evaluations. `μ` and the clearance are this project's choices, not from a source.
    fn default() -> Self {
        Self {
            speed: 0.7,
            speed_tolerance: 1e-3,
            friction: 0.6,
            clearance: 0.03,
            nodes: 60,
            max_evaluations: 20000,
        }
    }
}

/// Why no gait was returned.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GaitError {
    /// A setting is out of range.
    #[error("invalid gait setting `{field}` = {value}: {reason}")]
    InvalidSetting {
        /// The setting's name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused.
        reason: String,
    },
    /// The initial coefficients do not give virtual constraints with a zero dynamics.
    #[error("the initial coefficients give no zero dynamics: {0}")]
    Initial(String),
    /// The solver stopped on a point that violates a constraint.
    #[error(
        "no feasible gait found: {constraint} = {value:.3e} < 0 after {evaluations} evaluations (solver status {status})"
    )]
    Infeasible {
        /// The most violated constraint.
        constraint: &'static str,
        /// Its scaled value.
        value: f64,
        /// Evaluations used.
        evaluations: usize,
        /// The solver's status.
        status: String,
    },
}

/// An optimised gait.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimisedGait {
    /// The free coefficients `α_2, ..., α_M` found.
    pub free: Vec<SVector<f64, 4>>,
    /// The virtual constraints they give.
    pub constraints: VirtualConstraints,
    /// The zero dynamics' periodic orbit.
    pub orbit: ZeroDynamicsOrbit,
    /// Its step: cost, torques, impact, clearance.
    pub step: StepEvaluation,
    /// Every constraint's scaled value at the solution (`>= 0` is satisfied), by name.
    pub constraint_values: Vec<(&'static str, f64)>,
    /// Evaluations of the gait the solver made.
    pub evaluations: usize,
    /// The solver's final status.
    pub status: String,
}

/// The starting point of `biped gait`: degree-4 free coefficients `α_2, α_3, α_4` (rows
/// `[δ1, δ2, κ1, κ2]`, rad) from a coarse grid over impact postures and mid-step knee bends,
/// whose zero dynamics have a periodic orbit (`docs/decisions.md` §24; it grazes the ground and
/// needs `μ = 0.73`, so it is infeasible). A fixed start makes the command's output
/// reproducible.
pub fn initial_coefficients() -> Vec<SVector<f64, 4>> {
    use std::f64::consts::PI;
    vec![
        SVector::<f64, 4>::new(PI + 0.25, PI + 0.15, 0.0, -0.4),
        SVector::<f64, 4>::new(PI + 0.05, PI + 0.35, 0.0, -0.17),
        SVector::<f64, 4>::new(PI, PI + 0.4, 0.0, -0.1),
    ]
}

/// The names of the constraints, in the order of [`OptimisedGait::constraint_values`].
pub const CONSTRAINT_NAMES: [&str; 7] = [
    "orbit completes (slope zeta- - max V, / 100)",
    "speed above target - tolerance (m/s)",
    "speed below target + tolerance (m/s)",
    "friction cone (mu - |Ft/Fn|)",
    "lift-off (m/s)",
    "torque bound (1 - max|G| / limit)",
    "swing-foot clearance (min (z - profile) / h)",
];

/// The cost and the constraints' values at free coefficients `x`, or `None` where there is no
/// orbit.
fn judge(
    model: &RabbitModel,
    spec: &GaitSpec,
    free: &[SVector<f64, 4>],
) -> Option<(
    f64,
    [f64; 7],
    VirtualConstraints,
    ZeroDynamicsOrbit,
    StepEvaluation,
)> {
    let (vc, _) = impact_invariant(model, free).ok()?;
    let zd = vc.zero_dynamics(spec.nodes).ok()?;
    let (o, s) = zd.evaluate()?;
    let n = s.swing_foot_heights.len() - 1;
    let h = spec.clearance;
    let clearance = (1..n)
        .map(|k| {
            let sk = k as f64 / n as f64;
            (s.swing_foot_heights[k] - 4.0 * h * sk * (1.0 - sk)) / h
        })
        .fold(f64::INFINITY, f64::min);
    let values = [
        (o.slope * o.zeta_minus - zd.v_max()) / 100.0,
        o.speed - (spec.speed - spec.speed_tolerance),
        spec.speed + spec.speed_tolerance - o.speed,
        if s.impact.impulse[1] > 0.0 {
            spec.friction - s.impact.friction_ratio()
        } else {
            -1.0
        },
        s.impact.liftoff_velocity[1],
        1.0 - s.max_torque / model.params().torque_limit,
        clearance,
    ];
    Some((s.cost, values, vc, o, s))
}

/// Minimises the torque cost per step length over `α_2, ..., α_M` from `initial` (each
/// coefficient free within ±1 rad of its initial value). The initial point needs an orbit;
/// it need not satisfy the other constraints.
pub fn optimise(
    model: &RabbitModel,
    spec: &GaitSpec,
    initial: &[SVector<f64, 4>],
) -> Result<OptimisedGait, GaitError> {
    spec.validate()?;
    let to_free = |x: &[f64]| -> Vec<SVector<f64, 4>> {
        x.chunks(4)
            .map(SVector::<f64, 4>::from_column_slice)
            .collect()
    };
    let x0: Vec<f64> = initial.iter().flat_map(|a| a.iter().copied()).collect();
    if judge(model, spec, initial).is_none() {
        return Err(GaitError::Initial(
            "no periodic orbit on the zero dynamics (or none whose step completes)".into(),
        ));
    }
    // COBYLA asks for the cost and each constraint separately at the same point: one
    // evaluation per point, kept.
    type Judged = Option<(f64, [f64; 7])>;
    let cache: RefCell<Option<(Vec<f64>, Judged)>> = RefCell::new(None);
    let evaluations = RefCell::new(0usize);
    let eval = |x: &[f64]| -> Judged {
        if let Some((cx, j)) = cache.borrow().as_ref()
            && cx.as_slice() == x
        {
            return *j;
        }
        *evaluations.borrow_mut() += 1;
        let j = judge(model, spec, &to_free(x)).map(|(c, v, ..)| (c, v));
        *cache.borrow_mut() = Some((x.to_vec(), j));
        j
    };
    // Off the orbit's domain: a high cost and every constraint violated, so the solver steps
    // back.
    let cost = |x: &[f64], _: &mut ()| eval(x).map_or(1e4, |(c, _)| c * 1e-3);
    let c0 = |x: &[f64], _: &mut ()| eval(x).map_or(-1.0, |(_, v)| v[0]);
    let c1 = |x: &[f64], _: &mut ()| eval(x).map_or(-1.0, |(_, v)| v[1]);
    let c2 = |x: &[f64], _: &mut ()| eval(x).map_or(-1.0, |(_, v)| v[2]);
    let c3 = |x: &[f64], _: &mut ()| eval(x).map_or(-1.0, |(_, v)| v[3]);
    let c4 = |x: &[f64], _: &mut ()| eval(x).map_or(-1.0, |(_, v)| v[4]);
    let c5 = |x: &[f64], _: &mut ()| eval(x).map_or(-1.0, |(_, v)| v[5]);
    let c6 = |x: &[f64], _: &mut ()| eval(x).map_or(-1.0, |(_, v)| v[6]);
    let cons: [&dyn cobyla::Func<()>; 7] = [&c0, &c1, &c2, &c3, &c4, &c5, &c6];
    let bounds: Vec<(f64, f64)> = x0.iter().map(|v| (v - 1.0, v + 1.0)).collect();
    let stop = cobyla::StopTols {
        ftol_rel: 1e-9,
        ..Default::default()
    };
    let (status, x) = match cobyla::minimize(
        cost,
        &x0,
        &bounds,
        &cons,
        (),
        spec.max_evaluations,
        cobyla::RhoBeg::All(0.1),
        Some(stop),
    ) {
        Ok((st, x, _)) => (format!("{st:?}"), x),
        Err((st, x, _)) => (format!("{st:?}"), x),
    };
    let evaluations = *evaluations.borrow();
    let free = to_free(&x);
    let Some((_, values, constraints, orbit, step)) = judge(model, spec, &free) else {
        return Err(GaitError::Infeasible {
            constraint: CONSTRAINT_NAMES[0],
            value: -1.0,
            evaluations,
            status,
        });
    };
    // COBYLA ends on its constraints to within rounding of its linear models: allow 1e-9 of
    // the scaled values, refuse anything worse.
    let (worst, value) =
        values.iter().enumerate().fold(
            (0, f64::INFINITY),
            |(wi, wv), (i, &v)| if v < wv { (i, v) } else { (wi, wv) },
        );
    if value < -1e-9 {
        return Err(GaitError::Infeasible {
            constraint: CONSTRAINT_NAMES[worst],
            value,
            evaluations,
            status,
        });
    }
    Ok(OptimisedGait {
        free,
        constraints,
        orbit,
        step,
        constraint_values: CONSTRAINT_NAMES.iter().copied().zip(values).collect(),
        evaluations,
        status,
    })
}
