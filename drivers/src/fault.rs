//! The faults the emulated robot can take, shared by the robot plant (which schedules a
//! mission's bus and node faults), the emulated bus ([`BusFault`]) and the emulated
//! nodes ([`NodeFault`]): here so that the plant does not import the emulator.

use draisine_engine::scenario::Actuator;

/// A fault of an emulated node, active from `from_s` until `until_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeFault {
    /// Start, s (emulated time).
    pub from_s: f64,
    /// End, s.
    pub until_s: f64,
    /// What happens.
    pub kind: NodeFaultKind,
}

/// What a node fault does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NodeFaultKind {
    /// The drive of this actuator goes to fault (once, at `from_s`), sending an EMCY with
    /// this error code (e.g. 0x2310, continuous over-current). It stays in fault until
    /// the computer resets it.
    DriveFault {
        /// The actuator.
        actuator: Actuator,
        /// The EMCY error code.
        emcy_code: u16,
    },
    /// The node with this id sends nothing (dead node or broken wire).
    Silent {
        /// Node id.
        node: u8,
    },
    /// The node with this id stops its heartbeat only.
    NoHeartbeat {
        /// Node id.
        node: u8,
    },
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
