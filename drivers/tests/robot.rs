//! The robot plant over the emulated bus: start-up, arming, closed-loop balance through
//! the whole driver stack, limits, and every injectable fault ending in a health flag.

mod common;

use common::*;
use draisine_drivers::cia402::State402;
use draisine_drivers::fault::{BusFault, BusFaultKind, NodeFault, NodeFaultKind};
use draisine_engine::scenario::Actuator;
use draisine_engine::{Command, DriveState, Plant};

const PERIOD: f64 = 0.002;

/// Run `seconds` of closed-loop balance through the plant (arming first).
fn run_balance(plant: &mut RobotPlant<EmuBus>, seconds: f64) -> Vec<f64> {
    let k = balance_gain();
    let mut roll = Vec::new();
    let n = (seconds / PERIOD).round() as usize;
    for _ in 0..n {
        let o = plant.observe();
        plant.actuate(&balance(&k, &o));
        plant
            .advance(PERIOD)
            .expect("the robot plant never fails on the emulator");
        roll.push(o.alpha);
    }
    roll
}

use draisine_drivers::{CanBus, RobotPlant};

#[test]
fn starts_configures_by_sdo_and_stays_disabled_unarmed() {
    let mut plant = emulated_plant(LinearPhysics::at_roll(0.0), 1);
    for _ in 0..100 {
        plant.actuate(&Command {
            tau_b: 10.0,
            ..Command::default()
        });
        plant.advance(PERIOD).unwrap();
    }
    let emu = plant.bus().nodes();
    // Unarmed: the drives were never enabled and produced no torque.
    assert_eq!(
        emu.drive_state(Actuator::Balancer),
        Some(State402::SwitchOnDisabled)
    );
    assert_eq!(emu.actuation().tau_b, 0.0);
    let syncs = emu.syncs();
    let o = plant.observe();
    assert_eq!(o.health.drives[0], DriveState::Disabled);
    assert!(!o.health.heartbeat_lost);
    assert!(
        o.health.imu_age_s < PERIOD,
        "fresh IMU: {}",
        o.health.imu_age_s
    );
    assert_eq!(o.health.malformed_frames, 0);
    assert!(syncs >= 100);
}

#[test]
fn unarmed_sends_no_receive_pdo_at_all() {
    use draisine_drivers::transport::candump::{CandumpReplay, Recording};
    let config = bus_config();
    let emulator =
        draisine_drivers::RobotEmulator::new(&config, geometry(), LinearPhysics::at_roll(0.0));
    let bus = draisine_drivers::transport::emulated::EmulatedBus::new(emulator, 1_000_000, 3);
    let rec = Recording::new(bus, Vec::new(), "emu0", 0.0);
    let mut plant = RobotPlant::new(rec, config, geometry(), Box::new(PassThrough::default()));
    plant.start().unwrap();
    for _ in 0..50 {
        plant.actuate(&Command {
            tau_b: 5.0,
            f_r: 20.0,
            ..Command::default()
        });
        plant.advance(PERIOD).unwrap();
    }
    let (_, log, result) = plant.into_bus().finish();
    result.unwrap();
    let replay = CandumpReplay::read(log.as_slice(), Some("emu0")).unwrap();
    let ids: Vec<u32> = replay
        .events()
        .iter()
        .filter_map(|e| match e.event {
            draisine_drivers::BusEvent::Frame(f) => Some(f.id()),
            _ => None,
        })
        .collect();
    // SYNCs and TPDOs flowed (the sensors are read unarmed)...
    assert!(ids.iter().filter(|&&id| id == 0x080).count() >= 50);
    assert!(ids.contains(&0x181));
    // ...but not one RPDO (the fixture's RPDO COB-IDs are 0x201, 0x202, 0x203).
    assert!(
        !ids.iter().any(|id| (0x201..=0x203).contains(id)),
        "an RPDO was sent unarmed"
    );
}

