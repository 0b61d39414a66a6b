//! The feasibility check of a `WheelieTurn(angle, direction, speed)` mission step: a pure
//! function the engine's checks call through the registry.
//!
//! It answers two questions: does the step lie inside the envelope in which the
//! closed-loop turn has been tested, and how much room does it need (the [`Footprint`]),
//! compared with the smallest turning circle the robot could ride at that speed.

use draisine_sim::params::ModelParams;
use draisine_sim::robot::Robot;
use draisine_sim::wheelie::{WheelieModel, WheelieParams};

/// The region a wheelie turn sweeps, and what riding round would need instead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Radius of the disc about the rear contact that the robot sweeps while it turns
    /// on its rear wheel, m: the front wheel's far edge at the wheelie pitch,
    /// `b cos(psi_e) + r`, or the balancer's reach behind, whichever is larger.
    pub radius_m: f64,
    /// Radius of the smallest circle the robot's outer (front) wheel sweeps riding a
    /// U-turn at the step's speed, m: `sqrt(R² + b²) + r` with
    /// `R = max(b / tan(phi_max), v² / (g tan(alpha_max)))`.
    pub turning_circle_radius_m: f64,
    /// The wheelie pitch the footprint assumes, rad.
    pub wheelie_pitch_rad: f64,
}

/// The envelope of wheelie turns the closed loop has been tested in, and the riding
/// limits the turning circle is computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnEnvelope {
    /// Slowest approach speed at which the lift-off was tested, m/s.
    pub speed_min: f64,
    /// Fastest approach speed tested, m/s.
    pub speed_max: f64,
    /// Largest turn angle tested, rad.
    pub angle_max_rad: f64,
    /// Turn angles strictly between these are not tested (below `angle_max_rad`), rad;
    /// `(0, 0)`: no gap.
    pub angle_gap_rad: (f64, f64),
    /// Steering limit `phi_max`, rad (the robot file's; not in Table 2.1).
    pub steer_max_rad: f64,
    /// Largest roll the balance accepts in a steady turn, rad.
    pub roll_max_rad: f64,
    /// How far the robot rolls on along its heading from the start of the step to where
    /// it turns on the rear wheel (the lift pushes at 480 N until the frame coasts up,
    /// then the hold brakes to rest at 1.5 m/s², docs/wheelie.md §4.1), m.
    pub lift_run_out_m: f64,
}

impl TurnEnvelope {
    /// What has been tested as the robot runs it (see `docs/wheelie.md` §5.1): the whole
    /// step (lift, hold, turn, set-down, landing, mass out, ride on) in `draisine sim`
    /// through the robot file's sensors and the estimator, on seeds 1–3: the 180° left
    /// turn of `missions/narrow-alley.ron` completes (CI, `tests/cli_sim.rs`) and so does
    /// the 1° hop of `tests/missions/wheelie-straight.ron` (`tests/wheelie_sim.rs`). Turns
    /// between are not: the 90° right turn of `tests/missions/wheelie-quarter.ron` lands
    /// within 2° but its ride out falls on seeds 2 and 3 (it starts 0.37 m beside the
    /// planned path, which the tracker does not take up from rest, docs/wheelie.md §5.1),
    /// hence `angle_gap_rad`. The speeds are the 1 m/s
    /// approach (from a standstill after a stop); the riding limits are 40° of steering
    /// (a bicycle's usual stop; the robot file's value replaces it) and 10° of roll (the
    /// failsafe of the example missions). The roll-out is measured on the narrow alley,
    /// lift-off to landing, true positions: 24.61, 24.56, 24.34 m on seeds 1–3.
    pub const TESTED: TurnEnvelope = TurnEnvelope {
        speed_min: 1.0,
        speed_max: 1.0,
        angle_max_rad: std::f64::consts::PI,
        angle_gap_rad: (
            1.0 * std::f64::consts::PI / 180.0,
            175.0 * std::f64::consts::PI / 180.0,
        ),
        steer_max_rad: 40.0 * std::f64::consts::PI / 180.0,
        roll_max_rad: 10.0 * std::f64::consts::PI / 180.0,
        lift_run_out_m: 24.5,
    };

    /// What the sequence tests show on the bare wheelie plant with the true state and no
    /// sensor noise (`behaviours/tests/wheelie_sequence.rs`: 180° and −90° within 5°):
    /// the same turns as [`TurnEnvelope::TESTED`] now that they pass through the sensors
    /// (`draisine sim --untested-wheelie` widens nothing beyond it today).
    pub const ON_THE_WHEELIE_PLANT: TurnEnvelope = TurnEnvelope {
        angle_max_rad: std::f64::consts::PI,
        angle_gap_rad: (0.0, 0.0),
        ..TurnEnvelope::TESTED
    };
}

