//! The faults the emulated robot can take, shared by the robot plant (which schedules a
//! mission's bus and node faults), the emulated bus ([`BusFault`]) and the emulated
//! nodes ([`NodeFault`]): here so that the plant does not import the emulator. A node
//! fault keeps the mission's kind; a bus fault is resolved to the frames it hits.

pub use draisine_engine::scenario::NodeFaultKind;

/// A fault of an emulated node, active from `from_s` until `until_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeFault {
    /// Start, s (emulated time).
    pub from_s: f64,
    /// End, s.
    pub until_s: f64,
    /// What happens (a drive fault's code is the EMCY error code it sends).
    pub kind: NodeFaultKind,
}

/// What a scheduled bus fault does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BusFaultKind {
    /// Each frame (from anybody) is lost with this probability. `cob_ids`: only frames
    /// whose id is in this inclusive range.
    Loss {
        /// Probability of losing a frame, 0..=1.
        probability: f64,
        /// Inclusive id range the fault applies to.
        cob_ids: (u32, u32),
    },
    /// Each frame node `node` sends (every COB-ID whose low 7 bits are the node id:
    /// PDOs, heartbeat, EMCY, SDO answers) is lost with this probability.
    LossFrom {
        /// Probability of losing a frame, 0..=1.
        probability: f64,
        /// The sending node's id.
        node: u8,
    },
    /// Frames to the master arrive this much later, s (a gateway or a slow driver).
    Delay {
        /// Extra delay, s.
        delay_s: f64,
    },
    /// Each frame to the master is corrupted with this probability: another length and
    /// random bytes (what a faulty node or a gateway might pass on).
    Malformed {
        /// Probability of corrupting a frame, 0..=1.
        probability: f64,
    },
    /// The master's controller is bus-off: it neither sends nor receives.
    BusOff,
}

/// A bus fault active from `from_s` until `until_s` (simulated time, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusFault {
    /// Start, s.
    pub from_s: f64,
    /// End, s (`f64::INFINITY` for the rest of the run).
    pub until_s: f64,
    /// What happens.
    pub kind: BusFaultKind,
}

impl BusFault {
    pub(crate) fn active(&self, t_s: f64) -> bool {
        t_s >= self.from_s && t_s < self.until_s
    }
}
