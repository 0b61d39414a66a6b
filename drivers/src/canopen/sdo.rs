//! Service data objects (CiA 301 v4.2.0 §7.2.4.3): the client the computer uses to
//! configure nodes, and the server the emulated nodes answer with.
//!
//! Byte 0 of every SDO frame is the command specifier (§7.2.4.3.3–§7.2.4.3.17):
//!
//! | request (client → 0x600+id) | bits 7..5 | response (server → 0x580+id) | bits 7..5 |
//! |---|---|---|---|
//! | initiate download | 001 (ccs 1) | initiate download response | 011 (scs 3) |
//! | download segment | 000 (ccs 0) | download segment response | 001 (scs 1) |
//! | initiate upload | 010 (ccs 2) | initiate upload response | 010 (scs 2) |
//! | upload segment | 011 (ccs 3) | upload segment response | 000 (scs 0) |
//! | abort | 100 (cs 4) | abort | 100 |
//!
//! Initiate: bit 1 `e` expedited, bit 0 `s` size indicated, bits 3..2 `n` bytes of
//! bytes 4..7 that carry no data (expedited). Segments: bit 4 toggle `t`, bits 3..1 `n`
//! bytes of 1..7 that carry no data, bit 0 `c` last segment. Bytes 1..2 index (LE),
//! byte 3 sub-index; an abort carries a 32-bit abort code in bytes 4..7.

use super::{COB_SDO_RX, COB_SDO_TX};
use crate::frame::{Frame, Received};
use crate::transport::{BusError, CanBus};

/// An SDO abort code (CiA 301 v4.2.0 §7.2.4.3.17, Table 22).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AbortCode(pub u32);

impl AbortCode {
    /// Toggle bit not alternated.
    pub const TOGGLE_BIT: AbortCode = AbortCode(0x0503_0000);
    /// SDO protocol timed out.
    pub const TIMEOUT: AbortCode = AbortCode(0x0504_0000);
    /// Client/server command specifier not valid or unknown.
    pub const COMMAND_SPECIFIER: AbortCode = AbortCode(0x0504_0001);
    /// Out of memory.
    pub const OUT_OF_MEMORY: AbortCode = AbortCode(0x0504_0005);
    /// Unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: AbortCode = AbortCode(0x0601_0000);
    /// Attempt to read a write-only object.
    pub const WRITE_ONLY: AbortCode = AbortCode(0x0601_0001);
    /// Attempt to write a read-only object.
    pub const READ_ONLY: AbortCode = AbortCode(0x0601_0002);
    /// Object does not exist in the object dictionary.
    pub const NO_OBJECT: AbortCode = AbortCode(0x0602_0000);
    /// Object cannot be mapped to the PDO.
    pub const NOT_MAPPABLE: AbortCode = AbortCode(0x0604_0041);
    /// The number and length of the objects to be mapped would exceed the PDO length.
    pub const PDO_TOO_LONG: AbortCode = AbortCode(0x0604_0042);
    /// General parameter incompatibility.
    pub const PARAMETER_INCOMPATIBLE: AbortCode = AbortCode(0x0604_0043);
    /// General internal incompatibility in the device.
    pub const INTERNAL_INCOMPATIBLE: AbortCode = AbortCode(0x0604_0047);
    /// Access failed because of a hardware error.
    pub const HARDWARE: AbortCode = AbortCode(0x0606_0000);
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: AbortCode = AbortCode(0x0607_0010);
    /// Data type does not match, length of service parameter too high.
    pub const LENGTH_TOO_HIGH: AbortCode = AbortCode(0x0607_0012);
    /// Data type does not match, length of service parameter too low.
    pub const LENGTH_TOO_LOW: AbortCode = AbortCode(0x0607_0013);
    /// Sub-index does not exist.
    pub const NO_SUB_INDEX: AbortCode = AbortCode(0x0609_0011);
    /// Invalid value for parameter (download only).
    pub const INVALID_VALUE: AbortCode = AbortCode(0x0609_0030);
    /// Value of parameter written too high (download only).
    pub const VALUE_TOO_HIGH: AbortCode = AbortCode(0x0609_0031);
    /// Value of parameter written too low (download only).
    pub const VALUE_TOO_LOW: AbortCode = AbortCode(0x0609_0032);
    /// General error.
    pub const GENERAL: AbortCode = AbortCode(0x0800_0000);
    /// Data cannot be transferred or stored to the application.
    pub const CANNOT_STORE: AbortCode = AbortCode(0x0800_0020);
    /// … because of the present device state.
    pub const DEVICE_STATE: AbortCode = AbortCode(0x0800_0022);

