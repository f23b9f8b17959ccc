//! The commands that the passive compass gait has: `simulate`, `return-map`, `basin`, `inspect`
//! and `scenario`. It has no controller and no observer: nothing is fed back, and the output
//! says so.

use crate::cli::{BasinArgs, LoopArgs};
use crate::fingerprint::{Provenance, RunRecord};
use crate::output::{fmt_num, write_atomic, write_json};
use anyhow::Result;
use biped_core::analysis::basin::{settled_since, walk_points};
use biped_core::observer::registry::FeedbackPath;
use biped_core::prepared::{Prepared, RobotScenario};
use biped_core::robots::Robot;
use biped_core::robots::compass_gait::{CompassGait, CompassState};
use biped_core::scenario::CompassGaitScenario;
use biped_core::simulate::{LimitCycle, Outcome, Recorder, RunSummary, StartAt, StepRecord};
use nalgebra::SVector;
use serde::Serialize;

/// What the compass gait's runs say about feedback.
pub const FEEDBACK: &str = "none (passive robot: no controller, nothing to feed back)";

type Torque = SVector<f64, 0>;

/// Refuses the loop options that have no meaning for a passive robot, naming each.
fn refuse_loop_options(a: &LoopArgs) -> Result<()> {
    let mut given = Vec::new();
    let checks: [(&str, bool); 13] = [
        (
            "--observer",
            a.observer.as_ref().is_some_and(|o| o.0.is_some()),
        ),
        ("--velocities", a.velocities.is_some()),
        ("--differentiator", a.differentiator.is_some()),
        ("--contact", a.contact.is_some()),
        ("--singularity", a.singularity.is_some()),
        ("--discretization", a.discretization.is_some()),
        ("--friction", a.friction.is_some_and(|f| f != 0.0)),
        ("--noise", a.noise.is_some()),
        ("--velocity-noise", a.velocity_noise.is_some()),
        ("--encoder-counts", a.encoder_counts.is_some()),
        // The seed draws nothing but a model error's signs here.
        (
            "--seed",
            a.seed.is_some() && a.model_error.is_none_or(|f| f == 0.0),
        ),
        (
            "--feedback estimate",
            a.feedback == Some(crate::cli::FeedbackArg::Estimate),
        ),
        ("", false),
    ];
    for (name, on) in checks {
        if on {
            given.push(name);
        }
    }
    if given.is_empty() {
        Ok(())
    } else {
        Err(crate::bad_input(format!(
            "{}: the compass gait is passive (no actuator, no controller, no observer, no sensor in the loop), so these options have nothing to act on",
            given.join(", ")
        )))
    }
}

/// Applies the loop options to the compass gait's scenario: those it has (`--sample-rate`, the
/// rate at which its samples are taken; `--guard`, `--ground-tolerance`) are applied as for
/// the three-link biped, the others are refused by name.
pub fn apply(sc: &CompassGaitScenario, a: &LoopArgs) -> Result<CompassGaitScenario> {
    refuse_loop_options(a)?;
    let mut sc = sc.clone();
    if let Some(f) = a.model_error {
        sc.plant.model_error = f;
    }
    if let Some(s) = a.seed {
        sc.simulation.sensor.seed = s;
    }
    if let Some(r) = a.sample_rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(crate::bad_input(format!(
                "--sample-rate {r}: must be a finite number > 0 (Hz)"
            )));
        }
        sc.simulation.sample_rate = r;
    }
    // The guard is the robot's own or its foot reaching the slope: both apply to a passive
    // walker.
    if let Some(g) = a.guard {
        sc.simulation.guard = match g {
            crate::cli::GuardArg::Angle => biped_core::simulate::Guard::Angle,
            crate::cli::GuardArg::Contact => biped_core::simulate::Guard::Contact,
        };
    }
    if let Some(t) = a.ground_tolerance {
        if sc.simulation.guard != biped_core::simulate::Guard::Contact {
            return Err(crate::bad_input(format!(
                "--ground-tolerance {t}: only the contact guard has a ground tolerance; add --guard contact"
            )));
        }
        sc.simulation.ground_tolerance = t;
    }
    sc.validate()
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name)))?;
    Ok(sc)
}