/// The room a wheelie turn needs, whatever the envelope.
pub fn footprint(model: &WheelieModel, speed: f64, envelope: &TurnEnvelope) -> Footprint {
    let c = &model.consts;
    let b = model.wheelbase_m;
    let psi = model.wheelie_pitch(0.0);
    let front = b * psi.cos() + c.r;
    // Behind: the balancer joint and the arm at full travel, and the rear wheel.
    let joint_back = c.a_b * psi.cos() - (c.l - c.r) * psi.sin();
    let back = (c.h_b - joint_back).max(c.r);
    let radius_m = front.max(back);
    let g = c.g;
    let r_steer = b / envelope.steer_max_rad.tan();
    let r_roll = speed * speed / (g * envelope.roll_max_rad.tan());
    let r_min = r_steer.max(r_roll);
    Footprint {
        radius_m,
        turning_circle_radius_m: (r_min * r_min + b * b).sqrt() + c.r,
        wheelie_pitch_rad: psi,
    }
}

/// Check a `WheelieTurn(angle, direction, speed)` step for a robot file and its wheelie
/// section against [`TurnEnvelope::TESTED`], with the robot file's steering stop and
/// rear wheel force limit (the runtime clamps every command to the latter): the
/// footprint when the step is feasible, the reason when it is not. `angle_rad` is the
/// magnitude of the heading change (the direction does not change the envelope: the
/// robot and its swing are symmetric).
pub fn check_wheelie_turn(
    robot: &Robot,
    wheelie: &WheelieParams,
    angle_rad: f64,
    speed: f64,
) -> Result<Footprint, String> {
    let model = WheelieModel::new(&ModelParams::from_robot(robot), wheelie);
    let envelope = TurnEnvelope {
        steer_max_rad: robot.limits.phi_max_deg.to_radians(),
        ..TurnEnvelope::TESTED
    };
    let f_r_max = robot.limits.f_r_max.min(wheelie.rear_force_max_n);
    check_wheelie_turn_in(&model, &envelope, f_r_max, angle_rad, speed)
}

/// The same check for a model, an envelope and a rear wheel force limit, N.
pub fn check_wheelie_turn_in(
    model: &WheelieModel,
    envelope: &TurnEnvelope,
    f_r_max: f64,
    angle_rad: f64,
    speed: f64,
) -> Result<Footprint, String> {
    if !angle_rad.is_finite() || angle_rad <= 0.0 {
        return Err(format!(
            "wheelie turn angle must be a positive number of degrees, got {:.1}°",
            angle_rad.to_degrees()
        ));
    }
    if !speed.is_finite() || speed < envelope.speed_min || speed > envelope.speed_max {
        return Err(format!(
            "wheelie turn speed {speed:.2} m/s is outside the tested approach speeds \
             {:.2}..{:.2} m/s",
            envelope.speed_min, envelope.speed_max
        ));
    }
    let (gap_lo, gap_hi) = envelope.angle_gap_rad;
    if angle_rad > gap_lo && angle_rad < gap_hi && angle_rad <= envelope.angle_max_rad {
        return Err(format!(
            "wheelie turn of {:.1}° is outside the tested envelope: turns of up to {:.1}° \
             and from {:.1}° to {:.1}° are tested, not between",
            angle_rad.to_degrees(),
            gap_lo.to_degrees(),
            gap_hi.to_degrees(),
            envelope.angle_max_rad.to_degrees()
        ));
    }
    if angle_rad > envelope.angle_max_rad {
        return Err(if envelope.angle_max_rad == 0.0 {
            "wheelie turns are not yet validated in closed loop as a whole step (issue 7: \
             the hold and the turn on the spot are; lift, turn and landing together are \
             not, docs/wheelie.md §4), so no wheelie turn can be planned"
                .to_string()
        } else {
            format!(
                "wheelie turn of {:.1}° exceeds the largest tested turn, {:.1}°",
                angle_rad.to_degrees(),
                envelope.angle_max_rad.to_degrees()
            )
        });
    }
    let lift = lift_off_force(model);
    if lift > f_r_max {
        return Err(format!(
            "lifting the front wheel needs {lift:.0} N of rear wheel force; the robot \
             allows {f_r_max:.0} N"
        ));
    }
    Ok(footprint(model, speed, envelope))
}

/// The rear wheel force that unloads the front wheel of the rigid robot on level
/// ground, N: the front normal force is zero when the inertial moment `M a h_tot`
/// about the rear contact equals the weight's `M g c_tot`, so `F = M g c_tot / h_tot`
/// (wheel inertia neglected).
pub fn lift_off_force(model: &WheelieModel) -> f64 {
    let q0 = [0.0; draisine_sim::wheelie::model::NQ];
    let com = model.com(&q0);
    model.total_mass() * model.consts.g * com[0] / com[2]
}
