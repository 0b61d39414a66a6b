//! The robot file: everything Draisine knows of one physical robot, in RON
//! (`missions/robots/passol.ron` is the thesis robot).
//!
//! It lives in the simulator, the lowest crate every user of the whole file reaches (the
//! behaviours, the drivers' emulator and the CLI depend on it; the engine does not): the
//! simulator reads [`Params`], [`Sensors`] and [`Flywheel`], its own; the `limits`
//! section is the engine's ([`LimitsSection`], what the checks and the clamp use); the
//! `bus` section is the drivers' (`draisine_drivers::bus`), skipped here so that the
//! simulator names nothing of the bus.
//!
//! # Units
//! SI everywhere, except angles, which a person writes: every angle field says its unit in
//! its name (`eta_deg`, `phi_max_deg`, `gyro_noise_deg_s`). The methods ending in `_rad`
//! convert. Inside the program everything is SI.
//!
//! # Parameter ranges
//! Each model parameter of Table 2.1 is a [`Param`]: a nominal `value` and its adjustable
//! `range`, written either `Rel(0.3)` (±30 % of the value, as Table 2.1 prints it) or
//! `Abs(min: 40.0, max: 60.0)`. Sweeps draw from the range; the model uses the value.
//!
//! # Validation
//! Loading goes through `draisine_engine::source`: syntax errors, unknown or missing fields and
//! wrong types are located at file:line:col. [`Robot::validate`] then returns every
//! impossible value as a [`Problem`] (the dotted path of the field, `params.m.value`, and
//! the reason), and [`load_source`] locates each at its value in the file.

use serde::{Deserialize, Serialize};

use draisine_engine::robot::{Check, load_with};
pub use draisine_engine::robot::{LimitsSection, Problem, RobotError};
use draisine_engine::source::SourceFile;

/// A robot file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Human name of the robot.
    pub name: String,
    /// The model parameters of Table 2.1 with their adjustable ranges.
    pub params: Params,
    /// Gravitational acceleration, m/s². 9.81 reproduces the printed (2.41) to all digits
    /// (MODEL-NOTES.md).
    pub g: f64,
    /// Actuator limits: the engine clamps every command to these.
    pub limits: LimitsSection,
    /// Sensor specifications (the simulator's sensor models use them).
    pub sensors: Sensors,
    /// The flywheel balancer of chapter 5 (linear motor that moves the balancer mass).
    pub flywheel: Flywheel,
    /// Rate of the control loop (the runtime's tick), Hz. The thesis robot ran at 1 kHz.
    pub control_rate_hz: f64,
    /// The wheels on the ground: rolling resistance and the brake ([`Wheels::default`]
    /// when the file has none).
    #[serde(default)]
    pub wheels: Wheels,
    /// The robot's own fault checks: the actuator residuals' time constant and thresholds
    /// ([`Monitor::default`] when the file has none).
    #[serde(default)]
    pub monitor: Monitor,
    /// How the drives and sensors sit on the CAN bus: `draisine_drivers::bus` reads and
    /// checks it; the simulator skips it.
    #[serde(default, skip_serializing)]
    pub bus: Option<serde::de::IgnoredAny>,
}

/// The adjustable range of a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Range {
    /// ± this fraction of the nominal value (Table 2.1's "±30 %" is `Rel(0.3)`).
    Rel(f64),
    /// Explicit bounds, in the parameter's unit.
    Abs {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
}

/// A model parameter: nominal value and adjustable range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Param {
    /// Nominal value (the model uses it).
    pub value: f64,
    /// Adjustable range (parameter sweeps draw from it).
    pub range: Range,
}

impl Param {
    /// The range's bounds `(min, max)` in the parameter's unit.
    pub fn bounds(&self) -> (f64, f64) {
        match self.range {
            Range::Rel(f) => {
                let a = self.value * (1.0 - f);
                let b = self.value * (1.0 + f);
                (a.min(b), a.max(b))
            }
            Range::Abs { min, max } => (min, max),
        }
    }
}

