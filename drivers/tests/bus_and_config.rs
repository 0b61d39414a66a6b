//! The emulated bus's timing and arbitration, and the checks of the bus section.

mod common;

use draisine_drivers::bus::DriveObject;
use draisine_drivers::config::BusConfig;
use draisine_drivers::fault::{BusFault, BusFaultKind};
use draisine_drivers::transport::emulated::{EmulatedBus, EmulatedNodes, Outbox};
use draisine_drivers::{BusEvent, CanBus, Frame};

/// Nodes that answer every frame from the master with three frames of decreasing id.
struct Echo;
impl EmulatedNodes for Echo {
    fn on_frame(&mut self, t_s: f64, frame: &Frame, out: &mut Outbox) {
        if frame.id() == 0x080 {
            for id in [0x183u16, 0x182, 0x181] {
                out.push(t_s, Frame::new(id, &[0; 8]).unwrap());
            }
        }
    }
    fn advance_to(&mut self, _t_s: f64, _out: &mut Outbox) {}
    fn next_wakeup_s(&self) -> f64 {
        f64::INFINITY
    }
}

#[test]
fn arbitration_by_identifier_and_frame_timing() {
    let mut bus = EmulatedBus::new(Echo, 1_000_000, 1);
    bus.send(&Frame::new(0x080, &[]).unwrap()).unwrap();
    let mut got = Vec::new();
    while let Some(r) = bus.recv_until(0.01).unwrap() {
        if let BusEvent::Frame(f) = r.event {
            got.push((f.id(), r.t_s));
        }
    }
    // Lowest id wins arbitration, whatever the queue order.
    assert_eq!(
        got.iter().map(|g| g.0).collect::<Vec<_>>(),
        [0x181, 0x182, 0x183]
    );
    // SYNC: 47 bits; each 8-byte frame 47 + 64 = 111 bits (ISO 11898-1 without
    // stuffing), at 1 µs per bit.
    let expect = [47.0 + 111.0, 47.0 + 222.0, 47.0 + 333.0];
    for ((_, t), e) in got.iter().zip(expect) {
        assert!((t - e * 1e-6).abs() < 1e-12, "{t} vs {e} µs");
    }
}

#[test]
fn loss_is_seeded_and_bus_off_refuses_sends() {
    let count = |seed| {
        let mut bus = EmulatedBus::new(Echo, 1_000_000, seed);
        bus.inject(BusFault {
            from_s: 0.0,
            until_s: f64::INFINITY,
            kind: BusFaultKind::Loss {
                probability: 0.5,
                cob_ids: (0x181, 0x183),
            },
        });
        let mut n = 0;
        for k in 0..200 {
            bus.send(&Frame::new(0x080, &[]).unwrap()).unwrap();
            while bus.recv_until(f64::from(k + 1) * 1e-3).unwrap().is_some() {
                n += 1;
            }
        }
        n
    };
    let (a, b) = (count(5), count(5));
    assert_eq!(a, b, "same seed, same losses");
    // 600 frames at p = 0.5: 300 ± 5σ (σ ≈ 12).
    assert!((240..=360).contains(&a), "{a}");
    let mut bus = EmulatedBus::new(Echo, 1_000_000, 1);
    bus.inject(BusFault {
        from_s: 0.0,
        until_s: 1.0,
        kind: BusFaultKind::BusOff,
    });
    assert!(bus.send(&Frame::new(0x080, &[]).unwrap()).is_err());
    assert_eq!(
        bus.recv_until(0.5).unwrap().map(|r| r.event),
        Some(BusEvent::Error(
            draisine_drivers::frame::BusErrorKind::BusOff
        ))
    );
}

#[test]
fn the_fixture_compiles_with_its_budget() {
    let c = common::bus_config();
    assert_eq!(c.drives.len(), 4);
    // Worst-case cycle bits worked out by hand in passol-bus.ron's header (Davis et al.
    // 2007, eq. (3)): 1 400 bits of frames + 15.6 bits of heartbeats per 2 ms = 70.8%.
    assert!((c.cycle_bits - 1415.6).abs() < 0.5, "{}", c.cycle_bits);
    let load = c.bus_load();
    assert!((load - 0.7078).abs() < 0.001, "load {load}");
}

fn err(edit: impl FnOnce(&mut draisine_drivers::bus::BusSection)) -> String {
    let mut s = common::bus_section();
    edit(&mut s);
    BusConfig::compile(&s).unwrap_err().to_string()
}

#[test]
fn bad_bus_sections_are_refused_with_where_and_why() {
    let e = err(|s| {
        s.sync_period_s = 0.001;
        s.sync_window_s = 0.0006;
    });
    assert!(e.contains("lengthen the SYNC period"), "{e}");
    assert!(
        e.contains("1408 bits, 141%"),
        "the fixture's header works it out: {e}"
    );
    let e = err(|s| s.drives[1].node_id = 1);
    assert!(e.contains("node id 1 is already used"), "{e}");
    let e = err(|s| s.drives[1].node_id = 0);
    assert!(
        e.contains("drives[1] (Steering)") && e.contains("1..=127"),
        "{e}"
    );
    let e = err(|s| s.drives[0].tpdo[1].cob_id = 0x18A);
    assert!(
        e.contains("imu.frames[0]: COB-ID 0x18A is already used by drive Balancer Transmit PDO 2"),
        "{e}"
    );
    let e = err(|s| s.drives[0].rpdo[0].objects = vec![DriveObject::Controlword]);
    assert!(e.contains("must map TargetTorque"), "{e}");
    let e = err(|s| {
        s.drives[0].tpdo[0]
            .objects
            .push(DriveObject::VelocityActual)
    });
    assert!(e.contains("at most 8"), "{e}");
    let e = err(|s| s.drives[0].heartbeat_timeout_ms = 50);
    assert!(e.contains("must exceed heartbeat_period_ms"), "{e}");
    let e = err(|s| s.imu.frames[0].fields[1].byte = 7);
    assert!(
        e.contains("imu.frames[0].fields[1]") && e.contains("do not fit"),
        "{e}"
    );
    let e = err(|s| s.imu.frames[0].fields[1].byte = 1);
    assert!(e.contains("overlaps"), "{e}");
    let e = err(|s| {
        s.drives.remove(2);
    });
    assert!(e.contains("no drive for the RearWheel"), "{e}");
    let e = err(|s| s.sync_window_s = 0.003);
    assert!(e.contains("below the SYNC period"), "{e}");
    let e = err(|s| {
        if let draisine_drivers::bus::DriveScaling::Rotary { wheel_radius_m, .. } =
            &mut s.drives[2].scaling
        {
            *wheel_radius_m = None;
        }
    });
    assert!(e.contains("wheel_radius_m"), "{e}");
}

#[test]
fn the_bus_section_loads_inside_the_robot_file() {
    // passol.ron carries the fixture as its `bus` section: the drivers' section loader
    // (located diagnostics, hex literals) reads it, and it equals the fixture the driver
    // tests use.
    let robot = include_str!("../../missions/robots/passol.ron");
    let bus = draisine_drivers::bus::load_str(robot, "passol.ron").expect("passol.ron loads");
    assert_eq!(bus, Some(common::bus_section()));
}
