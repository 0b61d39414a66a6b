//! The numeric channels of a mission log: one protobuf message type per signal group, each
//! a flat list of `double` fields, so Foxglove's Plot panel reads them with no plugin and
//! encoding one costs a few stores per field.
//!
//! The schema (a `google.protobuf.FileDescriptorSet`, as MCAP's protobuf profile wants) is
//! generated from the same field list that the encoder walks, so the two cannot disagree.
//! Field numbers are positions in the list, from 1; never reorder a group's fields, only
//! append (old logs stay readable because the reader takes field names from each file's
//! own schema).

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

use draisine_engine::plant::{Actuator, Command, DriveState, Observation};
use draisine_engine::record::TickRecord;

/// One group of numeric signals: a channel of the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignalGroup {
    /// The channel's topic (`"/estimate"`).
    pub topic: &'static str,
    /// The protobuf message's fully qualified name (`"draisine.Observation"`).
    pub schema_name: &'static str,
    /// The fields, in order: the protobuf field number of `fields[i]` is `i + 1`.
    pub fields: &'static [&'static str],
    /// What the group holds, for people (channel metadata, README).
    pub description: &'static str,
    /// Which part of a tick's record the group's values come from.
    pub kind: GroupKind,
    /// Written on change rather than every tick (see [`SAMPLING_KEY`]).
    pub on_change: bool,
}

/// Channel metadata key saying how a numeric group is sampled: [`ON_CHANGE`] for a group
/// written only when its values change, absent for one written every recorded tick.
pub const SAMPLING_KEY: &str = "sampling";
/// The [`SAMPLING_KEY`] value of a group written on change: a message at the first
/// recorded tick, at each change (and the old values at the tick before it, so a plot
/// shows a step, not a ramp), at least every [`KEYFRAME_S`] (a log cut short still has
/// recent values) and at the last tick. The reader holds each message's values until
/// the next one, on the ticks of `/estimate`, so a reader sees one row per tick as if
/// the group had been written every tick.
pub const ON_CHANGE: &str = "on_change";
/// Longest time between two messages of a group written on change, s.
pub const KEYFRAME_S: f64 = 1.0;

/// Which part of a tick's record a [`SignalGroup`] holds (what [`group_values`] reads:
/// matched as a number each tick, not by topic name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GroupKind {
    /// The plant's true state.
    State,
    /// The estimate.
    Estimate,
    /// The mode's set-points.
    Reference,
    /// Path tracking.
    Tracking,
    /// The true state's distance and path error.
    StateTracking,
    /// Commands, applied and requested.
    Command,
    /// Where the limits clamped.
    Limits,
    /// Sensor and actuator health.
    Health,
}

/// Fields of an [`Observation`] as logged (SI units; booleans as 0 or 1).
pub const OBSERVATION_FIELDS: &[&str] = &[
    "alpha",
    "alpha_dot",
    "beta",
    "beta_dot",
    "sigma",
    "sigma_dot",
    "v_r",
    "theta",
    "x",
    "y",
    "pitch",
    "pitch_dot",
    "beta2",
    "beta2_dot",
    "shift",
    "front_contact",
];

/// The plant's true state (simulator only).
pub const STATE: SignalGroup = SignalGroup {
    topic: "/state",
    schema_name: "draisine.Observation",
    fields: OBSERVATION_FIELDS,
    description: "true state of the simulated plant (SI units: rad, rad/s, m, m/s)",
    kind: GroupKind::State,
    on_change: false,
};

/// The estimate the behaviours used.
pub const ESTIMATE: SignalGroup = SignalGroup {
    topic: "/estimate",
    schema_name: "draisine.Observation",
    fields: OBSERVATION_FIELDS,
    description: "estimated state the behaviours used (SI units: rad, rad/s, m, m/s)",
    kind: GroupKind::Estimate,
    on_change: false,
};

