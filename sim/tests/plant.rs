//! SimPlant: the plant behind the engine's `Plant` trait, with actuators, sensors,
//! disturbances and faults. Numbers come from the model (Table 2.1), the robot file
//! (`missions/robots/passol.ron`) or a derivation stated in each test.

use draisine_engine::plant::DriveState;
use draisine_engine::scenario::{
    Actuator, ActuatorFault, Scenario, ScenarioItem, Sensor, SensorFault, Trigger,
};
use draisine_engine::{Command, Estimator, Measurement, Observation, Plant};
use draisine_sim::full::{Locks, ix};
use draisine_sim::robot::{Robot, load_str};
use draisine_sim::{Configuration, ObservationSource, SimOptions, SimPlant};

// The project's counting allocator: it counts the allocations of the threads that
// arm it, so the other tests, on threads of their own, do not count.
#[path = "../../engine/tests/common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{ALLOCATIONS, ARMED};
use std::sync::atomic::Ordering;

const DEG: f64 = std::f64::consts::PI / 180.0;

fn passol() -> Robot {
    load_str(
        include_str!("../../missions/robots/passol.ron"),
        "passol.ron",
    )
    .unwrap()
}

fn plant(config: Configuration, items: Vec<ScenarioItem>, seed: u64) -> SimPlant {
    SimPlant::new(
        &passol(),
        &Scenario { items },
        SimOptions {
            seed,
            configuration: config,
            ..SimOptions::default()
        },
        ObservationSource::PerfectState,
    )
}

/// A stand-in estimator that passes the IMU roll through (to see the sensors' output).
struct ImuRoll;
impl Estimator for ImuRoll {
    fn reset(&mut self, _m: &Measurement) {}
    fn update(&mut self, m: &Measurement, _dt: f64) -> Observation {
        Observation {
            t_s: m.t_s,
            alpha: m.imu_roll,
            alpha_dot: m.imu_roll_rate,
            beta: m.beta,
            health: m.health,
            ..Observation::default()
        }
    }
}

fn hanging(p: &mut SimPlant) {
    let mut x = [0.0; 10];
    x[ix::ALPHA] = 170.0 * DEG;
    x[ix::BETA] = -10.0 * DEG;
    // A bicycle hanging in a rig: no ground under it.
    p.set_ground(false);
    p.set_state(x, 0.25);
}

#[test]
fn ticks_do_not_allocate() {
    // Every scenario item kind active, an estimator in the loop, full model.
    let items = vec![
        ScenarioItem::Wind {
            mean_nm: 1.0,
            gust_std_nm: 0.5,
            from_s: 0.0,
            until_s: f64::INFINITY,
        },
        ScenarioItem::RoughGround {
            amplitude_m: 0.005,
            wavelength_m: 1.0,
            from_m: 0.0,
            until_m: 100.0,
        },
        ScenarioItem::Push {
            at: Trigger::AtTime(0.1),
            impulse_n_s: 2.0,
            height_m: 1.0,
        },
        ScenarioItem::Sensor {
            sensor: Sensor::Imu,
            fault: SensorFault::Noise(0.01),
            at: Trigger::AtTime(0.0),
            duration_s: 1.0,
        },
        ScenarioItem::Actuator {
            actuator: Actuator::Steering,
            fault: ActuatorFault::Weak(0.5),
            at: Trigger::AtDistance(0.1),
            duration_s: 1.0,
        },
    ];
    let mut p = SimPlant::new(
        &passol(),
        &Scenario { items },
        SimOptions::default(),
        ObservationSource::Estimator(Box::new(ImuRoll)),
    );
    let mut x = [0.0; 10];
    x[ix::V_R] = 2.0;
    p.set_state(x, 0.25);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    ARMED.with(|a| a.set(true));
    for k in 0..500 {
        let o = p.observe();
        p.actuate(&Command {
            tau_b: -50.0 * o.alpha,
            f_r: 1.0,
            shift_target: 0.25,
            ..Command::default()
        });
        p.advance(1e-3).unwrap();
        if k == 250 {
            p.set_configuration(Configuration::Full(Locks {
                balancer: true,
                ..Locks::default()
            }));
        }
    }
    ARMED.with(|a| a.set(false));
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed) - before,
        0,
        "allocations in 500 ticks"
    );
}

