//! The CAN transport: the [`CanBus`] trait and its backends.
//!
//! - [`emulated::EmulatedBus`]: an in-process bus on simulated time, with arbitration,
//!   frame timing, and injectable faults; emulated nodes sit on it.
//! - [`candump`]: `candump -L` log files, for replay ([`candump::CandumpReplay`]) and for
//!   recording what a bus carried ([`candump::Recording`]).
//! - [`socketcan::SocketCanBus`] (Linux): a real interface (`can0`, `vcan0`).

pub mod candump;
pub mod emulated;
#[cfg(target_os = "linux")]
pub mod socketcan;

use crate::frame::{Frame, Received};

/// Why a bus operation failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BusError {
    /// The controller is bus-off: nothing can be sent until it recovers.
    #[error("the CAN controller is bus-off")]
    BusOff,
    /// The transmit queue is full (the bus is overloaded or nobody acknowledges).
    #[error("the CAN transmit queue is full")]
    TxFull,
    /// An operating-system error on the socket.
    #[error("CAN interface: {kind} (os error {code:?})")]
    Io {
        /// Kind of error.
        kind: std::io::ErrorKind,
        /// Raw OS error, if any.
        code: Option<i32>,
    },
    /// A replayed log has no more frames.
    #[error("the replayed log ended")]
    EndOfLog,
}

/// A CAN bus as the drivers use it: send frames, and receive them with their arrival
/// times, never waiting past a deadline (the robot cycle's timing rests on it).
///
/// The bus owns the clock the robot runs on: simulated time for the emulator, a monotonic
/// clock for a real interface, the recorded times for a replay. The drivers never read a
/// clock of their own.
pub trait CanBus {
    /// Current time on the bus clock, s.
    fn now_s(&self) -> f64;
    /// Queue a frame for transmission now.
    fn send(&mut self, frame: &Frame) -> Result<(), BusError>;
    /// The next event that arrives no later than `deadline_s`, or `None` once the bus
    /// clock has reached the deadline with nothing received. Returns at once when an
    /// event is already waiting; never blocks past the deadline.
    fn recv_until(&mut self, deadline_s: f64) -> Result<Option<Received>, BusError>;
    /// Where faults can be injected into this bus and its nodes: the emulated bus, for
    /// a mission's scenario in `draisine run --emulate`. `None` (the default) for a
    /// real bus or a replay.
    fn fault_injection(&mut self) -> Option<&mut dyn FaultInjection> {
        None
    }
    /// The true state of the robot behind the bus where the bus emulates it (the
    /// emulator's simulated physics, for the verdict and the log of `draisine run
    /// --emulate`); `None` (the default) for a real bus or a replay.
    fn truth(&self) -> Option<draisine_engine::Observation> {
        None
    }
}

/// A bus that takes injected faults ([`emulated::EmulatedBus`]). Times are the bus
/// clock's ([`CanBus::now_s`]).
pub trait FaultInjection {
    /// Schedule a bus fault; `false` when the bus holds no more.
    fn inject_bus_fault(&mut self, fault: crate::fault::BusFault) -> bool;
    /// Schedule a node fault; `false` when the nodes take none or no more.
    fn inject_node_fault(&mut self, fault: crate::fault::NodeFault) -> bool;
}

impl<B: CanBus + ?Sized> CanBus for Box<B> {
    fn fault_injection(&mut self) -> Option<&mut dyn FaultInjection> {
        (**self).fault_injection()
    }
    fn truth(&self) -> Option<draisine_engine::Observation> {
        (**self).truth()
    }
    fn now_s(&self) -> f64 {
        (**self).now_s()
    }
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        (**self).send(frame)
    }
    fn recv_until(&mut self, deadline_s: f64) -> Result<Option<Received>, BusError> {
        (**self).recv_until(deadline_s)
    }
}

/// Bits a classic CAN data frame occupies on the wire, without stuffing: start of frame,
/// arbitration, control, data, CRC, ACK, end of frame and the 3-bit intermission
/// (ISO 11898-1 frame format: 47 bits of overhead for an 11-bit id, 67 for a 29-bit one,
/// plus 8 per data byte).
pub const fn frame_bits(frame: &Frame) -> u32 {
    let overhead = if frame.is_extended() { 67 } else { 47 };
    let data = if frame.is_remote() {
        0
    } else {
        frame.len() as u32
    };
    overhead + 8 * data
}

/// Worst-case bits with stuffing: one stuff bit per 4 bits of the stuffed region
/// (34 + 8n bits for an 11-bit id, 54 + 8n for 29-bit), after Davis et al., "Controller
/// Area Network (CAN) schedulability analysis", Real-Time Systems 35 (2007), eq. (3).
pub const fn frame_bits_worst(frame: &Frame) -> u32 {
    let data = if frame.is_remote() {
        0
    } else {
        frame.len() as u32
    };
    let stuffed = if frame.is_extended() { 54 } else { 34 } + 8 * data;
    frame_bits(frame) + (stuffed - 1) / 4
}
