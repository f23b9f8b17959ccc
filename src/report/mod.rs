//! The report of `biped reproduce`: `summary.json` (key numbers), `claims.json`, a
//! self-contained `report.html` (PNG figures embedded as data URIs, the animation as an SVG
//! data URI) and `REPORT.md` (links to the PNGs), each figure beside the paper's caption.

pub mod claims;
mod markdown;
mod rabbit;

use crate::computed::{Computed, Run};
use crate::output::write_atomic;
use crate::paper::{CITATION, FigureDoc};
use anyhow::{Context, Result};
use biped_core::scenario::FeedbackKind;
use biped_core::simulate::LimitCycle;
use claims::Claim;
use serde::Serialize;
use std::path::Path;

/// The paper's errata, compiled in.
pub const ERRATA: &str = include_str!("../../docs/paper-errata.md");

/// Key numbers of a walk.
#[derive(Debug, Serialize)]
pub struct WalkSummary {
    /// Scenario.
    pub scenario: String,
    /// Feedback path.
    pub feedback: String,
    /// Coulomb friction (N·m).
    pub friction: f64,
    /// Outcome name.
    pub outcome: &'static str,
    /// Steps completed.
    pub steps_completed: usize,
    /// First step: `[T_O, T_C, T_I]` (s after the step's start; `null` if never).
    pub first_step_times: Option<[Option<f64>; 3]>,
    /// First impact: `[e_ψ, e_ψ̇]`.
    pub first_impact_errors: Option<[f64; 2]>,
    /// Last impact: `[e_ψ, e_ψ̇]`.
    pub last_impact_errors: Option<[f64; 2]>,
    /// `θ̇1⁻` of the last step (rad/s).
    pub last_thetadot1_minus: Option<f64>,
    /// The cycle, if the last two steps agree within `claims::CYCLE_TOL`.
    pub limit_cycle: Option<LimitCycle>,
}

impl WalkSummary {
    fn of(run: &Run) -> Self {
        let f = run.steps.first();
        let l = run.steps.last();
        Self {
            scenario: run.scenario.name.clone(),
            feedback: run.kind.name().to_string(),
            friction: run.scenario.simulation.friction,
            outcome: run.summary.outcome.name(),
            steps_completed: run.summary.steps_completed,
            first_step_times: f.map(|r| {
                [
                    r.observer_converged_at,
                    r.controller_converged_at,
                    Some(r.duration),
                ]
            }),
            first_impact_errors: f.and_then(|r| r.orientation_errors()).map(|(a, b)| [a, b]),
            last_impact_errors: l.and_then(|r| r.orientation_errors()).map(|(a, b)| [a, b]),
            last_thetadot1_minus: l.map(|r| r.thetadot1_minus),
            limit_cycle: LimitCycle::detect(&run.steps, claims::CYCLE_TOL),
        }
    }
}

/// `summary.json`.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// The settings (grids, steps).
    pub settings: crate::computed::Settings,
    /// The recorded walks.
    pub walks: Vec<WalkSummary>,
    /// The long walks that look for the cycle.
    pub cycles: Vec<WalkSummary>,
    /// The nominal step: duration, zero crossings and ranges of the determinants.
    pub nominal_step: NominalSummary,
    /// λ: fixed point, slope, domain, with no initial error and with the scenario's errors.
    pub lambda: [LambdaSummary; 2],
    /// Basin: points, converged, share, cycle.
    pub basin: BasinSummary,
    /// Return maps.
    pub return_map: [ReturnSummary; 2],
    /// The sample-rate study.
    pub sample_rate_study: Vec<crate::computed::RatePoint>,
    /// Claims that hold, out of all.
    pub claims_holding: [usize; 2],
    /// Fingerprint of what determined the report (`crate::fingerprint`): the settings, the two
    /// paper scenarios, the version.
    pub fingerprint: String,
}

/// Nominal step numbers.
#[derive(Debug, Serialize)]
pub struct NominalSummary {
    /// Duration (s).
    pub duration: f64,
    /// `θ̇1⁻` (rad/s).
    pub thetadot1_minus: f64,
    /// Zero crossings of det dΦ/dx, det dΦ33/dx, det dΦ42/dx (s).
    pub zero_crossings: [Vec<f64>; 3],
    /// Ranges `[min, max]` of the three determinants.
    pub ranges: [[f64; 2]; 3],
}

/// λ numbers.
#[derive(Debug, Serialize)]
pub struct LambdaSummary {
    /// `[e_ψ, e_ψ̇]` at `T_I⁰`.
    pub errors: [f64; 2],
    /// Grid points.
    pub points: usize,
    /// Points where λ is defined.
    pub defined: usize,
    /// Fixed point (rad/s).
    pub fixed_point: Option<f64>,
    /// Slope at the fixed point.
    pub slope: Option<f64>,
    /// Domain of `θ̂̇1(T_I¹)`.
    pub domain: Option<[f64; 2]>,
}

