//! The SocketCAN backend on a virtual interface. This machine's kernel may have no CAN
//! support: then the test says so and returns. Where `vcan0` exists
//! (`ip link add dev vcan0 type vcan && ip link set vcan0 up`) it runs.

#[cfg(target_os = "linux")]
#[test]
fn frames_go_out_and_come_back_on_vcan0() {
    use draisine_drivers::transport::socketcan::SocketCanBus;
    use draisine_drivers::{BusEvent, CanBus, Frame};
    let (mut a, mut b) = match (SocketCanBus::open("vcan0"), SocketCanBus::open("vcan0")) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("SKIPPED: no vcan0 on this machine ({e})");
            return;
        }
    };
    let f = Frame::new(0x181, &[0x37, 0x02, 0x18, 0xFC, 0xFF, 0xFF]).unwrap();
    a.send(&f).unwrap();
    let deadline = b.now_s() + 1.0;
    let got = loop {
        match b.recv_until(deadline).unwrap() {
            Some(r) => {
                if let BusEvent::Frame(g) = r.event {
                    break Some(g);
                }
            }
            None => break None,
        }
    };
    assert_eq!(got, Some(f));
    // Nothing more: a receive with a near deadline returns empty, on time.
    let t = b.now_s();
    assert!(b.recv_until(t + 0.01).unwrap().is_none());
    assert!(b.now_s() - t < 0.5);
}

#[cfg(target_os = "linux")]
#[test]
fn a_missing_interface_is_a_clear_error() {
    use draisine_drivers::transport::socketcan::SocketCanBus;
    let e = SocketCanBus::open("nosuchcan9").unwrap_err().to_string();
    assert!(e.contains("nosuchcan9"), "{e}");
}
