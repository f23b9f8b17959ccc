//! Command-line interface (stable: other tools read its output).

// clap reads doc comments as help text: the flattened argument groups and `--observer` (whose
// help is built from the registry) have none on purpose, so that `--help` stays as it is.
#![allow(missing_docs)]

use biped_core::observer::registry::{EstimatorSettings, FeedbackPath, unknown_estimator};
use biped_core::scenario::{ObserverSettings, RabbitObserverSettings};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Simulate, control and analyse a three-link biped walking on an estimate of its orientation.
#[derive(Parser, Debug)]
#[command(name = "biped", version, about)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the closed loop (plant, sensors, observer, controller) for a number of steps.
    Simulate(SimulateArgs),
    /// Print the model's matrices, the swing foot, the energy and the impact map at a state.
    Inspect(InspectArgs),
    /// Determinants of the observability maps along a nominal step (Figs. 2, 9, 10).
    Observability(ObservabilityArgs),
    /// Print a built-in scenario as TOML (a starting point for your own --config file).
    Scenario(ScenarioShowArgs),
    /// RABBIT's periodic gait by optimisation (hybrid zero dynamics): prints the scenario with
    /// the gait found, or a report with --json.
    Gait(GaitArgs),
    /// The restricted Poincaré map λ of section IV.2.2 (Fig. 7), its fixed point and slope.
    Poincare(PoincareArgs),
    /// The full return map on the impact surface: fixed point, Jacobian eigenvalues.
    ReturnMap(ReturnMapArgs),
    /// Basin of attraction over initial estimation errors (Fig. 8), in parallel, shardable.
    Basin(BasinArgs),
    /// Join the outputs of `basin --shard K/N` (or `benchmark --shard K/N`) runs into the output
    /// of the whole grid (or matrix).
    Merge(MergeArgs),
    /// Time the closed loop on this machine: real-time factor, cost per sample, controller and
    /// observer cost per sample.
    Bench(BenchArgs),
    /// Regenerate every figure of the paper with its data, a report and a claims table.
    Reproduce(ReproduceArgs),
    /// Rank every registered estimator on real sensors (encoders, differentiated velocities,
    /// noise), unmodelled friction and model error, under the contact guard: one fixed matrix.
    Benchmark(BenchmarkArgs),
}

/// `biped gait`.
#[derive(Args, Debug)]
pub struct GaitArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Target mean speed (m/s), 0.5-1.0 (default: the scenario's gait's, or 0.7).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Print a JSON report of the gait instead of the scenario.
    #[arg(long)]
    pub json: bool,
}

/// `biped reproduce`.
#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Output directory (figures, CSV, claims.json, summary.json, report.html, REPORT.md).
    #[arg(long, value_name = "DIR", default_value = "results")]
    pub out: PathBuf,
    /// Coarser grids for λ and the basin: seconds instead of about a minute.
    #[arg(long)]
    pub quick: bool,
}

/// `biped bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scenario for every feedback path (default: paper-smo for true-state feedback and
    /// observer 1, paper-step-by-step for observer 2).
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Steps walked by each feedback path.
    #[arg(long, default_value_t = 20)]
    pub steps: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `biped basin`.
#[derive(Args, Debug)]
pub struct BasinArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub run: LoopArgs,
    /// Grid size, the robot's own axes: the three-link biped NPSIxNDPSIxNTHETA over ψ in
    /// [0.8, 1.2] ψ_d, ψ̇ in [-0.1, 0.1] rad/s, θ̂̇1(T_I⁰) in [-3, -0.5] rad/s (default 5x5x11);
    /// RABBIT NPSIxNDPSIxNTHETA over the torso's angle and rate offsets in [-0.1, 0.1] rad and
    /// [-0.5, 0.5] rad/s and θ̇⁻ in [-3, -0.5] rad/s (default 5x5x11); the compass gait
    /// NSTANCExNSWING over the post-impact leg rates around the cycle's (default 20x20).
    #[arg(long)]
    pub grid: Option<String>,
    /// Steps walked from each point.
    #[arg(long, default_value_t = 25)]
    pub max_steps: usize,
    /// Run only shard K of N (1-based), e.g. 3/8, for a cluster job array.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Write basin.csv and basin.json here; the points done so far are kept in
    /// basin.partial.jsonl while the sweep runs.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Finish the interrupted sweep whose checkpoint is in --out (same options, same shard):
    /// only the missing points are computed, and the result is that of an uninterrupted run.
    #[arg(long, requires = "out")]
    pub resume: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Told of each point as it completes, besides the progress bar (the Python package's
    /// `progress=` callable).
    #[arg(skip)]
    pub progress: Option<Progress>,
}

