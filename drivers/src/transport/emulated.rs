//! An in-process CAN bus on simulated time.
//!
//! Frames are arbitrated as on a real bus: when the bus is free, the pending frame with
//! the lowest identifier wins, and it occupies the bus for its length in bits at the bit
//! rate ([`super::frame_bits`]); every other party receives it when it ends. Emulated
//! nodes ([`EmulatedNodes`]) sit on the bus with the master (the [`CanBus`] side). Time
//! moves only when the master waits ([`CanBus::recv_until`]), so a run is deterministic
//! and as fast as the CPU allows.
//!
//! Faults ([`BusFault`]) are scheduled in simulated time and drawn from a seeded ChaCha
//! generator: frame loss, extra delay, malformed frames and bus-off.
//!
//! Nothing here allocates after construction: the queues have fixed capacities (a full
//! queue drops the frame and counts an overflow, as a controller's FIFO does).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{BusError, CanBus, frame_bits};
use crate::fault::{BusFault, BusFaultKind, NodeFault};
use crate::frame::{BusErrorKind, BusEvent, Frame, Received};

/// Frames the nodes queue for sending, collected during one node call.
#[derive(Debug)]
pub struct Outbox {
    frames: [(f64, Frame); Outbox::CAPACITY],
    len: usize,
    overflow: u32,
}

impl Outbox {
    /// Frames one node call may queue.
    pub const CAPACITY: usize = 64;

    fn new() -> Outbox {
        Outbox {
            frames: [(0.0, Frame::default()); Outbox::CAPACITY],
            len: 0,
            overflow: 0,
        }
    }

    /// Queue `frame`, ready for arbitration at time `t_s`.
    pub fn push(&mut self, t_s: f64, frame: Frame) {
        if self.len < Outbox::CAPACITY {
            self.frames[self.len] = (t_s, frame);
            self.len += 1;
        } else {
            self.overflow += 1;
        }
    }
}

/// The emulated nodes on the bus: drives, sensors, whatever answers the master.
pub trait EmulatedNodes {
    /// A frame from the master (or another node) finished on the bus at `t_s`.
    fn on_frame(&mut self, t_s: f64, frame: &Frame, out: &mut Outbox);
    /// Let the nodes run up to `t_s` (physics, heartbeats). Called with increasing times.
    fn advance_to(&mut self, t_s: f64, out: &mut Outbox);
    /// The next time the nodes want to act by themselves (`f64::INFINITY` for never).
    fn next_wakeup_s(&self) -> f64;
    /// Schedule a node fault; `false` (the default) when these nodes take none.
    fn inject_fault(&mut self, _fault: NodeFault) -> bool {
        false
    }
    /// The true state of the robot these nodes emulate, where they know it.
    fn truth(&self) -> Option<draisine_engine::Observation> {
        None
    }
}

/// Counters of what the emulated bus did (for tests and diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmulatedStats {
    /// Frames that went over the bus.
    pub frames: u64,
    /// Frames lost by an injected loss fault.
    pub lost: u64,
    /// Frames corrupted by an injected malformed-frame fault.
    pub corrupted: u64,
    /// Frames dropped because a queue was full.
    pub overflow: u64,
    /// Bits transmitted (for bus load).
    pub bits: u64,
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    ready_s: f64,
    seq: u64,
    frame: Frame,
    from_master: bool,
}

const PENDING_CAPACITY: usize = 512;
const RX_CAPACITY: usize = 512;
const MAX_FAULTS: usize = 32;

/// The emulated bus with its nodes.
pub struct EmulatedBus<N: EmulatedNodes> {
    nodes: N,
    now_s: f64,
    bit_time_s: f64,
    bus_free_s: f64,
    in_flight: Option<(f64, Pending)>,
    pending: Vec<Pending>,
    rx: Vec<Received>,
    seq: u64,
    faults: Vec<BusFault>,
    bus_off_reported: bool,
    rng: ChaCha8Rng,
    outbox: Outbox,
    stats: EmulatedStats,
}

