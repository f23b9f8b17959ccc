//! Scenarios: everything a run needs (parameters, gait, gains, initial states), as one value that
//! a TOML file deserializes into. The paper's two scenarios are built in and also shipped as
//! `scenarios/*.toml`.

use crate::control::{ControllerParams, DecouplingController};
use crate::observer::StateObserver;
use crate::observer::registry::{EstimatorContext, EstimatorSettings, NoEstimators};
use crate::prepared::{Parts, Prepared, RobotScenario};
use crate::robots::three_link::{
    BipedModel, BipedParams, Gait, ModelError, State, StateVector, ThreeLinkBiped,
};
use crate::simulate::{ClosedLoop, SimConfig, StartAt};
use serde::{Deserialize, Serialize};

/// Initial true and estimated states, both just before an impact (the paper's convention,
/// section IV.2.2), as `[δ̇1, δ̇2, ψ̇, δ1, δ2, ψ]`.
///
/// Either may be omitted in a file: the default is section IV.2.1's (paper-smo).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialStates {
    /// The robot's true state.
    #[serde(rename = "true", default = "paper_true_state")]
    pub true_state: [f64; 6],
    /// The observer's initial estimate.
    #[serde(default = "paper_estimate")]
    pub estimate: [f64; 6],
}

/// Section IV.2.1's initial true state (before an impact).
fn paper_true_state() -> [f64; 6] {
    [-1.53, 1.53, -0.05, -2.9374, -2.4033, -0.6283]
}

/// Section IV.2.1's initial estimate.
fn paper_estimate() -> [f64; 6] {
    [-1.50, 1.50, 0.0, -2.8798, -2.3562, -0.5236]
}

impl Default for InitialStates {
    fn default() -> Self {
        Self {
            true_state: paper_true_state(),
            estimate: paper_estimate(),
        }
    }
}

fn custom_name() -> String {
    "custom".into()
}

pub use crate::observer::registry::FeedbackPath;
pub use crate::robots::rabbit::estimators::{RABBIT_OBSERVERS, RabbitObserverSettings};
pub use crate::robots::three_link::estimators::{OBSERVERS, ObserverSettings};

/// The three-link biped's feedback path: the true state, or one of [`OBSERVERS`].
pub type FeedbackKind = FeedbackPath<ObserverSettings>;

impl Default for FeedbackPath<ObserverSettings> {
    fn default() -> Self {
        FeedbackPath::Observer(OBSERVERS[0])
    }
}

impl FeedbackPath<ObserverSettings> {
    /// Observer 1 (the twisting observer).
    pub const SMO: FeedbackKind =
        FeedbackPath::Observer(&crate::robots::three_link::estimators::SMO);
    /// Observer 2 (the step-by-step observer).
    pub const STEP_BY_STEP: FeedbackKind =
        FeedbackPath::Observer(&crate::robots::three_link::estimators::STEP_BY_STEP);
}

/// RABBIT's feedback path: the true state, or one of [`RABBIT_OBSERVERS`].
pub type RabbitFeedback = FeedbackPath<RabbitObserverSettings>;

fn three_link_name() -> String {
    "three-link".into()
}

/// A complete run description of the three-link biped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name (`"custom"` if the file gives none).
    #[serde(default = "custom_name")]
    pub name: String,
    /// What it is.
    #[serde(default)]
    pub description: String,
    /// The robot's registry name (`crate::robots::ROBOTS`): `"three-link"`.
    #[serde(default = "three_link_name")]
    pub robot: String,
    /// The observer the scenario is about (used when the command line names none).
    #[serde(default)]
    pub feedback: FeedbackKind,
    /// Physical parameters.
    #[serde(default)]
    pub model: BipedParams,
    /// Set points and step angle.
    #[serde(default)]
    pub gait: Gait,
    /// Controller gains.
    #[serde(default)]
    pub controller: ControllerParams,
    /// Loop settings.
    #[serde(default)]
    pub simulation: SimConfig,
    /// Initial states.
    #[serde(default)]
    pub initial: InitialStates,
    /// Observer gains.
    #[serde(default)]
    pub observer: ObserverSettings,
    /// The plant, when it differs from `model` (the controller and the observers always use
    /// `model`): a relative model error and parameter overrides (issue 13).
    #[serde(default, skip_serializing_if = "Plant::is_nominal")]
    pub plant: Plant,
}

/// A robot's parameters as a model error scales them ([`Plant`]): the legs' and the torso's
/// masses, inertias and centre-of-mass distances (lengths, gears and gravity stay).
pub trait ModelErrorParams: Clone + Serialize + serde::de::DeserializeOwned {
    /// Multiplies the legs' masses, inertias and centre-of-mass distances by `legs` and the
    /// torso's (the compass gait's hip mass) by `torso`.
    fn scale_model(&mut self, legs: f64, torso: f64);
    /// Checks every parameter, naming the field.
    fn validate_params(&self) -> Result<(), ModelError>;
}

impl ModelErrorParams for BipedParams {
    fn scale_model(&mut self, kl: f64, kt: f64) {
        let p = self;
        for v in [
            &mut p.m1, &mut p.m2, &mut p.s1, &mut p.s2, &mut p.i1, &mut p.i2,
        ] {
            *v *= kl;
        }
        for v in [&mut p.m3, &mut p.s3, &mut p.i3] {
            *v *= kt;
        }
    }
    fn validate_params(&self) -> Result<(), ModelError> {
        self.validate()
    }
}

