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
         | return map: spectral radius | δ² (one coordinate, θ̇⁻) | {:.5} (9 coordinates; {}) |\n\n",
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
        "The true-state loop from the built-in push walks {} of {} steps{} and converges to the gait; \
         the two fixed points differ by the zero-order hold's error. The finite-time feedback zeroes the outputs within a step, \
         so the return map's spectrum is the zero dynamics' δ² and {} more of modulus at most {:.0e}, the finite differences' noise (`biped return-map --scenario rabbit`).\n\n",
        w.steps.len(),
        w.requested,
        if w.walked {
            String::new()
        } else {
            format!(" ({})", w.outcome)
        },
        r.return_map.eigenvalues.len().saturating_sub(1),
        second_modulus(&r.return_map),
    ));
    let e = &r.walk_estimated;
    m.push_str(&format!(
        "**Without the orientation sensor.** Fed by the {} at 1 kHz, started {:.3} rad and {:.2} rad/s off on the torso (section IV.2.1's error), the loop walks {} of {} steps{}{}. \
         The heat map below runs every RABBIT estimator (`biped simulate --scenario rabbit --observer NAME`: {}) on every sensor grade of the nominal plant; \
         in this run each walked on: {}. \
         `docs/results.md` (RABBIT's estimators) has the four-seed matrix with joint friction and model error, where no estimator removes the bias.\n\n",
        e.label,
        r.scenario.initial.estimate_error[0],
        r.scenario.initial.estimate_error[1],
        e.steps.len(),
        e.requested,
        if e.walked {
            String::new()
        } else {
            format!(" ({})", e.outcome)
        },
        e.steps
            .last()
            .map(|s| format!(", e_ψ = {:+.1e} rad at the last impact", s.orientation_errors_or_zero().0))
            .unwrap_or_default(),
        biped_core::scenario::RABBIT_OBSERVERS
            .iter()
            .map(|o| o.name)
            .collect::<Vec<_>>()
            .join(", "),
        walked_grades(r),
    ));
    m
}

/// Per estimator, the sensor grades on which the heat map's loop walked every step (from the
/// run, not typed in).
fn walked_grades(r: &RabbitComputed) -> String {
    biped_core::scenario::RABBIT_OBSERVERS
        .iter()
        .map(|o| {
            let g: Vec<&str> = r
                .matrix
                .iter()
                .filter(|c| c.estimator == o.name && c.walks as u64 == c.seeds)
                .map(|c| c.grade)
                .collect();
            let g = if g.is_empty() {
                "none".to_string()
            } else {
                g.join(", ")
            };
            format!("{} ({g})", o.name)
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The second largest eigenvalue modulus of a return map (0 for fewer than two).
fn second_modulus(m: &biped_core::analysis::poincare::ReturnMap) -> f64 {
    let mut v: Vec<f64> = m.eigenvalues.iter().map(|c| c.re.hypot(c.im)).collect();
    v.sort_by(|a, b| b.total_cmp(a));
    v.get(1).copied().unwrap_or(0.0)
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
        "<h3>Animation: RABBIT's first three steps on the EKF's estimate</h3>\n<p>True robot solid, the robot drawn from the estimate dashed orange. Files: <a href=\"rabbit_animation.svg\">rabbit_animation.svg</a> (SMIL, plays in a browser).</p>\n<p><img alt=\"RABBIT animation\" src=\"data:image/svg+xml;base64,{}\"></p>\n",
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
    m.push_str("### Animation: RABBIT's first three steps on the EKF's estimate\n\nTrue robot solid, the robot drawn from the estimate dashed: [rabbit_animation.svg](rabbit_animation.svg) (animated SVG; open it in a browser).\n\n");
    m
}