/// Basin numbers.
#[derive(Debug, Serialize)]
pub struct BasinSummary {
    /// Grid.
    pub grid: biped_core::robots::three_link::analysis::PaperGrid,
    /// `θ̇1*` (rad/s).
    pub cycle_thetadot1: f64,
    /// Points.
    pub points: usize,
    /// Converged points.
    pub converged: usize,
    /// The scenario's own point (the star of Fig. 8): `[e_ψ, e_ψ̇, θ̂̇1(T_I⁰)]`.
    pub star: [f64; 3],
}

/// Return-map numbers.
#[derive(Debug, Serialize)]
pub struct ReturnSummary {
    /// Feedback.
    pub feedback: &'static str,
    /// `"fixed-point"` or `"no-fixed-point"` (`ReturnMap::outcome`).
    pub outcome: &'static str,
    /// Spectral radius; `null` without a fixed point.
    pub spectral_radius: Option<f64>,
    /// Dimension.
    pub dimension: usize,
    /// Newton residual (`"inf"` if the search never evaluated the map).
    #[serde(serialize_with = "biped_core::json::f64_or_text")]
    pub residual: f64,
    /// Fixed point `[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]`; `null` without one.
    pub fixed_point: Option<Vec<f64>>,
}

fn minmax(v: impl Iterator<Item = f64>) -> [f64; 2] {
    v.fold([f64::INFINITY, f64::NEG_INFINITY], |[a, b], x| {
        [a.min(x), b.max(x)]
    })
}

/// Builds `summary.json`.
pub fn summary(d: &Computed, claims: &[Claim]) -> Summary {
    let n = &d.nominal;
    let t: Vec<f64> = n.dets.iter().map(|x| x.t).collect();
    let zc = |f: fn(&biped_core::analysis::Determinants) -> f64| {
        let v: Vec<f64> = n.dets.iter().map(f).collect();
        biped_core::analysis::zero_crossings(&t, &v)
    };
    let lam = |m: &biped_core::analysis::poincare::LambdaMap| LambdaSummary {
        errors: m.errors,
        points: m.points.len(),
        defined: m.points.iter().filter(|p| p.lambda.is_some()).count(),
        fixed_point: m.fixed_point,
        slope: m.slope,
        domain: m.domain,
    };
    let ret = |feedback, m: &biped_core::analysis::poincare::ReturnMap| ReturnSummary {
        feedback,
        outcome: m.outcome(),
        spectral_radius: m.converged.then_some(m.spectral_radius),
        dimension: m.dimension,
        residual: m.residual,
        fixed_point: m.converged.then(|| m.fixed_point.clone()),
    };
    Summary {
        settings: d.settings,
        walks: [
            &d.walk_smo,
            &d.walk_sbs,
            &d.walk_sbs_friction,
            &d.walk_smo_friction,
        ]
        .into_iter()
        .map(WalkSummary::of)
        .collect(),
        cycles: [
            &d.cycle_true,
            &d.cycle_smo,
            &d.cycle_sbs,
            &d.cycle_sbs_friction,
        ]
        .into_iter()
        .map(WalkSummary::of)
        .collect(),
        nominal_step: NominalSummary {
            duration: n.record.duration,
            thetadot1_minus: n.record.thetadot1_minus,
            zero_crossings: [zc(|x| x.phi), zc(|x| x.phi33), zc(|x| x.phi42)],
            ranges: [
                minmax(n.dets.iter().map(|x| x.phi)),
                minmax(n.dets.iter().map(|x| x.phi33)),
                minmax(n.dets.iter().map(|x| x.phi42)),
            ],
        },
        lambda: [lam(&d.lambda), lam(&d.lambda_errors)],
        basin: BasinSummary {
            grid: d.basin.grid,
            cycle_thetadot1: d.basin.cycle,
            points: d.basin.points.len(),
            converged: d.basin.points.iter().filter(|p| p.converged).count(),
            star: [d.basin.star.0, d.basin.star.1, d.basin.star.2],
        },
        return_map: [
            ret(FeedbackKind::TrueState.name(), &d.return_true),
            ret(d.smo.feedback.name(), &d.return_smo),
        ],
        sample_rate_study: d.rates.clone(),
        claims_holding: [claims.iter().filter(|c| c.holds).count(), claims.len()],
        // Serialising plain values cannot fail; if it ever did, the field says so.
        fingerprint: crate::fingerprint::RunRecord::new(
            "reproduce",
            "every feedback path",
            &d.settings,
            &[&d.smo, &d.sbs],
        )
        .map(|r| r.fingerprint())
        .unwrap_or_else(|e| format!("unavailable: {e}")),
    }
}

