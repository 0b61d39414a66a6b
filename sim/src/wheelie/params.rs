//! The wheelie's parameters: the `wheelie` section of the robot file.
//!
//! The thesis' Table 2.1 (`crate::params::ModelParams`, from the robot file's `params`) has
//! what the frontal model needs (`m, h, l, c, b, m_b, h_b, I_b`); the wheelie needs more (chapter 6 is missing from our copy), so every value here is
//! chosen and its reasoning written beside it, in this file and in
//! `missions/robots/passol-wheelie.ron`. The lead merges the section into the robot file;
//! until then it is loaded from its own file with [`WheelieParams::from_ron_str`].

use serde::{Deserialize, Serialize};

/// The tyre's resistance to pivoting about the vertical through the rear contact.
///
/// A contact patch of radius `a` pressed with a uniform pressure by the normal force `N`
/// resists pivoting with a Coulomb torque `(2/3) mu N a`; the model regularises the sign
/// function with `tanh(omega_n / omega_eps)` so the equations stay smooth for the
/// integrator (a pivot rate well below `omega_eps` meets a viscous-like resistance).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScrubParams {
    /// Tyre-ground friction coefficient `mu` (dry asphalt or concrete: 0.7–0.9).
    pub mu: f64,
    /// Contact patch radius `a`, m (a 20-inch tyre at 1–2 bar under 600 N: 1–1.5 cm).
    pub patch_radius_m: f64,
    /// Regularisation rate `omega_eps`, rad/s (the slip law `tanh(omega_n / omega_eps)`;
    /// with [`ScrubParams::stick`] it is used only by [`crate::wheelie::WheelieModel::scrub_torque`],
    /// the stateless slip law).
    pub rate_eps_rad_s: f64,
    /// The stick phase: a torsional bristle (a LuGre-type model) with a breakaway torque
    /// above the kinetic one (`docs/wheelie.md` §1). `None`: the stateless `tanh` slip law
    /// alone (no stick: a torque below the limit still creeps).
    #[serde(default)]
    pub stick: Option<StickParams>,
}

/// The tyre's stick phase about the vertical: a torsional bristle of deflection `z`
/// (the LuGre model of Canudas de Wit et al., 1995, about the vertical).
///
/// Scrub torque on the tyre `tau_s = -(sigma_0 z + sigma_1 z')` with the pivot rate `w`
/// and the bristle law `z' = w - |w| sigma_0 z / g(w)`,
/// `g(w) = tau_k + (tau_b - tau_k) e^{-(w/w_s)^2}` (Stribeck), `tau_k = (2/3) mu N a` the
/// kinetic torque and `tau_b = breakaway_ratio tau_k` the breakaway torque. Under a
/// steady torque below `tau_b` the tyre sticks (`w = 0`, `z = tau / sigma_0`, no creep);
/// sliding steadily, `z' = 0` and the torque is `g(w) -> tau_k`. Dissipative while
/// `|sigma_0 z| <= g(w)`: with `a = sigma_0 z / g`,
/// `d/dt (T + V + sigma_0 z^2 / 2) = -sigma_1 w^2 (1 - sign(w) a) - |w| g a^2 <= 0`
/// (`docs/wheelie.md` §1; checked numerically by `sim/tests/wheelie_plant.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StickParams {
    /// Breakaway over kinetic torque, `tau_b / tau_k` (rubber on dry concrete: static
    /// friction 1.2–1.3 times the kinetic).
    pub breakaway_ratio: f64,
    /// Torsional stiffness `sigma_0` of the stuck tyre about the vertical, N·m/rad (the
    /// carcass twist and the tread's shear; a scooter tyre: a few hundred).
    pub torsional_stiffness_nm_rad: f64,
    /// Damping `sigma_1` of the bristle, N·m·s/rad (acts on `z'`: in steady sliding
    /// `z' = 0` and it adds nothing).
    pub damping_nm_s_rad: f64,
    /// Stribeck rate `w_s`, rad/s: the pivot rate over which the breakaway torque falls to
    /// the kinetic one.
    pub stribeck_rate_rad_s: f64,
}

