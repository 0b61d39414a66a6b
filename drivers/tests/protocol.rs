//! Protocol tests with frames from the specifications. Section and table numbers are
//! those of CiA 301 v4.2.0 (CANopen application layer and communication profile) and
//! CiA 402-2 (drives and motion control, = IEC 61800-7-201); the frames are written out
//! by hand from the bit layouts those sections give.

use draisine_drivers::bus::{DriveObject, PdoBus};
use draisine_drivers::canopen::emcy;
use draisine_drivers::canopen::heartbeat;
use draisine_drivers::canopen::nmt::{self, NmtCommand, NmtState};
use draisine_drivers::canopen::pdo::{DriveValues, PdoKind, PdoLayout};
use draisine_drivers::canopen::sdo::{AbortCode, ObjectDictionary, SdoClient, SdoServer, SdoStep};
use draisine_drivers::canopen::sync::{self, SyncProducer};
use draisine_drivers::cia402::{
    self, Command402, DeviceStateMachine, Goal, State402, next_controlword,
};
use draisine_drivers::transport::candump::parse_line;
use draisine_drivers::{BusEvent, Frame};
use draisine_engine::DriveState;

/// A frame from its candump text, e.g. `"605#2B17100064000000"`.
fn f(text: &str) -> Frame {
    match parse_line(&format!("(0.000000) can0 {text}"), 1)
        .unwrap()
        .event
    {
        BusEvent::Frame(frame) => frame,
        e => panic!("not a frame: {e:?}"),
    }
}

#[test]
fn nmt_node_control_frames() {
    // §7.2.8.3.1.1: COB-ID 0, byte 0 the command specifier, byte 1 the node id.
    assert_eq!(NmtCommand::Start.frame(5), f("000#0105"));
    assert_eq!(NmtCommand::Stop.frame(5), f("000#0205"));
    assert_eq!(NmtCommand::EnterPreOperational.frame(0), f("000#8000"));
    assert_eq!(NmtCommand::ResetNode.frame(127), f("000#817F"));
    assert_eq!(NmtCommand::ResetCommunication.frame(0), f("000#8200"));
    assert_eq!(
        nmt::decode_command(&f("000#0105")),
        Some((NmtCommand::Start, 5))
    );
    // Node id 128 and an unknown specifier are not NMT commands.
    assert_eq!(nmt::decode_command(&f("000#0180")), None);
    assert_eq!(nmt::decode_command(&f("000#0305")), None);
    assert_eq!(nmt::decode_command(&f("000#01")), None);
}

#[test]
fn heartbeat_and_boot_up_frames() {
    // §7.2.8.3.2.2 (heartbeat), §7.2.8.3.3 (boot-up): COB-ID 0x700 + id, one byte state:
    // 0x00 boot-up, 0x04 stopped, 0x05 operational, 0x7F pre-operational.
    assert_eq!(heartbeat::decode(&f("705#00")), Some((5, NmtState::BootUp)));
    assert_eq!(
        heartbeat::decode(&f("705#04")),
        Some((5, NmtState::Stopped))
    );
    assert_eq!(
        heartbeat::decode(&f("705#05")),
        Some((5, NmtState::Operational))
    );
    assert_eq!(
        heartbeat::decode(&f("77F#7F")),
        Some((127, NmtState::PreOperational))
    );
    // Node guarding's toggle bit 7 is masked (§7.2.8.3.2.1).
    assert_eq!(
        heartbeat::decode(&f("705#85")),
        Some((5, NmtState::Operational))
    );
    assert_eq!(heartbeat::frame(5, NmtState::Operational), f("705#05"));
    assert_eq!(heartbeat::decode(&f("705#06")), None);
    assert_eq!(heartbeat::decode(&f("705#0500")), None);
    assert_eq!(heartbeat::decode(&f("700#05")), None);
}

#[test]
fn heartbeat_consumer_times_out_after_its_consumer_time() {
    // §7.2.8.3.2.2: the heartbeat event fires when no heartbeat comes within the
    // consumer time (object 0x1016); monitoring starts with the first heartbeat.
    let mut c = heartbeat::HeartbeatConsumer::new(0.0, 1.0);
    assert!(c.add(5, 0.15));
    c.on_heartbeat(0.1, 5, NmtState::Operational);
    assert!(!c.check(0.25));
    assert!(c.check(0.2501));
    assert_eq!(c.node(5).unwrap().losses, 1);
    c.on_heartbeat(0.3, 5, NmtState::Operational);
    assert!(!c.check(0.31));
    // A node never heard of is lost once the start-up time has passed.
    assert!(c.add(6, 0.15));
    c.check(0.9);
    assert!(!c.node(6).unwrap().lost);
    c.check(1.01);
    assert!(c.node(6).unwrap().lost);
}

