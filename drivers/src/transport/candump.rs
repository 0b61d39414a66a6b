//! `candump -L` log files: `(1436509053.249713) can0 123#DEADBEEF`.
//!
//! The format is can-utils' log format (`candump -L`, read by `canplayer` and
//! `log2asc`): a timestamp in seconds with six decimals in parentheses, the interface
//! name, and the frame in the compact `ID#DATA` form; 3 hex digits for an 11-bit id, 8
//! for a 29-bit one, `R` (with an optional length digit) for a remote frame, and error
//! frames as 8-digit ids with the error flag `0x20000000` set. CAN FD lines (`##`) are
//! refused with a clear error: the robot's bus is classic CAN.

use std::io::{BufRead, Write};

use super::{BusError, CanBus};
use crate::frame::{BusErrorKind, BusEvent, Frame, Received};

/// SocketCAN's error-frame flag in a can_id (`CAN_ERR_FLAG`, linux/can.h).
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// Error class: controller problems (`CAN_ERR_CRTL`, linux/can/error.h).
pub const CAN_ERR_CRTL: u32 = 0x0000_0004;
/// Error class: protocol violations (`CAN_ERR_PROT`).
pub const CAN_ERR_PROT: u32 = 0x0000_0008;
/// Error class: no ACK on transmission (`CAN_ERR_ACK`).
pub const CAN_ERR_ACK: u32 = 0x0000_0020;
/// Error class: bus off (`CAN_ERR_BUSOFF`).
pub const CAN_ERR_BUSOFF: u32 = 0x0000_0040;
/// Error class: controller restarted (`CAN_ERR_RESTARTED`).
pub const CAN_ERR_RESTARTED: u32 = 0x0000_0100;
/// Controller status byte 1: RX overflow (`CAN_ERR_CRTL_RX_OVERFLOW`).
pub const CAN_ERR_CRTL_RX_OVERFLOW: u8 = 0x01;
/// Controller status byte 1: error passive or warning (`CAN_ERR_CRTL_{RX,TX}_{WARNING,PASSIVE}`).
pub const CAN_ERR_CRTL_PASSIVE_OR_WARNING: u8 = 0x3C;

/// A line of a candump log that could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("candump log line {line}, column {column}: {message}")]
pub struct CandumpError {
    /// Line number, from 1.
    pub line: usize,
    /// Column, from 1.
    pub column: usize,
    /// What was expected.
    pub message: String,
}

/// One line of a candump log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogLine<'a> {
    /// Timestamp, s.
    pub t_s: f64,
    /// Interface name.
    pub iface: &'a str,
    /// The frame or error.
    pub event: BusEvent,
}

/// Classify a SocketCAN error frame (id with [`CAN_ERR_FLAG`]) by its class bits and
/// controller byte.
pub fn classify_error(id: u32, data: &[u8]) -> BusErrorKind {
    let class = id & !CAN_ERR_FLAG;
    let ctrl = data.get(1).copied().unwrap_or(0);
    if class & CAN_ERR_BUSOFF != 0 {
        BusErrorKind::BusOff
    } else if class & CAN_ERR_RESTARTED != 0 {
        BusErrorKind::Restarted
    } else if class & CAN_ERR_CRTL != 0 && ctrl & CAN_ERR_CRTL_RX_OVERFLOW != 0 {
        BusErrorKind::Overflow
    } else if class & CAN_ERR_CRTL != 0 && ctrl & CAN_ERR_CRTL_PASSIVE_OR_WARNING != 0 {
        BusErrorKind::ErrorPassive
    } else if class & (CAN_ERR_PROT | CAN_ERR_ACK) != 0 {
        BusErrorKind::Protocol
    } else {
        BusErrorKind::Other(class)
    }
}

/// The error frame SocketCAN would deliver for an error kind (for recording).
pub fn error_frame(kind: BusErrorKind) -> (u32, [u8; 8]) {
    let mut data = [0u8; 8];
    let class = match kind {
        BusErrorKind::BusOff => CAN_ERR_BUSOFF,
        BusErrorKind::Restarted => CAN_ERR_RESTARTED,
        BusErrorKind::Overflow => {
            data[1] = CAN_ERR_CRTL_RX_OVERFLOW;
            CAN_ERR_CRTL
        }
        BusErrorKind::ErrorPassive => {
            data[1] = 0x30; // RX and TX passive
            CAN_ERR_CRTL
        }
        BusErrorKind::Protocol => CAN_ERR_PROT,
        BusErrorKind::Other(c) => c & 0x1FFF_FFFF,
    };
    (CAN_ERR_FLAG | class, data)
}

fn err(line: usize, column: usize, message: impl Into<String>) -> CandumpError {
    CandumpError {
        line,
        column,
        message: message.into(),
    }
}