    /// The meaning CiA 301 gives the code.
    pub const fn meaning(self) -> &'static str {
        match self.0 {
            0x0503_0000 => "toggle bit not alternated",
            0x0504_0000 => "SDO protocol timed out",
            0x0504_0001 => "client/server command specifier not valid or unknown",
            0x0504_0002 => "invalid block size (block mode only)",
            0x0504_0003 => "invalid sequence number (block mode only)",
            0x0504_0004 => "CRC error (block mode only)",
            0x0504_0005 => "out of memory",
            0x0601_0000 => "unsupported access to an object",
            0x0601_0001 => "attempt to read a write only object",
            0x0601_0002 => "attempt to write a read only object",
            0x0602_0000 => "object does not exist in the object dictionary",
            0x0604_0041 => "object cannot be mapped to the PDO",
            0x0604_0042 => {
                "the number and length of the objects to be mapped would exceed PDO length"
            }
            0x0604_0043 => "general parameter incompatibility reason",
            0x0604_0047 => "general internal incompatibility in the device",
            0x0606_0000 => "access failed due to a hardware error",
            0x0607_0010 => "data type does not match, length of service parameter does not match",
            0x0607_0012 => "data type does not match, length of service parameter too high",
            0x0607_0013 => "data type does not match, length of service parameter too low",
            0x0609_0011 => "sub-index does not exist",
            0x0609_0030 => "invalid value for parameter (download only)",
            0x0609_0031 => "value of parameter written too high (download only)",
            0x0609_0032 => "value of parameter written too low (download only)",
            0x0609_0036 => "maximum value is less than minimum value",
            0x060A_0023 => "resource not available: SDO connection",
            0x0800_0000 => "general error",
            0x0800_0020 => "data cannot be transferred or stored to the application",
            0x0800_0021 => {
                "data cannot be transferred or stored to the application because of local control"
            }
            0x0800_0022 => {
                "data cannot be transferred or stored to the application because of the present device state"
            }
            0x0800_0023 => {
                "object dictionary dynamic generation fails or no object dictionary is present"
            }
            0x0800_0024 => "no data available",
            _ => "unknown abort code",
        }
    }
}

impl std::fmt::Display for AbortCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#010X} ({})", self.0, self.meaning())
    }
}

/// Why an SDO transfer failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SdoError {
    /// The server (or the client) aborted the transfer.
    #[error("SDO {op} of {index:#06X}:{sub} on node {node} aborted: {code}")]
    Abort {
        /// "download" or "upload".
        op: &'static str,
        /// Node id.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// The abort code.
        code: AbortCode,
    },
    /// No answer in time.
    #[error("SDO {op} of {index:#06X}:{sub} on node {node}: no answer within {timeout_s} s")]
    Timeout {
        /// "download" or "upload".
        op: &'static str,
        /// Node id.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// The timeout, s.
        timeout_s: f64,
    },
    /// The bus failed.
    #[error("SDO transfer with node {node}: {source}")]
    Bus {
        /// Node id.
        node: u8,
        /// The bus error.
        #[source]
        source: BusError,
    },
}

fn header(cs: u8, index: u16, sub: u8) -> [u8; 8] {
    let i = index.to_le_bytes();
    [cs, i[0], i[1], sub, 0, 0, 0, 0]
}

/// The abort frame for a transfer, from either side (`cob_base`: [`COB_SDO_RX`] for the
/// client, [`COB_SDO_TX`] for the server).
pub fn abort_frame(cob_base: u16, node: u8, index: u16, sub: u8, code: AbortCode) -> Frame {
    let mut d = header(0x80, index, sub);
    d[4..8].copy_from_slice(&code.0.to_le_bytes());
    Frame::std(cob_base + u16::from(node), d, 8)
}

