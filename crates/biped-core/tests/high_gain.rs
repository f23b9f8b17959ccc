//! The high-gain observer beyond the shared harness (`tests/observers.rs`): faster convergence
//! for a larger `θ` on ideal sensors, with peaking; whether it walks on quantized motor
//! encoders; the discretisation's stability bound on `θ`; the damped way across the
//! singularity.

use biped_core::observer::high_gain::RK4_REAL_STABILITY_LIMIT;
use biped_core::observer::{HighGainParams, HighGainSingularity};
use biped_core::robots::three_link::StateVector;
use biped_core::robots::three_link::estimators::HIGH_GAIN as ENTRY;
use biped_core::scenario::{FeedbackKind, Scenario, ScenarioError};
use biped_core::simulate::{Outcome, Sample, SimHooks, StepRecord};
use nalgebra::Vector2;

const HIGH_GAIN: FeedbackKind = FeedbackKind::Observer(&ENTRY);

/// Step records, the largest `|e_ψ̇|` of the first step (the peaking), the RMS of `e_ψ` over
/// steps 10 and later.
#[derive(Default)]
struct Watch {
    steps: Vec<StepRecord<StateVector>>,
    peak_dpsi_first_step: f64,
    sum: f64,
    n: usize,
}

impl SimHooks<StateVector, Vector2<f64>> for Watch {
    fn sample(&mut self, s: &Sample<StateVector, Vector2<f64>>) {
        if s.step == 1 {
            let e = (s.x[2] - s.x_hat[2]).abs();
            self.peak_dpsi_first_step = self.peak_dpsi_first_step.max(e);
        }
        if s.step >= 10 {
            self.sum += (s.x[5] - s.x_hat[5]).powi(2);
            self.n += 1;
        }
    }
    fn step(&mut self, r: &StepRecord<StateVector>) {
        self.steps.push(r.clone());
    }
}

impl Watch {
    fn rms(&self) -> f64 {
        (self.sum / self.n.max(1) as f64).sqrt()
    }
}

fn run(sc: &Scenario, steps: usize) -> (Outcome, Watch) {
    let mut lp = sc.closed_loop(HIGH_GAIN).unwrap();
    let mut w = Watch::default();
    let s = lp.run(&sc.initial_true().to_vector(), steps, &mut w);
    (s.outcome, w)
}

#[test]
fn a_larger_theta_converges_sooner_and_peaks_higher() {
    // From the paper's IV.2.1 initial errors on ideal sensors. The high-gain observer's error
    // decays like e^{-θt} times a polynomial in θt, so T_O shrinks with θ; the price is the
    // peaking of the higher coordinates, here seen on ψ̇ (an initial error on δ̇ is multiplied
    // by θ in ẑ3 = δ̈̂ and reaches ψ̂̇ through the inverse Jacobian).
    let mut last: Option<(f64, f64)> = None;
    for theta in [70.0, 100.0, 150.0, 200.0] {
        let mut sc = Scenario::paper_smo();
        sc.observer.high_gain.theta = theta;
        let (outcome, w) = run(&sc, 2);
        assert_eq!(outcome, Outcome::Walking, "theta {theta}");
        let t_o = w.steps[0]
            .observer_converged_at
            .unwrap_or_else(|| panic!("theta {theta}: not converged in the first step"));
        eprintln!(
            "theta {theta}: T_O = {t_o:.4} s of {:.4} s, peak |e_dpsi| = {:.3} rad/s",
            w.steps[0].duration, w.peak_dpsi_first_step
        );
        if let Some((t_prev, peak_prev)) = last {
            assert!(t_o < t_prev, "theta {theta}: T_O {t_o} not below {t_prev}");
            assert!(
                w.peak_dpsi_first_step > peak_prev,
                "theta {theta}: peak {} not above {peak_prev}",
                w.peak_dpsi_first_step
            );
        }
        last = Some((t_o, w.peak_dpsi_first_step));
    }
}

#[test]
fn on_quantized_motor_encoders_the_default_gain_walks_and_a_high_gain_does_not() {
    // 4096 and 16384 counts per motor revolution behind the 50:1 gear: 3.1e-5 and 7.7e-6 rad
    // at the joint. The default θ = 70 walks 60 steps on both; θ = 200 amplifies the
    // quantization (θ⁴ on the jerk row of Φ42) until the estimate is an observer fault.
    for counts in [16384, 4096] {
        let mut sc = Scenario::paper_smo();
        sc.simulation.sensor.encoder_counts = Some(counts);
        let (outcome, w) = run(&sc, 60);
        eprintln!(
            "{counts} counts, theta {}: {outcome:?}, {} steps, RMS e_psi over steps 10-60 = {:.2e} rad",
            sc.observer.high_gain.theta,
            w.steps.len(),
            w.rms()
        );
        assert_eq!(outcome, Outcome::Walking, "{counts} counts");
        assert!(w.rms() < 3e-3, "{counts} counts: RMS e_psi {}", w.rms());
        sc.observer.high_gain.theta = 200.0;
        let (outcome, w) = run(&sc, 60);
        eprintln!(
            "{counts} counts, theta 200: {outcome:?} after {} steps",
            w.steps.len()
        );
        assert_ne!(outcome, Outcome::Walking, "{counts} counts, theta 200");
    }
}

#[test]
fn the_damped_inverse_crosses_the_singularity_on_phi33() {
    // Without switching maps: the damped inverse of the 2×2 block keeps the correction bounded
    // where det ∂Φ33/∂x crosses zero; with θ = 200 it converges in the first step and walks.
    let mut sc = Scenario::paper_smo();
    sc.observer.high_gain.theta = 200.0;
    sc.observer.high_gain.singularity = HighGainSingularity::Damped { mu: 2.0 };
    let (outcome, w) = run(&sc, 12);
    assert_eq!(outcome, Outcome::Walking);
    assert!(w.steps[0].observer_converged_at.is_some());
    let last = w.steps.last().unwrap();
    assert!(
        last.psi_error_at_impact.unwrap().abs() < 1e-6,
        "{}",
        last.psi_error_at_impact.unwrap()
    );
}

#[test]
fn rk4_is_stable_on_the_error_poles_only_below_theta_h_2_785() {
    // The amplification factor of RK4 on ė = -θ e over a step h, z = -θ h.
    let r = |z: f64| 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
    assert!(r(-RK4_REAL_STABILITY_LIMIT + 1e-3).abs() < 1.0);
    assert!(r(-RK4_REAL_STABILITY_LIMIT - 1e-3).abs() > 1.0);
    // A scenario beyond the bound is refused, naming the field, the value and the reason.
    let mut sc = Scenario::paper_smo();
    sc.observer.high_gain.theta = 30_000.0;
    let err = sc.closed_loop(HIGH_GAIN).expect_err("refused");
    let ScenarioError::Gain(g) = &err else {
        panic!("{err}")
    };
    assert_eq!(g.field, "theta");
    assert_eq!(g.value, 30_000.0);
    assert!(
        err.to_string().contains("theta h / substeps = 3.000"),
        "{err}"
    );
    // Substeps move the bound.
    sc.observer.high_gain.substeps = 2;
    assert!(sc.validate().is_ok());
    let p = HighGainParams {
        theta: -1.0,
        ..Default::default()
    };
    assert_eq!(p.validate().unwrap_err().field, "theta");
}