/// The wheelie's parameters (what Table 2.1 does not give), each with its reasoning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelieParams {
    /// Rear wheel radius `r`, m. The robot is built on a Yamaha Passol (2002) electric
    /// scooter: wheelbase 1,040 mm (Table 2.1: b = 1.06 m), tyres 60/100-12, so
    /// `r = (12 × 25.4 mm + 2 × 60 mm) / 2 = 212 mm` (unloaded; the same value is in the
    /// robot file's encoder and drive sections).
    pub wheel_radius_m: f64,
    /// Rear wheel mass `m_w`, kg (a 20-inch wheel with tyre and sprocket: 1.5–2.5 kg). Part
    /// of Table 2.1's `m`: the frame gets `m - m_w`.
    pub wheel_mass_kg: f64,
    /// Rear wheel spin inertia `I_w`, kg m²: about `0.8 m_w r²` (rim and tyre carry most
    /// of the mass).
    pub wheel_spin_inertia_kg_m2: f64,
    /// Rear wheel diametral inertia, kg m²: half the spin inertia (thin disc).
    pub wheel_diametral_inertia_kg_m2: f64,
    /// Frame inertia about its own centre of mass along the frame's axes (roll, pitch,
    /// yaw), kg m². Table 2.1 treats the bicycle as a point mass; these use radii of
    /// gyration 0.15, 0.30, 0.28 m (a uniform box the frame's size, 1.06 × 0.3 × 0.8 m,
    /// gives 0.25, 0.38, 0.32 m; batteries and motors sit near the centre of mass).
    pub frame_inertia_kg_m2: [f64; 3],
    /// Horizontal distance from the rear contact to the balancer joint (both wheels
    /// down), m. Chosen equal to `c`: the balancer sits over the bicycle's centre of mass,
    /// as the frontal model (2.30) assumes frame and balancer in one frontal plane.
    pub balancer_joint_forward_m: f64,
    /// Balancer inertia about its own arm axis, kg m² (a compact mass on a rod: a quarter
    /// of `I_b`). The second, sagittal axis crosses the first at the joint (a gimbal), so
    /// the pitch arm of the balancer is the same `h_b` as its roll arm.
    pub balancer_axial_inertia_kg_m2: f64,
    /// Position of the balancer's moving mass along its arm during the wheelie, m from
    /// the joint (the linear stage of the flywheel balancer, chapter 5: 0 is the
    /// "centre", the robot file's `flywheel.shift_out_m` = 0.25 m is Table 2.1's
    /// balancer). A design choice, `docs/wheelie.md` §3.1: with the mass out the wheelie's
    /// frontal block has a right-half-plane zero just below its slow unstable pole and
    /// its region of attraction is 0.3°; at the centre the balancer is a reaction wheel
    /// and the region is 5° (80 N·m).
    pub balancer_shift_m: f64,
    /// The balancer's moving mass, kg (the robot file's `flywheel.moving_mass_kg`:
    /// `m_b h_b / 0.25 m`, so that the fixed part is balanced on the joint).
    pub balancer_moving_mass_kg: f64,
    /// Torque limit of the balancer's roll axis, N·m: the robot file's
    /// `limits.tau_b_max` (80 N·m, a 200 W class motor through a ~100:1 reduction).
    pub tau_b_max_nm: f64,
    /// Torque limit of the second (sagittal) balancer axis, N·m: the same actuator as
    /// the roll axis is assumed.
    pub tau_b2_max_nm: f64,
    /// Rear wheel force the wheelie needs the drive to deliver, N. Lift-off needs a
    /// forward acceleration of about `g c_tot / h_tot` (the front normal force is zero
    /// when the inertial moment `M a h_tot` balances the weight's `M g c_tot`): about
    /// 7.4 m/s², 456 N with the balancer's mass at the centre. The tyre's grip bounds it
    /// at `mu N` = 0.8 × 604 N = 483 N (the front unloaded, the whole weight on the
    /// rear tyre): 480 N, 102 N·m at the 0.212 m wheel. This is what a wheelie drive
    /// needs (a geared hub motor); the robot file's `limits.f_r_max` is what the drive
    /// fitted gives, and the feasibility check uses the smaller of the two.
    pub rear_force_max_n: f64,
    /// Largest travel of the balancer's roll axis from the frame, rad (mechanical stops).
    pub beta_max_rad: f64,
    /// Largest travel of the second axis, rad (mechanical stops).
    pub beta2_max_rad: f64,
    /// The tyre's pivoting resistance.
    pub scrub: ScrubParams,
    /// Power limit of each balancer axis's drive, W (the amplifier's output; both axes
    /// the same actuator). The robot file's `limits.tau_b_power_max_w`; see
    /// [`crate::drive`].
    #[serde(default = "default_balancer_power_w")]
    pub balancer_power_max_w: f64,
    /// No-load speed of each balancer axis at its joint, rad/s (the motor's no-load speed
    /// over the gear ratio). The robot file's `limits.beta_dot_no_load_rad_s`.
    #[serde(default = "default_balancer_no_load")]
    pub balancer_no_load_speed_rad_s: f64,
}