impl ModelErrorParams for crate::robots::rabbit::RabbitParams {
    fn scale_model(&mut self, kl: f64, kt: f64) {
        let p = self;
        for v in [&mut p.torso_mass, &mut p.torso_inertia, &mut p.torso_com] {
            *v *= kt;
        }
        for v in [
            &mut p.thigh_mass,
            &mut p.thigh_inertia,
            &mut p.thigh_com,
            &mut p.shin_mass,
            &mut p.shin_inertia,
            &mut p.shin_com,
        ] {
            *v *= kl;
        }
    }
    fn validate_params(&self) -> Result<(), ModelError> {
        self.validate()
    }
}

impl ModelErrorParams for crate::robots::compass_gait::CompassGaitParams {
    /// The compass gait's legs are point masses on massless rods (no inertia); its hip mass
    /// plays the torso's part.
    fn scale_model(&mut self, kl: f64, kt: f64) {
        self.mass_leg *= kl;
        self.center_of_mass_leg *= kl;
        self.mass_hip *= kt;
    }
    fn validate_params(&self) -> Result<(), ModelError> {
        self.validate().map_err(|e| ModelError::InvalidParameter {
            field: "model",
            value: f64::NAN,
            reason: e.to_string(),
        })
    }
}

/// The physical robot when it is not the model the controller and the estimators use, for
/// every robot with a model.
///
/// The plant's parameters are the model's with, first, the masses, inertias and centre-of-mass
/// distances multiplied by `1 ± model_error` (one sign for both legs, which stay equal, one for
/// the torso, drawn from `simulation.sensor.seed`; [`ModelErrorParams::scale_model`]), then
/// every key of `[plant]` other than `model_error` set as given (any key of `[model]`:
/// `[plant] m3 = 17.0`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Plant {
    /// Relative model error `F` (0 <= F < 1).
    pub model_error: f64,
    /// Model parameters overridden in the plant, by their `[model]` name.
    #[serde(flatten)]
    pub overrides: std::collections::BTreeMap<String, f64>,
}

impl Plant {
    /// No model error and no override: the plant is the model.
    pub fn is_nominal(&self) -> bool {
        self.model_error == 0.0 && self.overrides.is_empty()
    }

    /// The signs `(legs, torso)` of the model error drawn from `seed`: each ±1, independent,
    /// equally likely, the same for the same seed on every machine.
    pub fn error_signs(seed: u64) -> (f64, f64) {
        // A stream of its own (the constant), so the signs do not correlate with the noise.
        let bits = crate::simulate::sensor::SplitMix64(seed ^ 0x91A7_0E55_F00D).next_u64();
        let sign = |b: u64| if b & 1 == 1 { 1.0 } else { -1.0 };
        (sign(bits), sign(bits >> 1))
    }

    /// The plant's parameters from the model's `model` and the seed of the error signs.
    pub fn params<P: ModelErrorParams>(&self, model: &P, seed: u64) -> Result<P, ModelError> {
        let bad = |field: &'static str, value: f64, reason: String| ModelError::InvalidParameter {
            field,
            value,
            reason,
        };
        let f = self.model_error;
        if !(f.is_finite() && (0.0..1.0).contains(&f)) {
            return Err(bad(
                "plant.model_error",
                f,
                "must be in [0, 1) (a relative error; 0.05 is 5 %)".into(),
            ));
        }
        let (legs, torso) = Self::error_signs(seed);
        let (kl, kt) = (1.0 + legs * f, 1.0 + torso * f);
        let mut p = model.clone();
        if f != 0.0 {
            p.scale_model(kl, kt);
        }
        if self.overrides.is_empty() {
            return Ok(p);
        }
        // Overrides by name through the parameters' own serialisation, so every `[model]` key
        // is accepted and nothing else is.
        let mut table = match serde_json::to_value(&p) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => {
                return Err(bad(
                    "plant",
                    f64::NAN,
                    "the model's parameters are not a table".into(),
                ));
            }
        };
        for (k, v) in &self.overrides {
            match table.get_mut(k) {
                Some(slot) if v.is_finite() => *slot = serde_json::json!(v),
                Some(_) => {
                    return Err(bad("plant", *v, format!("`{k}` must be finite")));
                }
                None => {
                    return Err(bad(
                        "plant",
                        *v,
                        format!(
                            "unknown key `{k}`: [plant] takes `model_error` and the keys of [model] ({})",
                            table.keys().cloned().collect::<Vec<_>>().join(", ")
                        ),
                    ));
                }
            }
        }
        serde_json::from_value(serde_json::Value::Object(table))
            .map_err(|e| bad("plant", f64::NAN, e.to_string()))
    }
}

pub use crate::prepared::ScenarioError;

impl Scenario {
    /// Section IV.2.1: observer 1's scenario.
    pub fn paper_smo() -> Self {
        Self {
            name: "paper-smo".into(),
            description: "Section IV.2.1: second-order sliding-mode observer from joint angles and velocities".into(),
            robot: three_link_name(),
            feedback: FeedbackKind::SMO,
            model: BipedParams::default(),
            gait: Gait::default(),
            controller: ControllerParams::default(),
            simulation: SimConfig::default(),
            initial: InitialStates::default(),
            observer: ObserverSettings::default(),
            plant: Plant::default(),
        }
    }