fn hex_nibble(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

/// Parse one line (`line_no` from 1, for messages).
pub fn parse_line(text: &str, line_no: usize) -> Result<LogLine<'_>, CandumpError> {
    let t = text.trim_end_matches(['\r', '\n']);
    let lead = t.len() - t.trim_start().len();
    let t = t.trim_start();
    let col = |offset: usize| lead + offset + 1;
    if !t.starts_with('(') {
        return Err(err(line_no, col(0), "expected '(' and a timestamp"));
    }
    let close = t
        .find(')')
        .ok_or_else(|| err(line_no, col(0), "expected ')' after the timestamp"))?;
    let ts_text = &t[1..close];
    let t_s: f64 = ts_text
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite() && *v >= 0.0)
        .ok_or_else(|| {
            err(
                line_no,
                col(1),
                format!("expected a timestamp in seconds, found {ts_text:?}"),
            )
        })?;
    let rest = &t[close + 1..];
    let rest_off = close + 1;
    let rest_trim = rest.trim_start();
    let iface_off = rest_off + (rest.len() - rest_trim.len());
    let iface_end = rest_trim.find(char::is_whitespace).ok_or_else(|| {
        err(
            line_no,
            col(iface_off),
            "expected an interface name and a frame",
        )
    })?;
    let iface = &rest_trim[..iface_end];
    let frame_part = rest_trim[iface_end..].trim_start();
    let frame_off = iface_off + iface_end + (rest_trim[iface_end..].len() - frame_part.len());
    let frame_text = frame_part.split_whitespace().next().unwrap_or("");
    let hash = frame_text
        .find('#')
        .ok_or_else(|| err(line_no, col(frame_off), "expected a frame as ID#DATA"))?;
    let id_text = &frame_text[..hash];
    let after = &frame_text[hash + 1..];
    if after.starts_with('#') {
        return Err(err(
            line_no,
            col(frame_off + hash),
            "CAN FD frames (ID##FLAGS DATA) are not supported: the robot's bus is classic CAN",
        ));
    }
    let extended = match id_text.len() {
        3 => false,
        8 => true,
        _ => {
            return Err(err(
                line_no,
                col(frame_off),
                format!(
                    "expected a 3-digit (11-bit) or 8-digit (29-bit) hex id, found {id_text:?}"
                ),
            ));
        }
    };
    let mut id = 0u32;
    for (i, c) in id_text.bytes().enumerate() {
        let n = hex_nibble(c).ok_or_else(|| {
            err(
                line_no,
                col(frame_off + i),
                format!("expected a hex digit in the id, found {:?}", c as char),
            )
        })?;
        id = (id << 4) | u32::from(n);
    }
    let data_off = frame_off + hash + 1;
    if let Some(r) = after.strip_prefix('R').or_else(|| after.strip_prefix('r')) {
        let len = match r.as_bytes() {
            [] => 0,
            [d @ b'0'..=b'8'] => d - b'0',
            _ => {
                return Err(err(
                    line_no,
                    col(data_off + 1),
                    "expected a length digit 0..8 after R",
                ));
            }
        };
        let frame = Frame::remote(id, extended, len)
            .map_err(|e| err(line_no, col(frame_off), e.to_string()))?;
        return Ok(LogLine {
            t_s,
            iface,
            event: BusEvent::Frame(frame),
        });
    }
    let bytes = after.as_bytes();
    let mut data = [0u8; 8];
    let mut n = 0usize;
    let mut i = 0usize;
    while i < bytes.len() {
        if bytes[i] == b'.' {
            i += 1;
            continue;
        }
        if n == 8 {
            return Err(err(
                line_no,
                col(data_off + i),
                "more than 8 data bytes: a classic CAN frame carries at most 8",
            ));
        }
        let hi = hex_nibble(bytes[i]);
        let lo = bytes.get(i + 1).copied().and_then(hex_nibble);
        match (hi, lo) {
            (Some(h), Some(l)) => data[n] = (h << 4) | l,
            _ => {
                return Err(err(
                    line_no,
                    col(data_off + i),
                    "expected data as pairs of hex digits",
                ));
            }
        }
        n += 1;
        i += 2;
    }
    let event = if extended && id & CAN_ERR_FLAG != 0 {
        BusEvent::Error(classify_error(id, &data[..n]))
    } else {
        BusEvent::Frame(
            Frame::with_id(id, extended, &data[..n])
                .map_err(|e| err(line_no, col(frame_off), e.to_string()))?,
        )
    };
    Ok(LogLine { t_s, iface, event })
}

/// Write one line in `candump -L` form. Allocation-free for a `BufWriter`.
pub fn write_line<W: Write>(
    w: &mut W,
    t_s: f64,
    iface: &str,
    event: &BusEvent,
) -> std::io::Result<()> {
    // Six decimals, as candump prints (microseconds); split to avoid rounding up into
    // the next second.
    let micros = (t_s * 1e6).round().max(0.0) as u64;
    write!(
        w,
        "({}.{:06}) {} ",
        micros / 1_000_000,
        micros % 1_000_000,
        iface
    )?;
    match event {
        BusEvent::Frame(f) => writeln!(w, "{f}"),
        BusEvent::Error(kind) => {
            let (id, data) = error_frame(*kind);
            write!(w, "{id:08X}#")?;
            for b in data {
                write!(w, "{b:02X}")?;
            }
            writeln!(w)
        }
    }
}

