//! Prints the estimation errors along the first steps (every 5 ms).
use biped_core::observer::Discretization;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::Recorder;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mut sc =
        Scenario::builtin(a.get(1).map(|s| s.as_str()).unwrap_or("paper-step-by-step")).unwrap();
    let kind = match a.get(2).map(|s| s.as_str()) {
        Some("smo") => FeedbackKind::SMO,
        _ => FeedbackKind::STEP_BY_STEP,
    };
    let steps: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(2);
    if a.get(4).map(|s| s.as_str()) == Some("explicit") {
        sc.observer.step_by_step.discretization = Discretization::Explicit;
        sc.observer.smo.discretization = Discretization::Explicit;
    }
    let mut lp = sc.closed_loop(kind).unwrap();
    let mut rec = Recorder::new(50);
    lp.run(&sc.initial_true().to_vector(), steps, &mut rec);
    for s in &rec.samples {
        println!(
            "{:.4} st{} e=[{:+.2e} {:+.2e} {:+.2e} | {:+.2e} {:+.2e} {:+.2e}] det={:+.3e}",
            s.t,
            s.step,
            s.x[0] - s.x_hat[0],
            s.x[1] - s.x_hat[1],
            s.x[2] - s.x_hat[2],
            s.x[3] - s.x_hat[3],
            s.x[4] - s.x_hat[4],
            s.x[5] - s.x_hat[5],
            s.diagnostics.det_or_zero()
        );
    }
}
