//! The observer registry: every observer of the crate, by name. The CLI's `--observer` values,
//! the JSON names, the claim ids and the figure labels all come from here, so adding an
//! observer is its module, one line in [`OBSERVERS`] and its scenario section
//! ([`crate::scenario::ObserverSettings`]).

use super::StateObserver;
use crate::robots::three_link::StateVector;
use crate::scenario::{Scenario, ScenarioError};

/// What an observer reads from the robot's encoders.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Measures {
    /// Joint angles only.
    JointAngles,
    /// Joint angles and joint velocities.
    JointAnglesAndVelocities,
}

impl Measures {
    /// Words for reports.
    pub fn describe(self) -> &'static str {
        match self {
            Measures::JointAngles => "joint angles",
            Measures::JointAnglesAndVelocities => "joint angles and velocities",
        }
    }
}

/// Builds a registered observer from a scenario and an initial estimate (just before an
/// impact).
pub type BuildObserver =
    fn(&Scenario, &StateVector) -> Result<Box<dyn StateObserver>, ScenarioError>;

/// One registered observer.
#[derive(Clone, Copy)]
pub struct ObserverEntry {
    /// Its name: the CLI's `--observer` value, the scenario's `feedback`, the JSON name.
    pub name: &'static str,
    /// Prefix of its claim ids in `claims.json` (`observer1_...`).
    pub claim_id: &'static str,
    /// Its label in figures and reports ("observer 1").
    pub label: &'static str,
    /// One line: what it is and where it comes from.
    pub description: &'static str,
    /// What it reads.
    pub measures: Measures,
    /// Its gains' section in a scenario file.
    pub section: &'static str,
    /// The built-in scenario it is checked on (by the shared observer harness,
    /// `tests/observers.rs`).
    pub scenario: &'static str,
    /// Its constructor.
    pub build: BuildObserver,
}

impl std::fmt::Debug for ObserverEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObserverEntry")
            .field("name", &self.name)
            .field("measures", &self.measures)
            .finish_non_exhaustive()
    }
}

impl PartialEq for ObserverEntry {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}
impl Eq for ObserverEntry {}

/// Every observer of the three-link biped, in the order reports list them.
pub static OBSERVERS: &[&ObserverEntry] = &[
    &super::twisting::ENTRY,
    &super::twisting::ENTRY_ADAPTIVE,
    &super::step_by_step::ENTRY,
    &super::high_gain::ENTRY,
    &super::ekf::ENTRY,
    &super::ekf::ENTRY_GEOMETRY,
];

/// The observer registered as `name`.
pub fn find(name: &str) -> Option<&'static ObserverEntry> {
    OBSERVERS.iter().copied().find(|e| e.name == name)
}

/// The registered names, for error messages and `--help`.
pub fn names() -> Vec<&'static str> {
    OBSERVERS.iter().map(|e| e.name).collect()
}
