//! Physical parameters of RABBIT, the five-link planar biped (Chevallereau et al., "RABBIT: a
//! testbed for advanced control theory", IEEE Control Systems Magazine 23(5), 2003), in the
//! values of FROST's `example/rabbit/urdf/five_link_walker.urdf` (ayonga/frost-dev, commit
//! 2201711), which are those of Westervelt, Grizzle & Koditschek, "Hybrid zero dynamics of
//! planar biped walkers", IEEE TAC 48(1), 2003. `docs/decisions.md` §23 says where each value
//! comes from and where the sources disagree.

use serde::{Deserialize, Serialize};

pub use crate::robots::ModelError;

/// RABBIT's physical parameters: a torso, two identical thighs (femurs) and two identical shins
/// (tibias), point feet, four actuated joints (two hips, two knees). Every inertia is about the
/// link's own centre of mass (as in a URDF `<inertial>`); every centre of mass lies on its
/// link's axis at the given distance from the link's upper joint (the hip for the torso and the
/// thighs, the knee for the shins). `Default` is FROST's `five_link_walker.urdf`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RabbitParams {
    /// `M_T`: mass of the torso (kg).
    pub torso_mass: f64,
    /// `I_T`: inertia of the torso about its centre of mass (kg·m²).
    pub torso_inertia: f64,
    /// `p_MT`: distance from the hip up to the torso's centre of mass (m).
    pub torso_com: f64,
    /// `l_T`: length of the torso, hip to top (m); only used for drawing and the fall test.
    pub torso_length: f64,
    /// `M_f`: mass of each thigh (kg).
    pub thigh_mass: f64,
    /// `I_f`: inertia of each thigh about its centre of mass (kg·m²).
    pub thigh_inertia: f64,
    /// `p_Mf`: distance from the hip down to a thigh's centre of mass (m).
    pub thigh_com: f64,
    /// `l_f`: length of each thigh, hip to knee (m).
    pub thigh_length: f64,
    /// `M_t`: mass of each shin (kg).
    pub shin_mass: f64,
    /// `I_t`: inertia of each shin about its centre of mass (kg·m²).
    pub shin_inertia: f64,
    /// `p_Mt`: distance from the knee down to a shin's centre of mass (m).
    pub shin_com: f64,
    /// `l_t`: length of each shin, knee to foot (m).
    pub shin_length: f64,
    /// `J`: inertia of each motor's rotor (kg·m²), reflected on its joint as `N² J`
    /// (`docs/decisions.md` §23).
    pub rotor_inertia: f64,
    /// `N`: gear ratio of every joint's actuator (dimensionless).
    pub gear_ratio: f64,
    /// Bound on each joint torque (N·m), for the gait and the controller of later work.
    pub torque_limit: f64,
    /// `g`: gravitational acceleration (m/s²).
    pub g: f64,
}

impl Default for RabbitParams {
    fn default() -> Self {
        Self {
            torso_mass: 12.0,
            torso_inertia: 1.33,
            torso_com: 0.24,
            torso_length: 0.63,
            thigh_mass: 6.8,
            thigh_inertia: 0.47,
            thigh_com: 0.11,
            thigh_length: 0.4,
            shin_mass: 3.2,
            shin_inertia: 0.2,
            shin_com: 0.24,
            shin_length: 0.4,
            rotor_inertia: 3.32e-4,
            gear_ratio: 50.0,
            torque_limit: 150.0,
            g: 9.81,
        }
    }
}

impl RabbitParams {
    /// Refuses physically impossible values, naming the field, the value and the reason.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |field: &'static str, value: f64, reason: &str| {
            Err(ModelError::InvalidParameter {
                field,
                value,
                reason: reason.to_string(),
            })
        };
        let positive = [
            ("torso_mass", self.torso_mass),
            ("torso_length", self.torso_length),
            ("thigh_mass", self.thigh_mass),
            ("thigh_length", self.thigh_length),
            ("shin_mass", self.shin_mass),
            ("shin_length", self.shin_length),
            ("gear_ratio", self.gear_ratio),
            ("torque_limit", self.torque_limit),
            ("g", self.g),
        ];
        for (field, value) in positive {
            if !value.is_finite() {
                return bad(field, value, "must be finite");
            }
            if value <= 0.0 {
                return bad(field, value, "must be > 0");
            }
        }
        // A link may be a point mass on its axis (zero inertia about its centre of mass), and
        // the robot without rotors is a model researchers use: both are accepted.
        let nonneg = [
            ("torso_inertia", self.torso_inertia),
            ("torso_com", self.torso_com),
            ("thigh_inertia", self.thigh_inertia),
            ("thigh_com", self.thigh_com),
            ("shin_inertia", self.shin_inertia),
            ("shin_com", self.shin_com),
            ("rotor_inertia", self.rotor_inertia),
        ];
        for (field, value) in nonneg {
            if !value.is_finite() {
                return bad(field, value, "must be finite");
            }
            if value < 0.0 {
                return bad(field, value, "must be >= 0");
            }
        }
        for (field, s, link, l_name, l) in [
            (
                "torso_com",
                self.torso_com,
                "the torso",
                "torso_length",
                self.torso_length,
            ),
            (
                "thigh_com",
                self.thigh_com,
                "a thigh",
                "thigh_length",
                self.thigh_length,
            ),
            (
                "shin_com",
                self.shin_com,
                "a shin",
                "shin_length",
                self.shin_length,
            ),
        ] {
            if s > l {
                return bad(
                    field,
                    s,
                    &format!("centre of mass outside {link}: must be <= {l_name} = {l} m"),
                );
            }
        }
        Ok(())
    }

    /// Length of a straight leg, hip to foot (m).
    pub fn leg_length(&self) -> f64 {
        self.thigh_length + self.shin_length
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.torso_mass + 2.0 * (self.thigh_mass + self.shin_mass)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid() {
        RabbitParams::default().validate().unwrap();
    }

    #[test]
    fn a_negative_mass_is_refused_by_name() {
        let p = RabbitParams {
            shin_mass: -1.0,
            ..Default::default()
        };
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "invalid parameter `shin_mass` = -1: must be > 0"
        );
    }

    #[test]
    fn a_centre_of_mass_off_its_link_is_refused() {
        let p = RabbitParams {
            thigh_com: 0.5,
            ..Default::default()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("thigh_com") && e.contains("thigh_length"), "{e}");
    }
}