    /// Section IV.3.2: observer 2's scenario.
    pub fn paper_step_by_step() -> Self {
        Self {
            name: "paper-step-by-step".into(),
            description:
                "Section IV.3.2: step-by-step sliding-mode observer from joint angles only".into(),
            feedback: FeedbackKind::STEP_BY_STEP,
            initial: InitialStates {
                true_state: [-1.725, 1.725, 0.0, -2.8798, -2.3562, -0.6021],
                estimate: [-1.500, 1.500, 0.0, -2.8798, -2.3562, -0.5236],
            },
            ..Self::paper_smo()
        }
    }

    /// A built-in scenario by name.
    pub fn builtin(name: &str) -> Option<Self> {
        match name {
            "paper-smo" => Some(Self::paper_smo()),
            "paper-step-by-step" => Some(Self::paper_step_by_step()),
            _ => None,
        }
    }

    /// Names of the built-in three-link scenarios (see also [`CompassGaitScenario::drake`]).
    pub const BUILTIN: [&'static str; 2] = ["paper-smo", "paper-step-by-step"];

    /// Checks every part, naming the offending field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.robot != "three-link" {
            return Err(ScenarioError::Robot(self.robot.clone()));
        }
        self.model.validate()?;
        self.gait.validate()?;
        self.controller.validate()?;
        self.simulation.validate()?;
        State::from_paper(self.initial.true_state).validate("initial true")?;
        State::from_paper(self.initial.estimate).validate("initial estimated")?;
        self.observer.validate(1.0 / self.simulation.sample_rate)?;
        let x = State::from_paper(self.initial.true_state).to_vector();
        physically_possible(&self.plant_robot()?, &x, "true")?;
        Ok(())
    }

    /// The plant's parameters: `model` with `[plant]` applied ([`Plant::params`]).
    pub fn plant_params(&self) -> Result<BipedParams, ScenarioError> {
        plant_params(&self.plant, &self.model, self.simulation.sensor.seed)
    }

    /// The physical robot: the plant's parameters walking this scenario's gait (the guard is
    /// the gait's). Equals [`Self::robot`] unless `[plant]` says otherwise.
    pub fn plant_robot(&self) -> Result<ThreeLinkBiped, ScenarioError> {
        if self.plant.is_nominal() {
            return self.robot();
        }
        Ok(ThreeLinkBiped::new(
            BipedModel::new(self.plant_params()?)?,
            self.gait,
        ))
    }

    /// The model.
    pub fn biped(&self) -> Result<BipedModel, ScenarioError> {
        Ok(BipedModel::new(self.model.clone())?)
    }

    /// The robot: the model walking this scenario's gait.
    pub fn robot(&self) -> Result<ThreeLinkBiped, ScenarioError> {
        Ok(ThreeLinkBiped::new(self.biped()?, self.gait))
    }

    /// Builds an observer of the given kind with this scenario's initial estimate.
    pub fn observer(
        &self,
        kind: FeedbackKind,
    ) -> Result<Option<Box<dyn StateObserver>>, ScenarioError> {
        let x0 = State::from_paper(self.initial.estimate).to_vector();
        self.observer_from(kind, &x0)
    }

    /// Builds an observer of the given kind with the initial estimate `x0`.
    pub fn observer_from(
        &self,
        kind: FeedbackKind,
        x0: &StateVector,
    ) -> Result<Option<Box<dyn StateObserver>>, ScenarioError> {
        let model = self.robot()?;
        let cx = EstimatorContext {
            model: &model,
            settings: &self.observer,
            sensor: &self.simulation.sensor,
            sample_rate: self.simulation.sample_rate,
            ground_tolerance: self.simulation.ground_tolerance,
        };
        Ok(kind
            .build(&cx, x0)?
            .map(|o| -> Box<dyn StateObserver> { o }))
    }

    /// Builds the closed loop for a feedback path: the plant ([`Self::plant_robot`]: the model
    /// unless `[plant]` differs), the decoupling controller on the model and gait, the observer
    /// on the model ([`RobotScenario::prepare`]).
    pub fn closed_loop(
        &self,
        kind: FeedbackKind,
    ) -> Result<ClosedLoop<ThreeLinkBiped>, ScenarioError> {
        Ok(self.prepare(kind)?.closed_loop())
    }

    /// The initial true state.
    pub fn initial_true(&self) -> State {
        State::from_paper(self.initial.true_state)
    }

    /// The initial estimate.
    pub fn initial_estimate(&self) -> State {
        State::from_paper(self.initial.estimate)
    }
}

impl RobotScenario for Scenario {
    type Robot = ThreeLinkBiped;
    type Estimators = ObserverSettings;
    type Derived = ();
    const ROBOT: &'static str = "three-link";

    fn name(&self) -> &str {
        &self.name
    }
    fn simulation(&self) -> &SimConfig {
        &self.simulation
    }
    fn simulation_mut(&mut self) -> &mut SimConfig {
        &mut self.simulation
    }
    fn default_feedback(&self) -> FeedbackKind {
        self.feedback
    }

