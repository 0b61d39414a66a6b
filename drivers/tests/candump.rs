//! candump log files: the `candump -L` format of can-utils, parsing, writing, errors
//! with line and column, recording a bus and replaying it.

use draisine_drivers::frame::BusErrorKind;
use draisine_drivers::transport::candump::{CandumpReplay, parse_line, write_line};
use draisine_drivers::{BusEvent, CanBus, Frame};

#[test]
fn parses_the_documented_example() {
    // The example line of can-utils' log format (candump -L, read by canplayer).
    let l = parse_line("(1436509053.249713) can0 123#DEADBEEF", 1).unwrap();
    assert_eq!(l.iface, "can0");
    assert!((l.t_s - 1_436_509_053.249_713).abs() < 1e-6);
    assert_eq!(
        l.event,
        BusEvent::Frame(Frame::new(0x123, &[0xDE, 0xAD, 0xBE, 0xEF]).unwrap())
    );
}

#[test]
fn extended_remote_empty_and_error_frames() {
    let ext = parse_line("(0.5) vcan0 1ABCDEF0#0102", 3).unwrap();
    assert_eq!(
        ext.event,
        BusEvent::Frame(Frame::with_id(0x1ABC_DEF0, true, &[1, 2]).unwrap())
    );
    let rtr = parse_line("(0.5) vcan0 701#R", 1).unwrap();
    assert_eq!(
        rtr.event,
        BusEvent::Frame(Frame::remote(0x701, false, 0).unwrap())
    );
    let rtr1 = parse_line("(0.5) vcan0 701#R1", 1).unwrap();
    assert_eq!(
        rtr1.event,
        BusEvent::Frame(Frame::remote(0x701, false, 1).unwrap())
    );
    let sync = parse_line("(0.5) vcan0 080#", 1).unwrap();
    assert_eq!(sync.event, BusEvent::Frame(Frame::new(0x080, &[]).unwrap()));
    // SocketCAN error frames: CAN_ERR_FLAG 0x20000000 | CAN_ERR_BUSOFF 0x40.
    let off = parse_line("(0.5) can0 20000040#0000000000000000", 1).unwrap();
    assert_eq!(off.event, BusEvent::Error(BusErrorKind::BusOff));
    // CAN_ERR_CRTL 0x04 with byte 1 = RX passive 0x10.
    let passive = parse_line("(0.5) can0 20000004#0010000000000000", 1).unwrap();
    assert_eq!(passive.event, BusEvent::Error(BusErrorKind::ErrorPassive));
}

#[test]
fn bad_lines_say_where_and_what() {
    let cases = [
        ("1436509053.249713 can0 123#00", 1, "expected '('"),
        ("(abc) can0 123#00", 2, "timestamp"),
        ("(1.0) can0 12#00", 12, "3-digit"),
        ("(1.0) can0 12G#00", 14, "hex digit"),
        ("(1.0) can0 123#0", 16, "pairs of hex digits"),
        ("(1.0) can0 123#000102030405060708", 32, "more than 8"),
        ("(1.0) can0 123##1DEAD", 15, "CAN FD"),
        ("(1.0) can0", 7, "interface name and a frame"),
    ];
    for (line, column, what) in cases {
        let e = parse_line(line, 7).unwrap_err();
        assert_eq!(e.line, 7, "{line}");
        assert_eq!(e.column, column, "{line}: {e}");
        assert!(e.message.contains(what), "{line}: {e}");
    }
}

#[test]
fn writes_what_it_reads() {
    let lines = [
        "(1436509053.249713) can0 123#DEADBEEF",
        "(0.000001) can0 080#",
        "(12.500000) vcan0 1ABCDEF0#0102",
        "(12.500000) vcan0 701#R",
        "(12.500000) can0 20000040#0000000000000000",
    ];
    for line in lines {
        let l = parse_line(line, 1).unwrap();
        let mut out = Vec::new();
        write_line(&mut out, l.t_s, l.iface, &l.event).unwrap();
        assert_eq!(String::from_utf8(out).unwrap().trim_end(), line);
    }
}

#[test]
fn replay_delivers_frames_at_their_times() {
    let log = "\
(100.000000) can0 080#
(100.000300) can0 181#3702000000000000
# a comment
(100.002000) can0 080#
";
    let mut r = CandumpReplay::read(log.as_bytes(), None).unwrap();
    assert_eq!(r.events().len(), 3);
    let first = r.recv_until(0.0).unwrap().unwrap();
    assert_eq!(first.t_s, 0.0);
    assert!(r.recv_until(0.0001).unwrap().is_none());
    assert!((r.now_s() - 0.0001).abs() < 1e-12);
    let second = r.recv_until(0.001).unwrap().unwrap();
    assert!((second.t_s - 0.0003).abs() < 1e-9);
    r.recv_until(1.0).unwrap().unwrap();
    assert!(r.recv_until(2.0).is_err(), "end of log");
    // Time going backwards is refused with its line.
    let bad = "(2.0) can0 080#\n(1.0) can0 080#\n";
    let e = CandumpReplay::read(bad.as_bytes(), None).unwrap_err();
    assert_eq!(e.line, 2);
}
