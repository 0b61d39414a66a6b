//! The heartbeat consumer (CiA 301 v4.2.0 §7.2.8.3.2.2, object 0x1016): each monitored
//! node must send a heartbeat (`[state]` on COB-ID 0x700+id) within its consumer time,
//! or the heartbeat event ("heartbeat lost") is raised. The first heartbeat starts
//! monitoring, as the standard says; a node that never sends one is caught by
//! [`HeartbeatConsumer::check`]'s start-up deadline.

use super::COB_HEARTBEAT;
use super::nmt::NmtState;
use crate::frame::Frame;

/// Nodes one consumer monitors at most.
pub const MAX_NODES: usize = 16;

/// Heartbeat state of one monitored node.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Monitored {
    /// Node id.
    pub node: u8,
    /// Consumer time, s.
    pub timeout_s: f64,
    /// Time of the last heartbeat, s (`None` before the first).
    pub last_s: Option<f64>,
    /// State the last heartbeat reported.
    pub state: NmtState,
    /// The heartbeat is currently lost.
    pub lost: bool,
    /// Times the heartbeat was lost.
    pub losses: u32,
}

/// Decode a heartbeat frame: the node and its state. `None` for a frame that is not a
/// well-formed heartbeat (one byte, a known state).
pub fn decode(frame: &Frame) -> Option<(u8, NmtState)> {
    let cob = frame.cob_id()?;
    if cob & 0x780 != COB_HEARTBEAT || cob == COB_HEARTBEAT {
        return None;
    }
    match frame.data() {
        [b] => NmtState::from_code(*b).map(|s| ((cob & 0x7F) as u8, s)),
        _ => None,
    }
}

/// The heartbeat frame a node in `state` sends.
pub const fn frame(node: u8, state: NmtState) -> Frame {
    Frame::std(
        COB_HEARTBEAT + node as u16,
        [state.code(), 0, 0, 0, 0, 0, 0, 0],
        1,
    )
}

/// Monitors the heartbeats of up to [`MAX_NODES`] nodes; allocation-free.
#[derive(Debug, Clone, Copy)]
pub struct HeartbeatConsumer {
    nodes: [Monitored; MAX_NODES],
    n: usize,
    start_s: f64,
    startup_s: f64,
}

impl HeartbeatConsumer {
    /// An empty consumer; nodes that have sent nothing `startup_s` after `start_s` count
    /// as lost.
    pub fn new(start_s: f64, startup_s: f64) -> HeartbeatConsumer {
        HeartbeatConsumer {
            nodes: [Monitored::default(); MAX_NODES],
            n: 0,
            start_s,
            startup_s,
        }
    }

    /// Monitor `node` with consumer time `timeout_s`; `false` when full or already there.
    pub fn add(&mut self, node: u8, timeout_s: f64) -> bool {
        if self.n >= MAX_NODES || self.nodes[..self.n].iter().any(|m| m.node == node) {
            return false;
        }
        self.nodes[self.n] = Monitored {
            node,
            timeout_s,
            ..Monitored::default()
        };
        self.n += 1;
        true
    }

    /// Restart the start-up deadline (after the nodes were reset).
    pub fn restart(&mut self, start_s: f64) {
        self.start_s = start_s;
        for m in &mut self.nodes[..self.n] {
            m.last_s = None;
            m.lost = false;
        }
    }

    /// Fold in a heartbeat; `true` when it belonged to a monitored node.
    pub fn on_heartbeat(&mut self, t_s: f64, node: u8, state: NmtState) -> bool {
        match self.nodes[..self.n].iter_mut().find(|m| m.node == node) {
            Some(m) => {
                m.last_s = Some(t_s);
                m.state = state;
                m.lost = false;
                true
            }
            None => false,
        }
    }

    /// Update the lost flags at `now_s`; returns true when any heartbeat is lost.
    pub fn check(&mut self, now_s: f64) -> bool {
        let mut any = false;
        for m in &mut self.nodes[..self.n] {
            let lost = match m.last_s {
                Some(t) => now_s - t > m.timeout_s,
                None => now_s - self.start_s > self.startup_s.max(m.timeout_s),
            };
            if lost && !m.lost {
                m.losses += 1;
            }
            m.lost = lost;
            any |= lost;
        }
        any
    }

    /// The monitored nodes.
    pub fn nodes(&self) -> &[Monitored] {
        &self.nodes[..self.n]
    }

    /// The monitored node `node`.
    pub fn node(&self, node: u8) -> Option<&Monitored> {
        self.nodes[..self.n].iter().find(|m| m.node == node)
    }
}
