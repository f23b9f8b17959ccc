//! `biped inspect`: the model at one state.

use crate::cli::InspectArgs;
use crate::config;
use crate::robots::{CliRobot, Visitor};
use anyhow::Result;
use biped_core::json::{f64_or_text, rows_or_text, slice_or_text};
use biped_core::robots::three_link::BipedParams;
use biped_core::robots::{OdeState, Robot, SwingDynamics};
use biped_core::scenario::Scenario;
use nalgebra::SVector;
use serde::Serialize;

/// `N` comma-separated numbers given to `--name` (`what` names them in the message).
pub fn parse_n<const N: usize>(name: &str, s: &str, what: &str) -> Result<[f64; N]> {
    let parts: Vec<&str> = s.split(',').map(|p| p.trim()).collect();
    if parts.len() != N {
        return Err(crate::bad_input(format!(
            "--{name} `{s}`: expected {N} comma-separated numbers ({what})"
        )));
    }
    let mut out = [0.0; N];
    for (i, p) in parts.iter().enumerate() {
        out[i] = p
            .parse()
            .map_err(|_| crate::bad_input(format!("--{name} `{s}`: `{p}` is not a number")))?;
    }
    Ok(out)
}

/// The impact map at the inspected state.
#[derive(Debug, Serialize)]
pub struct ImpactReport {
    /// Post-impact state, relabelled.
    #[serde(serialize_with = "slice_or_text")]
    pub x_plus: Vec<f64>,
    /// Impulse on the new stance foot `[tangential, normal]` (N·s).
    #[serde(serialize_with = "slice_or_text")]
    pub impulse: [f64; 2],
    /// `|F_t| / F_n`.
    #[serde(serialize_with = "f64_or_text")]
    pub friction_ratio: f64,
    /// Positive normal impulse and lift-off.
    pub feasible: bool,
    /// Velocity of the old stance foot after the impact (m/s).
    #[serde(serialize_with = "slice_or_text")]
    pub liftoff_velocity: [f64; 2],
}

/// Prints the impact line of `inspect`.
pub fn print_impact(i: Option<&ImpactReport>) -> Result<()> {
    match i {
        Some(i) => crate::outln!(
            "impact: x+ = {:?}, impulse [t, n] = {:?} N.s, |Ft/Fn| = {:.3}, feasible = {}",
            i.x_plus,
            i.impulse,
            i.friction_ratio,
            i.feasible
        )?,
        None => crate::outln!("impact: singular")?,
    }
    Ok(())
}

/// `inspect`'s report, the same keys for every robot. A number that overflows (velocities so
/// large the energy is infinite) is written as the text `"inf"`, never as `null`.
#[derive(Debug, Serialize)]
pub struct InspectReport {
    #[serde(serialize_with = "slice_or_text")]
    q: Vec<f64>,
    #[serde(serialize_with = "slice_or_text")]
    qdot: Vec<f64>,
    #[serde(rename = "D")]
    #[serde(serialize_with = "rows_or_text")]
    d: Vec<Vec<f64>>,
    #[serde(rename = "C")]
    #[serde(serialize_with = "rows_or_text")]
    c: Vec<Vec<f64>>,
    #[serde(rename = "G")]
    #[serde(serialize_with = "slice_or_text")]
    g: Vec<f64>,
    #[serde(rename = "B")]
    #[serde(serialize_with = "rows_or_text")]
    b: Vec<Vec<f64>>,
    #[serde(serialize_with = "slice_or_text")]
    swing_foot: [f64; 2],
    #[serde(serialize_with = "slice_or_text")]
    hip: [f64; 2],
    /// Above the ground (for the compass gait, the slope).
    #[serde(serialize_with = "f64_or_text")]
    swing_foot_height: f64,
    #[serde(serialize_with = "f64_or_text")]
    energy: f64,
    #[serde(serialize_with = "f64_or_text")]
    kinetic_energy: f64,
    #[serde(serialize_with = "f64_or_text")]
    potential_energy: f64,
    impact: Option<ImpactReport>,
}

/// The rows of a matrix.
fn rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R)
        .map(|r| (0..C).map(|c| m[(r, c)]).collect())
        .collect()
}