/// What the client does next.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SdoStep {
    /// Send this frame and wait for the next response.
    Send(Frame),
    /// The transfer is complete; for an upload, the data.
    Done(Vec<u8>),
    /// The transfer failed with this code; send the frame if it is `Some` (the client's
    /// own abort), then report.
    Abort(AbortCode, Option<Frame>),
    /// The frame is not a response to this transfer (another node, another service).
    Ignore,
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Phase {
    Idle,
    DownloadInitiate,
    DownloadSegment {
        offset: usize,
        toggle: bool,
        last: bool,
    },
    UploadInitiate,
    UploadSegment {
        toggle: bool,
    },
}

/// An SDO client for one server, one transfer at a time (§7.2.4.3).
#[derive(Debug, Clone)]
pub struct SdoClient {
    node: u8,
    index: u16,
    sub: u8,
    phase: Phase,
    data: Vec<u8>,
    expected_len: Option<usize>,
}

impl SdoClient {
    /// A client for the server at `node`.
    pub fn new(node: u8) -> SdoClient {
        SdoClient {
            node,
            index: 0,
            sub: 0,
            phase: Phase::Idle,
            data: Vec::new(),
            expected_len: None,
        }
    }

    fn request(&self, d: [u8; 8]) -> Frame {
        Frame::std(COB_SDO_RX + u16::from(self.node), d, 8)
    }

    /// Start writing `data` to `index:sub`: expedited for up to 4 bytes (§7.2.4.3.3),
    /// segmented beyond (§7.2.4.3.3–4). Returns the first request.
    pub fn start_download(&mut self, index: u16, sub: u8, data: &[u8]) -> Frame {
        self.index = index;
        self.sub = sub;
        self.data.clear();
        self.phase = Phase::DownloadInitiate;
        if !data.is_empty() && data.len() <= 4 {
            let n = (4 - data.len()) as u8;
            let mut d = header(0x20 | (n << 2) | 0x03, index, sub);
            d[4..4 + data.len()].copy_from_slice(data);
            self.request(d)
        } else {
            self.data.extend_from_slice(data);
            let mut d = header(0x21, index, sub);
            d[4..8].copy_from_slice(&(data.len() as u32).to_le_bytes());
            self.request(d)
        }
    }

    /// Start reading `index:sub` (§7.2.4.3.6). Returns the request.
    pub fn start_upload(&mut self, index: u16, sub: u8) -> Frame {
        self.index = index;
        self.sub = sub;
        self.data.clear();
        self.expected_len = None;
        self.phase = Phase::UploadInitiate;
        self.request(header(0x40, index, sub))
    }

    fn abort(&mut self, code: AbortCode) -> SdoStep {
        self.phase = Phase::Idle;
        SdoStep::Abort(
            code,
            Some(abort_frame(
                COB_SDO_RX, self.node, self.index, self.sub, code,
            )),
        )
    }

    fn next_download_segment(&mut self, offset: usize, toggle: bool) -> SdoStep {
        let rest = &self.data[offset.min(self.data.len())..];
        let n = rest.len().min(7);
        let last = rest.len() <= 7;
        let mut d = [0u8; 8];
        d[0] = (u8::from(toggle) << 4) | (((7 - n) as u8) << 1) | u8::from(last);
        d[1..1 + n].copy_from_slice(&rest[..n]);
        self.phase = Phase::DownloadSegment {
            offset: offset + n,
            toggle,
            last,
        };
        SdoStep::Send(self.request(d))
    }