/// The parameters of Table 2.1 (Keo 2010, p. 30). Values and ranges are the table's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// `m`: bicycle total mass, kg (Table 2.1: 51.2, ±30 %).
    pub m: Param,
    /// `h`: height of the bicycle's centre of mass, m (Table 2.1: 0.42, ±30 %).
    pub h: Param,
    /// `l`: ground to balancer joint, m (Table 2.1: 0.68, ±20 %).
    pub l: Param,
    /// `c`: rear contact to centre of mass, horizontal, m (Table 2.1: 0.35, ±30 %).
    pub c: Param,
    /// `b`: wheelbase, m (Table 2.1: 1.06, ±20 %).
    pub b: Param,
    /// `eta`: head angle, degrees (Table 2.1: 65°, ±20 %). Must lie in (0°, 90°].
    pub eta_deg: Param,
    /// `Delta`: trail, m (Table 2.1: 0.12, ±20 %).
    pub delta: Param,
    /// `J_s`: steering inertia, kg·m² (Table 2.1: 0.32, ±30 %).
    pub j_s: Param,
    /// `m_b`: balancer mass, kg (Table 2.1: 10.39, ±30 %).
    pub m_b: Param,
    /// `h_b`: balancer joint to balancer centre of mass, m (Table 2.1: 0.22, ±30 %), with the
    /// flywheel balancer's mass "out" (see [`Flywheel`]).
    pub h_b: Param,
    /// `I_b`: balancer inertia about its centre of mass, kg·m² (Table 2.1: 0.18, ±30 %; the
    /// printed unit "[m]" is a typo).
    pub i_b: Param,
}

impl Params {
    /// Every parameter's name in the robot file, in Table 2.1's order: the one list that
    /// sweeps, overrides and variation files use.
    pub const NAMES: [&'static str; 11] = [
        "m", "h", "l", "c", "b", "eta_deg", "delta", "j_s", "m_b", "h_b", "i_b",
    ];

    /// Every parameter with its name, in [`Params::NAMES`]' order.
    pub fn fields(&self) -> [(&'static str, &Param); 11] {
        [
            ("m", &self.m),
            ("h", &self.h),
            ("l", &self.l),
            ("c", &self.c),
            ("b", &self.b),
            ("eta_deg", &self.eta_deg),
            ("delta", &self.delta),
            ("j_s", &self.j_s),
            ("m_b", &self.m_b),
            ("h_b", &self.h_b),
            ("i_b", &self.i_b),
        ]
    }

    /// Every parameter with its name, to change, in [`Params::NAMES`]' order.
    pub fn fields_mut(&mut self) -> [(&'static str, &mut Param); 11] {
        [
            ("m", &mut self.m),
            ("h", &mut self.h),
            ("l", &mut self.l),
            ("c", &mut self.c),
            ("b", &mut self.b),
            ("eta_deg", &mut self.eta_deg),
            ("delta", &mut self.delta),
            ("j_s", &mut self.j_s),
            ("m_b", &mut self.m_b),
            ("h_b", &mut self.h_b),
            ("i_b", &mut self.i_b),
        ]
    }

    /// The parameter named `name` (one of [`Params::NAMES`]).
    pub fn get(&self, name: &str) -> Option<&Param> {
        self.fields()
            .into_iter()
            .find(|(n, _)| *n == name)
            .map(|(_, p)| p)
    }

    /// The parameter named `name`, to change.
    pub fn get_mut(&mut self, name: &str) -> Option<&mut Param> {
        self.fields_mut()
            .into_iter()
            .find(|(n, _)| *n == name)
            .map(|(_, p)| p)
    }
}

/// Sensor specifications.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    /// The IMU.
    pub imu: Imu,
    /// The encoders.
    pub encoders: Encoders,
}

/// The inertial measurement unit (roll angle from its attitude filter, gyro rates).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Imu {
    /// Output rate, Hz.
    pub rate_hz: f64,
    /// Latency from motion to sample, s.
    pub latency_s: f64,
    /// Standard deviation of the roll angle's white noise, degrees.
    pub angle_noise_deg: f64,
    /// Constant roll angle bias, degrees.
    pub angle_bias_deg: f64,
    /// Standard deviation of the gyro's white noise, degrees/s.
    pub gyro_noise_deg_s: f64,
    /// Constant gyro bias, degrees/s.
    pub gyro_bias_deg_s: f64,
    /// Gyro full-scale range, degrees/s (readings saturate there).
    pub gyro_range_deg_s: f64,
}