/// The mode's set-points.
pub const REFERENCE: SignalGroup = SignalGroup {
    topic: "/reference",
    schema_name: "draisine.Reference",
    fields: &["time_in_mode_s", "speed", "alpha_ref", "gamma"],
    description: "the active mode's set-points (s, m/s, rad, 1)",
    kind: GroupKind::Reference,
    on_change: false,
};

/// Path tracking: progress, lateral error, distance.
pub const TRACKING: SignalGroup = SignalGroup {
    topic: "/tracking",
    schema_name: "draisine.Tracking",
    fields: &[
        "progress_m",
        "lateral_error_m",
        "distance_m",
        "segment_done",
        "tracks_path",
    ],
    description: "path tracking: progress along the segment, lateral error, distance travelled (m)",
    kind: GroupKind::Tracking,
    on_change: false,
};

/// The true state's distance and path error (simulator and emulated robot only): the
/// run's summary figures, beside the estimate's in `/tracking`.
pub const STATE_TRACKING: SignalGroup = SignalGroup {
    topic: "/state/tracking",
    schema_name: "draisine.StateTracking",
    fields: &["lateral_error_m", "distance_m", "tracks_path"],
    description: "the true rear contact's distance from the active path and distance travelled (m)",
    kind: GroupKind::StateTracking,
    on_change: false,
};

/// Commands after the limits (what the plant got) and before them (what was asked).
pub const COMMAND: SignalGroup = SignalGroup {
    topic: "/command",
    schema_name: "draisine.Command",
    fields: &[
        "tau_b",
        "tau_sigma",
        "f_r",
        "tau_b2",
        "shift_target",
        "brake",
        "tau_b_requested",
        "tau_sigma_requested",
        "f_r_requested",
        "tau_b2_requested",
        "shift_target_requested",
        "brake_requested",
    ],
    description: "actuator commands after clamping to the robot's limits, and as requested (N m, N, m)",
    kind: GroupKind::Command,
    on_change: false,
};

/// Which command channels the limits clamped this tick (1) or not (0). Written on change:
/// most ticks clamp nothing, and the same information, tick by tick, is in `/command`
/// (applied against requested).
pub const LIMITS: SignalGroup = SignalGroup {
    topic: "/limits",
    schema_name: "draisine.Limits",
    fields: &["tau_b", "tau_sigma", "f_r", "tau_b2", "shift_target"],
    description: "1 where the robot's limits clamped that command channel this tick, else 0",
    kind: GroupKind::Limits,
    on_change: true,
};

/// Sensor and actuator health.
pub const HEALTH: SignalGroup = SignalGroup {
    topic: "/health",
    schema_name: "draisine.Health",
    fields: &[
        "imu_age_s",
        "encoder_age_s",
        "drive_balancer",
        "drive_steering",
        "drive_rear_wheel",
        "drive_shift",
        "drive_balancer_pitch",
        "heartbeat_lost",
        "bus_errors",
        "malformed_frames",
    ],
    description: "sensor ages (s), drive states (0 unknown, 1 disabled, 2 enabled, 3 quick stop, 4 fault), bus counters",
    kind: GroupKind::Health,
    on_change: false,
};

/// Every numeric group, in the order they are written each tick.
pub const GROUPS: [SignalGroup; 8] = [
    STATE,
    ESTIMATE,
    REFERENCE,
    TRACKING,
    STATE_TRACKING,
    COMMAND,
    LIMITS,
    HEALTH,
];

/// Topic of the mode channel (`draisine.Mode`), for Foxglove's State Transitions panel.
pub const MODE_TOPIC: &str = "/mode";
/// Schema name of the mode channel.
pub const MODE_SCHEMA: &str = "draisine.Mode";

/// The `FileDescriptorSet` of a flat message of `double` fields.
pub fn flat_descriptor(schema_name: &str, fields: &[&str]) -> Vec<u8> {
    let (package, name) = schema_name.rsplit_once('.').unwrap_or(("", schema_name));
    let field = fields
        .iter()
        .zip(1i32..)
        .map(|(f, number)| FieldDescriptorProto {
            name: Some((*f).to_string()),
            number: Some(number),
            label: Some(Label::Optional as i32),
            r#type: Some(Type::Double as i32),
            json_name: Some((*f).to_string()),
            ..Default::default()
        })
        .collect();
    descriptor_set(package, name, field)
}