    /// Fold in a frame from the bus.
    pub fn on_frame(&mut self, frame: &Frame) -> SdoStep {
        if frame.cob_id() != Some(COB_SDO_TX + u16::from(self.node)) || self.phase == Phase::Idle {
            return SdoStep::Ignore;
        }
        let d = frame.data();
        if d.len() != 8 {
            return self.abort(AbortCode::COMMAND_SPECIFIER);
        }
        let scs = d[0] >> 5;
        let index = u16::from_le_bytes([d[1], d[2]]);
        let sub = d[3];
        let mux_ok = index == self.index && sub == self.sub;
        if scs == 4 {
            if !mux_ok {
                return SdoStep::Ignore;
            }
            self.phase = Phase::Idle;
            let code = u32::from_le_bytes([d[4], d[5], d[6], d[7]]);
            return SdoStep::Abort(AbortCode(code), None);
        }
        match self.phase.clone() {
            Phase::Idle => SdoStep::Ignore,
            Phase::DownloadInitiate => {
                if scs != 3 || !mux_ok {
                    return self.abort(AbortCode::COMMAND_SPECIFIER);
                }
                if self.data.is_empty() {
                    // Expedited (or an empty segmented write): done.
                    self.phase = Phase::Idle;
                    return SdoStep::Done(Vec::new());
                }
                self.next_download_segment(0, false)
            }
            Phase::DownloadSegment {
                offset,
                toggle,
                last,
            } => {
                if scs != 1 {
                    return self.abort(AbortCode::COMMAND_SPECIFIER);
                }
                if (d[0] >> 4) & 1 != u8::from(toggle) {
                    return self.abort(AbortCode::TOGGLE_BIT);
                }
                if last {
                    self.phase = Phase::Idle;
                    return SdoStep::Done(Vec::new());
                }
                self.next_download_segment(offset, !toggle)
            }
            Phase::UploadInitiate => {
                if scs != 2 || !mux_ok {
                    return self.abort(AbortCode::COMMAND_SPECIFIER);
                }
                let e = d[0] & 0x02 != 0;
                let s = d[0] & 0x01 != 0;
                if e {
                    let n = if s {
                        usize::from((d[0] >> 2) & 0x03)
                    } else {
                        0
                    };
                    self.phase = Phase::Idle;
                    return SdoStep::Done(d[4..8 - n].to_vec());
                }
                if s {
                    let len = u32::from_le_bytes([d[4], d[5], d[6], d[7]]) as usize;
                    if len > MAX_SEGMENTED {
                        return self.abort(AbortCode::OUT_OF_MEMORY);
                    }
                    self.expected_len = Some(len);
                }
                self.phase = Phase::UploadSegment { toggle: false };
                SdoStep::Send(self.request([0x60, 0, 0, 0, 0, 0, 0, 0]))
            }
            Phase::UploadSegment { toggle } => {
                if scs != 0 {
                    return self.abort(AbortCode::COMMAND_SPECIFIER);
                }
                if (d[0] >> 4) & 1 != u8::from(toggle) {
                    return self.abort(AbortCode::TOGGLE_BIT);
                }
                let n = usize::from((d[0] >> 1) & 0x07);
                let last = d[0] & 0x01 != 0;
                self.data.extend_from_slice(&d[1..8 - n]);
                if self.data.len() > MAX_SEGMENTED {
                    return self.abort(AbortCode::OUT_OF_MEMORY);
                }
                if last {
                    self.phase = Phase::Idle;
                    if let Some(len) = self.expected_len
                        && len != self.data.len()
                    {
                        return self.abort(AbortCode::LENGTH_MISMATCH);
                    }
                    return SdoStep::Done(std::mem::take(&mut self.data));
                }
                let next = !toggle;
                self.phase = Phase::UploadSegment { toggle: next };
                SdoStep::Send(self.request([0x60 | (u8::from(next) << 4), 0, 0, 0, 0, 0, 0, 0]))
            }
        }
    }
}

/// Largest segmented transfer accepted, bytes (the robot's objects are small; a server
/// announcing more is refused with "out of memory").
pub const MAX_SEGMENTED: usize = 4096;

/// Run one SDO transfer to completion over `bus`, waiting at most `timeout_s` for each
/// response. Frames that are not part of the transfer are handed to `other` (so the
/// caller keeps heartbeats and EMCYs seen meanwhile).
pub fn transfer<B: CanBus + ?Sized>(
    bus: &mut B,
    client: &mut SdoClient,
    first: Frame,
    op: &'static str,
    timeout_s: f64,
    other: &mut dyn FnMut(&Received),
) -> Result<Vec<u8>, SdoError> {
    let node = client.node;
    let (index, sub) = (client.index, client.sub);
    let bus_err = |source| SdoError::Bus { node, source };
    bus.send(&first).map_err(bus_err)?;
    let mut deadline = bus.now_s() + timeout_s;
    loop {
        let Some(rx) = bus.recv_until(deadline).map_err(bus_err)? else {
            let abort = abort_frame(COB_SDO_RX, node, index, sub, AbortCode::TIMEOUT);
            // Tell the server; if even this fails, the timeout is the error to report.
            let _ = bus.send(&abort);
            return Err(SdoError::Timeout {
                op,
                node,
                index,
                sub,
                timeout_s,
            });
        };
        let crate::frame::BusEvent::Frame(frame) = rx.event else {
            other(&rx);
            continue;
        };
        match client.on_frame(&frame) {
            SdoStep::Ignore => other(&rx),
            SdoStep::Send(f) => {
                bus.send(&f).map_err(bus_err)?;
                deadline = bus.now_s() + timeout_s;
            }
            SdoStep::Done(data) => return Ok(data),
            SdoStep::Abort(code, own) => {
                if let Some(f) = own {
                    let _ = bus.send(&f);
                }
                return Err(SdoError::Abort {
                    op,
                    node,
                    index,
                    sub,
                    code,
                });
            }
        }
    }
}