    /// The plant ([`Self::plant_robot`]), the decoupling controller on the model and gait, the
    /// estimator on the model from `initial.estimate`; the scenario as run names `feedback`.
    fn prepare(&self, feedback: FeedbackKind) -> Result<Prepared<Self>, ScenarioError> {
        self.validate()?;
        // The controller and the observers know the model; the plant may differ from it.
        let model = self.robot()?;
        let controller = DecouplingController::for_robot(&model, self.controller)?;
        let parts = Parts {
            plant: self.plant_robot()?,
            model,
            start: StartAt::BeforeImpact,
            x0: self.initial_true().to_vector(),
            x_hat0: self.initial_estimate().to_vector(),
            derived: (),
        };
        let mut sc = self.clone();
        sc.feedback = feedback;
        let settings = sc.observer;
        Prepared::assemble(sc, feedback, &settings, parts, Box::new(controller))
    }
}

/// The plant's parameters of a scenario (its `[plant]` applied to its `[model]`), with a bad
/// parameter named as the plant's.
fn plant_params<P: ModelErrorParams>(
    plant: &Plant,
    model: &P,
    seed: u64,
) -> Result<P, ScenarioError> {
    let p = plant.params(model, seed).map_err(|e| match e {
        // Name the table: a bad plant parameter is not a bad model parameter.
        ModelError::InvalidParameter {
            field,
            value,
            reason,
        } if !field.starts_with("plant") => ModelError::InvalidParameter {
            field,
            value,
            reason: format!("{reason} (in the plant)"),
        },
        e => e,
    })?;
    p.validate_params().map_err(|e| match e {
        ModelError::InvalidParameter {
            field,
            value,
            reason,
        } => ModelError::InvalidParameter {
            field,
            value,
            reason: format!("{reason} (in the plant: [model] with [plant] applied)"),
        },
        e => e,
    })?;
    Ok(p)
}

/// Refuses an initial state no robot can be in: the hip below the ground. `key` names the state
/// in `[initial]`. The swing foot is not judged here: the paper's own initial state (IV.2.1) has
/// it 6.6 cm under the ground, because its impact condition is an angle (`δ2 + ψ = δ2f + ψ_d`)
/// and the true `ψ` starts off `ψ_d` (`docs/paper-errata.md`); the run starts with the impact.
fn physically_possible<R: crate::robots::Robot>(
    robot: &R,
    x: &R::State,
    key: &'static str,
) -> Result<(), ScenarioError> {
    let pose = robot.pose(x, &mut R::Cache::default());
    let bad = |value: f64, reason: String| {
        Err(ScenarioError::Model(ModelError::InvalidState {
            what: "initial".into(),
            field: key,
            value,
            reason,
        }))
    };
    if pose.hip_height < 0.0 {
        return bad(
            pose.hip_height,
            format!(
                "puts the hip {:.3} m below the ground (the value is the hip's height, m)",
                -pose.hip_height
            ),
        );
    }
    Ok(())
}

/// Drake's initial condition of `examples/compass_gait/simulate.cc` (legs together).
fn drake_compass_state() -> [f64; 4] {
    [0.4, -2.0, 0.0, 0.0]
}

/// The compass gait's initial state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompassInitial {
    /// `[θ̇_st, θ̇_sw, θ_st, θ_sw]` (rad/s, rad); default Drake's `[0.4, -2, 0, 0]`.
    #[serde(default = "drake_compass_state")]
    pub state: [f64; 4],
    /// Where it is taken: `"swing"` (inside a step; Drake's initial condition) or
    /// `"before-impact"` (the three-link scenarios' convention).
    #[serde(default)]
    pub at: crate::simulate::StartAt,
}

/// A scenario of the passive compass gait (`robot = "compass-gait"` in its file). Any key
/// may be omitted: a missing top-level key takes the value of [`CompassGaitScenario::drake`]
/// (the name is then `"custom"`), a missing key inside a table its type's default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default = "CompassGaitScenario::custom", deny_unknown_fields)]
pub struct CompassGaitScenario {
    /// Name.
    pub name: String,
    /// What it is.
    #[serde(default)]
    pub description: String,
    /// The robot's registry name, `"compass-gait"`.
    pub robot: String,
    /// Physical parameters (Drake's `CompassGaitParams`).
    #[serde(default)]
    pub model: crate::robots::compass_gait::CompassGaitParams,
    /// Loop settings. The walker is passive: the sample rate only sets how often the state is
    /// recorded, and there is no sensor to speak of.
    #[serde(default)]
    pub simulation: SimConfig,
    /// Initial state.
    pub initial: CompassInitial,
    /// The plant, when it differs from `model` ([`Plant`]: the legs' masses and centres of
    /// mass and the hip mass scaled by `1 ± model_error`, overrides by `[model]` key).
    #[serde(default, skip_serializing_if = "Plant::is_nominal")]
    pub plant: Plant,
}

impl CompassGaitScenario {
    /// Drake's `examples/compass_gait`: default parameters, the initial condition of its
    /// `simulate.cc` (legs together, `θ̇_st = 0.4`, `θ̇_sw = -2.0` rad/s).
    pub fn drake() -> Self {
        Self {
            name: "compass-gait".into(),
            description: "Drake's passive compass gait (examples/compass_gait): default parameters, the initial condition of its simulate.cc".into(),
            robot: "compass-gait".into(),
            model: Default::default(),
            simulation: SimConfig {
                sample_rate: 1000.0,
                tolerances: crate::simulate::Tolerances::tight(),
                ..SimConfig::default()
            },
            initial: CompassInitial {
                state: drake_compass_state(),
                at: crate::simulate::StartAt::Swing,
            },
            plant: Plant::default(),
        }
    }