/// The `FileDescriptorSet` of `draisine.Mode { string mode = 1; }`.
pub fn mode_descriptor() -> Vec<u8> {
    let field = vec![FieldDescriptorProto {
        name: Some("mode".to_string()),
        number: Some(1),
        label: Some(Label::Optional as i32),
        r#type: Some(Type::String as i32),
        json_name: Some("mode".to_string()),
        ..Default::default()
    }];
    let (package, name) = MODE_SCHEMA.rsplit_once('.').unwrap_or(("", MODE_SCHEMA));
    descriptor_set(package, name, field)
}

fn descriptor_set(package: &str, name: &str, field: Vec<FieldDescriptorProto>) -> Vec<u8> {
    let file = FileDescriptorProto {
        name: Some(format!("{package}/{name}.proto")),
        package: Some(package.to_string()),
        message_type: vec![DescriptorProto {
            name: Some(name.to_string()),
            field,
            ..Default::default()
        }],
        syntax: Some("proto3".to_string()),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

/// The field names of a flat message, read from a schema written by
/// [`flat_descriptor`] (or any descriptor set whose named message has only scalar
/// fields). `None` when the data is not such a descriptor set.
pub fn flat_fields(schema_name: &str, descriptor: &[u8]) -> Option<Vec<(u32, String)>> {
    let set = FileDescriptorSet::decode(descriptor).ok()?;
    let (package, name) = schema_name.rsplit_once('.').unwrap_or(("", schema_name));
    let file = set
        .file
        .iter()
        .find(|f| f.package.as_deref().unwrap_or("") == package)?;
    let message = file
        .message_type
        .iter()
        .find(|m| m.name.as_deref() == Some(name))?;
    message
        .field
        .iter()
        .map(|f| {
            let number = u32::try_from(f.number?).ok()?;
            let is_double = f.r#type == Some(Type::Double as i32);
            is_double.then(|| (number, f.name.clone().unwrap_or_default()))
        })
        .collect()
}

/// Append one `double` field (wire type 1) to a protobuf message.
fn put_double(buf: &mut Vec<u8>, number: u32, value: f64) {
    put_varint(buf, u64::from(number << 3 | 1));
    buf.extend_from_slice(&value.to_le_bytes());
}

fn put_varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

/// Encode `values` as the flat message whose field `i + 1` is `values[i]`, replacing the
/// contents of `buf` (which keeps its capacity, so a reused buffer does not allocate).
///
/// Fields that are `+0.0` are left out, as proto3 does for a default value (a reader sees
/// 0 for an absent field; `-0.0` is written, so every value reads back bit for bit): a
/// quiet channel (`/limits`, most of `/health`, the wheelie's signals in a plain run)
/// costs next to nothing.
pub fn encode_flat(buf: &mut Vec<u8>, values: &[f64]) {
    buf.clear();
    append_flat(buf, values);
}

/// [`encode_flat`], appending the message to `buf` (the recorder encodes straight into
/// the chunk being built).
pub fn append_flat(buf: &mut Vec<u8>, values: &[f64]) {
    // Fields 1 to 15 have one-byte keys: assemble them on the stack and append once.
    let (short, long) = values.split_at(values.len().min(15));
    let mut tmp = [0u8; 15 * 9];
    let mut n = 0;
    for (value, number) in short.iter().zip(1u8..) {
        if value.to_bits() != 0 {
            tmp[n] = number << 3 | 1;
            tmp[n + 1..n + 9].copy_from_slice(&value.to_le_bytes());
            n += 9;
        }
    }
    buf.extend_from_slice(&tmp[..n]);
    for (value, number) in long.iter().zip(16u32..) {
        if value.to_bits() != 0 {
            put_double(buf, number, *value);
        }
    }
}

/// Encode the mode message.
pub fn encode_mode(buf: &mut Vec<u8>, mode: &str) {
    buf.clear();
    buf.push(1 << 3 | 2);
    put_varint(buf, mode.len() as u64);
    buf.extend_from_slice(mode.as_bytes());
}

/// A protobuf wire-format error: what was wrong and at which byte of the message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("malformed protobuf message at byte {offset}: {what}")]
pub struct WireError {
    /// Byte offset in the message.
    pub offset: usize,
    /// What was wrong.
    pub what: &'static str,
}

fn get_varint(data: &[u8], pos: &mut usize) -> Result<u64, WireError> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *data.get(*pos).ok_or(WireError {
            offset: *pos,
            what: "varint runs past the end",
        })?;
        *pos += 1;
        v |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return Ok(v);
        }
    }
    Err(WireError {
        offset: *pos,
        what: "varint longer than 10 bytes",
    })
}