impl<N: EmulatedNodes> std::fmt::Debug for EmulatedBus<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmulatedBus")
            .field("now_s", &self.now_s)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl<N: EmulatedNodes> EmulatedBus<N> {
    /// A bus at `bitrate_bps` with these nodes; faults and loss draw from `seed`.
    pub fn new(nodes: N, bitrate_bps: u32, seed: u64) -> EmulatedBus<N> {
        EmulatedBus {
            nodes,
            now_s: 0.0,
            bit_time_s: 1.0 / f64::from(bitrate_bps.max(1)),
            bus_free_s: 0.0,
            in_flight: None,
            pending: Vec::with_capacity(PENDING_CAPACITY),
            rx: Vec::with_capacity(RX_CAPACITY),
            seq: 0,
            faults: Vec::with_capacity(MAX_FAULTS),
            bus_off_reported: false,
            rng: ChaCha8Rng::seed_from_u64(seed),
            outbox: Outbox::new(),
            stats: EmulatedStats::default(),
        }
    }

    /// Schedule a fault (at most 32; further ones are refused with `false`).
    pub fn inject(&mut self, fault: BusFault) -> bool {
        if self.faults.len() < MAX_FAULTS {
            self.faults.push(fault);
            true
        } else {
            false
        }
    }

    /// The emulated nodes.
    pub fn nodes(&self) -> &N {
        &self.nodes
    }

    /// The emulated nodes, to change them (inject a drive fault, …).
    pub fn nodes_mut(&mut self) -> &mut N {
        &mut self.nodes
    }

    /// What the bus did so far.
    pub fn stats(&self) -> EmulatedStats {
        self.stats
    }

    fn bus_off(&self, t_s: f64) -> bool {
        self.faults
            .iter()
            .any(|f| f.kind == BusFaultKind::BusOff && f.active(t_s))
    }

    fn enqueue(&mut self, ready_s: f64, frame: Frame, from_master: bool) -> bool {
        if self.pending.len() >= PENDING_CAPACITY {
            self.stats.overflow += 1;
            return false;
        }
        self.seq += 1;
        self.pending.push(Pending {
            ready_s,
            seq: self.seq,
            frame,
            from_master,
        });
        true
    }

    fn drain_outbox(&mut self) {
        let n = self.outbox.len;
        self.stats.overflow += u64::from(self.outbox.overflow);
        self.outbox.overflow = 0;
        for i in 0..n {
            let (t, f) = self.outbox.frames[i];
            self.enqueue(t, f, false);
        }
        self.outbox.len = 0;
    }

    /// Start the next transmission if the bus is free and a frame is ready by `limit_s`.
    fn arbitrate(&mut self, limit_s: f64) -> Option<f64> {
        if self.in_flight.is_some() || self.pending.is_empty() {
            return None;
        }
        let earliest = self
            .pending
            .iter()
            .map(|p| p.ready_s)
            .fold(f64::INFINITY, f64::min);
        let start = earliest.max(self.bus_free_s);
        if start > limit_s {
            return None;
        }
        // Lowest identifier among the frames ready at `start` wins (CAN arbitration).
        let mut best: Option<usize> = None;
        for (i, p) in self.pending.iter().enumerate() {
            if p.ready_s <= start {
                best = match best {
                    Some(b) => {
                        let q = &self.pending[b];
                        if (p.frame.id(), p.seq) < (q.frame.id(), q.seq) {
                            Some(i)
                        } else {
                            Some(b)
                        }
                    }
                    None => Some(i),
                };
            }
        }
        let i = best?;
        let p = self.pending.swap_remove(i);
        let bits = frame_bits(&p.frame);
        let end = start + f64::from(bits) * self.bit_time_s;
        self.stats.bits += u64::from(bits);
        self.bus_free_s = end;
        self.in_flight = Some((end, p));
        Some(end)
    }

    fn push_rx(&mut self, r: Received) {
        if self.rx.len() >= RX_CAPACITY {
            self.stats.overflow += 1;
            return;
        }
        // Keep arrival order (a delay fault can make a frame overtake none: it only
        // postpones); insert after every event that is not later.
        let pos = self.rx.partition_point(|e| e.t_s <= r.t_s);
        self.rx.insert(pos, r);
    }

    fn finish(&mut self, end_s: f64, p: Pending) {
        self.stats.frames += 1;
        let mut frame = p.frame;
        let mut lost = false;
        let mut delay = 0.0;
        let mut corrupt = false;
        for f in &self.faults {
            if !f.active(end_s) {
                continue;
            }
            match f.kind {
                BusFaultKind::Loss {
                    probability,
                    cob_ids,
                } => {
                    if (cob_ids.0..=cob_ids.1).contains(&frame.id())
                        && self.rng.random::<f64>() < probability
                    {
                        lost = true;
                    }
                }
                BusFaultKind::LossFrom { probability, node } => {
                    if !p.from_master
                        && !frame.is_extended()
                        && frame.id() & 0x7F == u32::from(node)
                        && self.rng.random::<f64>() < probability
                    {
                        lost = true;
                    }
                }
                BusFaultKind::Delay { delay_s } => delay += delay_s,
                BusFaultKind::Malformed { probability } => {
                    if !p.from_master && self.rng.random::<f64>() < probability {
                        corrupt = true;
                    }
                }
                BusFaultKind::BusOff => {}
            }
        }
        if lost {
            self.stats.lost += 1;
            return;
        }
        if p.from_master {
            self.nodes.on_frame(end_s, &frame, &mut self.outbox);
            self.drain_outbox();
        } else {
            // Nodes hear each other too (a node could consume another's heartbeat).
            self.nodes.on_frame(end_s, &frame, &mut self.outbox);
            self.drain_outbox();
            if self.bus_off(end_s) {
                return;
            }
            if corrupt {
                self.stats.corrupted += 1;
                frame = self.corrupt(frame);
            }
            self.push_rx(Received {
                t_s: end_s + delay,
                event: BusEvent::Frame(frame),
            });
        }
    }

    /// A malformed copy of `frame`: the same identifier, another length (0..=8, never the
    /// original one), random bytes. CAN's CRC catches bit errors on the wire, so what
    /// reaches a CANopen stack malformed is a frame of the wrong length for its COB-ID (a
    /// wrong mapping, a faulty node or gateway); random bytes at the right length would be
    /// a node sending wrong values, which no receiver can tell from right ones.
    fn corrupt(&mut self, frame: Frame) -> Frame {
        let mut data = [0u8; 8];
        let original = frame.data().len();
        let mut len = self.rng.random_range(0..8usize);
        if len >= original {
            len += 1;
        }
        for b in data.iter_mut().take(len) {
            *b = self.rng.random();
        }
        // Keep the identifier (the receiver must reject a bad payload for a known id).
        Frame::with_id(frame.id(), frame.is_extended(), &data[..len]).unwrap_or(frame)
    }

    /// Run the bus and the nodes up to `t_s`, or until something arrives for the master.
    fn run_until(&mut self, t_s: f64) {
        loop {
            if self.rx.first().is_some_and(|r| r.t_s <= t_s) {
                return;
            }
            if self.in_flight.is_none() {
                self.arbitrate(t_s);
            }
            let flight_end = self.in_flight.map_or(f64::INFINITY, |(e, _)| e);
            let wake = self.nodes.next_wakeup_s();
            let next = flight_end.min(wake);
            if next > t_s {
                self.nodes.advance_to(t_s, &mut self.outbox);
                self.drain_outbox();
                // Nodes may have queued frames ready now; arbitrate once more.
                if self.in_flight.is_none() && self.arbitrate(t_s).is_some() {
                    continue;
                }
                self.now_s = self.now_s.max(t_s);
                return;
            }
            if wake <= flight_end {
                self.nodes.advance_to(wake, &mut self.outbox);
                self.drain_outbox();
                self.now_s = self.now_s.max(wake);
            } else if let Some((end, p)) = self.in_flight.take() {
                self.nodes.advance_to(end, &mut self.outbox);
                self.drain_outbox();
                self.now_s = self.now_s.max(end);
                self.finish(end, p);
            }
        }
    }
}