/// Write `data` to `node`'s `index:sub` (blocking, for configuration before the cycle).
pub fn download<B: CanBus + ?Sized>(
    bus: &mut B,
    node: u8,
    index: u16,
    sub: u8,
    data: &[u8],
    timeout_s: f64,
    other: &mut dyn FnMut(&Received),
) -> Result<(), SdoError> {
    let mut client = SdoClient::new(node);
    let first = client.start_download(index, sub, data);
    transfer(bus, &mut client, first, "download", timeout_s, other).map(|_| ())
}

/// Read `node`'s `index:sub` (blocking, for configuration before the cycle).
pub fn upload<B: CanBus + ?Sized>(
    bus: &mut B,
    node: u8,
    index: u16,
    sub: u8,
    timeout_s: f64,
    other: &mut dyn FnMut(&Received),
) -> Result<Vec<u8>, SdoError> {
    let mut client = SdoClient::new(node);
    let first = client.start_upload(index, sub);
    transfer(bus, &mut client, first, "upload", timeout_s, other)
}

/// A node's object dictionary, as an SDO server sees it.
pub trait ObjectDictionary {
    /// Read `index:sub` into `buf`, returning the length.
    fn read(&self, index: u16, sub: u8, buf: &mut [u8; 64]) -> Result<usize, AbortCode>;
    /// Write `data` to `index:sub`.
    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode>;
}

#[derive(Debug, Clone, Default)]
enum ServerPhase {
    #[default]
    Idle,
    Download {
        index: u16,
        sub: u8,
        size: Option<usize>,
        toggle: bool,
    },
    Upload {
        index: u16,
        sub: u8,
        offset: usize,
        toggle: bool,
    },
}

/// An SDO server (the emulated nodes' side of §7.2.4.3), with a 64-byte buffer.
#[derive(Debug, Clone)]
pub struct SdoServer {
    node: u8,
    phase: ServerPhase,
    buf: [u8; 64],
    len: usize,
}

impl SdoServer {
    /// The server of `node`.
    pub fn new(node: u8) -> SdoServer {
        SdoServer {
            node,
            phase: ServerPhase::Idle,
            buf: [0; 64],
            len: 0,
        }
    }

    fn response(&self, d: [u8; 8]) -> Frame {
        Frame::std(COB_SDO_TX + u16::from(self.node), d, 8)
    }

    fn abort(&mut self, index: u16, sub: u8, code: AbortCode) -> Option<Frame> {
        self.phase = ServerPhase::Idle;
        Some(abort_frame(COB_SDO_TX, self.node, index, sub, code))
    }

