//! The report's RABBIT section (issue 16, item 5): the paper's stated future work, a five-link
//! biped, with its numbers computed in the run and its figures.

use super::{base64, figure_html, figure_md, markdown, read};
use crate::computed::rabbit::RabbitComputed;
use crate::paper::FigureDoc;
use anyhow::Result;
use std::path::Path;

/// The section's heading.
const TITLE: &str = "RABBIT: the paper's future work, a five-link biped";

/// The section's text before its figures (Markdown), every number from the run.
fn intro(r: &RabbitComputed) -> String {
    let o = &r.orbit;
    let w = &r.walk;
    let last = w.steps.last();
    let mut m = String::new();
    m.push_str(
        "The paper ends: \"The future objectives consist to extend these results to a five link biped prototype.\" \
         This section runs that robot, RABBIT (Chevallereau et al., IEEE Control Systems Magazine 23(5), 2003), \
         with the parameters of FROST's `five_link_walker.urdf` (`docs/decisions.md` §23): a torso, two thighs, two shins, \
         four actuated joints and one unactuated degree of freedom. Its gait holds four virtual constraints, Bézier polynomials \
         of the virtual stance leg's angle, found by optimisation (`biped gait --scenario rabbit --speed 0.7`, §24-§25), \
         and the paper's finite-time feedback (eqs. 9-10) drives the four outputs (§27).\n\n",
    );
    m.push_str(&format!(
        "| quantity | hybrid zero dynamics | closed loop (10 kHz, true state) |\n|---|---|---|\n\
         | step period (s) | {:.6} | {} |\n| step length (m) | {:.6} | {} |\n| speed (m/s) | {:.6} | {} |\n\
         | λ's fixed point θ̇⁻* (rad/s) | {:.7} | {} |\n| λ's slope | δ² = {:.5} | {} |\n\
         | return map (9 coordinates): spectral radius | | {:.5} ({}) |\n\n",
        o.period,
        last.map(|s| format!("{:.6} (step {})", s.duration, s.index))
            .unwrap_or_else(|| "-".into()),
        o.step_length,
        last.map(|s| format!("{:.6}", s.step_length))
            .unwrap_or_else(|| "-".into()),
        o.speed,
        last.map(|s| format!("{:.6}", s.step_length / s.duration))
            .unwrap_or_else(|| "-".into()),
        o.thetadot_minus,
        r.lambda
            .fixed_point
            .map(|x| format!("{x:.7}"))
            .unwrap_or_else(|| "not bracketed".into()),
        o.slope,
        r.lambda
            .slope
            .map(|s| format!("{s:.5}"))
            .unwrap_or_else(|| "-".into()),
        r.return_map.spectral_radius,
        if r.return_map.converged {
            "Newton converged"
        } else {
            "no fixed point found"
        },
    ));
    m.push_str(&format!(
        "The true-state loop from the built-in push ({} of {} steps walked, {}) converges to the gait; \
         the two fixed points differ by the zero-order hold's error. The finite-time feedback zeroes the outputs within a step, \
         so the return map's spectrum is the zero dynamics' δ² and values at rounding level (`biped return-map --scenario rabbit`).\n\n",
        w.steps.len(),
        w.requested,
        w.outcome
    ));
    m
}

/// The section in `report.html`.
pub fn html(dir: &Path, r: &RabbitComputed, figures: &[&FigureDoc]) -> Result<String> {
    let mut h = format!("<h2 id=\"rabbit\">{TITLE}</h2>\n");
    h.push_str(&markdown::to_html(&intro(r), 2));
    for f in figures {
        h.push_str(&figure_html(dir, f)?);
    }
    let anim = read(dir, "rabbit_animation.svg")?;
    h.push_str(&format!(
        "<h3>Animation: RABBIT's first three steps</h3>\n<p>Files: <a href=\"rabbit_animation.svg\">rabbit_animation.svg</a> (SMIL, plays in a browser), data of the stick figures in <a href=\"rabbit01.csv\">rabbit01.csv</a>.</p>\n<p><img alt=\"RABBIT animation\" src=\"data:image/svg+xml;base64,{}\"></p>\n",
        base64(&anim)
    ));
    Ok(h)
}

/// The section in `REPORT.md`.
pub fn md(r: &RabbitComputed, figures: &[&FigureDoc]) -> String {
    let mut m = format!("## {TITLE}\n\n");
    m.push_str(&intro(r));
    for f in figures {
        m.push_str(&figure_md(f));
    }
    m.push_str("### Animation: RABBIT's first three steps\n\n[rabbit_animation.svg](rabbit_animation.svg) (animated SVG; open it in a browser).\n\n");
    m
}