#[test]
fn arming_enables_every_drive_through_the_state_machine() {
    let mut plant = emulated_plant(LinearPhysics::at_roll(0.0), 2);
    plant.arm();
    let mut states = Vec::new();
    for _ in 0..10 {
        plant.actuate(&Command::default());
        plant.advance(PERIOD).unwrap();
        states.push(plant.drive_state(0));
    }
    // CiA 402 transitions 2, 3, 4: one per cycle, each seen in the statusword.
    assert!(states.contains(&Some(State402::ReadyToSwitchOn)));
    assert!(states.contains(&Some(State402::SwitchedOn)));
    assert!(plant.all_enabled(), "states seen: {states:?}");
    let o = plant.observe();
    assert_eq!(o.health.drives[..4], [DriveState::OperationEnabled; 4]);
    // An absent drive (no second balancer axis on the Passol) stays Unknown.
    assert_eq!(o.health.drives[4], DriveState::Unknown);
    plant.disarm();
    for _ in 0..5 {
        plant.advance(PERIOD).unwrap();
    }
    assert_eq!(plant.drive_state(0), Some(State402::ReadyToSwitchOn));
}

#[test]
fn balances_through_the_bus_like_the_direct_simulation() {
    // From 2° of roll (CONTROL-NOTES: balance from 1–2°), 3 s of the pole-placement law.
    // The robot is held upright while the bus comes up and the drives are enabled, then
    // let go at 2° of roll.
    let alpha0 = 2f64.to_radians();
    let mut plant = emulated_plant(LinearPhysics::at_roll(0.0), 4);
    plant.arm();
    for _ in 0..5 {
        plant.actuate(&Command::default());
        plant.advance(PERIOD).unwrap();
    }
    plant.bus_mut().nodes_mut().physics_mut().x = [alpha0, 0.0, 0.0, 0.0];
    let start = *plant.bus().nodes().physics();
    let bus_roll = run_balance(&mut plant, 3.0);
    // Direct simulation: same physics, same law, the bus's one-period delay, no
    // quantisation.
    let k = balance_gain();
    let mut direct = start;
    let mut held = Command::default();
    let mut direct_roll = Vec::new();
    for _ in 0..bus_roll.len() {
        let m = direct.sensors();
        let o = draisine_engine::Observation {
            alpha: m.imu_roll,
            alpha_dot: m.imu_roll_rate,
            beta: m.beta,
            beta_dot: m.beta_dot,
            ..Default::default()
        };
        direct_roll.push(o.alpha);
        let next = balance(&k, &o);
        direct.advance(&held, PERIOD);
        held = next;
    }
    let peak = bus_roll.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    let last = bus_roll.last().copied().unwrap_or(f64::NAN);
    assert!(peak < 4.0 * alpha0, "stayed up: peak roll {peak}");
    assert!(last.abs() < 0.05 * alpha0, "settled: final roll {last}");
    // The bus run's first observation predates the let-go (sampled at the SYNC before).
    let max_diff = bus_roll[1..]
        .iter()
        .zip(&direct_roll)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // Quantisation (1e-4 rad IMU, 1 ‰ torque = 0.05 N·m) and one more period of
    // latency: the runs agree to 10% of the initial roll.
    assert!(
        max_diff < 0.1 * alpha0,
        "bus vs direct differ by {max_diff} rad"
    );
}

#[test]
fn torque_limit_is_enforced_at_the_driver() {
    let mut plant = emulated_plant(LinearPhysics::at_roll(0.0), 5);
    plant.arm();
    for _ in 0..10 {
        plant.actuate(&Command {
            tau_b: 1000.0,
            tau_sigma: f64::NAN,
            ..Command::default()
        });
        plant.advance(PERIOD).unwrap();
    }
    let a = *plant.bus().nodes().actuation();
    // The fixture's balancer limit: max_joint_torque_nm = 80.
    assert!(
        (a.tau_b - 80.0).abs() < 0.05,
        "limited to 80 N·m: {}",
        a.tau_b
    );
    assert_eq!(a.tau_sigma, 0.0, "a NaN command gives no torque");
    assert!(plant.diagnostics().clamped_commands > 0);
    assert!(plant.diagnostics().non_finite_commands > 0);
}

fn armed(seed: u64) -> RobotPlant<EmuBus> {
    let mut plant = emulated_plant(LinearPhysics::at_roll(0.0), seed);
    plant.arm();
    for _ in 0..10 {
        plant.actuate(&Command::default());
        plant.advance(PERIOD).unwrap();
    }
    assert!(plant.all_enabled());
    plant
}

fn run(plant: &mut RobotPlant<EmuBus>, cycles: usize) {
    for _ in 0..cycles {
        plant.actuate(&Command::default());
        plant.advance(PERIOD).unwrap();
    }
}

