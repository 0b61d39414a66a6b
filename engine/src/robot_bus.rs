//! The `bus` section of a robot file: how the robot's drives and sensors sit on its CAN bus
//! (node ids, PDO mapping, scaling, IMU frame layout). Filled by the drivers issue; the
//! simulator ignores it.

use serde::{Deserialize, Serialize};

/// The robot's CAN bus layout (placeholder until the drivers issue defines it).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSection {}