/// Joint and wheel encoders.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Encoders {
    /// Sample rate of the encoder readings (drive PDOs), Hz.
    pub rate_hz: f64,
    /// Balancer joint encoder, counts per revolution of the joint.
    pub balancer_counts_per_rev: f64,
    /// Steering encoder, counts per revolution of the front wheel direction `phi`.
    pub steering_counts_per_rev: f64,
    /// Rear wheel encoder, counts per revolution of the wheel.
    pub wheel_counts_per_rev: f64,
    /// Rear wheel radius, m (turns wheel counts into distance).
    pub wheel_radius_m: f64,
    /// Linear motor position resolution, m.
    pub shift_resolution_m: f64,
}

/// The flywheel balancer of chapter 5: the balancer arm turns freely (whole turns), and a
/// linear motor moves a mass `moving_mass_kg` along it, between the joint's "centre"
/// (gravity no longer depends on `beta`: a flywheel) and "out" (a balancer: Table 2.1).
///
/// Which parameters change with the shift: `h_b` and `I_b` (the first moment
/// `m_b h_b = S0 + m_s r` and the inertia about the joint `I_b + m_b h_b² = J0 + m_s r²`,
/// where `r` is the mass's distance from the joint); `m_b` does not. The fixed part
/// (`S0`, `J0`) is derived so that at `shift_out_m` the balancer is Table 2.1's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Flywheel {
    /// Mass moved by the linear motor, kg (part of `m_b`).
    pub moving_mass_kg: f64,
    /// Position of the moving mass in flywheel mode ("centre"), m from the joint.
    pub shift_centre_m: f64,
    /// Position of the moving mass in balancer mode ("out"), m from the joint: here the
    /// balancer has Table 2.1's `h_b` and `I_b`.
    pub shift_out_m: f64,
    /// Natural frequency of the linear motor's position servo, Hz (critically damped).
    pub servo_bandwidth_hz: f64,
}

/// The wheels on the ground: what resists rolling and what stops it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Wheels {
    /// Rolling resistance coefficient `c_rr` of the tyres: the force opposing the motion
    /// is `c_rr (m + m_b) g`, over both wheels.
    pub rolling_resistance: f64,
    /// The brake's largest force at the rear contact, N. It acts on the wheel, not through
    /// the rear drive: a faulted or stuck drive still brakes.
    pub brake_force_max_n: f64,
}

impl Default for Wheels {
    /// passol.ron's values, with their sources there.
    fn default() -> Self {
        Wheels {
            rolling_resistance: 0.010,
            brake_force_max_n: 480.0,
        }
    }
}

/// The robot's own fault checks (`draisine_engine::residual`): command against response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Monitor {
    /// Time constant of the residual observers, s.
    pub residual_time_constant_s: f64,
    /// Balancer residual (torque at the joint beyond the commanded one) at which
    /// `actuator_residual` reaches 1, N·m.
    pub balancer_residual_max_nm: f64,
    /// Time constant of the rear drive's observer, s.
    pub drive_time_constant_s: f64,
    /// Drive residual (force at the rear contact beyond the commanded one) at which
    /// `actuator_residual` reaches 1, N.
    pub drive_residual_max_n: f64,
}

impl Default for Monitor {
    /// passol.ron's values, with their sources there.
    fn default() -> Self {
        Monitor {
            residual_time_constant_s: 0.05,
            balancer_residual_max_nm: 6.0,
            drive_time_constant_s: 0.5,
            drive_residual_max_n: 10.0,
        }
    }
}

/// The longest height or length of a bicycle-class robot, m (see `Robot::validate`).
const LENGTH_M: f64 = 3.0;