/// A candump log read into memory, replayed as a bus: events come out at their recorded
/// times (relative to the first line, so the replay's clock starts at 0); frames sent to
/// it are counted and dropped.
#[derive(Debug, Clone)]
pub struct CandumpReplay {
    events: Vec<Received>,
    next: usize,
    now_s: f64,
    sent: u64,
}

impl CandumpReplay {
    /// Read a whole log. Lines that are blank or start with `#` are skipped; `iface`, when
    /// given, keeps only that interface's lines.
    pub fn read<R: BufRead>(reader: R, iface: Option<&str>) -> Result<CandumpReplay, CandumpError> {
        let mut events = Vec::new();
        let mut t0 = None;
        for (i, line) in reader.lines().enumerate() {
            let line = line.map_err(|e| err(i + 1, 1, format!("cannot read: {e}")))?;
            let trimmed = line.trim();
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            let parsed = parse_line(&line, i + 1)?;
            if iface.is_some_and(|name| name != parsed.iface) {
                continue;
            }
            let start = *t0.get_or_insert(parsed.t_s);
            if let Some(last) = events.last().map(|e: &Received| e.t_s)
                && parsed.t_s - start < last
            {
                return Err(err(
                    i + 1,
                    2,
                    "timestamps go backwards: a candump log is in time order",
                ));
            }
            events.push(Received {
                t_s: parsed.t_s - start,
                event: parsed.event,
            });
        }
        Ok(CandumpReplay {
            events,
            next: 0,
            now_s: 0.0,
            sent: 0,
        })
    }

    /// Events in the log.
    pub fn events(&self) -> &[Received] {
        &self.events
    }

    /// Frames sent to the replay (dropped).
    pub fn sent(&self) -> u64 {
        self.sent
    }
}

impl CanBus for CandumpReplay {
    fn now_s(&self) -> f64 {
        self.now_s
    }
    fn send(&mut self, _frame: &Frame) -> Result<(), BusError> {
        self.sent += 1;
        Ok(())
    }
    fn recv_until(&mut self, deadline_s: f64) -> Result<Option<Received>, BusError> {
        match self.events.get(self.next) {
            Some(e) if e.t_s <= deadline_s => {
                self.next += 1;
                self.now_s = self.now_s.max(e.t_s);
                Ok(Some(*e))
            }
            Some(_) => {
                self.now_s = self.now_s.max(deadline_s);
                Ok(None)
            }
            None => Err(BusError::EndOfLog),
        }
    }
}

/// A bus that records everything it sends and receives to a candump log.
///
/// A failed write does not stop the robot: it is counted ([`Recording::write_errors`])
/// and the first error kept for [`Recording::finish`].
#[derive(Debug)]
pub struct Recording<B: CanBus, W: Write> {
    bus: B,
    out: W,
    iface: &'static str,
    epoch_s: f64,
    write_errors: u64,
    first_error: Option<std::io::Error>,
}

impl<B: CanBus, W: Write> Recording<B, W> {
    /// Record `bus` into `out`, naming the interface `iface`; `epoch_s` is added to the
    /// bus clock for the timestamps (the wall-clock time of the bus clock's zero on a
    /// robot; 0 for an emulated run, so its log is reproducible).
    pub fn new(bus: B, out: W, iface: &'static str, epoch_s: f64) -> Recording<B, W> {
        Recording {
            bus,
            out,
            iface,
            epoch_s,
            write_errors: 0,
            first_error: None,
        }
    }

    /// The recorded bus.
    pub fn inner(&self) -> &B {
        &self.bus
    }

    /// The recorded bus, mutably.
    pub fn inner_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// Writes that failed.
    pub fn write_errors(&self) -> u64 {
        self.write_errors
    }

    /// Flush the log and hand back the bus and the writer; the first write error, if any.
    pub fn finish(mut self) -> (B, W, std::io::Result<()>) {
        let flushed = self.out.flush();
        let result = match self.first_error.take() {
            Some(e) => Err(e),
            None => flushed,
        };
        (self.bus, self.out, result)
    }

    fn log(&mut self, t_s: f64, event: &BusEvent) {
        if let Err(e) = write_line(&mut self.out, self.epoch_s + t_s, self.iface, event) {
            self.write_errors += 1;
            if self.first_error.is_none() {
                self.first_error = Some(e);
            }
        }
    }
}

impl<B: CanBus, W: Write> CanBus for Recording<B, W> {
    fn fault_injection(&mut self) -> Option<&mut dyn super::FaultInjection> {
        self.bus.fault_injection()
    }

    fn truth(&self) -> Option<draisine_engine::Observation> {
        self.bus.truth()
    }

    fn now_s(&self) -> f64 {
        self.bus.now_s()
    }
    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        let r = self.bus.send(frame);
        if r.is_ok() {
            let t = self.bus.now_s();
            self.log(t, &BusEvent::Frame(*frame));
        }
        r
    }
    fn recv_until(&mut self, deadline_s: f64) -> Result<Option<Received>, BusError> {
        let r = self.bus.recv_until(deadline_s)?;
        if let Some(rx) = &r {
            self.log(rx.t_s, &rx.event);
        }
        Ok(r)
    }
}
