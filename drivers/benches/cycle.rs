//! Speed of the robot cycle.
//!
//! - `robot_cycle`: one cycle of the robot plant (receive and decode the cycle's PDOs
//!   and sensor frames, build the measurement, estimate, watchdog, encode and send the
//!   RPDOs and SYNC) over a bus that hands the frames over at once, with a pass-through
//!   estimator. Target ≤ 20 µs.
//! - `robot_cycle_state_estimator`: the same with `draisine-behaviours`' state estimator
//!   and the gains of missions/robots/passol-gains.ron (what `draisine run` uses).
//! - `emulated_cycle`: one 2 ms cycle of the whole emulated robot (the driver plus the
//!   emulated bus, drives, sensors and a linear physics model). Real-time factor =
//!   2 ms / this time; target ≥ 50×.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use draisine_drivers::canopen::pdo::DriveValues;
use draisine_drivers::frame::Received;
use draisine_drivers::{BusError, BusEvent, CanBus, Frame, RobotPlant};
use draisine_engine::Plant;
use std::hint::black_box;

/// Hands over one cycle's frames (the fixture's TPDOs and sensor frames, statusword
/// "operation enabled") each time a SYNC is sent.
struct Scripted {
    cycle: Vec<Frame>,
    next: usize,
    now: f64,
    pending: bool,
}

impl CanBus for Scripted {
    fn now_s(&self) -> f64 {
        self.now
    }
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        if frame.id() == 0x080 {
            self.pending = true;
            self.next = 0;
        }
        Ok(())
    }
    fn recv_until(&mut self, deadline: f64) -> Result<Option<Received>, BusError> {
        if self.pending && self.next < self.cycle.len() {
            let f = self.cycle[self.next];
            self.next += 1;
            self.now += 20e-6;
            return Ok(Some(Received {
                t_s: self.now,
                event: BusEvent::Frame(f),
            }));
        }
        self.pending = false;
        self.now = self.now.max(deadline);
        Ok(None)
    }
}

fn cycle_frames(config: &draisine_drivers::BusConfig) -> Vec<Frame> {
    let mut frames = Vec::new();
    let fb = DriveValues {
        statusword: 0x0237,
        position: 1234,
        velocity: -56,
        ..DriveValues::default()
    };
    for d in &config.drives {
        for p in &d.tpdo {
            let mut data = [0u8; 8];
            let n = p.pack(&fb, &mut data);
            frames.push(Frame::new(p.cob_id, &data[..n]).unwrap());
        }
    }
    for s in [&config.imu, &config.wheel_encoder] {
        for f in &s.frames {
            frames.push(
                Frame::new(f.cob_id, &[1, 2, 3, 4, 5, 6, 7, 8][..usize::from(f.len)]).unwrap(),
            );
        }
    }
    for node in [1u16, 2, 3, 10, 11] {
        frames.push(Frame::new(0x700 + node, &[0x05]).unwrap());
    }
    frames
}

fn robot_cycle(c: &mut Criterion) {
    let config = common::bus_config();
    let frames = cycle_frames(&config);
    let bus = Scripted {
        cycle: frames,
        next: 0,
        now: 0.0,
        pending: false,
    };
    let mut plant = RobotPlant::new(
        bus,
        config,
        common::geometry(),
        Box::new(common::PassThrough::default()),
    );
    plant.arm();
    let k = common::balance_gain();
    c.bench_function("robot_cycle", |b| {
        b.iter(|| {
            let o = plant.observe();
            plant.actuate(&common::balance(&k, &o));
            plant.advance(black_box(0.002)).unwrap();
        })
    });
}

fn robot_cycle_state_estimator(c: &mut Criterion) {
    let config = common::bus_config();
    let frames = cycle_frames(&config);
    let bus = Scripted {
        cycle: frames,
        next: 0,
        now: 0.0,
        pending: false,
    };
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let gains =
        draisine_behaviours::gains::GainTable::load(&root.join("missions/robots/passol-gains.ron"))
            .expect("the gain table loads");
    let estimator = draisine_behaviours::estimator::StateEstimator::new(1.06, &gains.estimator);
    let mut plant = RobotPlant::new(bus, config, common::geometry(), Box::new(estimator));
    plant.arm();
    let k = common::balance_gain();
    c.bench_function("robot_cycle_state_estimator", |b| {
        b.iter(|| {
            let o = plant.observe();
            plant.actuate(&common::balance(&k, &o));
            plant.advance(black_box(0.002)).unwrap();
        })
    });
}

fn emulated_cycle(c: &mut Criterion) {
    let mut plant = common::emulated_plant(common::LinearPhysics::at_roll(0.0), 3);
    plant.arm();
    let k = common::balance_gain();
    plant.bus_mut().nodes_mut().physics_mut().x[0] = 0.01;
    c.bench_function("emulated_cycle_2ms", |b| {
        b.iter(|| {
            let o = plant.observe();
            plant.actuate(&common::balance(&k, &o));
            plant.advance(black_box(0.002)).unwrap();
        })
    });
}

criterion_group!(
    benches,
    robot_cycle,
    robot_cycle_state_estimator,
    emulated_cycle
);
criterion_main!(benches);