/// A callback told `(done, total)` points as a sweep's points complete, from its worker
/// threads.
#[derive(Clone)]
pub struct Progress(pub std::sync::Arc<dyn Fn(usize, usize) + Send + Sync>);

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Progress(..)")
    }
}

/// `biped benchmark`.
#[derive(Args, Debug)]
pub struct BenchmarkArgs {
    /// The scenario whose robot's estimators are ranked (default paper-smo): paper-smo (the
    /// three-link matrix, defined on section IV.2.1's scenario) or a RABBIT scenario (rabbit:
    /// RABBIT's estimators, 5 sensor grades × 2 frictions × 2 model errors × 4 seeds, 60 steps
    /// at 1 kHz, from the scenario's gait and gains).
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The robot (an alias kept for scripts: `--robot rabbit` is `--scenario rabbit`,
    /// `--robot three-link` is `--scenario paper-smo`).
    #[arg(long, value_name = "ROBOT", conflicts_with_all = ["scenario", "config"])]
    pub robot: Option<String>,
    /// A reduced matrix (ideal and the three encoder grades, 0 and 0.5 N·m, 2 seeds, 20 steps):
    /// seconds instead of minutes.
    #[arg(long)]
    pub quick: bool,
    /// Write benchmark.json, benchmark.csv (the cells), benchmark-runs.csv (every run) and
    /// benchmark-cost.json (this machine's cost per sample) here, checkpointing as it goes.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Run only shard K of N (1-based), e.g. 3/8; join the shards with `biped merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Finish an interrupted run from the checkpoint in --out.
    #[arg(long)]
    pub resume: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `biped merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Output directories of the shards.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where to write the merged basin.csv and basin.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `biped poincare`.
#[derive(Args, Debug)]
pub struct PoincareArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub run: LoopArgs,
    /// Lowest θ̂̇1(T_I⁰) of the grid (rad/s).
    #[arg(long, default_value_t = -3.0, allow_hyphen_values = true)]
    pub from: f64,
    /// Highest θ̂̇1(T_I⁰) of the grid (rad/s).
    #[arg(long, default_value_t = -0.5, allow_hyphen_values = true)]
    pub to: f64,
    /// Number of grid points.
    #[arg(long, default_value_t = 51)]
    pub points: usize,
    /// Error ψ - ψ̂ of the real state at T_I⁰ (rad; default: the scenario's initial error).
    #[arg(long, allow_hyphen_values = true)]
    pub psi_error: Option<f64>,
    /// Error ψ̇ - ψ̂̇ at T_I⁰ (rad/s; default: the scenario's).
    #[arg(long, allow_hyphen_values = true)]
    pub dpsi_error: Option<f64>,
    /// Write lambda.csv and poincare.json here; the points done so far are kept in
    /// lambda.partial.jsonl while the sweep runs.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Finish the interrupted sweep whose checkpoint is in --out (same options): only the
    /// missing points are computed, and the result is that of an uninterrupted run.
    #[arg(long, requires = "out")]
    pub resume: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `biped return-map`.
#[derive(Args, Debug)]
pub struct ReturnMapArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub run: LoopArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `biped scenario`.
#[derive(Args, Debug)]
pub struct ScenarioShowArgs {
    /// paper-smo, paper-step-by-step, compass-gait or rabbit.
    pub name: String,
}

/// Where the scenario comes from.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// A built-in scenario: paper-smo (section IV.2.1), paper-step-by-step (IV.3.2),
    /// compass-gait (Drake's passive walker) or rabbit (the five-link RABBIT: its feedback
    /// controller on the true state or on an estimate: smo, high-gain, ekf, ekf-geometry).
    #[arg(long, conflicts_with = "config")]
    pub scenario: Option<String>,
    /// A scenario file (TOML, see scenarios/).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// A scenario given as a value, not on the command line (the Python package's): it is
    /// validated as a file's would be and takes the place of `--scenario` and `--config`.
    #[arg(skip)]
    pub value: Option<biped_core::scenario::AnyScenario>,
}

/// Feedback path.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeedbackArg {
    /// The controller reads the true state.
    TrueState,
    /// The controller reads the observer's estimate.
    Estimate,
}

/// Observer choice: an estimator's name, resolved against the scenario's robot's estimators
/// once the scenario is loaded ([`ObserverArg::feedback`]), or `none` for true-state feedback.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObserverArg(pub Option<String>);

impl ObserverArg {
    /// The feedback path it selects on the robot whose estimators' settings are `E`: a name
    /// that is not one of the robot's estimators is refused by name, with the robot's list.
    pub fn feedback<E: EstimatorSettings>(&self) -> anyhow::Result<FeedbackPath<E>> {
        match &self.0 {
            None => Ok(FeedbackPath::TrueState),
            Some(name) => FeedbackPath::<E>::parse(name)
                .filter(|p| *p != FeedbackPath::TrueState)
                .ok_or_else(|| {
                    crate::bad_input(unknown_estimator::<E>(&format!("--observer `{name}`")))
                }),
        }
    }
}

/// Parses `--observer`: any name (checked against the robot's estimators once the scenario is
/// loaded) or `none`.
pub fn parse_observer(s: &str) -> Result<ObserverArg, String> {
    Ok(ObserverArg((s != "none").then(|| s.to_string())))
}

/// The help line of `--observer`, from the robots' estimator lists.
pub fn observer_help(default: &str) -> String {
    fn list<E: EstimatorSettings>(detail: bool) -> String {
        let names: Vec<String> = E::estimators()
            .iter()
            .map(|e| {
                if detail {
                    format!("{} ({}; {})", e.name, e.label, e.measures.describe())
                } else {
                    e.name.to_string()
                }
            })
            .collect();
        format!("{}: {}", E::ROBOT, names.join(", "))
    }
    format!(
        "Observer of the loop, one of the scenario's robot's estimators ({}; {}), or none (true-state feedback). Default: {default}",
        list::<ObserverSettings>(true),
        list::<RabbitObserverSettings>(false)
    )
}

/// Singularity handling of observer 1.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum SingularityArg {
    /// Proposition 2: correction off near the singularity.
    Prop2,
    /// Proposition 3: correction scaled by |det|/D_min.
    Prop3,
}

/// Discretization of the sign terms.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscretizationArg {
    /// Sign at the last sample (the paper's).
    Explicit,
    /// Set-valued sign solved at the new sample (no numerical chattering).
    Implicit,
}

/// Options shared by the commands that run the closed loop (simulate, poincare, return-map,
/// basin), applied to the scenario the same way in each (`config::apply`).
#[derive(Args, Debug, Clone)]
pub struct LoopArgs {
    /// Feedback: the estimate (of the scenario's observer, or --observer) or the true state.
    /// Default: the scenario's.
    #[arg(long, value_enum)]
    pub feedback: Option<FeedbackArg>,
    #[arg(help = observer_help("the scenario's"), value_parser = parse_observer)]
    #[arg(long)]
    pub observer: Option<ObserverArg>,
    /// Observer 1's way across the observability singularity.
    #[arg(long, value_enum)]
    pub singularity: Option<SingularityArg>,
    /// Discretization of the observers' sign terms.
    #[arg(long, value_enum)]
    pub discretization: Option<DiscretizationArg>,
    /// Coulomb friction in the hip joints of the plant, Γ_rot (N·m, eq. 47).
    #[arg(long, value_name = "NM")]
    pub friction: Option<f64>,
    /// Standard deviation of the joint-angle measurement noise (rad).
    #[arg(long, value_name = "STD")]
    pub noise: Option<f64>,
    /// Standard deviation of the joint-velocity measurement noise (rad/s).
    #[arg(long, value_name = "STD")]
    pub velocity_noise: Option<f64>,
    /// Motor-side encoder counts per revolution (quantization through the gear ratio).
    #[arg(long, value_name = "N")]
    pub encoder_counts: Option<u64>,
    /// Seed of the noise generator.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Observer/controller sample rate (Hz).
    #[arg(long, value_name = "HZ")]
    pub sample_rate: Option<f64>,
    /// Joint velocities the observer reads: from tachometers (measured, the paper's) or
    /// differentiated from the encoder angles (a robot without tachometers).
    #[arg(long, value_enum)]
    pub velocities: Option<VelocitiesArg>,
    /// The differentiator of the encoder angles (with --velocities differentiated), with its
    /// default parameters (scenario key simulation.sensor.differentiator for others).
    #[arg(long, value_enum)]
    pub differentiator: Option<DifferentiatorArg>,
    /// When the observer learns of a foot contact: at the impact instant (exact, the paper's
    /// simulation) or at the first sample after it (sampled, a contact switch).
    #[arg(long, value_enum)]
    pub contact: Option<ContactArg>,
    /// What ends a step: the paper's angle condition on the true orientation, or the swing
    /// foot reaching the ground at or past the step angle (contact).
    #[arg(long, value_enum)]
    pub guard: Option<GuardArg>,
    /// With --guard contact, the swing foot's height (m) at which it touches the ground.
    #[arg(long, value_name = "M")]
    pub ground_tolerance: Option<f64>,
    /// Relative model error of the plant: its masses, inertias and centres of mass are the
    /// model's times 1 ± F (one sign for the legs, one for the torso, drawn from --seed); the
    /// controller and the observer keep the model.
    #[arg(long, value_name = "F")]
    pub model_error: Option<f64>,
}

/// `--velocities`.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum VelocitiesArg {
    /// Tachometers.
    Measured,
    /// Differentiated from the encoder angles.
    Differentiated,
}

/// `--differentiator`.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum DifferentiatorArg {
    /// Levant's robust exact differentiator, implicit discretisation (L = 100 rad/s²).
    Levant,
    /// Backward difference through a first-order low-pass (τ = 2 ms).
    FilteredDifference,
}

/// `--contact`.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactArg {
    /// At the impact instant.
    Exact,
    /// At the first sample after the impact.
    Sampled,
}

/// `--guard`.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum GuardArg {
    /// The paper's `δ2 + ψ = δ2f + ψ_d`.
    Angle,
    /// The swing foot at the ground, at or past the step angle.
    Contact,
}

/// `biped simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub run: LoopArgs,
    /// Number of steps to walk.
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Write trajectory.csv and summary.json to this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Keep one sample in N in trajectory.csv (1 = every sample).
    #[arg(long, default_value_t = 10, value_name = "N")]
    pub record_every: usize,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `biped inspect`.
#[derive(Args, Debug)]
pub struct InspectArgs {
    /// Configuration, comma-separated (rad): [δ1, δ2, ψ] for the three-link biped, [θ_st, θ_sw]
    /// for the compass gait, [δ1, δ2, κ1, κ2, ψ] for RABBIT. Any finite angle is accepted.
    #[arg(long, value_name = "Q1,Q2,..", allow_hyphen_values = true)]
    pub q: String,
    /// Velocities, comma-separated (rad/s): [δ̇1, δ̇2, ψ̇], [θ̇_st, θ̇_sw], or
    /// [δ̇1, δ̇2, κ̇1, κ̇2, ψ̇].
    #[arg(long, value_name = "QD1,QD2,..", allow_hyphen_values = true)]
    pub qdot: String,
    /// A built-in scenario whose robot and model to use (paper-smo, paper-step-by-step,
    /// compass-gait, rabbit; default: the paper's three-link model).
    #[arg(long, conflicts_with = "config")]
    pub scenario: Option<String>,
    /// Scenario file whose robot and model parameters to use.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// A scenario given as a value (see [`ScenarioArgs::value`]).
    #[arg(skip)]
    pub value: Option<biped_core::scenario::AnyScenario>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `biped observability`.
#[derive(Args, Debug)]
pub struct ObservabilityArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Steps walked on the true state before the recorded (nominal) step.
    #[arg(long, default_value_t = 30)]
    pub warmup: usize,
    /// Write determinants.csv and observability.json here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}