#[test]
fn drive_fault_is_reported_with_its_emcy_and_reset_on_arming() {
    let mut plant = armed(6);
    let t = plant.bus().nodes().truth().t_s;
    plant.bus_mut().nodes_mut().inject(NodeFault {
        from_s: t + 0.01,
        until_s: f64::INFINITY,
        kind: NodeFaultKind::DriveFault {
            actuator: Actuator::Steering,
            code: 0x2310,
        },
    });
    run(&mut plant, 20);
    let o = plant.observe();
    assert_eq!(o.health.drives[1], DriveState::Fault);
    assert!(o.health.any_drive_fault());
    let cause = plant.cause().unwrap();
    assert!(cause.contains("steering drive in fault"), "{cause}");
    assert!(cause.contains("0x2310"), "{cause}");
    // The computer never resets a fault by itself...
    run(&mut plant, 10);
    assert_eq!(plant.drive_state(1), Some(State402::Fault));
    // ...arming again does (transition 15), then 2, 3, 4.
    plant.arm();
    run(&mut plant, 12);
    assert!(plant.all_enabled());
}

#[test]
fn heartbeat_loss_is_flagged_within_the_consumer_time() {
    let mut plant = armed(7);
    let t = plant.bus().nodes().truth().t_s;
    plant.bus_mut().nodes_mut().inject(NodeFault {
        from_s: t,
        until_s: f64::INFINITY,
        kind: NodeFaultKind::NoHeartbeat { node: 3 },
    });
    // Consumer time 150 ms (fixture): not lost after 100 ms, lost by 210 ms.
    run(&mut plant, 50);
    assert!(!plant.observe().health.heartbeat_lost);
    run(&mut plant, 55);
    let o = plant.observe();
    assert!(o.health.heartbeat_lost);
    assert_eq!(plant.diagnostics().heartbeat_lost_node, Some(3));
    // Its drive can no longer be trusted to be enabled.
    assert_eq!(o.health.drives[2], DriveState::Unknown);
}

#[test]
fn every_nodes_lost_heartbeat_is_detected_within_its_consumer_time() {
    // Every node the bus section monitors (the drives, the IMU, the wheel encoder), each
    // in its own run: the heartbeat stops at t; the consumer (CiA 301 §7.2.8.3.2.2) must
    // flag it once its consumer time has passed since the last heartbeat, not before,
    // and no later than the cycle after (a 2 ms SYNC period).
    let config = bus_config();
    let mut nodes: Vec<(u8, f64)> = config
        .drives
        .iter()
        .map(|d| (d.node_id, d.heartbeat_timeout_s))
        .collect();
    nodes.push((config.imu.node_id, config.imu.heartbeat_timeout_s));
    nodes.push((
        config.wheel_encoder.node_id,
        config.wheel_encoder.heartbeat_timeout_s,
    ));
    assert_eq!(nodes.len(), config.drives.len() + 2);
    for (i, &(node, timeout_s)) in nodes.iter().enumerate() {
        let mut plant = armed(20 + i as u64);
        let t = plant.bus().now_s();
        plant.bus_mut().nodes_mut().inject(NodeFault {
            from_s: t,
            until_s: f64::INFINITY,
            kind: NodeFaultKind::NoHeartbeat { node },
        });
        let last = plant
            .heartbeats()
            .node(node)
            .and_then(|m| m.last_s)
            .expect("every node sent a heartbeat during start-up");
        let mut flagged = None;
        for _ in 0..200 {
            run(&mut plant, 1);
            let now = plant.bus().now_s();
            if plant.observe().health.heartbeat_lost {
                flagged = Some(now);
                break;
            }
        }
        let flagged = flagged.unwrap_or_else(|| panic!("node {node}: never flagged"));
        let after = flagged - last;
        assert!(
            after > timeout_s && after <= timeout_s + 2.0 * PERIOD,
            "node {node}: flagged {after:.4} s after its last heartbeat (consumer time {timeout_s} s)"
        );
        assert_eq!(plant.diagnostics().heartbeat_lost_node, Some(node));
        let cause = plant.cause().unwrap_or_default();
        assert!(
            cause.contains(&format!("heartbeat lost (node {node})")),
            "{cause}"
        );
    }
}