fn take<'a>(data: &'a [u8], pos: &mut usize, n: usize) -> Result<&'a [u8], WireError> {
    let end = pos
        .checked_add(n)
        .filter(|&e| e <= data.len())
        .ok_or(WireError {
            offset: *pos,
            what: "field runs past the end",
        })?;
    let s = &data[*pos..end];
    *pos = end;
    Ok(s)
}

/// Walk the fields of a protobuf message: `f(number, value)` for each `double` field,
/// `s(number, bytes)` for each length-delimited one; other scalars are skipped.
fn walk(
    data: &[u8],
    mut f: impl FnMut(u32, f64),
    mut s: impl FnMut(u32, &[u8]),
) -> Result<(), WireError> {
    let mut pos = 0;
    while pos < data.len() {
        let key = get_varint(data, &mut pos)?;
        let number = u32::try_from(key >> 3).map_err(|_| WireError {
            offset: pos,
            what: "field number too large",
        })?;
        match key & 7 {
            0 => {
                get_varint(data, &mut pos)?;
            }
            1 => {
                let b = take(data, &mut pos, 8)?;
                let mut a = [0u8; 8];
                a.copy_from_slice(b);
                f(number, f64::from_le_bytes(a));
            }
            2 => {
                let len = get_varint(data, &mut pos)?;
                let len = usize::try_from(len).map_err(|_| WireError {
                    offset: pos,
                    what: "length too large",
                })?;
                s(number, take(data, &mut pos, len)?);
            }
            5 => {
                take(data, &mut pos, 4)?;
            }
            _ => {
                return Err(WireError {
                    offset: pos,
                    what: "unsupported wire type",
                });
            }
        }
    }
    Ok(())
}

/// Decode a flat message into `out`, where `columns[k]` is the field number of `out[k]`.
/// Fields absent from the message (proto3 leaves zeros out) read as 0.
pub fn decode_flat(data: &[u8], numbers: &[u32], out: &mut [f64]) -> Result<(), WireError> {
    out.iter_mut().for_each(|v| *v = 0.0);
    walk(
        data,
        |number, value| {
            if let Some(k) = numbers.iter().position(|&n| n == number) {
                out[k] = value;
            }
        },
        |_, _| {},
    )
}

/// Decode the mode message.
pub fn decode_mode(data: &[u8]) -> Result<String, WireError> {
    let mut mode = String::new();
    walk(
        data,
        |_, _| {},
        |number, bytes| {
            if number == 1 {
                mode = String::from_utf8_lossy(bytes).into_owned();
            }
        },
    )?;
    Ok(mode)
}

