//! The paper's figures, one registered function each, sharing [`style`].
//!
//! Each function reads the [`Computed`] results and writes into an output directory
//! `figNN.svg`, `figNN.png` and the data behind the figure as `figNN.csv` (some write a second
//! CSV). [`FIGURES`] is the registry the reproduce command draws and hands to the report.

mod benchmark;
mod observability;
mod phase;
pub mod rabbit;
mod robot;
mod sampling;
mod stability;
pub mod style;
mod time_series;

pub use robot::{animation, frame_strip};

use crate::computed::Computed;
use crate::paper::FigureDoc;
use anyhow::Result;
use std::path::Path;

/// One registered figure: how the report presents it, and the function that draws it.
#[derive(Debug)]
pub struct Figure {
    /// Its label, caption and reading.
    pub doc: FigureDoc,
    /// Writes the figure and its CSV into the directory.
    pub render: fn(&Computed, &Path) -> Result<()>,
}

/// Every figure, in the paper's order.
pub const FIGURES: [Figure; 19] = [
    Figure {
        doc: FigureDoc {
            id: "fig01",
            label: "Fig. 1",
            caption: Some(
                "Three-link biped's diagram: generalized coordinates, torques, forces applied to the leg tips.",
            ),
            reading: "Drawn from the model's kinematics at the paper's initial estimate (IV.2.1), the symmetric pre-impact posture; angles as in docs/conventions.md.",
            extra_csv: &[],
        },
        render: robot::fig01,
    },
    Figure {
        doc: FigureDoc {
            id: "fig02",
            label: "Fig. 2",
            caption: Some("det(dΦ(x)/dx) versus time (sec.) along one step."),
            reading: "Observer 1's map Φ (indices {2,2,1,1}) along the nominal step: the true-state loop settled on its cycle.",
            extra_csv: &[],
        },
        render: observability::fig02,
    },
    Figure {
        doc: FigureDoc {
            id: "fig03",
            label: "Fig. 3",
            caption: Some(
                "Absolute orientation ψ (rad) (top) and estimation error ψ − ψ̂ (rad) (bottom) versus time (sec.).",
            ),
            reading: "Scenario paper-smo (IV.2.1), observer 1, sampled every 1 ms.",
            extra_csv: &[],
        },
        render: time_series::fig03,
    },
    Figure {
        doc: FigureDoc {
            id: "fig04",
            label: "Fig. 4",
            caption: Some(
                "Absolute velocity ψ̇ (rad/s) (top) and estimation error ψ̇ − ψ̇ (rad/s) (bottom) versus time (sec.).",
            ),
            reading: "The caption's error reads ψ̇ − ψ̇ in the paper's text; it is ψ̇ − ψ̂̇. Scenario paper-smo, observer 1.",
            extra_csv: &[],
        },
        render: time_series::fig04,
    },
    Figure {
        doc: FigureDoc {
            id: "fig05",
            label: "Fig. 5",
            caption: Some("Plot of walking as a sequence of stick figure."),
            reading: "Observer 1's walk (paper-smo), one figure every 50 ms; each step is shifted by the measured step lengths. Legs coloured by physical leg (they swap roles at each impact).",
            extra_csv: &[],
        },
        render: robot::fig05,
    },
    Figure {
        doc: FigureDoc {
            id: "fig06",
            label: "Fig. 6",
            caption: Some(
                "Scheme defining the observer convergence time T_O^i, the controller convergence time T_C^i, the impact time T_I^i and the behavior of the observer (through the estimation error) and the controller (through the output h(x) and its time derivative), over several steps.",
            ),
            reading: "The paper's Fig. 6 is a scheme; here it is measured on observer 1's walk: estimation errors and |v| on log scales with T_O, T_C, T_I of each step (T_O: |ψ − ψ̂| < 1e-3 rad and |ψ̇ − ψ̂̇| < 1e-2 rad/s until the impact; T_C: |v1|, |v2| < 1e-3 rad). fig06_steps.csv lists the times.",
            extra_csv: &["fig06_steps"],
        },
        render: time_series::fig06,
    },
    Figure {
        doc: FigureDoc {
            id: "fig07",
            label: "Fig. 7",
            caption: Some(
                "Function λ (dotted line) and identity function (bold line) versus θ̂⁻(T_I⁰). This graph describes the existence of an asymptotically stable walking motion.",
            ),
            reading: "λ(θ̂̇1(T_I¹)) = θ̂̇1(T_I²) sampled on θ̂̇1(T_I⁰) ∈ [−3, −0.5] rad/s and plotted against its argument θ̂̇1(T_I¹), as the text (IV.2.2) describes; with no initial error on ψ, ψ̇ and with the scenario's initial errors.",
            extra_csv: &[],
        },
        render: stability::fig07,
    },
    Figure {
        doc: FigureDoc {
            id: "fig08",
            label: "Fig. 8",
            caption: Some(
                "θ̂1⁻(T_I¹) in terms of e_ψ(T_I⁰) and e_ψ(T_I⁰). Each point of this 3D-area allows a convergence to the stable limit walking cycle. The star-point corresponds to the conditions for which the biped evolves on the stable limit cycle.",
            ),
            reading: "The caption's second e_ψ is e_ψ̇. The grid is the text's: ψ ∈ [0.8, 1.2] ψ_d, ψ̇ ∈ [−0.1, 0.1] rad/s, θ̂̇1(T_I⁰) ∈ [−3, −0.5] rad/s (we plot the grid value θ̂̇1(T_I⁰), not θ̂̇1(T_I¹)); a point converges when θ̇1⁻ stays within the grid tolerance of the cycle.",
            extra_csv: &[],
        },
        render: stability::fig08,
    },
    Figure {
        doc: FigureDoc {
            id: "fig09",
            label: "Fig. 9",
            caption: Some(
                "Det[dΦ33(x)/dx] (Bold line) and Det[dΦ42(x)/dx] (Dotted line) versus time (s.) over one step.",
            ),
            reading: "Along the nominal step (true state). Φ33 holds the same functions as observer 1's Φ (δ1, δ2 and their first two derivatives) in another order, so its determinant equals Fig. 2's.",
            extra_csv: &[],
        },
        render: observability::fig09,
    },
    Figure {
        doc: FigureDoc {
            id: "fig10",
            label: "Fig. 10",
            caption: Some(
                "Det[dΦ33(x̂)/dx̂] (Bold line) and Det[dΦ42(x̂)/dx̂] (Dotted line) versus time (s.) over one step.",
            ),
            reading: "Along the estimate of the first step of observer 2's walk (paper-step-by-step), with the switching threshold D_SW and the measured switching time T_SW.",
            extra_csv: &[],
        },
        render: observability::fig10,
    },
    Figure {
        doc: FigureDoc {
            id: "fig11",
            label: "Fig. 11",
            caption: Some(
                "Absolute orientation ψ (rad) (top), estimation error ψ − ψ̂ (rad) (bottom) versus time (sec.).",
            ),
            reading: "Scenario paper-step-by-step (IV.3.2), observer 2 (joint angles only).",
            extra_csv: &[],
        },
        render: time_series::fig11,
    },
    Figure {
        doc: FigureDoc {
            id: "fig12",
            label: "Fig. 12",
            caption: Some(
                "Absolute velocity ψ̇ (rad/s) (top), estimation error ψ̇ − ψ̇ (rad/s) (bottom) versus time (sec.).",
            ),
            reading: "The caption's error is ψ̇ − ψ̂̇. Scenario paper-step-by-step, observer 2.",
            extra_csv: &[],
        },
        render: time_series::fig12,
    },
    Figure {
        doc: FigureDoc {
            id: "fig13",
            label: "Fig. 13",
            caption: Some("Plot of walking as a sequence of stick figure."),
            reading: "Observer 2's walk (paper-step-by-step), one figure every 50 ms.",
            extra_csv: &[],
        },
        render: robot::fig13,
    },
    Figure {
        doc: FigureDoc {
            id: "fig14",
            label: "Fig. 14",
            caption: Some("Phase plan (δ̇1, δ1), (δ̇2, δ2) and (ψ̇, ψ)."),
            reading: "Observer 2's walk, true state; each step is one curve (the legs are relabelled at each impact, so δ1 and δ2 jump between curves). The first step, while the observer converges, is drawn apart.",
            extra_csv: &[],
        },
        render: phase::fig14,
    },
    Figure {
        doc: FigureDoc {
            id: "fig15",
            label: "Fig. 15",
            caption: Some(
                "Phase plan (δ̇1, δ1), (δ̇2, δ2) and (ψ̇, ψ), effect of a Coulomb friction.",
            ),
            reading: "As Fig. 14 with Γ_rot = 2 N·m of Coulomb friction in both hips of the plant (eq. 47); neither the observer nor the controller models it.",
            extra_csv: &[],
        },
        render: phase::fig15,
    },
    Figure {
        doc: FigureDoc {
            id: "fig16",
            label: "Extension: sample rate",
            caption: None,
            reading: "Residual estimation error max |ψ − ψ̂| and max |ψ̇ − ψ̂̇| over the samples of steps 3 to 5 against the observer/controller sample rate, for the explicit (the paper's) and implicit discretizations of the sign terms, both observers. A run that falls or leaves the domain is marked with a cross.",
            extra_csv: &[],
        },
        render: sampling::fig16,
    },
    Figure {
        doc: FigureDoc {
            id: "fig17",
            label: "Extension: return map",
            caption: None,
            reading: "Eigenvalues of the Jacobian of the full return map on the impact surface at its fixed point (central differences), with true-state feedback (5 section coordinates) and with observer 1 (plus the 6 estimation-error coordinates), against the unit circle.",
            extra_csv: &[],
        },
        render: stability::fig17,
    },
    Figure {
        doc: FigureDoc {
            id: "fig18",
            label: "Extension: sensor benchmark",
            caption: None,
            reading: "Walk rates of every registered estimator on every sensor grade of the benchmark matrix (ideal: exact angles and tachometers; encN: motor encoders of N counts per revolution behind the gears, velocities differentiated), one panel per plant (unmodelled hip friction, model error), under the contact guard, from the paper's IV.2.1 initial state and estimate: runs that walked every step / runs on the true-state cycle of the same plant, of the seeds run; green is every seed on the cycle, red none walking. The full matrix (and --quick's reduced one) is in docs/results.md and fig18.csv.",
            extra_csv: &[],
        },
        render: benchmark::fig18,
    },
    Figure {
        doc: FigureDoc {
            id: "fig19",
            label: "Extension: error against encoder resolution",
            caption: None,
            reading: "Median RMS orientation error over the statistics steps of each estimator against the joint resolution of its encoders (no added noise, nominal plant, no friction, contact guard); an estimator whose runs all fell before the statistics steps has no point.",
            extra_csv: &[],
        },
        render: benchmark::fig19,
    },
];

#[cfg(test)]
mod tests {
    use super::FIGURES;
    use crate::paper::{HIP_FRICTION, LAMBDA_ARGUMENT, typeset};

    fn reading(id: &str) -> &'static str {
        FIGURES
            .iter()
            .find(|f| f.doc.id == id)
            .map(|f| f.doc.reading)
            .unwrap_or_default()
    }

    /// The readings are prose, so they spell the paper's numbers out: they must be the ones the
    /// figures are computed with.
    #[test]
    fn readings_quote_the_papers_numbers() {
        let range = format!(
            "[{}, {}] rad/s",
            typeset(LAMBDA_ARGUMENT[0]),
            typeset(LAMBDA_ARGUMENT[1])
        );
        assert!(reading("fig07").contains(&range));
        assert!(reading("fig08").contains(&range));
        let friction = format!("Γ_rot = {} N·m", typeset(HIP_FRICTION));
        assert!(reading("fig15").contains(&friction));
    }
}
