//! Walks the paper's biped on its true state from the initial state of section IV.2.1 and
//! prints one line per step.
use biped_core::control::{ControllerParams, DecouplingController, EpsilonScaling};
use biped_core::impact::Gait;
use biped_core::simulate::{ClosedLoop, Feedback, Recorder, SimConfig};
use biped_core::{BipedModel, State};

fn main() {
    let scaling = match std::env::args().nth(1).as_deref() {
        Some("literal") => EpsilonScaling::Literal,
        Some("refs") => EpsilonScaling::RefsSquared,
        _ => EpsilonScaling::Rate,
    };
    let which = std::env::args().nth(2).unwrap_or_default();
    let steps: usize = std::env::args()
        .nth(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let model = BipedModel::paper();
    let gait = Gait::default();
    let params = ControllerParams {
        epsilon_scaling: scaling,
        ..Default::default()
    };
    let controller = DecouplingController::new(model.clone(), params, gait).unwrap();
    let x0 = if which == "sbs" {
        State::from_paper([-1.725, 1.725, 0.0, -2.8798, -2.3562, -0.6021])
    } else {
        State::from_paper([-1.53, 1.53, -0.05, -2.9374, -2.4033, -0.6283])
    };
    let mut lp = ClosedLoop {
        model,
        gait,
        controller,
        feedback: Feedback::TrueState,
        config: SimConfig::default(),
    };
    let mut rec = Recorder::new(0);
    let t0 = std::time::Instant::now();
    let s = lp.run(&x0, None, steps, &mut rec);
    let el = t0.elapsed();
    for r in &rec.steps {
        println!(
            "{:3} T={:.4} td1-={:+.8} |v|={:.2e} tau={:6.1} sat={:5} L={:.4} zI={:+.4} zmin={:+.4} F=[{:+.2},{:+.2}] Tc={:?}",
            r.index,
            r.duration,
            r.thetadot1_minus,
            r.output_norm_at_impact,
            r.max_abs_torque,
            r.saturated_samples,
            r.step_length,
            r.swing_foot_height_at_impact,
            r.min_swing_foot_height,
            r.impulse[0],
            r.impulse[1],
            r.controller_converged_at
        );
    }
    println!("{:?} in {:?}", s.outcome, el);
}