/// The robot file's balancer power limit (passol.ron `limits.tau_b_power_max_w`), W.
fn default_balancer_power_w() -> f64 {
    400.0
}

/// The robot file's balancer no-load speed (passol.ron `limits.beta_dot_no_load_rad_s`),
/// rad/s.
fn default_balancer_no_load() -> f64 {
    25.0
}

impl WheelieParams {
    /// The roll axis's (`beta`) drive: torque, power and no-load speed.
    pub fn beta_drive(&self) -> crate::drive::DriveLimits {
        crate::drive::DriveLimits {
            torque_max_nm: self.tau_b_max_nm,
            power_max_w: self.balancer_power_max_w,
            no_load_speed_rad_s: self.balancer_no_load_speed_rad_s,
        }
    }

    /// The second (sagittal) axis's (`beta2`) drive: the same actuator.
    pub fn beta2_drive(&self) -> crate::drive::DriveLimits {
        crate::drive::DriveLimits {
            torque_max_nm: self.tau_b2_max_nm,
            ..self.beta_drive()
        }
    }
}

/// An error in the wheelie section.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// The RON text does not parse or does not match the section's fields.
    #[error("wheelie parameters: {0}")]
    Parse(#[from] ron::error::SpannedError),
    /// A value is out of its physical range.
    #[error("wheelie parameter `{name}` = {value}: {reason}")]
    Invalid {
        /// Field name.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
}

impl WheelieParams {
    /// Parse a `wheelie` section from RON text and check every value's range.
    pub fn from_ron_str(text: &str) -> Result<Self, ParamsError> {
        let p: WheelieParams = ron::from_str(text)?;
        p.validate()?;
        Ok(p)
    }

    /// Check that every value is finite and in its physical range.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let positive: [(&'static str, f64); 16] = [
            ("wheel_radius_m", self.wheel_radius_m),
            ("wheel_mass_kg", self.wheel_mass_kg),
            ("wheel_spin_inertia_kg_m2", self.wheel_spin_inertia_kg_m2),
            (
                "wheel_diametral_inertia_kg_m2",
                self.wheel_diametral_inertia_kg_m2,
            ),
            ("frame_inertia_kg_m2[0]", self.frame_inertia_kg_m2[0]),
            ("frame_inertia_kg_m2[1]", self.frame_inertia_kg_m2[1]),
            ("frame_inertia_kg_m2[2]", self.frame_inertia_kg_m2[2]),
            (
                "balancer_axial_inertia_kg_m2",
                self.balancer_axial_inertia_kg_m2,
            ),
            ("balancer_moving_mass_kg", self.balancer_moving_mass_kg),
            ("tau_b_max_nm", self.tau_b_max_nm),
            ("tau_b2_max_nm", self.tau_b2_max_nm),
            ("rear_force_max_n", self.rear_force_max_n),
            ("beta_max_rad", self.beta_max_rad),
            ("beta2_max_rad", self.beta2_max_rad),
            ("balancer_power_max_w", self.balancer_power_max_w),
            (
                "balancer_no_load_speed_rad_s",
                self.balancer_no_load_speed_rad_s,
            ),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamsError::Invalid {
                    name,
                    value,
                    reason: "must be a finite number greater than zero",
                });
            }
        }
        let non_negative: [(&'static str, f64); 5] = [
            ("balancer_joint_forward_m", self.balancer_joint_forward_m),
            ("balancer_shift_m", self.balancer_shift_m),
            ("scrub.mu", self.scrub.mu),
            ("scrub.patch_radius_m", self.scrub.patch_radius_m),
            ("scrub.rate_eps_rad_s", self.scrub.rate_eps_rad_s),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamsError::Invalid {
                    name,
                    value,
                    reason: "must be a finite number, zero or more",
                });
            }
        }
        if self.scrub.mu > 0.0 && self.scrub.rate_eps_rad_s <= 0.0 {
            return Err(ParamsError::Invalid {
                name: "scrub.rate_eps_rad_s",
                value: self.scrub.rate_eps_rad_s,
                reason: "must be greater than zero when scrub.mu is",
            });
        }
        if let Some(st) = &self.scrub.stick {
            let fields: [(&'static str, f64); 4] = [
                ("scrub.stick.breakaway_ratio", st.breakaway_ratio),
                (
                    "scrub.stick.torsional_stiffness_nm_rad",
                    st.torsional_stiffness_nm_rad,
                ),
                ("scrub.stick.damping_nm_s_rad", st.damping_nm_s_rad),
                ("scrub.stick.stribeck_rate_rad_s", st.stribeck_rate_rad_s),
            ];
            for (name, value) in fields {
                if !(value.is_finite() && value > 0.0) {
                    return Err(ParamsError::Invalid {
                        name,
                        value,
                        reason: "must be a finite number greater than zero",
                    });
                }
            }
            if st.breakaway_ratio < 1.0 {
                return Err(ParamsError::Invalid {
                    name: "scrub.stick.breakaway_ratio",
                    value: st.breakaway_ratio,
                    reason: "the breakaway torque cannot be below the kinetic one (ratio >= 1)",
                });
            }
        }
        if self.beta2_max_rad >= std::f64::consts::FRAC_PI_2 {
            return Err(ParamsError::Invalid {
                name: "beta2_max_rad",
                value: self.beta2_max_rad,
                reason: "the second axis must stay short of ±90° (gimbal lock)",
            });
        }
        Ok(())
    }
}