#[test]
fn silent_imu_shows_as_a_stale_sensor() {
    let mut plant = armed(8);
    let t = plant.bus().nodes().truth().t_s;
    plant.bus_mut().nodes_mut().inject(NodeFault {
        from_s: t,
        until_s: f64::INFINITY,
        kind: NodeFaultKind::Silent { node: 10 },
    });
    run(&mut plant, 25);
    let o = plant.observe();
    assert!(o.health.imu_age_s >= 0.045, "age {}", o.health.imu_age_s);
    assert!(o.health.encoder_age_s < 0.003);
}

#[test]
fn malformed_frames_are_counted_and_ignored() {
    let mut plant = armed(9);
    let t = plant.bus().nodes().truth().t_s;
    plant.bus_mut().inject(BusFault {
        from_s: t,
        until_s: t + 0.1,
        kind: BusFaultKind::Malformed { probability: 0.3 },
    });
    run(&mut plant, 100);
    let o = plant.observe();
    let corrupted = plant.bus().stats().corrupted;
    assert!(corrupted > 10, "some frames were corrupted: {corrupted}");
    assert!(o.health.malformed_frames > 0);
    // A corrupted frame keeps its id and gets another length: every one is caught.
    assert_eq!(u64::from(o.health.malformed_frames), corrupted);
    // The robot keeps running: drives enabled, samples fresh after the fault ends.
    run(&mut plant, 10);
    let o = plant.observe();
    assert!(o.health.imu_age_s < 0.003);
}

#[test]
fn bus_off_is_a_bus_error_and_stales_every_sample() {
    let mut plant = armed(10);
    let t = plant.bus().now_s();
    plant.bus_mut().inject(BusFault {
        from_s: t,
        until_s: t + 0.3,
        kind: BusFaultKind::BusOff,
    });
    run(&mut plant, 100);
    let o = plant.observe();
    assert!(o.health.bus_errors >= 1);
    assert!(plant.diagnostics().bus_off);
    assert!(o.health.imu_age_s > 0.15);
    assert!(o.health.heartbeat_lost);
    let cause = plant.cause().unwrap();
    assert!(cause.contains("bus-off"), "{cause}");
    // The drives lost their SYNC for more than 10 periods and faulted (EMCY 0x8100).
    run(&mut plant, 200);
    let o = plant.observe();
    assert!(!plant.diagnostics().bus_off);
    assert_eq!(o.health.drives[0], DriveState::Fault);
}

#[test]
fn frame_loss_and_delay_degrade_but_do_not_stop_the_robot() {
    let mut plant = armed(11);
    let t = plant.bus().now_s();
    plant.bus_mut().inject(BusFault {
        from_s: t,
        until_s: f64::INFINITY,
        kind: BusFaultKind::Loss {
            probability: 0.2,
            cob_ids: (0x180, 0x2FF),
        },
    });
    plant.bus_mut().inject(BusFault {
        from_s: t,
        until_s: f64::INFINITY,
        kind: BusFaultKind::Delay { delay_s: 0.0015 },
    });
    run(&mut plant, 200);
    let stats = plant.bus().stats();
    assert!(stats.lost > 50);
    assert!(plant.diagnostics().late_frames > 0);
    let o = plant.observe();
    // With 20% loss a sample is at most a few periods old.
    assert!(o.health.imu_age_s < 0.02, "age {}", o.health.imu_age_s);
}

#[test]
fn same_seed_same_run_bit_for_bit() {
    let go = || {
        let mut plant = emulated_plant(LinearPhysics::at_roll(0.02), 12);
        plant.arm();
        plant.bus_mut().inject(BusFault {
            from_s: 0.0,
            until_s: f64::INFINITY,
            kind: BusFaultKind::Loss {
                probability: 0.1,
                cob_ids: (0, 0x7FF),
            },
        });
        run_balance(&mut plant, 0.5)
    };
    let a = go();
    let b = go();
    assert_eq!(
        a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn brake_is_the_rear_drives_quick_stop() {
    let mut p = LinearPhysics::at_roll(0.0);
    p.v_r = 2.0;
    let mut plant = emulated_plant(p, 13);
    plant.arm();
    run(&mut plant, 10);
    for _ in 0..10 {
        plant.actuate(&Command {
            brake: true,
            ..Command::default()
        });
        plant.advance(PERIOD).unwrap();
    }
    assert_eq!(plant.drive_state(2), Some(State402::QuickStopActive));
    assert_eq!(plant.observe().health.drives[2], DriveState::QuickStop);
    // Braking force opposes the motion.
    assert!(plant.bus().nodes().actuation().f_r < 0.0);
}