/// The provenance of a compass-gait output.
pub fn provenance(
    command: &str,
    options: &impl Serialize,
    sc: &CompassGaitScenario,
) -> Result<Provenance> {
    Ok(Provenance::of(RunRecord::new(
        command, FEEDBACK, options, sc,
    )?))
}

/// The scenario prepared for a run ([`RobotScenario::prepare`]), or the reason it cannot run
/// (bad input).
pub fn prepared(sc: &CompassGaitScenario) -> Result<Prepared<CompassGaitScenario>> {
    sc.prepare(FeedbackPath::TrueState)
        .map_err(|e| crate::bad_input(format!("scenario `{}`: {e}", sc.name)))
}

/// Walks `steps` steps from the scenario's initial state, keeping the step records (the
/// analyses' short walks; `simulate` streams instead).
fn walk(
    p: &Prepared<CompassGaitScenario>,
    steps: usize,
) -> (RunSummary<CompassState>, Recorder<CompassState, Torque>) {
    let mut rec = Recorder::new(0);
    let s = p.run(steps, &mut rec);
    (s, rec)
}

/// The period-one cycle of a walk, with its pre-impact state.
#[derive(Debug, Serialize)]
pub struct Cycle {
    /// Period, step length, speed, `θ̇1⁻`.
    #[serde(flatten)]
    pub cycle: LimitCycle,
    /// The pre-impact state on the cycle, `[θ̇_st, θ̇_sw, θ_st, θ_sw]`.
    pub pre_impact_state: Vec<f64>,
    /// The post-impact state on the cycle.
    pub post_impact_state: Vec<f64>,
}

/// The cycle of the last steps of a walk, if the last two agree within 1e-9 rad/s.
pub fn cycle_of(robot: &CompassGait, steps: &[StepRecord<CompassState>]) -> Option<Cycle> {
    let cycle = LimitCycle::detect(steps, 1e-9)?;
    let last = steps.last()?;
    let plus = Robot::impact(robot, &last.x_minus)?.x_plus;
    Some(Cycle {
        cycle,
        pre_impact_state: last.x_minus.as_slice().to_vec(),
        post_impact_state: plus.as_slice().to_vec(),
    })
}

/// Half-widths of the compass gait's basin grid (rad/s): the post-impact leg rates range over
/// the cycle's own (about 1.09 and 0.38 rad/s for Drake's walker) plus or minus these, at the
/// cycle's post-impact configuration; an odd grid has the cycle at its centre.
const STANCE_HALF_WIDTH: f64 = 0.3;
const SWING_HALF_WIDTH: f64 = 0.6;

#[derive(Serialize)]
struct BasinRow {
    index: usize,
    thetadot_stance: f64,
    thetadot_swing: f64,
    converged: bool,
    steps: Option<usize>,
    outcome: &'static str,
}

#[derive(Serialize)]
struct CompassBasin {
    scenario: String,
    robot: &'static str,
    feedback: &'static str,
    /// Axes: post-impact `θ̇_st` and `θ̇_sw` (rad/s), legs at the cycle's post-impact angles.
    grid: [usize; 2],
    thetadot_stance: [f64; 2],
    thetadot_swing: [f64; 2],
    configuration: [f64; 2],
    max_steps: usize,
    tolerance: f64,
    cycle_thetadot_stance_minus: f64,
    points: usize,
    converged: usize,
    share: f64,
    fingerprint: String,
    run: RunRecord,
}

fn parse_grid2(s: &str) -> Result<(usize, usize)> {
    // The compass gait's basin is two-dimensional (post-impact stance and swing rates).
    let n = super::parse_grid(s, &["NSTANCE", "NSWING"], "20x20")?;
    Ok((n[0], n[1]))
}

fn axis(n: usize, r: [f64; 2], i: usize) -> f64 {
    if n == 1 {
        0.5 * (r[0] + r[1])
    } else {
        r[0] + (r[1] - r[0]) * i as f64 / (n - 1) as f64
    }
}