    /// What a file that names only `robot = "compass-gait"` describes: [`Self::drake`] under
    /// the name `"custom"`.
    pub fn custom() -> Self {
        Self {
            name: custom_name(),
            description: String::new(),
            ..Self::drake()
        }
    }

    /// Checks every part, naming the offending field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.model.validate()?;
        self.simulation.validate()?;
        if self.simulation.friction != 0.0 {
            return Err(ScenarioError::Model(ModelError::InvalidParameter {
                field: "simulation.friction",
                value: self.simulation.friction,
                reason: "the compass gait has no actuated joint for friction to act on (its hip is frictionless, as Drake's)".into(),
            }));
        }
        let m = self.robot_model()?;
        use crate::robots::Robot;
        m.validate_state(&self.initial_state(), "initial")?;
        physically_possible(&m, &self.initial_state(), "state")?;
        Ok(())
    }

    /// The model.
    pub fn robot_model(&self) -> Result<crate::robots::compass_gait::CompassGait, ScenarioError> {
        Ok(crate::robots::compass_gait::CompassGait::new(
            self.model.clone(),
        )?)
    }

    /// The initial state as a vector.
    pub fn initial_state(&self) -> crate::robots::compass_gait::CompassState {
        crate::robots::compass_gait::CompassState::from_column_slice(&self.initial.state)
    }

    /// The closed loop: the passive walker, no controller, nothing fed back.
    pub fn closed_loop(
        &self,
    ) -> Result<ClosedLoop<crate::robots::compass_gait::CompassGait>, ScenarioError> {
        Ok(self.prepare(FeedbackPath::TrueState)?.closed_loop())
    }
}

impl RobotScenario for CompassGaitScenario {
    type Robot = crate::robots::compass_gait::CompassGait;
    type Estimators = NoEstimators<crate::robots::compass_gait::CompassGait>;
    type Derived = ();
    const ROBOT: &'static str = "compass-gait";

    fn name(&self) -> &str {
        &self.name
    }
    fn simulation(&self) -> &SimConfig {
        &self.simulation
    }
    fn simulation_mut(&mut self) -> &mut SimConfig {
        &mut self.simulation
    }
    fn default_feedback(&self) -> FeedbackPath<Self::Estimators> {
        FeedbackPath::TrueState
    }

    /// The passive walker (the plant is the model), no controller, nothing fed back.
    fn prepare(
        &self,
        feedback: FeedbackPath<Self::Estimators>,
    ) -> Result<Prepared<Self>, ScenarioError> {
        self.validate()?;
        let model = self.robot_model()?;
        let x0 = self.initial_state();
        let plant = match self.plant.is_nominal() {
            true => model.clone(),
            false => crate::robots::compass_gait::CompassGait::new(plant_params(
                &self.plant,
                &self.model,
                self.simulation.sensor.seed,
            )?)?,
        };
        let parts = Parts {
            plant,
            model,
            start: self.initial.at,
            x0,
            x_hat0: x0,
            derived: (),
        };
        Prepared::assemble(
            self.clone(),
            feedback,
            &NoEstimators::default(),
            parts,
            Box::new(crate::control::Passive),
        )
    }
}

/// RABBIT's initial state: the gait's fixed point on the impact surface (the periodic orbit of
/// the hybrid zero dynamics just before its impact) moved by `offset` in the impact surface's
/// coordinates ([`crate::robots::Robot::section_coordinates`]: `[δ̇1, δ̇2, κ̇1, κ̇2, ψ̇, δ1, δ2,
/// κ1, ψ]`; the swing knee `κ2` is then set so that the swing foot is on the ground,
/// [`crate::robots::Robot::state_on_section`]). The run starts with the impact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RabbitInitial {
    /// The offset from the fixed point (rad/s for the first five, rad for the last four).
    #[serde(default = "rabbit_initial_offset")]
    pub offset: [f64; 9],
    /// The estimate's error on what the encoders do not see, `[ψ̂ - ψ, ψ̂̇ - ψ̇]` (rad, rad/s),
    /// at the initial state; the joints start at their true values. The default is the paper's
    /// IV.2.1 error (0.105 rad, 0.05 rad/s).
    #[serde(default = "rabbit_initial_estimate_error")]
    pub estimate_error: [f64; 2],
}

/// Section IV.2.1's initial error on the orientation and its rate.
fn rabbit_initial_estimate_error() -> [f64; 2] {
    [0.105, 0.05]
}

/// The built-in perturbation of RABBIT's fixed point, a push off the zero-dynamics manifold
/// that the feedback must undo (`docs/decisions.md` §27): the rates `δ̇1 + 0.3`, `δ̇2 - 0.5`,
/// `κ̇1 + 0.5`, `ψ̇ - 0.3` rad/s, and the torso turned 0.05 rad counter-clockwise (backwards)
/// against the legs, whose absolute angles stay (`ψ + 0.05`, `δ1 - 0.05`, `δ2 - 0.05` rad), so
/// the posture stays in double support.
fn rabbit_initial_offset() -> [f64; 9] {
    [0.3, -0.5, 0.5, 0.0, -0.3, -0.05, -0.05, 0.0, 0.05]
}

impl Default for RabbitInitial {
    fn default() -> Self {
        Self {
            offset: rabbit_initial_offset(),
            estimate_error: rabbit_initial_estimate_error(),
        }
    }
}