/// The physically sane range of the parameter `name` for a robot of this class, and what
/// it says ([`Robot::validate`]); `None` for the head angle, which its own check bounds.
fn sane_range(name: &str) -> Option<(f64, f64, &'static str)> {
    Some(match name {
        "m" => (1.0, 1000.0, "the mass must lie in [1, 1000] kg"),
        "h" | "l" => (0.0, LENGTH_M, "a height must lie in (0, 3] m"),
        "c" => (0.0, LENGTH_M, "a distance must lie in (0, 3] m"),
        "b" => (0.0, 5.0, "the wheelbase must lie in (0, 5] m"),
        "delta" => (0.0, 1.0, "the trail must lie in (0, 1] m"),
        "j_s" | "i_b" => (0.0, 100.0, "an inertia must lie in (0, 100] kg·m²"),
        "m_b" => (0.0, 1000.0, "the balancer mass must lie in (0, 1000] kg"),
        "h_b" => (0.0, LENGTH_M, "a length must lie in (0, 3] m"),
        _ => return None,
    })
}

/// A value in a message: 1e308 reads as itself, not as 309 digits.
fn shown(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// A Table 2.1 parameter whose value and whole range must lie in `(lo, hi]`
/// (`lo_open`: exclusive lower bound).
fn param(c: &mut Check<'_>, name: &str, p: &Param, lo: f64, hi: f64, what: &str) {
    let vpath = format!("params.{name}.value");
    if !c.finite(&vpath, p.value) {
        return;
    }
    if !(p.value > lo && p.value <= hi) {
        c.fail(&vpath, format!("{what}, got {}", shown(p.value)));
        return;
    }
    match p.range {
        Range::Rel(f) => {
            let rpath = format!("params.{name}.range");
            if !c.finite(&rpath, f) {
                return;
            }
            if !(0.0..1.0).contains(&f) {
                c.fail(
                    &rpath,
                    format!("a relative range must be in [0, 1), got {f}"),
                );
                return;
            }
        }
        Range::Abs { min, max } => {
            let rpath = format!("params.{name}.range");
            if !c.finite(&rpath, min) || !c.finite(&rpath, max) {
                return;
            }
            if min > max {
                c.fail(&rpath, format!("min {min} is above max {max}"));
                return;
            }
            if p.value < min || p.value > max {
                c.fail(
                    &rpath,
                    format!(
                        "range [{min}, {max}] excludes the nominal value {}",
                        p.value
                    ),
                );
                return;
            }
        }
    }
    let (a, b) = p.bounds();
    if !(a > lo && b <= hi) {
        c.fail(
            &format!("params.{name}.range"),
            format!("the range [{a}, {b}] leaves the possible values: {what}"),
        );
    }
}

impl Robot {
    /// Every impossible value, in the order of the file's sections. Empty when the robot
    /// is usable.
    pub fn validate(&self) -> Vec<Problem> {
        let mut problems = Vec::new();
        let mut c = Check {
            problems: &mut problems,
        };
        let p = &self.params;
        let inf = f64::INFINITY;
        param(&mut c, "m", &p.m, 0.0, inf, "a mass must be positive");
        param(&mut c, "h", &p.h, 0.0, inf, "a height must be positive");
        param(&mut c, "l", &p.l, 0.0, inf, "a height must be positive");
        param(&mut c, "c", &p.c, 0.0, inf, "a distance must be positive");
        param(
            &mut c,
            "b",
            &p.b,
            0.0,
            inf,
            "the wheelbase must be positive",
        );
        param(
            &mut c,
            "eta_deg",
            &p.eta_deg,
            0.0,
            90.0,
            "the head angle must lie in (0°, 90°]",
        );
        param(
            &mut c,
            "delta",
            &p.delta,
            0.0,
            inf,
            "the trail must be positive",
        );
        param(
            &mut c,
            "j_s",
            &p.j_s,
            0.0,
            inf,
            "an inertia must be positive",
        );
        param(&mut c, "m_b", &p.m_b, 0.0, inf, "a mass must be positive");
        param(&mut c, "h_b", &p.h_b, 0.0, inf, "a length must be positive");
        param(
            &mut c,
            "i_b",
            &p.i_b,
            0.0,
            inf,
            "an inertia must be positive",
        );
        // Physically sane for a robot of this class, a bicycle with a balancer (Table 2.1:
        // 51.2 kg, a 1.06 m wheelbase, a centre of mass at 0.42 m): generous bounds that
        // any two-wheeler meets (a motorcycle is 150-300 kg on a 1.5 m wheelbase, its
        // trail about 0.1 m) and that keep a typo (a 1e308 kg robot validated) out of the
        // model, whose matrices would overflow. Each value and its whole range must lie
        // in them; checked only where the value and range passed the checks above.
        for (name, q) in p.fields() {
            let Some((lo, hi, what)) = sane_range(name) else {
                continue;
            };
            if c.problems
                .iter()
                .any(|pr| pr.path.starts_with(&format!("params.{name}.")))
            {
                continue;
            }
            let (a, b) = q.bounds();
            let sane = |v: f64| v >= lo && v <= hi;
            if !sane(q.value) {
                c.fail(
                    &format!("params.{name}.value"),
                    format!("{what} for a bicycle-class robot, got {}", shown(q.value)),
                );
            } else if !(sane(a) && sane(b)) {
                c.fail(
                    &format!("params.{name}.range"),
                    format!(
                        "the range [{a}, {b}] leaves what a bicycle-class robot can be: {what}"
                    ),
                );
            }
        }
        if c.finite("g", self.g) && !(self.g > 0.0 && self.g < 100.0) {
            c.fail("g", format!("must be in (0, 100) m/s², got {}", self.g));
        }
        let l = &self.limits;
        c.limits(l);
        let imu = &self.sensors.imu;
        c.positive("sensors.imu.rate_hz", imu.rate_hz);
        c.non_negative("sensors.imu.latency_s", imu.latency_s);
        c.non_negative("sensors.imu.angle_noise_deg", imu.angle_noise_deg);
        c.finite("sensors.imu.angle_bias_deg", imu.angle_bias_deg);
        c.non_negative("sensors.imu.gyro_noise_deg_s", imu.gyro_noise_deg_s);
        c.finite("sensors.imu.gyro_bias_deg_s", imu.gyro_bias_deg_s);
        c.positive("sensors.imu.gyro_range_deg_s", imu.gyro_range_deg_s);
        let e = &self.sensors.encoders;
        c.positive("sensors.encoders.rate_hz", e.rate_hz);
        c.positive(
            "sensors.encoders.balancer_counts_per_rev",
            e.balancer_counts_per_rev,
        );
        c.positive(
            "sensors.encoders.steering_counts_per_rev",
            e.steering_counts_per_rev,
        );
        c.positive(
            "sensors.encoders.wheel_counts_per_rev",
            e.wheel_counts_per_rev,
        );
        c.positive("sensors.encoders.wheel_radius_m", e.wheel_radius_m);
        if e.wheel_radius_m.is_finite() && e.wheel_radius_m > LENGTH_M / 2.0 {
            c.fail(
                "sensors.encoders.wheel_radius_m",
                format!(
                    "the wheel radius must lie in (0, 1.5] m for a bicycle-class robot, got {}",
                    shown(e.wheel_radius_m)
                ),
            );
        }
        c.positive("sensors.encoders.shift_resolution_m", e.shift_resolution_m);
        let w = &self.wheels;
        if c.finite("wheels.rolling_resistance", w.rolling_resistance)
            && !(0.0..=0.5).contains(&w.rolling_resistance)
        {
            c.fail(
                "wheels.rolling_resistance",
                format!(
                    "a tyre's rolling resistance lies in [0, 0.5] (0.4 is a car tyre in loose sand), got {}",
                    shown(w.rolling_resistance)
                ),
            );
        }
        c.positive("wheels.brake_force_max_n", w.brake_force_max_n);
        c.positive(
            "monitor.residual_time_constant_s",
            self.monitor.residual_time_constant_s,
        );
        c.positive(
            "monitor.balancer_residual_max_nm",
            self.monitor.balancer_residual_max_nm,
        );
        let f = &self.flywheel;
        c.positive("flywheel.moving_mass_kg", f.moving_mass_kg);
        if f.moving_mass_kg.is_finite() && f.moving_mass_kg > p.m_b.value {
            c.fail(
                "flywheel.moving_mass_kg",
                format!(
                    "the moving mass ({} kg) is part of the balancer and cannot exceed m_b ({} kg)",
                    f.moving_mass_kg, p.m_b.value
                ),
            );
        }
        for (path, v) in [
            ("flywheel.shift_centre_m", f.shift_centre_m),
            ("flywheel.shift_out_m", f.shift_out_m),
        ] {
            if c.finite(path, v) && (v < l.shift_min || v > l.shift_max) {
                c.fail(
                    path,
                    format!(
                        "{v} m is outside the linear motor's travel [{}, {}] m",
                        l.shift_min, l.shift_max
                    ),
                );
            }
        }
        // The fixed part of the balancer must keep a positive inertia about the joint.
        let j_total = p.i_b.value + p.m_b.value * p.h_b.value * p.h_b.value;
        let j0 = j_total - f.moving_mass_kg * f.shift_out_m * f.shift_out_m;
        if j0.is_finite() && j0 <= 0.0 {
            c.fail(
                "flywheel.shift_out_m",
                format!(
                    "with the mass out at {} m the moving mass alone has more inertia about \
                     the joint ({:.4} kg·m²) than the whole balancer of Table 2.1 ({j_total:.4} kg·m²)",
                    f.shift_out_m,
                    f.moving_mass_kg * f.shift_out_m * f.shift_out_m
                ),
            );
        }
        c.positive("flywheel.servo_bandwidth_hz", f.servo_bandwidth_hz);
        c.control_rate(self.control_rate_hz);
        problems
    }

    /// Head angle `eta`, rad.
    pub fn eta_rad(&self) -> f64 {
        self.params.eta_deg.value.to_radians()
    }

    /// The actuator residuals' model for the engine's runtime: the balancer row of (2.26)
    /// at the nominal parameters, split into the linear motor's moving mass and the fixed
    /// part as [`crate::flywheel::ShiftParams`], with the `monitor` section's thresholds.
    /// The controllers' view: designed for the nominal robot, as on the real one.
    pub fn residual_model(&self) -> draisine_engine::residual::ResidualModel {
        let p = crate::params::ModelParams::from_robot(self);
        let sp = crate::flywheel::ShiftParams::from_robot(self, &p);
        draisine_engine::residual::ResidualModel {
            balancer: Some(draisine_engine::residual::BalancerRow {
                s0_kg_m: sp.s0,
                j0_kg_m2: sp.j0,
                moving_mass_kg: sp.m_s,
                m_b_kg: p.m_b,
                l_m: p.l,
                g_m_s2: p.g,
                stop_rad: self.limits.beta_max_deg.to_radians(),
                stops_from_shift_m: sp.r_centre
                    + crate::plant::STOP_CLEAR_FRACTION * (sp.r_out - sp.r_centre),
            }),
            time_constant_s: self.monitor.residual_time_constant_s,
            balancer_max_nm: self.monitor.balancer_residual_max_nm,
            drive: Some(draisine_engine::residual::DriveRow {
                mass_kg: p.m + p.m_b,
                rolling_n: self.wheels.rolling_resistance * (p.m + p.m_b) * p.g,
                rolling_speed_m_s: crate::plant::BRAKE_SPEED_M_S,
            }),
            drive_time_constant_s: self.monitor.drive_time_constant_s,
            drive_max_n: self.monitor.drive_residual_max_n,
        }
    }
}

/// Parse and validate a robot file. Syntax, type, unknown and missing fields stop at the
/// first error; impossible values are all reported, each at its value.
pub fn load_source(file: &SourceFile) -> Result<Robot, RobotError> {
    load_with(file, Robot::validate)
}

/// Parse and validate a robot file's text; `name` names the file in errors.
pub fn load_str(text: &str, name: &str) -> Result<Robot, RobotError> {
    load_source(&SourceFile::new(name, text))
}

/// Read, parse and validate a robot file.
pub fn load_file(path: &std::path::Path) -> Result<Robot, RobotError> {
    load_source(&SourceFile::read(path)?)
}