/// `biped basin` on the compass gait: a grid over the post-impact leg rates, the legs at the
/// cycle's post-impact angles; a point converges if the stance rate before impact settles
/// within 1e-6 rad/s of the cycle's.
pub fn basin(sc: &CompassGaitScenario, a: &BasinArgs) -> Result<()> {
    let sc = &apply(sc, &a.run)?;
    if a.shard.is_some() {
        return Err(crate::bad_input(
            "--shard: the compass gait's basin is not sharded (it takes seconds)",
        ));
    }
    if a.resume {
        return Err(crate::bad_input(
            "--resume: the compass gait's basin is not checkpointed (it takes seconds)",
        ));
    }
    let (ns, nw) = parse_grid2(&a.grid)?;
    if a.max_steps == 0 || a.max_steps > 10_000 {
        return Err(crate::bad_input(format!(
            "--max-steps {}: must be in [1, 10000]",
            a.max_steps
        )));
    }
    let p = prepared(sc)?;
    let robot = p.model.clone();
    let (_, rec) = walk(&p, 60);
    let cycle = cycle_of(&robot, &rec.steps).ok_or_else(|| {
        anyhow::anyhow!("the scenario's walk does not settle on a period-one cycle")
    })?;
    let conf = [cycle.post_impact_state[2], cycle.post_impact_state[3]];
    let around = |c: f64, w: f64| [c - w, c + w];
    let stance_rates = around(cycle.post_impact_state[0], STANCE_HALF_WIDTH);
    let swing_rates = around(cycle.post_impact_state[1], SWING_HALF_WIDTH);
    let tol = 1e-6;
    let start = |i: usize| {
        let x = CompassState::new(
            axis(ns, stance_rates, i / nw),
            axis(nw, swing_rates, i % nw),
            conf[0],
            conf[1],
        );
        (x, x)
    };
    let make = || p.closed_loop();
    // Each point starts in the swing phase, just after an impact.
    let walked = walk_points(
        &make,
        StartAt::Swing,
        start,
        0..ns * nw,
        a.max_steps,
        &|| {},
    );
    let rows: Vec<BasinRow> = walked
        .iter()
        .enumerate()
        .map(|(i, (o, rates))| {
            let since = settled_since(rates, cycle.cycle.thetadot1_minus, tol);
            let converged = *o == Outcome::Walking && since.is_some();
            let (x, _) = start(i);
            BasinRow {
                index: i,
                thetadot_stance: x[0],
                thetadot_swing: x[1],
                converged,
                steps: since.filter(|_| converged),
                outcome: o.name(),
            }
        })
        .collect();
    let converged = rows.iter().filter(|r| r.converged).count();
    let prov = provenance(
        "basin",
        &serde_json::json!({"grid": [ns, nw], "max_steps": a.max_steps}),
        sc,
    )?;
    let s = CompassBasin {
        scenario: sc.name.clone(),
        robot: "compass-gait",
        feedback: FEEDBACK,
        grid: [ns, nw],
        thetadot_stance: stance_rates,
        thetadot_swing: swing_rates,
        configuration: conf,
        max_steps: a.max_steps,
        tolerance: tol,
        cycle_thetadot_stance_minus: cycle.cycle.thetadot1_minus,
        points: rows.len(),
        converged,
        share: converged as f64 / rows.len() as f64,
        fingerprint: prov.fingerprint,
        run: prov.run,
    };
    if let Some(dir) = &a.out {
        let mut csv = String::from(
            "index,thetadot_stance_rad_per_s,thetadot_swing_rad_per_s,converged,steps,outcome\n",
        );
        for r in &rows {
            csv.push_str(&format!(
                "{},{},{},{},{},{}\n",
                r.index,
                fmt_num(r.thetadot_stance),
                fmt_num(r.thetadot_swing),
                r.converged as u8,
                r.steps.map(|v| v.to_string()).unwrap_or_default(),
                r.outcome
            ));
        }
        write_atomic(&dir.join("basin.csv"), csv.as_bytes())?;
        write_json(&dir.join("basin.json"), &s)?;
    }
    if a.json {
        crate::outln!("{}", serde_json::to_string(&s)?)?;
    } else {
        crate::outln!(
            "basin of {} (compass gait; feedback: {FEEDBACK}): {} of {} points reach the cycle (share {:.3}); axes: post-impact thetadot_stance in {:?}, thetadot_swing in {:?} rad/s at the cycle's post-impact angles {:?} rad",
            s.scenario,
            s.converged,
            s.points,
            s.share,
            stance_rates,
            swing_rates,
            conf
        )?;
    }
    Ok(())
}
