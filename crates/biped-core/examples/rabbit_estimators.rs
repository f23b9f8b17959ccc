//! RABBIT's estimators on a real robot's sensors (issue 16 item 4): the full matrix of
//! [`biped_core::robots::rabbit::benchmark`] (every RABBIT estimator × 5 sensor grades ×
//! joint friction {0, 0.5 N·m} × model error {0, 5 %} × 4 seeds, 60 steps at 1 kHz under the
//! contact guard) on the built-in scenario, printed as the Markdown table of docs/results.md.
//! `biped benchmark --robot rabbit` runs the same matrix and writes it as CSV and JSON.
//!
//! `cargo run --release -p biped-core --example rabbit_estimators`

use biped_core::robots::rabbit::benchmark::{RabbitMatrix, run_matrix};
use biped_core::scenario::RabbitScenario;

fn main() {
    let m = RabbitMatrix::full();
    let cells = run_matrix(&RabbitScenario::rabbit(), &m).expect("the built-in scenario runs");
    println!(
        "| estimator | sensor | friction (N·m) | model error | walks | median steps | RMS e_ψ, steps 10-60 (rad) | max |θ̇⁻ - true-state cycle|, steps 30-60 (rad/s) | first failure |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for c in cells {
        let e = |v: Option<f64>| v.map(|v| format!("{v:.1e}")).unwrap_or_else(|| "-".into());
        println!(
            "| {} | {} | {} | {:.0} % | {}/{} | {} | {} | {} | {} |",
            c.estimator,
            c.grade,
            c.friction,
            c.model_error * 100.0,
            c.walks,
            c.seeds,
            c.median_steps,
            e(c.rms_psi_error),
            e(c.max_cycle_offset),
            c.first_failure.unwrap_or_default()
        );
    }
}
