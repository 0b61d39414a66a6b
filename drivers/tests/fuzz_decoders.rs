//! Malformed frames never panic: random frames into every decoder, and into the robot
//! plant's cycle through a bus that delivers nothing but random frames.

mod common;

use draisine_drivers::bus::{DriveObject, FieldKind, PdoBus};
use draisine_drivers::canopen::pdo::{DriveValues, PdoKind, PdoLayout};
use draisine_drivers::canopen::sdo::{AbortCode, ObjectDictionary, SdoClient, SdoServer};
use draisine_drivers::canopen::{emcy, heartbeat, nmt, sync};
use draisine_drivers::cia402::{Command402, DeviceStateMachine, State402};
use draisine_drivers::config::read_field;
use draisine_drivers::frame::Received;
use draisine_drivers::transport::candump::parse_line;
use draisine_drivers::{BusError, BusEvent, CanBus, Frame, RobotPlant};
use draisine_engine::Plant;
use proptest::prelude::*;

fn frame() -> impl Strategy<Value = Frame> {
    (0u32..0x800, proptest::collection::vec(any::<u8>(), 0..=8))
        .prop_map(|(id, data)| Frame::with_id(id, false, &data).unwrap())
}

struct Od;
impl ObjectDictionary for Od {
    fn read(&self, _i: u16, _s: u8, buf: &mut [u8; 64]) -> Result<usize, AbortCode> {
        buf[..20].fill(7);
        Ok(20)
    }
    fn write(&mut self, _i: u16, _s: u8, _d: &[u8]) -> Result<(), AbortCode> {
        Ok(())
    }
}

proptest! {
    #[test]
    fn protocol_decoders_never_panic(frames in proptest::collection::vec(frame(), 1..40)) {
        let tpdo = PdoLayout::compile(PdoKind::Transmit, &PdoBus {
            number: 1,
            cob_id: 0x181,
            objects: vec![DriveObject::Statusword, DriveObject::PositionActual],
        }).unwrap();
        let mut client = SdoClient::new(1);
        client.start_upload(0x1008, 0);
        let mut server = SdoServer::new(1);
        let mut device = DeviceStateMachine::new();
        for f in &frames {
            let _ = nmt::decode_command(f);
            let _ = heartbeat::decode(f);
            let _ = emcy::decode(f);
            let _ = sync::decode(f);
            let mut v = DriveValues::default();
            let _ = tpdo.unpack(f.data(), &mut v);
            let _ = State402::from_statusword(v.statusword);
            let _ = client.on_frame(f);
            let _ = server.on_frame(f, &mut Od);
            let word = u16::from_le_bytes([
                f.data().first().copied().unwrap_or(0),
                f.data().get(1).copied().unwrap_or(0),
            ]);
            let _ = Command402::from_controlword(word, 0);
            let _ = device.apply(word);
            for kind in [FieldKind::I16, FieldKind::U32, FieldKind::Bit(7), FieldKind::I32] {
                for byte in 0..8 {
                    prop_assert!(read_field(f.data(), byte, kind).is_finite());
                }
            }
        }
    }

    #[test]
    fn candump_parser_never_panics(line in "\\PC{0,60}", tail in "[0-9A-Fa-f#R.]{0,24}") {
        let _ = parse_line(&line, 1);
        let _ = parse_line(&format!("(1.0) can0 {tail}"), 1);
        let _ = parse_line(&format!("({line}) can0 123#{tail}"), 1);
    }
}

/// A bus that answers the robot with random frames (and errors) only.
struct Noise {
    frames: Vec<Received>,
    next: usize,
    now: f64,
}
impl CanBus for Noise {
    fn now_s(&self) -> f64 {
        self.now
    }
    fn send(&mut self, _f: &Frame) -> Result<(), BusError> {
        Ok(())
    }
    fn recv_until(&mut self, deadline: f64) -> Result<Option<Received>, BusError> {
        match self.frames.get(self.next) {
            Some(r) if r.t_s <= deadline => {
                self.next += 1;
                self.now = self.now.max(r.t_s);
                Ok(Some(*r))
            }
            _ => {
                self.now = self.now.max(deadline);
                Ok(None)
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn the_robot_cycle_survives_random_frames(
        // Ids near the robot's own (PDOs, heartbeats, EMCY) so the real paths are hit.
        raw in proptest::collection::vec(
            (prop_oneof![0x080u32..0x090, 0x180u32..0x190, 0x280u32..0x290, 0x700u32..0x710, 0u32..0x800],
             proptest::collection::vec(any::<u8>(), 0..=8), any::<bool>()),
            1..300),
    ) {
        let frames = raw
            .iter()
            .enumerate()
            .map(|(i, (id, data, err))| Received {
                t_s: i as f64 * 1e-4,
                event: if *err && data.first() == Some(&0) {
                    BusEvent::Error(draisine_drivers::frame::BusErrorKind::Protocol)
                } else {
                    BusEvent::Frame(Frame::with_id(*id, false, data).unwrap())
                },
            })
            .collect();
        let bus = Noise { frames, next: 0, now: 0.0 };
        let mut plant = RobotPlant::new(
            bus,
            common::bus_config(),
            common::geometry(),
            Box::new(common::PassThrough::default()),
        );
        plant.arm();
        for _ in 0..20 {
            plant.actuate(&draisine_engine::Command { tau_b: f64::NAN, ..Default::default() });
            plant.advance(0.002).unwrap();
            let o = plant.observe();
            prop_assert!(o.health.imu_age_s >= 0.0);
        }
    }
}