fn bool01(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

fn drive_code(d: DriveState) -> f64 {
    match d {
        DriveState::Unknown => 0.0,
        DriveState::Disabled => 1.0,
        DriveState::OperationEnabled => 2.0,
        DriveState::QuickStop => 3.0,
        DriveState::Fault => 4.0,
    }
}

/// The values of [`OBSERVATION_FIELDS`] for an observation.
pub fn observation_values(o: &Observation) -> [f64; 16] {
    [
        o.alpha,
        o.alpha_dot,
        o.beta,
        o.beta_dot,
        o.sigma,
        o.sigma_dot,
        o.v_r,
        o.theta,
        o.x,
        o.y,
        o.pitch,
        o.pitch_dot,
        o.beta2,
        o.beta2_dot,
        o.shift,
        bool01(o.front_contact),
    ]
}

fn command_values(c: &Command) -> [f64; 6] {
    [
        c.tau_b,
        c.tau_sigma,
        c.f_r,
        c.tau_b2,
        c.shift_target,
        bool01(c.brake),
    ]
}

/// The values of a group for one tick, written into `out` (which must hold at least
/// `group.fields.len()` values); returns how many were written, or `None` when the tick
/// has nothing for this group (no true state on the robot).
pub fn group_values(
    group: &SignalGroup,
    tick: &TickRecord<'_>,
    out: &mut [f64; 16],
) -> Option<usize> {
    let n = group.fields.len();
    match group.kind {
        GroupKind::State => out.copy_from_slice(&observation_values(tick.truth.as_ref()?)),
        GroupKind::Estimate => out.copy_from_slice(&observation_values(&tick.observation)),
        GroupKind::Reference => {
            let r = &tick.reference;
            out[..n].copy_from_slice(&[r.time_in_mode_s, r.speed, r.alpha_ref, r.gamma]);
        }
        GroupKind::Tracking => {
            let s = &tick.status;
            out[..n].copy_from_slice(&[
                s.progress_m,
                s.lateral_error_m,
                tick.distance_m,
                bool01(s.segment_done),
                bool01(s.tracks_path),
            ]);
        }
        GroupKind::StateTracking => {
            let t = tick.truth_track.as_ref()?;
            out[..n].copy_from_slice(&[t.lateral_error_m, t.distance_m, bool01(t.tracks_path)]);
        }
        GroupKind::Command => {
            out[..6].copy_from_slice(&command_values(&tick.command_applied));
            out[6..12].copy_from_slice(&command_values(&tick.command_requested));
        }
        GroupKind::Limits => {
            let (a, r) = (&tick.command_applied, &tick.command_requested);
            let clamped = |x: f64, y: f64| bool01(x != y);
            out[..n].copy_from_slice(&[
                clamped(a.tau_b, r.tau_b),
                clamped(a.tau_sigma, r.tau_sigma),
                clamped(a.f_r, r.f_r),
                clamped(a.tau_b2, r.tau_b2),
                clamped(a.shift_target, r.shift_target),
            ]);
        }
        GroupKind::Health => {
            let h = &tick.observation.health;
            out[..n].copy_from_slice(&[
                h.imu_age_s,
                h.encoder_age_s,
                drive_code(h.drive(Actuator::Balancer)),
                drive_code(h.drive(Actuator::Steering)),
                drive_code(h.drive(Actuator::RearWheel)),
                drive_code(h.drive(Actuator::Shift)),
                drive_code(h.drive(Actuator::BalancerPitch)),
                bool01(h.heartbeat_lost),
                f64::from(h.bus_errors),
                f64::from(h.malformed_frames),
            ]);
        }
    }
    Some(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mission's thesis-symbol signal names (`alpha` for `roll`) are the fields the log
    /// writes for them.
    #[test]
    fn signal_aliases_are_logged_fields() {
        use draisine_engine::mission::signals::Signal;
        let aliases: Vec<&str> = Signal::ALL.iter().filter_map(|s| s.alias()).collect();
        assert!(aliases.len() >= 9, "{aliases:?}");
        for a in aliases {
            assert!(OBSERVATION_FIELDS.contains(&a), "{a} is not a logged field");
        }
    }

    /// `/health` names each drive `drive_` and the actuator's name, in [`Actuator::ALL`]'s
    /// order: the log says what the engine, the drivers and the scenarios say.
    #[test]
    fn health_fields_name_the_actuators() {
        let drives: Vec<&str> = HEALTH
            .fields
            .iter()
            .filter_map(|f| f.strip_prefix("drive_"))
            .collect();
        let names: Vec<&str> = Actuator::ALL.iter().map(|a| a.name()).collect();
        assert_eq!(drives, names);
    }

    #[test]
    fn flat_message_round_trips_through_its_own_schema() {
        let descriptor = flat_descriptor(COMMAND.schema_name, COMMAND.fields);
        let fields = flat_fields(COMMAND.schema_name, &descriptor).expect("a flat schema");
        let names: Vec<&str> = fields.iter().map(|(_, n)| n.as_str()).collect();
        assert_eq!(names, COMMAND.fields);
        let values: Vec<f64> = (0..COMMAND.fields.len())
            .map(|i| i as f64 * 0.5 - 2.25)
            .collect();
        let mut buf = Vec::new();
        encode_flat(&mut buf, &values);
        // 12 fields, each a one-byte key and 8 bytes of value.
        assert_eq!(buf.len(), 12 * 9);
        let numbers: Vec<u32> = fields.iter().map(|(n, _)| *n).collect();
        let mut out = vec![0.0; numbers.len()];
        decode_flat(&buf, &numbers, &mut out).expect("decodes");
        assert_eq!(out, values);
    }

    #[test]
    fn flat_message_agrees_with_prost() {
        // prost's own encoding of `message M { double a = 1; double b = 2; }` with a = 1.5,
        // b = -2: key 0x09, 8 bytes; key 0x11, 8 bytes.
        let mut buf = Vec::new();
        encode_flat(&mut buf, &[1.5, -2.0]);
        let mut expect = vec![0x09];
        expect.extend_from_slice(&1.5f64.to_le_bytes());
        expect.push(0x11);
        expect.extend_from_slice(&(-2.0f64).to_le_bytes());
        assert_eq!(buf, expect);
    }

    #[test]
    fn fields_past_fifteen_take_two_byte_keys() {
        // 16 fields (an observation): field 16's key is the varint of 16 << 3 | 1 = 129.
        let values: Vec<f64> = (1..=16).map(f64::from).collect();
        let mut buf = Vec::new();
        encode_flat(&mut buf, &values);
        assert_eq!(buf.len(), 15 * 9 + 10);
        assert_eq!(&buf[135..137], &[0x81, 0x01]);
        let numbers: Vec<u32> = (1..=16).collect();
        let mut out = [0.0; 16];
        decode_flat(&buf, &numbers, &mut out).expect("decodes");
        assert_eq!(&out[..], &values[..]);
    }

    #[test]
    fn zeros_are_left_out_and_read_back_as_zeros() {
        // +0.0 is proto3's default and is not written; -0.0 is (its bits differ).
        let values = [0.0, 1.0, -0.0, 0.0];
        let mut buf = Vec::new();
        encode_flat(&mut buf, &values);
        assert_eq!(buf.len(), 2 * 9);
        let mut out = [f64::NAN; 4];
        decode_flat(&buf, &[1, 2, 3, 4], &mut out).expect("decodes");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&out), bits(&values));
        encode_flat(&mut buf, &[0.0; 5]);
        assert!(buf.is_empty());
    }

    #[test]
    fn mode_round_trips() {
        let mut buf = Vec::new();
        encode_mode(&mut buf, "straight_1");
        assert_eq!(decode_mode(&buf).expect("decodes"), "straight_1");
        assert!(flat_fields(MODE_SCHEMA, &mode_descriptor()).is_none());
    }

    #[test]
    fn truncated_message_is_an_error_not_a_panic() {
        let mut buf = Vec::new();
        encode_flat(&mut buf, &[1.0, 2.0]);
        let mut out = [0.0; 2];
        for cut in 1..buf.len() {
            if cut % 9 != 0 {
                assert!(
                    decode_flat(&buf[..cut], &[1, 2], &mut out).is_err(),
                    "cut at {cut}"
                );
            }
        }
    }
}