/// A scenario of RABBIT, the five-link biped (`robot = "rabbit"` in its file): its model, a
/// gait (impact-invariant virtual constraints found by `biped gait`), the feedback controller's
/// gains ([`crate::control::rabbit::RabbitController`]), the loop's settings and the initial
/// state and estimate, and the estimators' gains (`[observer.*]`, [`RABBIT_OBSERVERS`]). Any key may be
/// omitted: a missing top-level key takes the value of [`RabbitScenario::rabbit`] (the name is
/// then `"custom"`), a missing key inside a table its default (FROST's value in `[model]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default = "RabbitScenario::custom", deny_unknown_fields)]
pub struct RabbitScenario {
    /// Name.
    pub name: String,
    /// What it is.
    #[serde(default)]
    pub description: String,
    /// The robot's registry name, `"rabbit"`.
    pub robot: String,
    /// Physical parameters (FROST's `five_link_walker.urdf`, `docs/decisions.md` §23).
    #[serde(default)]
    pub model: crate::robots::rabbit::RabbitParams,
    /// The gait: impact-invariant virtual constraints found by `biped gait` (§25), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gait: Option<RabbitGait>,
    /// The feedback controller's gains (`α`, `ε`; its torque bound is `model.torque_limit`).
    #[serde(default)]
    pub controller: ControllerParams,
    /// Loop settings.
    #[serde(default)]
    pub simulation: SimConfig,
    /// Initial state.
    #[serde(default)]
    pub initial: RabbitInitial,
    /// RABBIT's estimators' gains (`docs/decisions.md` §28); the EKF's noise comes from
    /// `simulation.sensor`.
    #[serde(default)]
    pub observer: RabbitObserverSettings,
    /// The plant, when it differs from `model` (the controller and the estimators always use
    /// `model`): a relative model error and parameter overrides, as the three-link robot's
    /// ([`Plant`]).
    #[serde(default, skip_serializing_if = "Plant::is_nominal")]
    pub plant: Plant,
}

/// RABBIT's gait as a scenario stores it: what `biped gait` was asked for and the free Bézier
/// coefficients it found; `α_0`, `α_1`, `θ⁺`, `θ⁻` follow from them and the model
/// ([`crate::robots::rabbit::hzd::impact_invariant`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RabbitGait {
    /// Target speed (m/s).
    pub speed: f64,
    /// Allowed distance from the target speed (m/s).
    pub speed_tolerance: f64,
    /// Friction coefficient the impact may use.
    pub friction: f64,
    /// Peak of the swing foot's clearance profile (m).
    pub clearance: f64,
    /// Phase nodes of the quadratures and constraints.
    pub nodes: usize,
    /// `α_2, ..., α_M`, one `[δ1, δ2, κ1, κ2]` row each (rad).
    pub free: Vec<[f64; 4]>,
}

impl RabbitGait {
    /// The settings it was found with.
    pub fn spec(&self) -> crate::robots::rabbit::gait::GaitSpec {
        crate::robots::rabbit::gait::GaitSpec {
            speed: self.speed,
            speed_tolerance: self.speed_tolerance,
            friction: self.friction,
            clearance: self.clearance,
            nodes: self.nodes,
            ..Default::default()
        }
    }

    /// The free coefficients as vectors.
    pub fn free_coefficients(&self) -> Vec<nalgebra::SVector<f64, 4>> {
        self.free
            .iter()
            .map(|r| nalgebra::SVector::<f64, 4>::from_column_slice(r))
            .collect()
    }

    /// The stored form of an optimised gait.
    pub fn of(
        g: &crate::robots::rabbit::gait::OptimisedGait,
        spec: &crate::robots::rabbit::gait::GaitSpec,
    ) -> Self {
        Self {
            speed: spec.speed,
            speed_tolerance: spec.speed_tolerance,
            friction: spec.friction,
            clearance: spec.clearance,
            nodes: spec.nodes,
            free: g.free.iter().map(|a| [a[0], a[1], a[2], a[3]]).collect(),
        }
    }
}

/// The gait `biped gait --scenario rabbit --speed 0.7` finds (from
/// [`crate::robots::rabbit::gait::initial_coefficients`], with the default settings), stored
/// as its output prints it; `tests/cli.rs` checks that the command reproduces it.
fn rabbit_gait_0_7() -> RabbitGait {
    RabbitGait {
        speed: 0.7,
        speed_tolerance: 1e-3,
        friction: 0.6,
        clearance: 0.03,
        nodes: 60,
        free: RABBIT_GAIT_0_7.to_vec(),
    }
}

/// The free coefficients of [`rabbit_gait_0_7`].
const RABBIT_GAIT_0_7: [[f64; 4]; 3] = [
    [
        3.2064415205498418,
        3.462211620396128,
        -0.01142142950867489,
        -1.1354304943920184,
    ],
    [
        3.080360341381106,
        3.747593088663237,
        0.017478846996913003,
        -0.8144672755309208,
    ],
    [
        3.038396084023884,
        3.7391486044821614,
        -0.18131839388275875,
        -0.4469947800248529,
    ],
];

