//! Network management (CiA 301 v4.2.0 §7.2.8.3.1, "NMT node control"; node states
//! §7.3.2.2, Figure 48).
//!
//! The master sends `[command specifier, node id]` on COB-ID 0x000 (node id 0 addresses
//! every node). A node's state is reported in its heartbeat (§7.2.8.3.2.2): 0x00
//! boot-up, 0x04 stopped, 0x05 operational, 0x7F pre-operational.

use super::COB_NMT;
use crate::frame::Frame;

/// NMT command specifiers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NmtCommand {
    /// 0x01: to operational.
    Start,
    /// 0x02: to stopped.
    Stop,
    /// 0x80: to pre-operational.
    EnterPreOperational,
    /// 0x81: reset the application (and communication).
    ResetNode,
    /// 0x82: reset communication parameters.
    ResetCommunication,
}

impl NmtCommand {
    /// The command specifier byte.
    pub const fn specifier(self) -> u8 {
        match self {
            NmtCommand::Start => 0x01,
            NmtCommand::Stop => 0x02,
            NmtCommand::EnterPreOperational => 0x80,
            NmtCommand::ResetNode => 0x81,
            NmtCommand::ResetCommunication => 0x82,
        }
    }

    /// The command for a specifier byte.
    pub const fn from_specifier(cs: u8) -> Option<NmtCommand> {
        match cs {
            0x01 => Some(NmtCommand::Start),
            0x02 => Some(NmtCommand::Stop),
            0x80 => Some(NmtCommand::EnterPreOperational),
            0x81 => Some(NmtCommand::ResetNode),
            0x82 => Some(NmtCommand::ResetCommunication),
            _ => None,
        }
    }

    /// The NMT frame addressing `node` (0: all nodes).
    pub const fn frame(self, node: u8) -> Frame {
        Frame::std(COB_NMT, [self.specifier(), node, 0, 0, 0, 0, 0, 0], 2)
    }
}

/// Decode an NMT frame: the command and the addressed node (0 = all). `None` if the
/// frame is not a well-formed NMT command.
pub fn decode_command(frame: &Frame) -> Option<(NmtCommand, u8)> {
    if frame.cob_id() != Some(COB_NMT) {
        return None;
    }
    match frame.data() {
        [cs, node] if *node <= 127 => NmtCommand::from_specifier(*cs).map(|c| (c, *node)),
        _ => None,
    }
}

/// NMT states of a node as its heartbeat reports them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NmtState {
    /// No heartbeat seen yet.
    #[default]
    Unknown,
    /// 0x00: the boot-up message (the node has just entered pre-operational).
    BootUp,
    /// 0x04: stopped.
    Stopped,
    /// 0x05: operational (PDOs run).
    Operational,
    /// 0x7F: pre-operational (SDO only).
    PreOperational,
}

impl NmtState {
    /// The heartbeat state byte (bit 7, the node-guarding toggle, is masked off by the
    /// decoder).
    pub const fn code(self) -> u8 {
        match self {
            NmtState::Unknown | NmtState::BootUp => 0x00,
            NmtState::Stopped => 0x04,
            NmtState::Operational => 0x05,
            NmtState::PreOperational => 0x7F,
        }
    }

    /// The state for a heartbeat byte.
    pub const fn from_code(code: u8) -> Option<NmtState> {
        match code & 0x7F {
            0x00 => Some(NmtState::BootUp),
            0x04 => Some(NmtState::Stopped),
            0x05 => Some(NmtState::Operational),
            0x7F => Some(NmtState::PreOperational),
            _ => None,
        }
    }
}
