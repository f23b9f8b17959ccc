//! Walks a paper scenario and prints one line per step.
//!
//! `cargo run --release -p biped-core --example walk -- [paper-smo|paper-step-by-step]
//!  [true-state|smo|step-by-step] [steps] [explicit|implicit] [prop2|prop3]`
use biped_core::observer::{Discretization, Singularity};
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{LimitCycle, Recorder};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mut sc =
        Scenario::builtin(a.get(1).map(|s| s.as_str()).unwrap_or("paper-smo")).expect("scenario");
    let kind = match a.get(2).map(|s| s.as_str()) {
        Some("smo") => FeedbackKind::SMO,
        Some("step-by-step") => FeedbackKind::STEP_BY_STEP,
        _ => FeedbackKind::TrueState,
    };
    let steps: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    if a.get(4).map(|s| s.as_str()) == Some("explicit") {
        sc.observer.smo.discretization = Discretization::Explicit;
        sc.observer.step_by_step.discretization = Discretization::Explicit;
    }
    if a.get(5).map(|s| s.as_str()) == Some("prop2") {
        sc.observer.smo.singularity = Singularity::Prop2 { threshold: 0.5 };
    }
    let mut lp = sc.closed_loop(kind).expect("valid scenario");
    let mut rec = Recorder::new(0);
    let t0 = std::time::Instant::now();
    let s = lp.run(&sc.initial_true().to_vector(), steps, &mut rec);
    let el = t0.elapsed();
    for r in &rec.steps {
        println!(
            "{:3} T={:.4} td1-={:+.8} |v|={:.1e} sat={:4} L={:.4} e_psi={:?} e_dpsi={:?} To={:?} Tc={:?} sw={:?}",
            r.index,
            r.duration,
            r.thetadot1_minus,
            r.output_norm_at_impact,
            r.saturated_samples,
            r.step_length,
            r.psi_error_at_impact,
            r.dpsi_error_at_impact,
            r.observer_converged_at.map(|v| (v * 1e4).round() / 1e4),
            r.controller_converged_at.map(|v| (v * 1e4).round() / 1e4),
            r.switched_at
        );
    }
    println!(
        "{:?} in {:?}; cycle {:?}",
        s.outcome,
        el,
        LimitCycle::detect(&rec.steps, 1e-6)
    );
}