/// The model of any robot at `(q, q̇)`: D, C, G, B, kinematics, energies, the impact map.
pub fn report<R, const N: usize, const U: usize>(
    robot: &R,
    q: &[f64; N],
    qd: &[f64; N],
) -> Result<InspectReport>
where
    R: Robot + SwingDynamics<N, U>,
{
    let mut xs = qd.to_vec();
    xs.extend_from_slice(q);
    let x = R::State::from_slice(&xs)
        .ok_or_else(|| anyhow::anyhow!("the robot's state has {} components", xs.len()))?;
    robot
        .validate_state(&x, "inspected")
        .map_err(|e| crate::bad_input(e.to_string()))?;
    let (qv, qdv) = (SVector::<f64, N>::from(*q), SVector::<f64, N>::from(*qd));
    let l = robot.landmarks(&qv);
    let pose = robot.pose(&x, &mut R::Cache::default());
    let (kinetic, potential) = (robot.kinetic_energy(&qv, &qdv), robot.potential_energy(&qv));
    Ok(InspectReport {
        q: q.to_vec(),
        qdot: qd.to_vec(),
        d: rows(&robot.mass_matrix(&qv)),
        c: rows(&robot.coriolis_matrix(&qv, &qdv)),
        g: robot.gravity(&qv).as_slice().to_vec(),
        b: rows(&robot.input_matrix()),
        swing_foot: [l.swing_foot[0], l.swing_foot[1]],
        hip: [l.hip[0], l.hip[1]],
        swing_foot_height: pose.swing_foot_height,
        energy: kinetic + potential,
        kinetic_energy: kinetic,
        potential_energy: potential,
        impact: robot.impact(&x).map(|r| ImpactReport {
            x_plus: r.x_plus.as_slice().to_vec(),
            impulse: r.impulse,
            friction_ratio: r.friction_ratio(),
            feasible: r.is_feasible(),
            liftoff_velocity: r.liftoff_velocity,
        }),
    })
}

/// Prints a report, as JSON or as text headed by `title`.
pub fn print(rep: &InspectReport, json: bool, title: &str) -> Result<()> {
    if json {
        crate::outln!("{}", serde_json::to_string_pretty(rep)?)?;
        return Ok(());
    }
    crate::outln!("{title} at q = {:?}, qdot = {:?}", rep.q, rep.qdot)?;
    crate::outln!("D = {:?}", rep.d)?;
    crate::outln!("C = {:?}", rep.c)?;
    crate::outln!("G = {:?}", rep.g)?;
    crate::outln!("B = {:?}", rep.b)?;
    crate::outln!(
        "swing foot = {:?} m ({:.6} m above the ground), hip = {:?} m",
        rep.swing_foot,
        rep.swing_foot_height,
        rep.hip
    )?;
    crate::outln!(
        "energy = {} J (kinetic {} J, potential {} J)",
        rep.energy,
        rep.kinetic_energy,
        rep.potential_energy
    )?;
    print_impact(rep.impact.as_ref())
}

/// `biped inspect`: the model of any robot at one state ([`crate::robots::CliRobot::inspect`]);
/// without a scenario, the paper's three-link biped with the default parameters.
pub fn run(a: &InspectArgs) -> Result<()> {
    let sc = match (&a.scenario, &a.config, &a.value) {
        (None, None, None) => config::AnyScenario::ThreeLink(Box::new(Scenario {
            model: BipedParams::default(),
            ..Scenario::paper_smo()
        })),
        _ => config::load_any(&crate::cli::ScenarioArgs {
            scenario: a.scenario.clone(),
            config: a.config.clone(),
            value: a.value.clone(),
        })?,
    };
    crate::robots::visit(sc, Inspect(a))
}

struct Inspect<'a>(&'a InspectArgs);

impl Visitor for Inspect<'_> {
    type Output = Result<()>;
    fn visit<S: CliRobot>(self, sc: S) -> Result<()> {
        let (rep, title) = sc.inspect(&self.0.q, &self.0.qdot)?;
        print(&rep, self.0.json, title)
    }
}