fn esc(s: &str) -> String {
    markdown::escape(s)
}

fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (c.get(1).copied().unwrap_or(0) as u32) << 8
            | c.get(2).copied().unwrap_or(0) as u32;
        out.push(A[(n >> 18) as usize & 63] as char);
        out.push(A[(n >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 {
            A[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if c.len() > 2 {
            A[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

fn read(dir: &Path, name: &str) -> Result<Vec<u8>> {
    std::fs::read(dir.join(name)).with_context(|| format!("cannot read {name}"))
}

const CSS: &str = "body{font-family:sans-serif;max-width:1500px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{font-size:1.7em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}\
table{border-collapse:collapse;margin:1em 0;font-size:.9em}td,th{border:1px solid #bbb;padding:.3em .5em;vertical-align:top;text-align:left}\
th{background:#f0f0f0}.yes{background:#e6f4e6}.no{background:#fbe3e3}\
.fig{display:flex;gap:1.5em;align-items:flex-start;margin:1.5em 0;border-top:1px solid #eee;padding-top:1em}\
.fig img{max-width:960px;width:62%;height:auto;border:1px solid #ddd}.fig .text{flex:1}\
blockquote{margin:.5em 0;padding:.3em .8em;border-left:4px solid #999;background:#f7f7f7}\
pre{background:#f5f5f5;padding:.6em;overflow-x:auto}code{background:#f3f3f3;padding:0 .2em}\
.wide img{width:100%;max-width:none}";

/// Writes `report.html` and `REPORT.md` into `dir`: the claims, then each of `figures` (whose
/// files must be there already) beside its caption, then the animation.
pub fn write(
    d: &Computed,
    dir: &Path,
    claims: &[Claim],
    figures: &[&FigureDoc],
    rabbit: (&crate::computed::rabbit::RabbitComputed, &[&FigureDoc]),
) -> Result<()> {
    let held = claims.iter().filter(|c| c.holds).count();
    let mode = if d.settings.quick {
        "with --quick: coarse grids for λ and the basin"
    } else {
        "full settings"
    };
    let intro = format!(
        "Regenerated by `biped reproduce` ({mode}) from the built-in scenarios {} (IV.2.1) and {} (IV.3.2). Every number below is computed in the run; the data behind each figure is the CSV beside it. {held} of {} claims hold.",
        d.smo.name,
        d.sbs.name,
        claims.len()
    );

    // HTML.
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>biped-observer: reproduction report</title>\n<style>");
    h.push_str(CSS);
    h.push_str("</style>\n</head>\n<body>\n");
    h.push_str(&format!(
        "<h1>Reproduction of Lebastard, Aoustin &amp; Plestan (2006)</h1>\n<p><i>{}</i></p>\n<p>{}</p>\n",
        esc(CITATION),
        markdown::inline(&intro)
    ));
    h.push_str("<ul><li><a href=\"#claims\">Claims</a></li><li><a href=\"#figures\">Figures</a></li><li><a href=\"#animation\">Animation</a></li><li><a href=\"#rabbit\">RABBIT</a></li><li><a href=\"#errata\">Paper errata</a></li></ul>\n");
    h.push_str("<h2 id=\"claims\">Claims</h2>\n<table>\n<tr><th>claim</th><th>paper</th><th>ours (this run)</th><th>holds</th><th>criterion</th><th>explanation</th></tr>\n");
    for c in claims {
        h.push_str(&format!(
            "<tr class=\"{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            if c.holds { "yes" } else { "no" },
            esc(&c.claim),
            esc(&c.paper),
            esc(&c.ours),
            if c.holds { "yes" } else { "<b>no</b>" },
            esc(&c.criterion),
            esc(&c.explanation)
        ));
    }
    h.push_str("</table>\n<h2 id=\"figures\">Figures</h2>\n");
    for f in figures {
        h.push_str(&figure_html(dir, f)?);
    }
    let anim = read(dir, "walk_animation.svg")?;
    let strip = read(dir, "walk_frames.png")?;
    h.push_str(&format!(
        "<h2 id=\"animation\">Animation: {}'s first three steps</h2>\n<p>True robot solid, estimated robot (drawn from x̂) dashed orange: the estimate joins the robot during the first step. Files: <a href=\"walk_animation.svg\">walk_animation.svg</a> (SMIL, plays in a browser), <a href=\"walk_animation.csv\">walk_animation.csv</a>, <a href=\"walk_frames.svg\">walk_frames.svg</a>, <a href=\"walk_frames.csv\">walk_frames.csv</a>.</p>\n<p><img alt=\"walk animation\" src=\"data:image/svg+xml;base64,{}\"></p>\n<div class=\"wide\"><img alt=\"frame strip\" src=\"data:image/png;base64,{}\"></div>\n",
        d.walk_sbs.label(),
        base64(&anim),
        base64(&strip)
    ));
    h.push_str(&rabbit::html(dir, rabbit.0, rabbit.1)?);
    h.push_str("<h2 id=\"errata\">Paper errata</h2>\n<p>From <code>docs/paper-errata.md</code> (compiled into the binary).</p>\n");
    h.push_str(&markdown::to_html(ERRATA, 2));
    h.push_str("</body>\n</html>\n");
    write_atomic(&dir.join("report.html"), h.as_bytes())?;

    // Markdown.
    let mut m = String::new();
    m.push_str("# Reproduction of Lebastard, Aoustin & Plestan (2006)\n\n");
    m.push_str(&format!("*{CITATION}*\n\n{intro}\n\nSelf-contained version with the same content: [report.html](report.html).\n\n"));
    m.push_str("## Claims\n\n| claim | paper | ours (this run) | holds | criterion | explanation |\n|---|---|---|---|---|---|\n");
    for c in claims {
        m.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            cell(&c.claim),
            cell(&c.paper),
            cell(&c.ours),
            if c.holds { "yes" } else { "**no**" },
            cell(&c.criterion),
            cell(&c.explanation)
        ));
    }
    m.push_str("\n## Figures\n\n");
    for f in figures {
        m.push_str(&figure_md(f));
    }
    m.push_str(&format!("## Animation: {}'s first three steps\n\nTrue robot solid, estimated robot dashed: [walk_animation.svg](walk_animation.svg) (animated SVG; open it in a browser), data in [walk_animation.csv](walk_animation.csv).\n\n![frames](walk_frames.png)\n\n", d.walk_sbs.label()));
    m.push_str(&rabbit::md(rabbit.0, rabbit.1));
    m.push_str("## Paper errata\n\nFrom `docs/paper-errata.md`:\n\n");
    m.push_str(&markdown::demote(ERRATA, 2));
    write_atomic(&dir.join("REPORT.md"), m.as_bytes())?;
    Ok(())
}

/// A figure's block in `report.html`: the PNG embedded, the paper's caption or "an extension",
/// the reading, the files.
fn figure_html(dir: &Path, f: &FigureDoc) -> Result<String> {
    let png = read(dir, &format!("{}.png", f.id))?;
    let mut h = format!(
        "<div class=\"fig\" id=\"{id}\">\n<img alt=\"{id}\" src=\"data:image/png;base64,{}\">\n<div class=\"text\">\n<h3>{} <small>({id})</small></h3>\n",
        base64(&png),
        esc(f.label),
        id = f.id
    );
    match f.caption {
        Some(c) => h.push_str(&format!(
            "<p>Paper's caption:</p><blockquote>{}. {}</blockquote>\n",
            esc(f.label),
            esc(c)
        )),
        None => h.push_str("<p><i>Not in the paper (an extension).</i></p>\n"),
    }
    h.push_str(&format!("<p>{}</p>\n", markdown::inline(f.reading)));
    h.push_str(&format!(
        "<p>Files: <a href=\"{id}.svg\">{id}.svg</a>, <a href=\"{id}.png\">{id}.png</a>, {}</p>\n</div>\n</div>\n",
        csv_links(f, true),
        id = f.id
    ));
    Ok(h)
}

/// The same block in `REPORT.md`.
fn figure_md(f: &FigureDoc) -> String {
    let mut m = format!("### {} ({})\n\n", f.label, f.id);
    match f.caption {
        Some(c) => m.push_str(&format!("Paper's caption:\n\n> {}. {}\n\n", f.label, c)),
        None => m.push_str("*Not in the paper (an extension).*\n\n"),
    }
    m.push_str(&format!("{}\n\n", f.reading));
    m.push_str(&format!(
        "![{id}]({id}.png)\n\nFiles: [{id}.svg]({id}.svg), {}\n\n",
        csv_links(f, false),
        id = f.id
    ));
    m
}

fn csv_links(f: &FigureDoc, html: bool) -> String {
    std::iter::once(f.id)
        .chain(f.extra_csv.iter().copied())
        .map(|n| {
            if html {
                format!("<a href=\"{n}.csv\">{n}.csv</a>")
            } else {
                format!("[{n}.csv]({n}.csv)")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A Markdown table cell: no line breaks, pipes escaped.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}
