//! RABBIT's estimators (issue 16 item 4): the torso's absolute angle `ψ` and rate `ψ̇` from the
//! four joint encoders, behind [`super::StateObserver`]`<`[`crate::robots::rabbit::Rabbit`]`>`.
//!
//! * [`observability`]: observer 1's map generalised to four joints and its determinant along
//!   the optimised gait;
//! * [`smo`]: the paper's first observer (twisting, eqs. 16-27) on RABBIT;
//! * [`high_gain`]: the high-gain observer from the angles only, on the same map;
//! * [`geometry`]: `ψ` from the joint angles when both feet are on flat ground (the relation
//!   `ekf-geometry` uses at each contact, in closed form);
//! * [`benchmark`]: the sensor benchmark on RABBIT.
//!
//! RABBIT's EKF is the one filter of every robot, [`super::ekf::Ekf`] on RABBIT
//! ([`crate::robots::rabbit::estimators::RabbitEkf`]). What is shared with the three-link
//! robot's estimators is reused, not copied: the general model pieces of [`super::generic`],
//! the sensor's noise model ([`super::ekf::MeasurementNoise`]), the twisting gain and the
//! implicit sign of [`super::common`].

pub mod benchmark;
pub mod geometry;
pub mod high_gain;
pub mod observability;
pub mod smo;