/// The nominal wheelie section, as in `missions/robots/passol-wheelie.ron`.
impl Default for WheelieParams {
    fn default() -> Self {
        WheelieParams {
            wheel_radius_m: 0.212,
            wheel_mass_kg: 2.0,
            wheel_spin_inertia_kg_m2: 0.10,
            wheel_diametral_inertia_kg_m2: 0.05,
            frame_inertia_kg_m2: [1.1, 4.5, 3.9],
            balancer_joint_forward_m: 0.35,
            balancer_axial_inertia_kg_m2: 0.045,
            balancer_shift_m: 0.0,
            balancer_moving_mass_kg: 9.1432,
            tau_b_max_nm: 80.0,
            tau_b2_max_nm: 80.0,
            rear_force_max_n: 480.0,
            beta_max_rad: 1.2,
            beta2_max_rad: 1.2,
            scrub: ScrubParams {
                mu: 0.8,
                patch_radius_m: 0.01,
                rate_eps_rad_s: 0.05,
                stick: Some(StickParams {
                    breakaway_ratio: 1.25,
                    torsional_stiffness_nm_rad: 300.0,
                    damping_nm_s_rad: 37.0,
                    stribeck_rate_rad_s: 0.02,
                }),
            },
            balancer_power_max_w: default_balancer_power_w(),
            balancer_no_load_speed_rad_s: default_balancer_no_load(),
        }
    }
}