    /// Answer a request frame (`None` if it is not for this server or needs no answer).
    pub fn on_frame<D: ObjectDictionary + ?Sized>(
        &mut self,
        frame: &Frame,
        od: &mut D,
    ) -> Option<Frame> {
        if frame.cob_id() != Some(COB_SDO_RX + u16::from(self.node)) {
            return None;
        }
        let d = frame.data();
        if d.len() != 8 {
            return self.abort(0, 0, AbortCode::COMMAND_SPECIFIER);
        }
        let ccs = d[0] >> 5;
        let index = u16::from_le_bytes([d[1], d[2]]);
        let sub = d[3];
        match ccs {
            4 => {
                self.phase = ServerPhase::Idle;
                None
            }
            1 => {
                let e = d[0] & 0x02 != 0;
                let s = d[0] & 0x01 != 0;
                if e {
                    let n = if s { usize::from((d[0] >> 2) & 3) } else { 0 };
                    if let Err(code) = od.write(index, sub, &d[4..8 - n]) {
                        return self.abort(index, sub, code);
                    }
                    self.phase = ServerPhase::Idle;
                    return Some(self.response(header(0x60, index, sub)));
                }
                let size = s.then(|| u32::from_le_bytes([d[4], d[5], d[6], d[7]]) as usize);
                if size.is_some_and(|n| n > self.buf.len()) {
                    return self.abort(index, sub, AbortCode::OUT_OF_MEMORY);
                }
                self.len = 0;
                self.phase = ServerPhase::Download {
                    index,
                    sub,
                    size,
                    toggle: false,
                };
                Some(self.response(header(0x60, index, sub)))
            }
            0 => {
                let ServerPhase::Download {
                    index,
                    sub,
                    size,
                    toggle,
                } = self.phase
                else {
                    return self.abort(index, sub, AbortCode::COMMAND_SPECIFIER);
                };
                if (d[0] >> 4) & 1 != u8::from(toggle) {
                    return self.abort(index, sub, AbortCode::TOGGLE_BIT);
                }
                let n = usize::from((d[0] >> 1) & 7);
                let chunk = &d[1..8 - n];
                if self.len + chunk.len() > self.buf.len() {
                    return self.abort(index, sub, AbortCode::OUT_OF_MEMORY);
                }
                self.buf[self.len..self.len + chunk.len()].copy_from_slice(chunk);
                self.len += chunk.len();
                let reply = self.response([0x20 | (u8::from(toggle) << 4), 0, 0, 0, 0, 0, 0, 0]);
                if d[0] & 1 != 0 {
                    if size.is_some_and(|s| s != self.len) {
                        return self.abort(index, sub, AbortCode::LENGTH_MISMATCH);
                    }
                    let data = self.buf;
                    if let Err(code) = od.write(index, sub, &data[..self.len]) {
                        return self.abort(index, sub, code);
                    }
                    self.phase = ServerPhase::Idle;
                } else {
                    self.phase = ServerPhase::Download {
                        index,
                        sub,
                        size,
                        toggle: !toggle,
                    };
                }
                Some(reply)
            }
            2 => {
                let mut buf = [0u8; 64];
                let len = match od.read(index, sub, &mut buf) {
                    Ok(n) => n.min(64),
                    Err(code) => return self.abort(index, sub, code),
                };
                if len <= 4 {
                    let n = (4 - len) as u8;
                    let mut r = header(0x40 | (n << 2) | 0x03, index, sub);
                    r[4..4 + len].copy_from_slice(&buf[..len]);
                    self.phase = ServerPhase::Idle;
                    return Some(self.response(r));
                }
                self.buf = buf;
                self.len = len;
                self.phase = ServerPhase::Upload {
                    index,
                    sub,
                    offset: 0,
                    toggle: false,
                };
                let mut r = header(0x41, index, sub);
                r[4..8].copy_from_slice(&(len as u32).to_le_bytes());
                Some(self.response(r))
            }
            3 => {
                let ServerPhase::Upload {
                    index,
                    sub,
                    offset,
                    toggle,
                } = self.phase
                else {
                    return self.abort(index, sub, AbortCode::COMMAND_SPECIFIER);
                };
                if (d[0] >> 4) & 1 != u8::from(toggle) {
                    return self.abort(index, sub, AbortCode::TOGGLE_BIT);
                }
                let rest = self.len - offset;
                let n = rest.min(7);
                let last = rest <= 7;
                let mut r = [0u8; 8];
                r[0] = (u8::from(toggle) << 4) | (((7 - n) as u8) << 1) | u8::from(last);
                r[1..1 + n].copy_from_slice(&self.buf[offset..offset + n]);
                self.phase = if last {
                    ServerPhase::Idle
                } else {
                    ServerPhase::Upload {
                        index,
                        sub,
                        offset: offset + n,
                        toggle: !toggle,
                    }
                };
                Some(self.response(r))
            }
            _ => self.abort(index, sub, AbortCode::COMMAND_SPECIFIER),
        }
    }
}