impl RabbitScenario {
    /// RABBIT with the parameters of FROST's `five_link_walker.urdf`.
    pub fn rabbit() -> Self {
        Self {
            name: "rabbit".into(),
            description: "RABBIT, the five-link biped (Chevallereau et al. 2003): FROST's five_link_walker.urdf parameters; an optimised HZD gait at 0.7 m/s held by the finite-time decoupling feedback; the initial state a push off the gait's fixed point".into(),
            robot: "rabbit".into(),
            model: Default::default(),
            gait: Some(rabbit_gait_0_7()),
            controller: ControllerParams::default(),
            simulation: SimConfig::default(),
            initial: RabbitInitial::default(),
            observer: Default::default(),
            plant: Plant::default(),
        }
    }

    /// What a file that names only `robot = "rabbit"` describes: [`Self::rabbit`] under the
    /// name `"custom"`.
    pub fn custom() -> Self {
        Self {
            name: custom_name(),
            description: String::new(),
            ..Self::rabbit()
        }
    }

    /// Checks every part, naming the offending field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.robot != "rabbit" {
            return Err(ScenarioError::WrongRobot {
                expected: "rabbit",
                found: self.robot.clone(),
            });
        }
        self.model.validate()?;
        if let Some(g) = &self.gait {
            // The optimiser's own checks: every run derives the zero dynamics from them.
            g.spec().validate().map_err(|e| {
                ScenarioError::Model(ModelError::InvalidParameter {
                    field: match e.field {
                        "speed" => "gait.speed",
                        "speed_tolerance" => "gait.speed_tolerance",
                        "friction" => "gait.friction",
                        "clearance" => "gait.clearance",
                        "nodes" => "gait.nodes",
                        other => other,
                    },
                    value: e.value,
                    reason: e.reason,
                })
            })?;
        }
        self.virtual_constraints()?;
        self.controller.validate()?;
        self.simulation.validate()?;
        self.observer.validate()?;
        for (i, v) in self.initial.estimate_error.iter().enumerate() {
            if !v.is_finite() {
                return Err(ScenarioError::Model(ModelError::InvalidState {
                    what: "initial".into(),
                    field: "estimate_error",
                    value: *v,
                    reason: format!("component {i} must be finite"),
                }));
            }
        }
        for (i, v) in self.initial.offset.iter().enumerate() {
            if !v.is_finite() {
                return Err(ScenarioError::Model(ModelError::InvalidState {
                    what: "initial".into(),
                    field: "offset",
                    value: *v,
                    reason: format!("component {i} must be finite"),
                }));
            }
        }
        if let Some(x) = self.initial_state()? {
            let robot = self.robot_model()?;
            use crate::robots::Robot;
            robot.validate_state(&x, "initial")?;
            physically_possible(&robot, &x, "offset")?;
            // The run starts with the impact: the posture must be in double support.
            let pose = robot.pose(&x, &mut ());
            let bad = |value: f64, reason: String| {
                Err(ScenarioError::Model(ModelError::InvalidState {
                    what: "initial".into(),
                    field: "offset",
                    value,
                    reason,
                }))
            };
            if pose.swing_foot_height.abs() > 1e-9 {
                return bad(
                    pose.swing_foot_height,
                    format!(
                        "leaves the swing foot {:.4} m above the ground: no double-support posture (the swing knee is more than a shin above the ground; the value is the foot's height, m)",
                        pose.swing_foot_height
                    ),
                );
            }
            if pose.step_length <= 0.0 {
                return bad(
                    pose.step_length,
                    "puts the swing foot behind the stance foot: no foot strike (the value is the step length, m)".into(),
                );
            }
        }
        Ok(())
    }

    /// The gait's zero dynamics (on the scenario's phase nodes) and their periodic orbit;
    /// `None` without a gait.
    pub fn zero_dynamics(
        &self,
    ) -> Result<
        Option<(
            crate::robots::rabbit::hzd::ZeroDynamics,
            crate::robots::rabbit::hzd::ZeroDynamicsOrbit,
        )>,
        ScenarioError,
    > {
        let (Some(vc), Some(g)) = (self.virtual_constraints()?, &self.gait) else {
            return Ok(None);
        };
        let zd = vc.zero_dynamics(g.nodes)?;
        let orbit = zd.orbit().ok_or_else(|| {
            ScenarioError::Hzd(crate::robots::rabbit::hzd::HzdError::NotMonotone {
                reason: "the gait's zero dynamics have no periodic orbit whose step completes"
                    .into(),
            })
        })?;
        Ok(Some((zd, orbit)))
    }

    /// The gait's fixed point on the impact surface (just before the impact); `None` without a
    /// gait.
    pub fn fixed_point(&self) -> Result<Option<crate::robots::rabbit::RabbitState>, ScenarioError> {
        Ok(self
            .zero_dynamics()?
            .map(|(zd, orbit)| zd.pre_impact_state(&orbit)))
    }

    /// The initial state: [`Self::fixed_point`] moved by `initial.offset` on the impact
    /// surface ([`RabbitInitial`]); `None` without a gait.
    pub fn initial_state(
        &self,
    ) -> Result<Option<crate::robots::rabbit::RabbitState>, ScenarioError> {
        use crate::robots::Robot;
        let Some(x) = self.fixed_point()? else {
            return Ok(None);
        };
        let robot = self.robot_model()?;
        let mut z = robot.section_coordinates(&x);
        for (zi, d) in z.iter_mut().zip(self.initial.offset) {
            *zi += d;
        }
        Ok(Some(robot.state_on_section(&z)))
    }

    /// The initial estimate of the initial state `x0`: the joints' angles and rates as they
    /// are, `ψ` and `ψ̇` off by `initial.estimate_error`.
    pub fn initial_estimate(
        &self,
        x0: &crate::robots::rabbit::RabbitState,
    ) -> crate::robots::rabbit::RabbitState {
        let mut x = *x0;
        x[9] += self.initial.estimate_error[0];
        x[4] += self.initial.estimate_error[1];
        x
    }

    /// The feedback controller on the model and the gait.
    pub fn controller(&self) -> Result<crate::control::rabbit::RabbitController, ScenarioError> {
        let vc = self
            .virtual_constraints()?
            .ok_or(ScenarioError::NoRabbitGait)?;
        Ok(crate::control::rabbit::RabbitController::new(
            crate::robots::rabbit::RabbitModel::new(self.model.clone())?,
            vc,
            self.controller,
        )?)
    }

    /// The closed loop for a feedback path: the robot, the feedback controller holding the
    /// gait's virtual constraints, the true state or one of [`RABBIT_OBSERVERS`]
    /// ([`RobotScenario::prepare`]).
    pub fn closed_loop(
        &self,
        feedback: RabbitFeedback,
    ) -> Result<ClosedLoop<crate::robots::rabbit::Rabbit>, ScenarioError> {
        Ok(self.prepare(feedback)?.closed_loop())
    }

    /// The gait's virtual constraints, if the scenario has a gait.
    pub fn virtual_constraints(
        &self,
    ) -> Result<Option<crate::robots::rabbit::hzd::VirtualConstraints>, ScenarioError> {
        let Some(g) = &self.gait else {
            return Ok(None);
        };
        let model = crate::robots::rabbit::RabbitModel::new(self.model.clone())?;
        let (vc, _) = crate::robots::rabbit::hzd::impact_invariant(&model, &g.free_coefficients())?;
        Ok(Some(vc))
    }

    /// The robot.
    pub fn robot_model(&self) -> Result<crate::robots::rabbit::Rabbit, ScenarioError> {
        Ok(crate::robots::rabbit::Rabbit::new(
            crate::robots::rabbit::RabbitModel::new(self.model.clone())?,
        ))
    }
}