#[test]
fn sdo_expedited_download() {
    // §7.2.4.3.3, initiate SDO download, expedited: ccs = 1, n = 4 − size, e = 1, s = 1.
    // Writing 100 ms (u16) to the producer heartbeat time 0x1017:00 of node 5:
    // 0x2B = 001 0 10 1 1 (n = 2).
    let mut c = SdoClient::new(5);
    assert_eq!(
        c.start_download(0x1017, 0, &100u16.to_le_bytes()),
        f("605#2B17100064000000")
    );
    // Response: scs = 3, 0x60, multiplexer echoed.
    assert_eq!(
        c.on_frame(&f("585#6017100000000000")),
        SdoStep::Done(vec![])
    );
    // A u32 (0x23 = n 0) and a u8 (0x2F = n 3).
    let mut c = SdoClient::new(1);
    assert_eq!(
        c.start_download(0x1800, 1, &0x8000_0181u32.to_le_bytes()),
        f("601#2300180181010080")
    );
    assert_eq!(
        c.start_download(0x6060, 0, &[10]),
        f("601#2F6060000A000000")
    );
}

#[test]
fn sdo_expedited_upload() {
    // §7.2.4.3.6: initiate upload, ccs = 2 (0x40). The response of a CiA 402 servo
    // drive to 0x1000 (device type 0x00020192: profile 402, servo): scs = 2, e = 1,
    // s = 1, n = 0 → 0x43.
    let mut c = SdoClient::new(3);
    assert_eq!(c.start_upload(0x1000, 0), f("603#4000100000000000"));
    assert_eq!(
        c.on_frame(&f("583#4300100092010200")),
        SdoStep::Done(vec![0x92, 0x01, 0x02, 0x00])
    );
    // A one-byte object: 0x4F (n = 3).
    let mut c = SdoClient::new(3);
    c.start_upload(0x6061, 0);
    assert_eq!(
        c.on_frame(&f("583#4F6160000A000000")),
        SdoStep::Done(vec![10])
    );
}

#[test]
fn sdo_segmented_upload() {
    // §7.2.4.3.6–7: initiate response without e, with s: 0x41 and the size (15 bytes,
    // the manufacturer device name 0x1008 "Passol balancer"); then upload segment
    // requests 0x60 / 0x70 (toggle) and responses with t, n (bytes without data) and c.
    let mut c = SdoClient::new(1);
    c.start_upload(0x1008, 0);
    assert_eq!(
        c.on_frame(&f("581#410810000F000000")),
        SdoStep::Send(f("601#6000000000000000"))
    );
    // "Passol " — t = 0, n = 0, c = 0.
    assert_eq!(
        c.on_frame(&f("581#00506173736F6C20")),
        SdoStep::Send(f("601#7000000000000000"))
    );
    // "balance" — t = 1.
    assert_eq!(
        c.on_frame(&f("581#1062616C616E6365")),
        SdoStep::Send(f("601#6000000000000000"))
    );
    // "r" — t = 0, n = 6, c = 1: 0x0D.
    assert_eq!(
        c.on_frame(&f("581#0D72000000000000")),
        SdoStep::Done(b"Passol balancer".to_vec())
    );
}

#[test]
fn sdo_segmented_download() {
    // §7.2.4.3.3–4 (download initiate, download segment): initiate with s and the size (0x21), segments with t, n, c; the
    // server answers each segment with 0x20 | t << 4.
    let mut c = SdoClient::new(2);
    let data = b"steering-01";
    assert_eq!(c.start_download(0x2000, 1, data), f("602#210020010B000000"));
    // "steerin" — t = 0, n = 0, c = 0.
    assert_eq!(
        c.on_frame(&f("582#6000200100000000")),
        SdoStep::Send(f("602#00737465657269 6E".replace(' ', "").as_str()))
    );
    // "g-01" — t = 1, n = 3, c = 1: 0x17.
    assert_eq!(
        c.on_frame(&f("582#2000000000000000")),
        SdoStep::Send(f("602#17672D3031000000"))
    );
    assert_eq!(
        c.on_frame(&f("582#3000000000000000")),
        SdoStep::Done(vec![])
    );
}