#[test]
fn the_same_seed_gives_the_same_run_bit_for_bit() {
    let items = || {
        vec![ScenarioItem::Wind {
            mean_nm: 0.0,
            gust_std_nm: 2.0,
            from_s: 0.0,
            until_s: f64::INFINITY,
        }]
    };
    let run = |seed| {
        let mut p = SimPlant::new(
            &passol(),
            &Scenario { items: items() },
            SimOptions {
                seed,
                ..SimOptions::default()
            },
            ObservationSource::Estimator(Box::new(ImuRoll)),
        );
        hanging(&mut p);
        let mut out = Vec::new();
        for _ in 0..300 {
            p.advance(1e-3).unwrap();
            out.push((p.observe().alpha.to_bits(), p.state()[ix::ALPHA].to_bits()));
        }
        out
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn balancer_only_plant_follows_the_case_1_model_and_conserves_energy() {
    // Unforced from the Fig. 2.10 start: RK4 at 1 kHz, energy drift ≤ 1e-6 (issue 2).
    let mut p = plant(Configuration::BalancerOnly, vec![], 0);
    hanging(&mut p);
    let e0 = p.energy();
    for _ in 0..2000 {
        p.advance(1e-3).unwrap();
    }
    assert!(((p.energy() - e0) / e0).abs() < 1e-6);
    let o = p.observe();
    assert_eq!(o.alpha, p.state()[ix::ALPHA]);
    assert!((o.t_s - 2.0).abs() < 1e-12);
}

#[test]
fn a_push_changes_the_roll_rate_by_the_impulse_over_the_inertia() {
    // Balancer locked, standing upright: a lateral impulse J at height z gives
    // alpha_dot = J z / M11 with M11 = m h² + m_b (h_b² + l²) + I_b + 2 h_b l m_b (beta = 0)
    // = 9.0317 + 10.39 (0.0484 + 0.4624) + 0.18 + 2·0.22·0.68·10.39 = 17.6352 kg·m² (Table 2.1).
    let m11 =
        51.2 * 0.42 * 0.42 + 10.39 * (0.22 * 0.22 + 0.68 * 0.68) + 0.18 + 2.0 * 0.22 * 0.68 * 10.39;
    let items = vec![ScenarioItem::Push {
        at: Trigger::AtTime(0.0),
        impulse_n_s: 5.0,
        height_m: 0.8,
    }];
    let mut p = plant(
        Configuration::Full(Locks {
            balancer: true,
            steering: true,
            rear_speed: true,
        }),
        items,
        0,
    );
    p.advance(1e-6).unwrap();
    let ad = p.state()[ix::ALPHA_DOT];
    assert!(
        (ad - 5.0 * 0.8 / m11).abs() < 1e-5,
        "{ad} vs {}",
        5.0 * 0.8 / m11
    );
}

#[test]
fn steady_wind_tilts_the_locked_bicycle_like_gravity_would() {
    // A steady roll torque T on the hanging bicycle (balancer locked at 0, alpha near π) is
    // balanced where (m h + m_b (l + h_b)) g sin(alpha) = -T: a pendulum's static deflection.
    // Check the mean of the swing over whole periods is near that angle.
    let t_nm = 20.0;
    let items = vec![ScenarioItem::Wind {
        mean_nm: t_nm,
        gust_std_nm: 0.0,
        from_s: 0.0,
        until_s: f64::INFINITY,
    }];
    let mut p = plant(
        Configuration::Full(Locks {
            balancer: true,
            steering: true,
            rear_speed: true,
        }),
        items,
        0,
    );
    let mut x = [0.0; 10];
    x[ix::ALPHA] = std::f64::consts::PI;
    p.set_ground(false);
    p.set_state(x, 0.25);
    let mut sum = 0.0;
    let n = 20_000;
    for _ in 0..n {
        p.advance(1e-3).unwrap();
        sum += p.state()[ix::ALPHA];
    }
    let gm = (51.2 * 0.42 + 10.39 * (0.68 + 0.22)) * 9.81;
    let expect = std::f64::consts::PI + (t_nm / gm).asin();
    let mean = sum / n as f64;
    assert!((mean - expect).abs() < 0.002, "{mean} vs {expect}");
}

#[test]
fn rough_ground_disturbs_only_when_moving() {
    let items = || {
        vec![ScenarioItem::RoughGround {
            amplitude_m: 0.01,
            wavelength_m: 1.0,
            from_m: 0.0,
            until_m: 1000.0,
        }]
    };
    let locks = Locks {
        balancer: true,
        steering: true,
        rear_speed: true,
    };
    let mut still = plant(Configuration::Full(locks), items(), 3);
    let mut moving = plant(Configuration::Full(locks), items(), 3);
    let mut x = [0.0; 10];
    x[ix::ALPHA] = std::f64::consts::PI;
    still.set_ground(false);
    moving.set_ground(false);
    still.set_state(x, 0.25);
    x[ix::V_R] = 3.0;
    moving.set_state(x, 0.25);
    for _ in 0..1000 {
        still.advance(1e-3).unwrap();
        moving.advance(1e-3).unwrap();
    }
    assert_eq!(still.state()[ix::ALPHA], std::f64::consts::PI);
    assert!((moving.state()[ix::ALPHA] - std::f64::consts::PI).abs() > 1e-4);
    assert!((moving.travelled() - 3.0).abs() < 1e-9);
}

#[test]
fn imu_rate_latency_and_encoder_quantisation() {
    // passol.ron: IMU 500 Hz, 2 ms latency; balancer encoder 2000 counts x 25:1 = 50000 per turn.
    let mut robot = passol();
    robot.sensors.imu.angle_noise_deg = 0.0;
    robot.sensors.imu.angle_bias_deg = 0.0;
    robot.sensors.imu.gyro_noise_deg_s = 0.0;
    robot.sensors.imu.gyro_bias_deg_s = 0.0;
    let mut p = SimPlant::new(
        &robot,
        &Scenario::default(),
        SimOptions {
            configuration: Configuration::BalancerOnly,
            ..SimOptions::default()
        },
        ObservationSource::PerfectState,
    );
    hanging(&mut p);
    let mut history = vec![p.state()[ix::ALPHA]];
    let mut new_samples = 0;
    for k in 1..=100 {
        p.advance(1e-3).unwrap();
        history.push(p.state()[ix::ALPHA]);
        let m = *p.measurement();
        // A fresh sample is exactly the latency old.
        if (m.health.imu_age_s - 0.002).abs() < 1e-9 {
            new_samples += 1;
            // The sample is the roll of 2 ms (two ticks) earlier.
            assert_eq!(m.imu_roll, history[k.max(2) - 2], "tick {k}");
        }
        let step = std::f64::consts::TAU / robot.sensors.encoders.balancer_counts_per_rev;
        assert_eq!(robot.sensors.encoders.balancer_counts_per_rev, 50_000.0);
        assert!((m.beta - p.state()[ix::BETA]).abs() <= 0.5 * step + 1e-15);
        assert!(((m.beta / step).round() * step - m.beta).abs() < 1e-15);
    }
    assert_eq!(new_samples, 50, "500 Hz over 100 ms");
}

#[test]
fn imu_dropout_ages_and_freeze_holds() {
    let items = vec![
        ScenarioItem::Sensor {
            sensor: Sensor::Imu,
            fault: SensorFault::Dropout,
            at: Trigger::AtTime(0.05),
            duration_s: 0.05,
        },
        ScenarioItem::Sensor {
            sensor: Sensor::BalancerEncoder,
            fault: SensorFault::Freeze,
            at: Trigger::AtTime(0.05),
            duration_s: 0.05,
        },
    ];
    let mut p = plant(Configuration::BalancerOnly, items, 0);
    hanging(&mut p);
    let mut worst_age: f64 = 0.0;
    let mut beta_at_fault = None;
    for k in 1..=150 {
        p.advance(1e-3).unwrap();
        let m = *p.measurement();
        let t = k as f64 * 1e-3;
        if (0.052..0.1).contains(&t) {
            worst_age = worst_age.max(m.health.imu_age_s);
            let b = *beta_at_fault.get_or_insert(m.beta);
            assert_eq!(m.beta, b, "frozen encoder at {t}");
        }
        if t > 0.104 {
            assert!(
                m.health.imu_age_s < 0.005,
                "recovered at {t}: {}",
                m.health.imu_age_s
            );
        }
    }
    // 50 ms without samples plus the 2 ms latency.
    assert!(worst_age > 0.045, "{worst_age}");
}

/// Issue 18: a frozen stream repeats its sample counter, so the computer sees it age as a
/// dropped one (before, a frozen IMU kept `imu_age_s` at its 2 ms latency and the robot
/// balanced on a stale roll); one encoder gone ages `encoder_age_s` although the others
/// still sample (before, any fresh encoder kept the age small).
#[test]
fn frozen_imu_and_one_dropped_encoder_age() {
    for (sensor, fault) in [
        (Sensor::Imu, SensorFault::Freeze),
        (Sensor::WheelEncoder, SensorFault::Dropout),
        (Sensor::SteeringEncoder, SensorFault::Freeze),
    ] {
        let items = vec![ScenarioItem::Sensor {
            sensor,
            fault,
            at: Trigger::AtTime(0.05),
            duration_s: 0.05,
        }];
        let mut p = plant(Configuration::BalancerOnly, items, 0);
        hanging(&mut p);
        let mut worst: f64 = 0.0;
        for k in 1..=150 {
            p.advance(1e-3).unwrap();
            let h = p.measurement().health;
            let age = if sensor == Sensor::Imu {
                h.imu_age_s
            } else {
                h.encoder_age_s
            };
            let t = k as f64 * 1e-3;
            if (0.052..0.1).contains(&t) {
                worst = worst.max(age);
            }
            if t > 0.104 {
                assert!(age < 0.005, "{sensor:?} {fault:?} recovered at {t}: {age}");
            }
        }
        // 50 ms without a new sample (less one sample period of 2 ms at 500 Hz).
        assert!(worst > 0.045, "{sensor:?} {fault:?}: worst age {worst}");
    }
}

/// Issue 18: each encoder has its own stream age, a guard signal
/// (`balancer_encoder_age`, `steering_encoder_age`, `wheel_encoder_age`). A dropout of one
/// encoder ages its own stream and the oldest-encoder age, and leaves the other two fresh
/// (at most one 1 ms sample period of passol.ron's 1 kHz encoders).
#[test]
fn each_encoder_dropout_ages_its_own_stream() {
    for (k, sensor) in [
        Sensor::BalancerEncoder,
        Sensor::SteeringEncoder,
        Sensor::WheelEncoder,
    ]
    .into_iter()
    .enumerate()
    {
        let items = vec![ScenarioItem::Sensor {
            sensor,
            fault: SensorFault::Dropout,
            at: Trigger::AtTime(0.05),
            duration_s: 0.05,
        }];
        let mut p = plant(Configuration::BalancerOnly, items, 0);
        hanging(&mut p);
        let mut worst = [0.0f64; 3];
        for step in 1..=150 {
            p.advance(1e-3).unwrap();
            let h = p.measurement().health;
            let ages = [
                h.balancer_encoder_age_s,
                h.steering_encoder_age_s,
                h.wheel_encoder_age_s,
            ];
            assert!(h.encoder_age_s >= ages[k] - 1e-12, "{sensor:?}");
            let t = step as f64 * 1e-3;
            if (0.052..0.1).contains(&t) {
                for (w, a) in worst.iter_mut().zip(ages) {
                    *w = w.max(a);
                }
            }
            if t > 0.104 {
                assert!(ages[k] < 0.002, "{sensor:?} recovered at {t}: {}", ages[k]);
            }
        }
        for (j, w) in worst.iter().enumerate() {
            if j == k {
                // 50 ms without a sample, less one 1 ms sample period.
                assert!(*w > 0.045, "{sensor:?}: worst age {w}");
            } else {
                assert!(*w < 0.0015, "{sensor:?}: stream {j} aged {w}");
            }
        }
    }
}

#[test]
fn actuator_faults() {
    let fault = |f| {
        vec![ScenarioItem::Actuator {
            actuator: Actuator::Balancer,
            fault: f,
            at: Trigger::AtTime(0.01),
            duration_s: f64::INFINITY,
        }]
    };
    let cases = [
        (ActuatorFault::DriveFault, 0.0),
        (ActuatorFault::Weak(0.25), 10.0),
        (ActuatorFault::Saturated(5.0), 5.0),
        (ActuatorFault::Stuck, 20.0), // held at the command before the fault
    ];
    for (f, expect) in cases {
        let mut p = plant(Configuration::BalancerOnly, fault(f), 0);
        for k in 0..20 {
            let tau = if k < 10 { 20.0 } else { 40.0 };
            p.actuate(&Command {
                tau_b: tau,
                ..Command::default()
            });
            p.advance(1e-3).unwrap();
        }
        assert_eq!(p.applied().tau_b, expect, "{f:?}");
        let drive = p.observe().health.drives[0];
        assert_eq!(
            drive == DriveState::Fault,
            f == ActuatorFault::DriveFault,
            "{f:?}"
        );
    }
    // And the limit of passol.ron (80 N m) without faults.
    let mut p = plant(Configuration::BalancerOnly, vec![], 0);
    p.actuate(&Command {
        tau_b: 500.0,
        ..Command::default()
    });
    p.advance(1e-3).unwrap();
    assert_eq!(p.applied().tau_b, 80.0);
}

#[test]
fn the_linear_motor_moves_at_its_rate_limit_and_settles() {
    // passol.ron: 0.5 m/s, 10 Hz servo: from 0.25 m to 0 m the motor runs saturated for most
    // of the way (about 0.5 s) and settles within a few servo time constants.
    let mut p = plant(Configuration::Flywheel, vec![], 0);
    p.actuate(&Command {
        shift_target: 0.0,
        ..Command::default()
    });
    let mut top_speed: f64 = 0.0;
    for _ in 0..1000 {
        p.advance(1e-3).unwrap();
        top_speed = top_speed.max(p.shift()[1].abs());
    }
    assert!(top_speed <= 0.5 + 1e-9 && top_speed > 0.49, "{top_speed}");
    assert!(p.shift()[0].abs() < 1e-4, "{:?}", p.shift());
    assert!(
        p.params().h_b.abs() < 1e-3,
        "at the centre the balancer is balanced"
    );
}

#[test]
fn the_balancer_stops_catch_the_mass_out_and_let_the_flywheel_turn() {
    // The stops act on the moving mass's carriage (plant.rs, STOP_CLEAR_FRACTION): with the
    // mass drawn in to the centre the arm turns through whole turns in the full-model
    // configurations too, and once past the stop's angle modulo 2π it is free; with the
    // mass out the same arm speed is caught at beta_max = 90°. Arm set spinning at 15 rad/s
    // (about what a 6 N s push gives the flywheel: missions/rubble-crossing.ron), roll
    // locked out by starting upright and running only 0.5 s.
    for (shift, whole_turns) in [(0.0, true), (0.25, false)] {
        let mut p = plant(Configuration::BalancerOnly, vec![], 0);
        let mut x = [0.0; 10];
        x[ix::BETA_DOT] = 15.0;
        p.set_state(x, shift);
        p.actuate(&Command {
            shift_target: shift,
            ..Command::default()
        });
        for _ in 0..500 {
            p.advance(1e-3).unwrap();
        }
        let beta = p.state()[ix::BETA];
        if whole_turns {
            assert!(
                beta > std::f64::consts::TAU,
                "mass in: the arm turns, beta {beta}"
            );
        } else {
            assert!(
                beta < 96f64.to_radians(),
                "mass out: the stop holds, beta {}°",
                beta.to_degrees()
            );
        }
    }
}

#[test]
fn the_balancer_stops_at_its_travel_and_the_steering_at_its_stop() {
    // passol.ron: beta_max = 90°, phi_max = 45°. A steady 30 N m on the balancer (more than
    // the 22.4 N m that gravity can hold at 90°) drives it into the stop; the stop holds it
    // within a few degrees (STOP_OMEGA = 100 rad/s). In flywheel mode there is no stop.
    let mut p = plant(Configuration::BalancerOnly, vec![], 0);
    for _ in 0..3000 {
        p.actuate(&Command {
            tau_b: 30.0,
            // The mass stays out (passol.ron's shift_out_m), where the stops catch it.
            shift_target: 0.25,
            ..Command::default()
        });
        p.advance(1e-3).unwrap();
    }
    let beta = p.state()[ix::BETA].to_degrees();
    assert!(beta > 89.0 && beta < 96.0, "beta {beta}");
    let mut f = plant(Configuration::Flywheel, vec![], 0);
    f.actuate(&Command {
        tau_b: 5.0,
        shift_target: 0.0,
        ..Command::default()
    });
    for _ in 0..3000 {
        f.advance(1e-3).unwrap();
    }
    assert!(
        f.state()[ix::BETA] > std::f64::consts::TAU,
        "whole turns: {}",
        f.state()[ix::BETA]
    );

    // Free steering of a leaning bicycle at rest runs into the stop (the trail term of K4)
    // and is held there instead of diverging as the bare model does.
    let mut s = plant(
        Configuration::Full(Locks {
            balancer: true,
            ..Locks::default()
        }),
        vec![],
        0,
    );
    let mut x = [0.0; 10];
    x[ix::ALPHA] = std::f64::consts::PI - 0.2;
    s.set_ground(false);
    s.set_state(x, 0.25);
    let mut phi_max: f64 = 0.0;
    for _ in 0..3000 {
        s.advance(1e-3).unwrap();
        phi_max = phi_max.max((1.06 * s.state()[ix::SIGMA]).atan().to_degrees().abs());
    }
    assert!(phi_max > 44.0 && phi_max < 50.0, "largest phi {phi_max}");
}

#[test]
fn sampled_parameters_lie_in_the_ranges_of_table_2_1() {
    use rand::SeedableRng;
    let robot = passol();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for _ in 0..200 {
        let p = draisine_sim::ModelParams::sample(&robot, &mut rng);
        // Table 2.1: m ±30 %, eta ±20 %, h_b ±30 %.
        assert!(p.m >= 51.2 * 0.7 && p.m <= 51.2 * 1.3);
        assert!(p.eta.to_degrees() >= 52.0 - 1e-9 && p.eta.to_degrees() <= 78.0 + 1e-9);
        assert!(p.h_b >= 0.22 * 0.7 && p.h_b <= 0.22 * 1.3);
        let plant = SimPlant::with_params(
            &robot,
            p,
            &Scenario::default(),
            SimOptions::default(),
            ObservationSource::PerfectState,
        );
        assert_eq!(plant.params().m, p.m);
    }
}

#[test]
fn sampled_flywheels_stay_physical() {
    // Over many draws from Table 2.1's ranges the fixed part of the flywheel balancer keeps
    // a positive inertia and the mass at the centre still balances the arm.
    use rand::SeedableRng;
    let robot = passol();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for _ in 0..1000 {
        let p = draisine_sim::ModelParams::sample(&robot, &mut rng);
        let sh = draisine_sim::flywheel::ShiftParams::from_robot(&robot, &p);
        assert!(sh.j0 > 0.0);
        assert!(sh.moments(sh.r_centre).0.abs() < 1e-9);
    }
}

#[test]
fn the_frame_cannot_roll_through_the_ground() {
    // Issue 18: with no ground an unbalanced frame turned on to 1436°. Let go at 20° with
    // no torque, it falls and lies on the ground at 90° (draisine_sim::GROUND_CONTACT_RAD),
    // its roll rate taken away; without the ground (a hanging rig) it swings through.
    let fall = |ground: bool| {
        let mut p = SimPlant::new(
            &passol(),
            &Scenario::default(),
            SimOptions {
                ground,
                ..SimOptions::default()
            },
            ObservationSource::PerfectState,
        );
        let mut x = [0.0; 10];
        x[ix::ALPHA] = 20.0 * DEG;
        p.set_state(x, 0.25);
        let mut max: f64 = 0.0;
        for _ in 0..3000 {
            p.actuate(&Command {
                shift_target: 0.25,
                ..Command::default()
            });
            p.advance(1e-3).unwrap();
            max = max.max(p.truth().alpha.abs());
        }
        (max, p.truth())
    };
    let (max, end) = fall(true);
    assert!(max <= draisine_sim::GROUND_CONTACT_RAD, "{}", max / DEG);
    assert_eq!(end.alpha, draisine_sim::GROUND_CONTACT_RAD);
    assert_eq!(end.alpha_dot, 0.0);
    let (max, _) = fall(false);
    assert!(max > 100.0 * DEG, "{}", max / DEG);
}
