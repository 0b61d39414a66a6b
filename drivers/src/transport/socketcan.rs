//! A real CAN interface through Linux SocketCAN (the `socketcan` crate).
//!
//! The bus clock is a monotonic clock started when the interface is opened: this is the
//! one place where the robot reads a clock, at the I/O edge, as a real bus demands.
//! Receiving polls the socket with a timeout that ends at the deadline, so the robot
//! cycle never waits past its slot. Error frames are enabled and come out as
//! [`BusEvent::Error`].

use std::io::ErrorKind;
use std::time::{Duration, Instant};

use socketcan::{
    CanFrame, CanSocket, EmbeddedFrame, ExtendedId, Frame as _, Id, Socket, SocketOptions,
    StandardId,
};

use super::candump::classify_error;
use super::{BusError, CanBus};
use crate::frame::{BusEvent, Frame, Received};

/// A SocketCAN interface (`can0`, `vcan0`).
#[derive(Debug)]
pub struct SocketCanBus {
    socket: CanSocket,
    iface: String,
    start: Instant,
}

/// Why an interface could not be opened.
#[derive(Debug, thiserror::Error)]
#[error(
    "cannot open CAN interface {iface:?}: {source} (is it up? `ip link set {iface} up type can bitrate 1000000`; this kernel may lack SocketCAN)"
)]
pub struct OpenError {
    /// The interface.
    pub iface: String,
    /// The system's reason.
    #[source]
    pub source: std::io::Error,
}

fn io(e: &std::io::Error) -> BusError {
    BusError::Io {
        kind: e.kind(),
        code: e.raw_os_error(),
    }
}

impl SocketCanBus {
    /// Open `iface`, receiving every frame and every error class.
    pub fn open(iface: &str) -> Result<SocketCanBus, OpenError> {
        let wrap = |source| OpenError {
            iface: iface.to_string(),
            source,
        };
        let socket = CanSocket::open(iface).map_err(wrap)?;
        socket.set_error_filter_accept_all().map_err(wrap)?;
        socket.set_nonblocking(false).map_err(wrap)?;
        Ok(SocketCanBus {
            socket,
            iface: iface.to_string(),
            start: Instant::now(),
        })
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    fn convert(&self, frame: CanFrame) -> BusEvent {
        match frame {
            CanFrame::Error(e) => {
                let id = e.id_word();
                BusEvent::Error(classify_error(id, e.data()))
            }
            other => {
                let (id, extended) = match other.id() {
                    Id::Standard(s) => (u32::from(s.as_raw()), false),
                    Id::Extended(x) => (x.as_raw(), true),
                };
                let f = if other.is_remote_frame() {
                    Frame::remote(id, extended, other.dlc().min(8) as u8)
                } else {
                    Frame::with_id(id, extended, other.data())
                };
                // SocketCAN hands out classic frames of at most 8 bytes with valid ids.
                BusEvent::Frame(f.unwrap_or_default())
            }
        }
    }
}

impl CanBus for SocketCanBus {
    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        let id: Id = if frame.is_extended() {
            ExtendedId::new(frame.id()).map(Id::Extended)
        } else {
            StandardId::new(frame.id() as u16).map(Id::Standard)
        }
        .ok_or(BusError::Io {
            kind: ErrorKind::InvalidInput,
            code: None,
        })?;
        let out = if frame.is_remote() {
            CanFrame::new_remote(id, frame.len())
        } else {
            CanFrame::new(id, frame.data())
        }
        .ok_or(BusError::Io {
            kind: ErrorKind::InvalidInput,
            code: None,
        })?;
        match self.socket.write_frame(&out) {
            Ok(()) => Ok(()),
            Err(e) if e.raw_os_error() == Some(libc_enobufs()) => Err(BusError::TxFull),
            Err(e) if e.raw_os_error() == Some(libc_enetdown()) => Err(BusError::BusOff),
            Err(e) => Err(io(&e)),
        }
    }

    fn recv_until(&mut self, deadline_s: f64) -> Result<Option<Received>, BusError> {
        let now = self.now_s();
        let wait = (deadline_s - now).max(0.0);
        match self
            .socket
            .read_frame_timeout(Duration::from_secs_f64(wait))
        {
            Ok(frame) => Ok(Some(Received {
                t_s: self.now_s(),
                event: self.convert(frame),
            })),
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => Ok(None),
            Err(e) if e.kind() == ErrorKind::Interrupted => Ok(None),
            Err(e) => Err(io(&e)),
        }
    }
}

// errno values on Linux (asm-generic/errno.h): the transmit queue is full (ENOBUFS) and
// the interface is down, as after bus-off without auto-restart (ENETDOWN).
const fn libc_enobufs() -> i32 {
    105
}
const fn libc_enetdown() -> i32 {
    100
}