#[test]
fn sdo_abort_codes_and_toggle_errors() {
    // §7.2.4.3.17: abort, cs = 4 (0x80), code in bytes 4..7; Table 22 gives meanings.
    let mut c = SdoClient::new(5);
    c.start_upload(0x2100, 0);
    match c.on_frame(&f("585#8000210000000206")) {
        SdoStep::Abort(code, None) => {
            assert_eq!(code, AbortCode::NO_OBJECT);
            assert_eq!(
                code.meaning(),
                "object does not exist in the object dictionary"
            );
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(AbortCode(0x0504_0000).meaning(), "SDO protocol timed out");
    assert_eq!(
        AbortCode(0x0601_0002).meaning(),
        "attempt to write a read only object"
    );
    assert_eq!(
        AbortCode(0x0604_0042).to_string(),
        "0x06040042 (the number and length of the objects to be mapped would exceed PDO length)"
    );
    // A segment with the wrong toggle: the client aborts with 0x05030000.
    let mut c = SdoClient::new(1);
    c.start_upload(0x1008, 0);
    c.on_frame(&f("581#410810000F000000"));
    match c.on_frame(&f("581#10506173736F6C20")) {
        SdoStep::Abort(code, Some(frame)) => {
            assert_eq!(code, AbortCode::TOGGLE_BIT);
            assert_eq!(frame, f("601#8008100000000305"));
        }
        other => panic!("{other:?}"),
    }
    // Another node's answer is not ours.
    let mut c = SdoClient::new(1);
    c.start_upload(0x1000, 0);
    assert_eq!(c.on_frame(&f("582#4300100092010200")), SdoStep::Ignore);
}

struct Od([u8; 15]);
impl ObjectDictionary for Od {
    fn read(&self, index: u16, sub: u8, buf: &mut [u8; 64]) -> Result<usize, AbortCode> {
        match (index, sub) {
            (0x1008, 0) => {
                buf[..15].copy_from_slice(&self.0);
                Ok(15)
            }
            (0x1008, _) => Err(AbortCode::NO_SUB_INDEX),
            _ => Err(AbortCode::NO_OBJECT),
        }
    }
    fn write(&mut self, index: u16, _sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        match index {
            0x1008 if data.len() == 15 => {
                self.0.copy_from_slice(data);
                Ok(())
            }
            0x1008 => Err(AbortCode::LENGTH_MISMATCH),
            _ => Err(AbortCode::NO_OBJECT),
        }
    }
}

#[test]
fn sdo_server_answers_the_same_frames() {
    // The emulated nodes' server produces the responses the client tests above expect.
    let mut od = Od(*b"Passol balancer");
    let mut s = SdoServer::new(1);
    assert_eq!(
        s.on_frame(&f("601#4008100000000000"), &mut od),
        Some(f("581#410810000F000000"))
    );
    assert_eq!(
        s.on_frame(&f("601#6000000000000000"), &mut od),
        Some(f("581#00506173736F6C20"))
    );
    assert_eq!(
        s.on_frame(&f("601#7000000000000000"), &mut od),
        Some(f("581#1062616C616E6365"))
    );
    assert_eq!(
        s.on_frame(&f("601#6000000000000000"), &mut od),
        Some(f("581#0D72000000000000"))
    );
    // Unknown object: abort 0x06020000.
    assert_eq!(
        s.on_frame(&f("601#4000210000000000"), &mut od),
        Some(f("581#8000210000000206"))
    );
}

#[test]
fn sync_frames() {
    // §7.2.5.3.1: SYNC on 0x080, no data, or one counter byte 1..=overflow (0x1019).
    let mut p = SyncProducer::without_counter();
    assert_eq!(p.next_frame(), f("080#"));
    let mut p = SyncProducer::with_counter(3);
    let counters: Vec<Frame> = (0..4).map(|_| p.next_frame()).collect();
    assert_eq!(
        counters,
        [f("080#01"), f("080#02"), f("080#03"), f("080#01")]
    );
    assert_eq!(sync::decode(&f("080#")), Some(None));
    assert_eq!(sync::decode(&f("080#05")), Some(Some(5)));
    assert_eq!(sync::decode(&f("080#00")), None);
    assert_eq!(sync::decode(&f("080#0102")), None);
}

#[test]
fn emcy_frames() {
    // §7.2.7.3.1: EMCY on 0x080 + id: error code (LE), error register (0x1001), five
    // manufacturer bytes. 0x2310 continuous over-current (CiA 402), register bit 0
    // (generic error) and bit 1 (current).
    let e = emcy::decode(&f("083#1023030000000000")).unwrap();
    assert_eq!(e.node, 3);
    assert_eq!(e.code, 0x2310);
    assert_eq!(e.register, 0x03);
    assert_eq!(e.class(), "continuous over-current (CiA 402)");
    // Table 21 classes and the error reset.
    assert_eq!(
        emcy::class_of(0x8130),
        "life guard error or heartbeat error"
    );
    assert_eq!(emcy::class_of(0x4210), "temperature");
    assert!(emcy::decode(&f("083#0000000000000000")).unwrap().is_reset());
    assert_eq!(e.frame(), f("083#1023030000000000"));
    assert_eq!(emcy::decode(&f("083#1023")), None);
    assert_eq!(emcy::decode(&f("080#1023030000000000")), None);
}

#[test]
fn pdo_mapping_by_sdo_follows_the_prescribed_procedure() {
    // §7.5.2.35–36: make the PDO invalid (COB-ID bit 31), clear sub 0, write the entries
    // (index << 16 | sub << 8 | bits: statusword 0x60410010, position actual 0x60640020),
    // set sub 0, set the transmission type (1: every SYNC), make the PDO valid.
    let pdo = PdoBus {
        number: 1,
        cob_id: 0x181,
        objects: vec![DriveObject::Statusword, DriveObject::PositionActual],
    };
    let layout = PdoLayout::compile(PdoKind::Transmit, &pdo).unwrap();
    let writes: Vec<(u16, u8, Vec<u8>)> = layout
        .configuration()
        .iter()
        .map(|w| (w.index, w.sub, w.data().to_vec()))
        .collect();
    assert_eq!(
        writes,
        vec![
            (0x1800, 1, 0x8000_0181u32.to_le_bytes().to_vec()),
            (0x1A00, 0, vec![0]),
            (0x1A00, 1, 0x6041_0010u32.to_le_bytes().to_vec()),
            (0x1A00, 2, 0x6064_0020u32.to_le_bytes().to_vec()),
            (0x1A00, 0, vec![2]),
            (0x1800, 2, vec![1]),
            (0x1800, 1, 0x0000_0181u32.to_le_bytes().to_vec()),
        ]
    );
    // Unpack a TPDO: statusword 0x0237 (operation enabled), position −1000 counts.
    let mut v = DriveValues::default();
    assert!(layout.unpack(f("181#370218FCFFFF").data(), &mut v));
    assert_eq!(v.statusword, 0x0237);
    assert_eq!(v.position, -1000);
    // The wrong length is refused and changes nothing.
    assert!(!layout.unpack(f("181#3702").data(), &mut v));
    // RPDO: controlword 0x000F, target torque −250 ‰.
    let rpdo = PdoBus {
        number: 1,
        cob_id: 0x201,
        objects: vec![DriveObject::Controlword, DriveObject::TargetTorque],
    };
    let layout = PdoLayout::compile(PdoKind::Receive, &rpdo).unwrap();
    assert_eq!(layout.mapping_index(), 0x1600);
    let mut out = [0u8; 8];
    let values = DriveValues {
        controlword: 0x000F,
        target_torque: -250,
        ..DriveValues::default()
    };
    let n = layout.pack(&values, &mut out);
    assert_eq!(&out[..n], f("201#0F0006FF").data());
    // A target in a TPDO, or nine bytes, are refused.
    let bad = PdoBus {
        number: 1,
        cob_id: 0x181,
        objects: vec![DriveObject::TargetTorque],
    };
    assert!(PdoLayout::compile(PdoKind::Transmit, &bad).is_err());
    let long = PdoBus {
        number: 1,
        cob_id: 0x181,
        objects: vec![
            DriveObject::Statusword,
            DriveObject::PositionActual,
            DriveObject::VelocityActual,
        ],
    };
    assert!(PdoLayout::compile(PdoKind::Transmit, &long).is_err());
}

#[test]
fn statusword_decodes_every_state() {
    // CiA 402-2 statusword state coding (bits 6, 5, 3, 2, 1, 0), with the other bits as a
    // drive reports them (bit 4 voltage enabled, bit 9 remote).
    let cases = [
        (0x0000, State402::NotReadyToSwitchOn),
        (0x0250, State402::SwitchOnDisabled),
        (0x0231, State402::ReadyToSwitchOn),
        (0x0233, State402::SwitchedOn),
        (0x0237, State402::OperationEnabled),
        (0x0217, State402::QuickStopActive),
        (0x021F, State402::FaultReactionActive),
        (0x0218, State402::Fault),
        // Bit 5 (quick stop) is "x" for fault and fault reaction active.
        (0x0238, State402::Fault),
        (0x023F, State402::FaultReactionActive),
        // Warning (bit 7) and target reached (bit 10) do not change the state.
        (0x06B7, State402::OperationEnabled),
    ];
    for (word, state) in cases {
        assert_eq!(
            State402::from_statusword(word),
            Some(state),
            "statusword {word:#06X}"
        );
        // And what an emulated drive in that state sends decodes back to it.
        assert_eq!(
            State402::from_statusword(state.statusword_bits()),
            Some(state)
        );
    }
    // Combinations the profile leaves undefined.
    for word in [0x0001u16, 0x0003, 0x0041, 0x0027 & !0x0020 | 0x0040] {
        assert_eq!(State402::from_statusword(word), None, "{word:#06X}");
    }
    assert_eq!(State402::Fault.drive_state(), DriveState::Fault);
    assert_eq!(State402::SwitchedOn.drive_state(), DriveState::Disabled);
}

#[test]
fn controlword_commands_and_the_state_machine() {
    // CiA 402-2 controlword command coding and transitions 2, 3, 4 (enable), 5, 4, 11,
    // 16, 8, 3, 6, 7 and fault reset 15.
    assert_eq!(Command402::Shutdown.controlword(), 0x0006);
    assert_eq!(Command402::SwitchOn.controlword(), 0x0007);
    assert_eq!(Command402::EnableOperation.controlword(), 0x000F);
    assert_eq!(Command402::DisableVoltage.controlword(), 0x0000);
    assert_eq!(Command402::QuickStop.controlword(), 0x0002);
    assert_eq!(Command402::FaultReset.controlword(), 0x0080);
    let mut d = DeviceStateMachine::new();
    assert_eq!(d.state(), State402::SwitchOnDisabled);
    // The computer's side picks the next word; the device's side applies it.
    let mut seen = vec![d.state()];
    for _ in 0..5 {
        let w = next_controlword(d.state(), Goal::Enabled);
        seen.push(d.apply(w));
    }
    assert_eq!(
        seen[..4],
        [
            State402::SwitchOnDisabled,
            State402::ReadyToSwitchOn,
            State402::SwitchedOn,
            State402::OperationEnabled
        ]
    );
    assert_eq!(d.apply(0x0007), State402::SwitchedOn); // 5 disable operation
    assert_eq!(d.apply(0x000F), State402::OperationEnabled); // 4
    assert_eq!(d.apply(0x0002), State402::QuickStopActive); // 11
    assert_eq!(d.apply(0x000F), State402::OperationEnabled); // 16
    assert_eq!(d.apply(0x0006), State402::ReadyToSwitchOn); // 8
    assert_eq!(d.apply(0x0007), State402::SwitchedOn); // 3
    assert_eq!(d.apply(0x0006), State402::ReadyToSwitchOn); // 6
    assert_eq!(d.apply(0x0000), State402::SwitchOnDisabled); // 7
    // Fault and reset: bit 7 acts on its rising edge only (transition 15).
    d.fault();
    assert_eq!(d.apply(0x0080), State402::SwitchOnDisabled);
    d.fault();
    assert_eq!(d.apply(0x0080), State402::Fault, "no edge: still in fault");
    assert_eq!(d.apply(cia402::fault_reset_word(0)), State402::Fault);
    assert_eq!(
        d.apply(cia402::fault_reset_word(1)),
        State402::SwitchOnDisabled
    );
    // The computer never resets a fault on its own.
    assert_eq!(next_controlword(State402::Fault, Goal::Enabled), 0x0000);
    // Quick stop goal from operation enabled; disable voltage otherwise.
    assert_eq!(
        next_controlword(State402::OperationEnabled, Goal::QuickStop),
        0x0002
    );
    assert_eq!(next_controlword(State402::SwitchedOn, Goal::Off), 0x0000);
}
