//! CANopen (CiA 301 v4.2.0) on the robot's bus: the pieces the robot uses.
//!
//! - [`nmt`]: network management commands and node states (§7.2.8);
//! - [`sdo`]: the SDO client, expedited and segmented, and abort codes (§7.2.4);
//! - [`pdo`]: PDO mapping (§7.2.2, objects 0x1400–0x1BFF) and packing/unpacking;
//! - [`sync`]: the SYNC producer's frames (§7.2.5);
//! - [`heartbeat`]: the heartbeat consumer with timeouts (§7.2.8.3.2);
//! - [`emcy`]: emergency messages (§7.2.7).
//!
//! COB-IDs follow the pre-defined connection set (§7.3.5, Table 43 in v4.2.0):
//! NMT 0x000, SYNC 0x080, EMCY 0x080+id, TPDO1..4 0x180/0x280/0x380/0x480+id,
//! RPDO1..4 0x200/0x300/0x400/0x500+id, SDO server→client 0x580+id, client→server
//! 0x600+id, heartbeat 0x700+id.

pub mod emcy;
pub mod heartbeat;
pub mod nmt;
pub mod pdo;
pub mod sdo;
pub mod sync;

/// COB-ID of NMT node control.
pub const COB_NMT: u16 = 0x000;
/// COB-ID of SYNC.
pub const COB_SYNC: u16 = 0x080;
/// Base of EMCY COB-IDs (+ node id).
pub const COB_EMCY: u16 = 0x080;
/// Base of SDO responses, server → client (+ node id).
pub const COB_SDO_TX: u16 = 0x580;
/// Base of SDO requests, client → server (+ node id).
pub const COB_SDO_RX: u16 = 0x600;
/// Base of heartbeat / boot-up (+ node id).
pub const COB_HEARTBEAT: u16 = 0x700;

/// A CANopen node id is 1..=127 (§7.3.2.1).
pub const fn valid_node_id(id: u8) -> bool {
    id >= 1 && id <= 127
}

/// The function code (upper 4 bits of an 11-bit COB-ID) and the node id (lower 7 bits).
pub const fn split_cob_id(cob_id: u16) -> (u16, u8) {
    (cob_id & 0x780, (cob_id & 0x7F) as u8)
}