impl<N: EmulatedNodes> super::FaultInjection for EmulatedBus<N> {
    fn inject_bus_fault(&mut self, fault: BusFault) -> bool {
        self.inject(fault)
    }
    fn inject_node_fault(&mut self, fault: crate::fault::NodeFault) -> bool {
        self.nodes.inject_fault(fault)
    }
}

impl<N: EmulatedNodes> CanBus for EmulatedBus<N> {
    fn now_s(&self) -> f64 {
        self.now_s
    }

    fn fault_injection(&mut self) -> Option<&mut dyn super::FaultInjection> {
        Some(self)
    }

    fn truth(&self) -> Option<draisine_engine::Observation> {
        self.nodes.truth()
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        if self.bus_off(self.now_s) {
            return Err(BusError::BusOff);
        }
        if self.enqueue(self.now_s, *frame, true) {
            Ok(())
        } else {
            Err(BusError::TxFull)
        }
    }

    fn recv_until(&mut self, deadline_s: f64) -> Result<Option<Received>, BusError> {
        let off = self.bus_off(self.now_s);
        if off && !self.bus_off_reported {
            self.bus_off_reported = true;
            return Ok(Some(Received {
                t_s: self.now_s,
                event: BusEvent::Error(BusErrorKind::BusOff),
            }));
        }
        if !off && self.bus_off_reported {
            self.bus_off_reported = false;
            return Ok(Some(Received {
                t_s: self.now_s,
                event: BusEvent::Error(BusErrorKind::Restarted),
            }));
        }
        self.run_until(deadline_s);
        if self.rx.first().is_some_and(|r| r.t_s <= deadline_s) {
            let r = self.rx.remove(0);
            self.now_s = self.now_s.max(r.t_s);
            return Ok(Some(r));
        }
        self.now_s = self.now_s.max(deadline_s);
        Ok(None)
    }
}