/// What preparing a RABBIT scenario derives: its gait's virtual constraints, their zero
/// dynamics (on the gait's phase nodes) and the zero dynamics' periodic orbit.
#[derive(Clone, Debug)]
pub struct RabbitDerived {
    /// The gait's virtual constraints.
    pub virtual_constraints: crate::robots::rabbit::hzd::VirtualConstraints,
    /// Their zero dynamics.
    pub zero_dynamics: crate::robots::rabbit::hzd::ZeroDynamics,
    /// The zero dynamics' periodic orbit.
    pub orbit: crate::robots::rabbit::hzd::ZeroDynamicsOrbit,
}

impl RobotScenario for RabbitScenario {
    type Robot = crate::robots::rabbit::Rabbit;
    type Estimators = RabbitObserverSettings;
    type Derived = RabbitDerived;
    const ROBOT: &'static str = "rabbit";

    fn name(&self) -> &str {
        &self.name
    }
    fn simulation(&self) -> &SimConfig {
        &self.simulation
    }
    fn simulation_mut(&mut self) -> &mut SimConfig {
        &mut self.simulation
    }
    fn default_feedback(&self) -> RabbitFeedback {
        FeedbackPath::TrueState
    }

    /// The robot, the feedback controller holding the gait's virtual constraints, the
    /// estimator from the initial state with `initial.estimate_error`; a scenario without a
    /// gait is refused ([`ScenarioError::NoRabbitGait`]).
    fn prepare(&self, feedback: RabbitFeedback) -> Result<Prepared<Self>, ScenarioError> {
        self.validate()?;
        let (Some(virtual_constraints), Some((zero_dynamics, orbit))) =
            (self.virtual_constraints()?, self.zero_dynamics()?)
        else {
            return Err(ScenarioError::NoRabbitGait);
        };
        let x0 = self.initial_state()?.ok_or(ScenarioError::NoRabbitGait)?;
        let model = self.robot_model()?;
        let controller = crate::control::rabbit::RabbitController::new(
            model.model().clone(),
            virtual_constraints.clone(),
            self.controller,
        )?;
        let plant = match self.plant.is_nominal() {
            true => model.clone(),
            false => crate::robots::rabbit::Rabbit::new(crate::robots::rabbit::RabbitModel::new(
                plant_params(&self.plant, &self.model, self.simulation.sensor.seed)?,
            )?),
        };
        let parts = Parts {
            plant,
            model,
            start: StartAt::BeforeImpact,
            x0,
            x_hat0: self.initial_estimate(&x0),
            derived: RabbitDerived {
                virtual_constraints,
                zero_dynamics,
                orbit,
            },
        };
        Prepared::assemble(
            self.clone(),
            feedback,
            &self.observer,
            parts,
            Box::new(controller),
        )
    }
}

/// A scenario of any registered robot (`crate::robots::ROBOTS`).
#[derive(Debug, Clone)]
pub enum AnyScenario {
    /// The paper's three-link biped.
    ThreeLink(Box<crate::scenario::Scenario>),
    /// The passive compass gait.
    CompassGait(Box<crate::scenario::CompassGaitScenario>),
    /// RABBIT, the five-link biped (model, gait, feedback controller, estimators).
    Rabbit(Box<crate::scenario::RabbitScenario>),
}
