//! The hybrid, sampled-data closed loop (eq. 7 with the controller of section III and an
//! observer of section IV), with outcomes reported as values.
//!
//! Generic over the [`Robot`](crate::robots::Robot) (the three-link biped by default). The
//! plant is integrated by an error-controlled Dormand-Prince 5(4) method with dense output; the
//! impact is the upward zero crossing of the robot's guard (for the three-link biped `δ2 + ψ -
//! (δ2f + ψ_d)`) with the swing foot ahead of the stance foot, located by root finding on the
//! dense output. The observer and controller run at a fixed sample rate with zero-order hold;
//! the foot contact is sensed at once (a contact switch, so the sampling clock restarts at each
//! impact) or at the next sample ([`ContactSensing`]).
//!
//! The files, by concept: `config.rs` the run's settings ([`SimConfig`]); `closed_loop.rs` the
//! loop ([`ClosedLoop`], [`Feedback`]) and its entry points; `run.rs` one run in phases (start,
//! sample, hold, impact), each ending the run with a `Stop` that one `finish` turns into the
//! [`RunSummary`]; `hold.rs` the plant over one hold; `record.rs` what a run hands its
//! [`SimHooks`]; `outcome.rs` how it ended; `dopri.rs` the integrator; `sensor.rs` the encoders.

mod closed_loop;
mod config;
pub mod dopri;
mod hold;
mod outcome;
mod record;
mod run;
pub(crate) mod sensor;

pub use closed_loop::{ClosedLoop, Feedback};
pub use config::{Guard, SimConfig, StartAt};
pub use dopri::{DensePolynomial, DenseStep, Dopri5, IntegrationFailure, Tolerances};
pub use outcome::{Outcome, RunSummary};
pub use record::{LimitCycle, NoHooks, Recorder, Sample, SimHooks, StepRecord};
pub use sensor::{ContactSensing, Sensor, SensorConfig, VelocitySource};
