//! Round trips through the recorder and the reader: every channel read back with its
//! schema and message count, Foxglove's published definitions, truncation at any byte,
//! repair.

use std::io::Cursor;

use foxglove::schemas::{FrameTransforms, Log, SceneUpdate};
use foxglove::{Decode, Encode};

use super::reader::{ChannelData, LogReader, repair_bytes};
use super::signals::{self, GROUPS, LIMITS, MODE_TOPIC, ON_CHANGE, SAMPLING_KEY};
use super::synthetic::{finish_to_vec, info, synthetic_run, write_log};
use super::writer::*;
use draisine_engine::record::TickRecord;

#[test]
fn every_channel_reads_back_with_its_schema_and_count() {
    let (bytes, stats, ticks) = write_log(5.0, LogOptions::default());
    let log = LogReader::from_bytes(&bytes).expect("reads");
    assert!(log.recovery.complete, "{}", log.recovery.describe());
    assert_eq!(log.recovery.lost_bytes(), 0);
    assert_eq!(stats.ticks, ticks);

    // Numeric groups: one message per tick at full rate, every field named by the schema.
    for group in GROUPS {
        let c = log.channel(group.topic).expect(group.topic);
        assert_eq!(c.message_encoding, "protobuf");
        assert_eq!(
            c.schema.as_ref().map(|s| s.name.as_str()),
            Some(group.schema_name)
        );
        if group.on_change {
            // `/limits`: tau_b is clamped where |8 sin(3t)| > 5, i.e. 3t mod π in
            // (asin 5/8, π - asin 5/8) = (0.675, 2.467); 3t runs over [0, 15) in 5 s, so
            // it enters or leaves the clamp 9 times (the next, at 15.03, is past the end).
            // Messages: the first tick, 2 per change (the old value at the tick before,
            // the new one), no keyframe (changes are at most 0.6 s apart, the last 0.59 s
            // before the end), the last tick: 1 + 18 + 1.
            assert_eq!(
                c.metadata.get(SAMPLING_KEY).map(String::as_str),
                Some(ON_CHANGE)
            );
            assert_eq!(c.message_count, 20, "{}", group.topic);
        } else {
            assert_eq!(c.message_count, ticks, "{}", group.topic);
        }
        assert_eq!(c.undecodable, 0);
        let ChannelData::Signals(t) = &c.data else {
            panic!("{} is not decoded as signals", group.topic)
        };
        assert_eq!(t.fields, group.fields);
        assert_eq!(t.len() as u64, ticks);
    }
    // Values come back bit for bit: the estimate's roll is the synthetic run's.
    let est = log.signals("/estimate").expect("estimate");
    let i = 1234;
    let t = i as f64 / 1000.0;
    assert_eq!(est.t_s[i], (t * 1e9).round() * 1e-9);
    assert_eq!(
        est.column("alpha").expect("alpha")[i],
        0.1 * (3.0 * t).sin() + 0.001
    );
    let limits = log.signals("/limits").expect("limits");
    let clamped = limits
        .column("tau_b")
        .expect("tau_b")
        .iter()
        .filter(|v| **v == 1.0)
        .count();
    assert!(clamped > 0 && (clamped as u64) < ticks);
    // Held on the ticks, the on-change channel reads as if written every tick: 1 exactly
    // where the synthetic run's requested tau_b, 8 sin(3t), exceeds the limit of 5.
    let tau_b = limits.column("tau_b").expect("tau_b");
    for (i, v) in tau_b.iter().enumerate() {
        let t = i as f64 / 1000.0;
        let expect = if (8.0 * (3.0 * t).sin()).abs() > 5.0 {
            1.0
        } else {
            0.0
        };
        assert_eq!(*v, expect, "tick {i}");
    }
    assert_eq!(limits.t_s, est.t_s);

    // Mode: one sample per change plus the final one.
    let modes = log.modes();
    let names: Vec<&str> = modes.iter().map(|(_, m)| m.as_str()).collect();
    assert_eq!(names, ["balance", "track", "stop", "stop"]);
    assert_eq!(log.channel(MODE_TOPIC).expect("mode").message_count, 4);

    // Events, transforms and scene, decoded with Foxglove's own message types, and the
    // schema in the file is Foxglove's published descriptor.
    fn check_schema<T: Encode>(log: &LogReader, topic: &str) {
        let c = log.channel(topic).expect(topic);
        let published = T::get_schema().expect("schema");
        let s = c.schema.as_ref().expect("has a schema");
        assert_eq!(s.name, published.name, "{topic}");
        assert!(s.name.starts_with("foxglove."));
        assert_eq!(s.encoding, "protobuf");
        assert_eq!(s.data, published.data.as_ref(), "{topic}");
    }
    check_schema::<Log>(&log, EVENTS_TOPIC);
    check_schema::<FrameTransforms>(&log, TF_TOPIC);
    for topic in [PLANNED_PATH_TOPIC, DRIVEN_PATH_TOPIC, BICYCLE_TOPIC] {
        check_schema::<SceneUpdate>(&log, topic);
    }
    let events: Vec<Log> = log
        .raw(EVENTS_TOPIC)
        .iter()
        .map(|m| Log::decode(&m.data[..]).expect("a foxglove.Log"))
        .collect();
    assert_eq!(events.len(), 2);
    assert_eq!(events[1].name, "failsafe");
    assert_eq!(events[1].message, "abs(roll) > 8 deg for 50 ms");
    // The cause's name is a field of its own (`file`); an event without a cause has none.
    assert_eq!(events[1].file, "tilt");
    assert_eq!(events[0].file, "");
    // Transforms at 50 Hz for 5 s: 250, each world→body, body→steering, body→balancer.
    let tf = log.raw(TF_TOPIC);
    assert_eq!(tf.len(), 250);
    for m in tf {
        let t = FrameTransforms::decode(&m.data[..]).expect("transforms");
        let pairs: Vec<(&str, &str)> = t
            .transforms
            .iter()
            .map(|f| (f.parent_frame_id.as_str(), f.child_frame_id.as_str()))
            .collect();
        assert_eq!(
            pairs,
            [
                ("world", "body"),
                ("body", "steering"),
                ("body", "balancer")
            ]
        );
    }
    for topic in [PLANNED_PATH_TOPIC, BICYCLE_TOPIC] {
        assert_eq!(log.raw(topic).len(), 1, "{topic}");
        SceneUpdate::decode(&log.raw(topic)[0].data[..]).expect("scene update");
    }
    // Driven path: one piece per second (4 while running, the last at finish).
    assert_eq!(log.raw(DRIVEN_PATH_TOPIC).len(), 5);

    // Foxglove's definitions hold every field written: decoding with Foxglove's own types
    // and encoding again gives the same bytes (an unknown field, or a known one with the
    // wrong wire type, would be dropped or rewritten by the round trip).
    fn round_trips<T: Decode + Encode>(log: &LogReader, topic: &str) {
        for m in log.raw(topic) {
            let message = T::decode(&m.data[..]).expect(topic);
            let mut again = Vec::new();
            message.encode(&mut again).expect("encodes");
            assert_eq!(again, m.data, "{topic}");
        }
    }
    round_trips::<Log>(&log, EVENTS_TOPIC);
    round_trips::<FrameTransforms>(&log, TF_TOPIC);
    for topic in [PLANNED_PATH_TOPIC, DRIVEN_PATH_TOPIC, BICYCLE_TOPIC] {
        round_trips::<SceneUpdate>(&log, topic);
    }
    // The mode schema is a descriptor set naming `draisine.Mode { string mode = 1; }`.
    let mode_schema = log
        .channel(MODE_TOPIC)
        .and_then(|c| c.schema.as_ref())
        .expect("mode schema");
    let set = <prost_types::FileDescriptorSet as prost::Message>::decode(&mode_schema.data[..])
        .expect("a FileDescriptorSet");
    let file = &set.file[0];
    assert_eq!(file.package.as_deref(), Some("draisine"));
    let field = &file.message_type[0].field[0];
    assert_eq!(
        (field.name.as_deref(), field.number, field.r#type),
        (
            Some("mode"),
            Some(1),
            Some(prost_types::field_descriptor_proto::Type::String as i32)
        )
    );

    // Every channel in the file is one checked above: nothing is written unchecked.
    let mut topics: Vec<&str> = log.channels.values().map(|c| c.topic.as_str()).collect();
    topics.sort();
    let mut expected: Vec<&str> = GROUPS.iter().map(|g| g.topic).collect();
    expected.extend([
        MODE_TOPIC,
        EVENTS_TOPIC,
        TF_TOPIC,
        PLANNED_PATH_TOPIC,
        DRIVEN_PATH_TOPIC,
        BICYCLE_TOPIC,
    ]);
    expected.sort();
    assert_eq!(topics, expected);

    // Metadata and attachments say how to re-run it.
    assert_eq!(log.meta(RUN_METADATA, "seed"), Some("1234"));
    assert_eq!(log.meta(RUN_METADATA, "mission"), Some("circle"));
    assert_eq!(log.meta(END_METADATA, "outcome"), Some("failsafe"));
    let mission = log
        .attachment(MISSION_ATTACHMENT)
        .expect("mission attached");
    assert_eq!(mission.data, info().mission_source.as_bytes());
    assert!(log.attachment(ROBOT_ATTACHMENT).is_some());
}

#[test]
fn decimation_keeps_events_and_modes() {
    let options = LogOptions {
        decimation: 10,
        ..LogOptions::default()
    };
    let (bytes, stats, ticks) = write_log(5.0, options);
    let log = LogReader::from_bytes(&bytes).expect("reads");
    assert_eq!(stats.ticks_written, ticks / 10);
    assert_eq!(
        log.channel("/estimate").expect("estimate").message_count,
        ticks / 10
    );
    assert_eq!(log.raw(EVENTS_TOPIC).len(), 2);
    assert_eq!(log.modes().len(), 4);
}

#[test]
fn truncated_anywhere_loses_at_most_the_flush_interval() {
    let (bytes, _, ticks) = write_log(3.0, LogOptions::default());
    let full = LogReader::from_bytes(&bytes).expect("reads");
    let est_full = full.signals("/estimate").expect("estimate").len();
    assert_eq!(est_full as u64, ticks);
    // Cut at many offsets through the file, including inside headers and chunks.
    let step = (bytes.len() / 97).max(1);
    let mut cut = 1;
    let mut checked = 0;
    while cut < bytes.len() {
        match LogReader::from_bytes(&bytes[..cut]) {
            Err(_) => {
                // Nothing readable: only possible before the first channel record.
                assert!(cut < 2048, "unreadable at {cut} of {}", bytes.len());
            }
            Ok(log) => {
                assert!(!log.recovery.complete);
                let est = log
                    .signals("/estimate")
                    .map(|t| t.t_s.clone())
                    .unwrap_or_default();
                let recovered_to = est.last().copied().unwrap_or(0.0);
                // Everything up to the last tick before the cut was flushed except at most
                // 0.1 s (the flush interval); the time of the tick the bytes reach is
                // bounded by the full log.
                let reached = full_time_at(&bytes, cut);
                assert!(
                    reached - recovered_to <= 0.1 + 1e-9,
                    "cut at {cut}: recovered to {recovered_to}, file reached {reached}"
                );
                // What is recovered is exactly the first rows of the full log.
                let full_t = &full.signals("/estimate").expect("estimate").t_s;
                assert_eq!(&full_t[..est.len()], &est[..]);
                checked += 1;
            }
        }
        cut += step;
    }
    assert!(checked > 80);
}

/// The time of the last message whose chunk starts before byte `cut` of the full file,
/// i.e. how far the run had got when the file was that long.
fn full_time_at(bytes: &[u8], cut: usize) -> f64 {
    // Reading a prefix padded to its chunk's end is not possible; instead, scan chunk
    // headers: a chunk starting before `cut` holds ticks the writer had produced.
    let mut pos = 8;
    let mut reached = 0.0;
    while pos + 9 <= bytes.len() && pos < cut {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes")) as usize;
        if op == mcap::records::op::CHUNK {
            let end_ns = u64::from_le_bytes(bytes[pos + 17..pos + 25].try_into().expect("8 bytes"));
            reached = end_ns as f64 * 1e-9;
        }
        pos += 9 + len;
    }
    reached
}

#[test]
fn not_a_log_is_an_error() {
    assert!(LogReader::from_bytes(b"").is_err());
    assert!(LogReader::from_bytes(b"hello world, not an mcap file").is_err());
    let mut out = Cursor::new(Vec::new());
    assert!(repair_bytes(b"nonsense", &mut out).is_err());
}

#[test]
fn bad_options_are_refused() {
    let options = LogOptions {
        decimation: 0,
        ..LogOptions::default()
    };
    assert!(McapRecorder::new(Cursor::new(Vec::new()), &info(), options).is_err());
    let options = LogOptions {
        flush_interval_s: f64::NAN,
        ..LogOptions::default()
    };
    assert!(McapRecorder::new(Cursor::new(Vec::new()), &info(), options).is_err());
}

/// Bad options are refused before the file is touched: an earlier log at the path stays
/// as it was (`--decimation 0` emptied it).
#[test]
fn bad_options_leave_an_earlier_log_as_it_was() {
    let dir = test_dir("bad-options");
    let path = dir.join("run.mcap");
    std::fs::write(&path, b"an earlier log").expect("write");
    let options = LogOptions {
        decimation: 0,
        ..LogOptions::default()
    };
    assert!(McapRecorder::create(&path, &info(), options).is_err());
    assert_eq!(
        std::fs::read(&path).expect("still there"),
        b"an earlier log"
    );
    let names: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(names, ["run.mcap"], "nothing created beside it");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A log missing at its name while a partial file of it is left (its writer was killed
/// too): the error names the partial file.
#[test]
fn a_missing_log_names_its_partial_file() {
    let dir = test_dir("partial-left");
    let path = dir.join("run.mcap");
    std::fs::write(dir.join("run.mcap.partial-7"), b"half").expect("write");
    let e = LogReader::open(&path).expect_err("no log at the name");
    assert!(e.to_string().contains("run.mcap.partial-7"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_foxglove_layout_names_only_what_the_recorder_writes() {
    let layout: serde_json::Value =
        serde_json::from_str(include_str!("../../foxglove/draisine-layout.json"))
            .expect("layout is JSON");
    let mut paths = Vec::new();
    fn collect(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, v) in m {
                    match (k.as_str(), v) {
                        ("value" | "topicToRender", serde_json::Value::String(s)) => {
                            out.push(s.clone())
                        }
                        _ => collect(v, out),
                    }
                }
            }
            serde_json::Value::Array(a) => a.iter().for_each(|v| collect(v, out)),
            _ => {}
        }
    }
    collect(&layout["configById"], &mut paths);
    assert!(paths.len() >= 10);
    let (bytes, _, _) = write_log(1.0, LogOptions::default());
    let log = LogReader::from_bytes(&bytes).expect("reads");
    for p in &paths {
        let (topic, field) = p.split_once('.').unwrap_or((p.as_str(), ""));
        let channel = log
            .channel(topic)
            .unwrap_or_else(|| panic!("layout names {topic}, not in the log"));
        if field.is_empty() {
            continue;
        }
        match &channel.data {
            ChannelData::Signals(t) => assert!(t.column(field).is_some(), "{p}"),
            ChannelData::Modes(_) => assert_eq!(field, "mode", "{p}"),
            ChannelData::Raw(_) => panic!("{p}: not a plottable channel"),
        }
    }
    // Topics of the 3D panel are the scene topics.
    for topic in layout["configById"]["3D!bicycle"]["topics"]
        .as_object()
        .expect("topics")
        .keys()
    {
        assert!(log.channel(topic).is_some(), "{topic}");
    }
}

#[test]
fn the_mcap_crate_reads_every_log_through_its_summary_and_indexes() {
    // The recorder writes MCAP itself (log::mcap_out); the `mcap` crate, the reference
    // Rust implementation, must read every compression's file linearly (checking each
    // chunk's CRC) and through the summary section the way an indexed reader (Foxglove's)
    // does.
    for compression in LogCompression::ALL {
        let options = LogOptions {
            compression,
            ..LogOptions::default()
        };
        let mut recorder =
            McapRecorder::new(Cursor::new(Vec::new()), &info(), options).expect("recorder");
        synthetic_run(&mut recorder, 2.0, 1000.0);
        let end = RunEnd::default();
        let (stats, out) = recorder.finish_into_inner(&end).expect("finishes");
        let bytes = out.into_inner();
        let name = compression.name();

        let linear = mcap::MessageStream::new(&bytes)
            .expect("a linear reader")
            .collect::<Result<Vec<_>, _>>()
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(linear.len() as u64, stats.messages, "{name}");

        let summary = mcap::Summary::read(&bytes)
            .expect("summary parses")
            .expect("summary present");
        let s = summary.stats.as_ref().expect("statistics");
        assert_eq!(s.message_count, stats.messages, "{name}");
        assert_eq!(s.channel_count as usize, summary.channels.len());
        assert_eq!(s.schema_count as usize, summary.schemas.len());
        assert_eq!(s.attachment_count, 2);
        assert_eq!(s.metadata_count, 2);
        assert_eq!(s.chunk_count as usize, summary.chunk_indexes.len());
        let ours = LogReader::from_bytes(&bytes).expect("reads");
        for (id, c) in &summary.channels {
            let n = s.channel_message_counts.get(id).copied().unwrap_or(0);
            assert_eq!(
                n,
                ours.channel(&c.topic).expect("channel").message_count,
                "{name} {}",
                c.topic
            );
        }
        assert_eq!(summary.attachment_indexes.len(), 2);
        assert_eq!(summary.metadata_indexes.len(), 2);
        let mut indexed = 0;
        for index in &summary.chunk_indexes {
            let messages = summary
                .stream_chunk(&bytes, index)
                .expect("chunk")
                .collect::<Result<Vec<_>, _>>()
                .expect("chunk messages");
            let entries = summary
                .read_message_indexes(&bytes, index)
                .expect("message indexes");
            let n: usize = entries.values().map(Vec::len).sum();
            assert_eq!(n, messages.len(), "{name}");
            for (channel, list) in &entries {
                for e in list {
                    let m = summary
                        .seek_message(&bytes, index, e)
                        .expect("the index entry points at a message");
                    assert_eq!(m.channel.id, channel.id);
                    assert_eq!(m.log_time, e.log_time);
                }
            }
            assert!(index.message_start_time <= index.message_end_time);
            indexed += messages.len();
        }
        assert_eq!(indexed as u64, stats.messages, "{name}");
        for a in &summary.attachment_indexes {
            let attachment = mcap::read::attachment(&bytes, a).expect("attachment (its CRC)");
            assert_eq!(attachment.name, a.name);
        }
        for m in &summary.metadata_indexes {
            mcap::read::metadata(&bytes, m).expect("metadata");
        }
    }
}

/// A writer whose writes wait while `stalled` is set: a disk that stops answering.
struct StallingSink {
    bytes: Vec<u8>,
    stalled: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl std::io::Write for StallingSink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        while self.stalled.load(std::sync::atomic::Ordering::Acquire) {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        self.bytes.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn on_the_robot_a_stalled_disk_drops_batches_instead_of_blocking_the_tick() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let stalled = Arc::new(AtomicBool::new(false));
    let robot = RunInfo {
        plant: "robot".into(),
        ..info()
    };
    let sink = StallingSink {
        bytes: Vec::new(),
        stalled: Arc::clone(&stalled),
    };
    // The header, metadata and attachments are written before the disk stalls.
    let mut recorder = McapRecorder::new(sink, &robot, LogOptions::default()).expect("starts");
    stalled.store(true, Ordering::Release);
    // Were a tick to wait for the disk, the watchdog would free it (and say so) instead
    // of letting the test hang.
    let watchdog_fired = Arc::new(AtomicBool::new(false));
    {
        let (stalled, fired) = (Arc::clone(&stalled), Arc::clone(&watchdog_fired));
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_secs(30));
            fired.store(true, Ordering::Release);
            stalled.store(false, Ordering::Release);
        });
    }
    // 1 s at 1 kHz: hand-overs at ticks 40, 80, ..., 960 (every 0.04 s from 0.04 s),
    // 24 of them. The first batch (ticks 0 to 40) goes to the recording thread, which
    // stalls writing it; the 23 after find no written batch to swap with and are
    // dropped, 40 ticks each.
    let ticks = synthetic_run(&mut recorder, 1.0, 1000.0);
    assert!(
        !watchdog_fired.load(Ordering::Acquire),
        "a tick waited for the stalled disk"
    );
    let stats = recorder.stats();
    assert_eq!(stats.ticks, ticks);
    assert_eq!(stats.dropped_batches, 23);
    assert_eq!(stats.dropped_ticks, 23 * 40);
    // The disk comes back; closing waits for it and writes the rest: the first batch
    // and the ticks after the last drop (961 to 999).
    stalled.store(false, Ordering::Release);
    let (_, sink) = recorder
        .finish_into_inner(&RunEnd::default())
        .expect("finishes");
    let log = LogReader::from_bytes(&sink.bytes).expect("reads");
    assert!(log.recovery.complete, "{}", log.recovery.describe());
    assert_eq!(log.meta(END_METADATA, "dropped_batches"), Some("23"));
    let estimate = log.signals("/estimate").expect("estimate");
    assert_eq!(estimate.len() as u64, ticks - 23 * 40);
    assert!((estimate.t_s[40] - 0.040).abs() < 1e-9);
    assert!((estimate.t_s[41] - 0.961).abs() < 1e-9);
    // The mode is recorded again after the gap.
    let modes: Vec<f64> = log.modes().iter().map(|(t, _)| *t).collect();
    assert!((modes[1] - 0.961).abs() < 1e-9, "{modes:?}");
}

#[test]
fn in_a_dry_run_nothing_is_dropped() {
    // The same stall with the simulator: the tick that closes a batch waits for the
    // disk, so the file holds every tick (and stays the same bit for bit).
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let stalled = Arc::new(AtomicBool::new(false));
    let sink = StallingSink {
        bytes: Vec::new(),
        stalled: Arc::clone(&stalled),
    };
    let mut recorder = McapRecorder::new(sink, &info(), LogOptions::default()).expect("starts");
    stalled.store(true, Ordering::Release);
    {
        let stalled = Arc::clone(&stalled);
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(50));
            stalled.store(false, Ordering::Release);
        });
    }
    let ticks = synthetic_run(&mut recorder, 0.5, 1000.0);
    assert_eq!(recorder.stats().dropped_batches, 0);
    let (_, sink) = recorder
        .finish_into_inner(&RunEnd::default())
        .expect("finishes");
    // The same run on a disk that never stalls.
    let never = StallingSink {
        bytes: Vec::new(),
        stalled: Arc::new(AtomicBool::new(false)),
    };
    let mut recorder = McapRecorder::new(never, &info(), LogOptions::default()).expect("starts");
    synthetic_run(&mut recorder, 0.5, 1000.0);
    let (_, unstalled) = recorder
        .finish_into_inner(&RunEnd::default())
        .expect("finishes");
    assert!(sink.bytes == unstalled.bytes, "the stall changed the file");
    let log = LogReader::from_bytes(&sink.bytes).expect("reads");
    assert_eq!(
        log.signals("/estimate").map(|s| s.len() as u64),
        Some(ticks)
    );
}

#[test]
fn a_group_written_on_change_draws_steps_and_keeps_keyframes() {
    // /limits in 2.5 s of the synthetic run, read as written (the mcap crate's linear
    // reader, no holding): tau_b's clamp changes at 3t = 0.675, 2.467, 3.816, 5.608,
    // 6.958 (see every_channel_reads_back_with_its_schema_and_count).
    let (bytes, _, _) = write_log(2.5, LogOptions::default());
    let limits: Vec<(u64, f64)> = mcap::MessageStream::new(&bytes)
        .expect("a linear reader")
        .filter_map(Result::ok)
        .filter(|m| m.channel.topic == LIMITS.topic)
        .map(|m| {
            let mut v = [0.0];
            signals::decode_flat(&m.data, &[1], &mut v).expect("decodes");
            (m.log_time, v[0])
        })
        .collect();
    // The first tick, then each change as a pair one tick apart (old value, new value),
    // then the last tick: 1 + 2 x 5 + 1.
    assert_eq!(limits.len(), 12, "{limits:?}");
    assert_eq!(limits[0], (0, 0.0));
    for pair in limits[1..11].chunks(2) {
        let ((t0, old), (t1, new)) = (pair[0], pair[1]);
        assert_eq!(t1 - t0, 1_000_000, "one tick apart: {pair:?}");
        assert_ne!(old, new);
    }
    // The first change: 3t = asin(5/8) = 0.6751 rad, t = 0.2250 s, so the first clamped
    // tick is 0.226 s.
    assert_eq!(limits[2], (226_000_000, 1.0));
    assert_eq!(limits[11].0, 2_499_000_000);

    // A run that never clamps: /limits holds only the keyframes, one every KEYFRAME_S,
    // and the last tick.
    let mut recorder =
        McapRecorder::new(Cursor::new(Vec::new()), &info(), LogOptions::default()).expect("ok");
    let quiet = TickRecord {
        t_s: 0.0,
        mode: "hold",
        observation: Default::default(),
        truth: None,
        reference: Default::default(),
        command_requested: Default::default(),
        command_applied: Default::default(),
        status: Default::default(),
        distance_m: 0.0,
        truth_track: None,
        events: &[],
    };
    for i in 0..3500 {
        recorder.record_tick(&TickRecord {
            t_s: i as f64 / 1000.0,
            ..quiet
        });
    }
    let bytes = finish_to_vec(recorder);
    let times: Vec<u64> = mcap::MessageStream::new(&bytes)
        .expect("a linear reader")
        .filter_map(Result::ok)
        .filter(|m| m.channel.topic == LIMITS.topic)
        .map(|m| m.log_time)
        .collect();
    // Keyframes at 0, 1, 2 and 3 s, and the last tick, 3.499 s.
    let s = 1_000_000_000;
    assert_eq!(times, [0, s, 2 * s, 3 * s, 3_499_000_000]);
    // Held on the ticks, it reads as 3500 rows of zeros.
    let log = LogReader::from_bytes(&bytes).expect("reads");
    let table = log.signals(LIMITS.topic).expect("limits");
    assert_eq!(table.len(), 3500);
    assert!(table.columns.iter().flatten().all(|v| *v == 0.0));
}

/// A new directory for a test's log files.
fn test_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("draisine-writer-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    dir
}

/// A log file written by a writer process (the default options) in a new directory
/// named after `name`, with `seconds` of the synthetic run recorded and not yet finished:
/// the directory, the file, the recorder and the ticks.
fn file_log(
    name: &str,
    seconds: f64,
) -> (std::path::PathBuf, std::path::PathBuf, McapRecorder, u64) {
    let dir = test_dir(name);
    let path = dir.join(format!("{name}.mcap"));
    let mut recorder =
        McapRecorder::create(&path, &info(), LogOptions::default()).expect("creates");
    let ticks = synthetic_run(&mut recorder, seconds, 1000.0);
    (dir, path, recorder, ticks)
}

fn test_end() -> RunEnd {
    RunEnd {
        outcome: "failsafe".into(),
        reason: "abs(roll) > 8 deg for 50 ms".into(),
        expected: true,
        wall_time_s: 0.5,
    }
}

/// A log file at `path` written by a writer process ([`McapRecorder::create`]) or, for
/// `"thread"`, by a recording thread ([`McapRecorder::new`] on the file, as `create` does
/// where no process can be started).
fn file_recorder(
    path: &std::path::Path,
    info: &RunInfo,
    writer: &str,
) -> Result<McapRecorder, LogError> {
    match writer {
        "thread" => {
            let file = std::fs::File::create(path).map_err(|source| LogError::Io {
                path: path.display().to_string(),
                source,
            })?;
            McapRecorder::new(file, info, LogOptions::default())
        }
        _ => McapRecorder::create(path, info, LogOptions::default()),
    }
}

#[test]
fn a_writer_process_writes_the_same_file_as_a_writer_thread() {
    // Each slot is one chunk, whoever writes it: the file depends on the ticks only.
    let dir = test_dir("same");
    let mut files = Vec::new();
    for writer in ["process", "thread"] {
        let path = dir.join(format!("{writer}.mcap"));
        let mut recorder = file_recorder(&path, &info(), writer).expect("creates");
        let ticks = synthetic_run(&mut recorder, 5.0, 1000.0);
        let stats = recorder.finish(&test_end()).expect("finishes");
        assert_eq!(stats.ticks, ticks);
        let bytes = std::fs::read(&path).expect("the log");
        let log = LogReader::from_bytes(&bytes).expect("reads");
        assert!(log.recovery.complete, "{}", log.recovery.describe());
        let linear = mcap::MessageStream::new(&bytes)
            .expect("a linear reader")
            .collect::<Result<Vec<_>, _>>()
            .expect("every message reads");
        assert!(stats.messages > 0);
        assert_eq!(linear.len() as u64, stats.messages, "{writer}");
        files.push(bytes);
    }
    let (in_memory, _, _) = write_log(5.0, LogOptions::default());
    assert!(files[0] == files[1], "the writer process and thread differ");
    assert!(
        files[0] == in_memory,
        "the file and the in-memory log differ"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_writer_process_that_fails_stops_the_log_and_finish_says_why() {
    use std::os::unix::ffi::OsStrExt;
    use std::os::unix::fs::OpenOptionsExt;
    use std::os::unix::io::AsRawFd;
    // The log is a named pipe whose reader hangs up once the log is created: the writer
    // process's first write after that (the log's start or its first chunk, whichever
    // comes after the hang-up) meets a closed pipe.
    let dir = test_dir("fifo");
    let fifo = dir.join("pipe.mcap");
    let c_path = std::ffi::CString::new(fifo.as_os_str().as_bytes()).expect("a path");
    // SAFETY: a valid C string.
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0);
    let reader = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(&fifo)
        .expect("the pipe's reader");
    // SAFETY: a pipe's descriptor.
    unsafe { libc::fcntl(reader.as_raw_fd(), libc::F_SETPIPE_SZ, 1 << 20) };
    let mut recorder =
        McapRecorder::create(&fifo, &info(), LogOptions::default()).expect("creates");
    drop(reader);
    // The run goes on (a tick never waits for a writer that has stopped).
    let ticks = synthetic_run(&mut recorder, 2.0, 1000.0);
    assert!(recorder.stats().ticks <= ticks);
    let error = recorder
        .finish(&test_end())
        .expect_err("the writer process failed");
    assert!(matches!(error, LogError::Writer(_)), "{error:?}");
    let text = error.to_string();
    assert!(text.contains("Broken pipe"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_recorder_dropped_unfinished_leaves_a_whole_log_that_did_not_end() {
    // With a writer process (the default): what was handed over, then the summary.
    let (dir, path, recorder, ticks) = file_log("dropped", 1.0);
    drop(recorder);
    let log = LogReader::open(&path).expect("reads");
    assert!(log.recovery.complete, "{}", log.recovery.describe());
    assert_eq!(log.meta(END_METADATA, "outcome"), None);
    assert_eq!(
        log.signals("/estimate").map(|s| s.len() as u64),
        Some(ticks)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_reader_waits_for_the_writer_process_to_finish_the_file() {
    // The writer process holds its lock from its start until the file is whole; a review
    // started meanwhile (after a killed run, say) waits for it instead of reading a file
    // still being written.
    let (dir, path, recorder, _) = file_log("lock", 0.5);
    let reading = path.clone();
    let reader = std::thread::spawn(move || LogReader::open(&reading));
    std::thread::sleep(std::time::Duration::from_millis(100));
    assert!(
        !reader.is_finished(),
        "the reader read the log while its writer was still writing it"
    );
    recorder.finish(&test_end()).expect("finishes");
    let log = reader.join().expect("the reader").expect("reads");
    assert!(log.recovery.complete, "{}", log.recovery.describe());
    assert_eq!(log.meta(END_METADATA, "outcome"), Some("failsafe"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `/dev/full`: opens for writing, and every write fails with ENOSPC (a full disk). None
/// where the system has no such device.
fn full_device() -> Option<std::path::PathBuf> {
    let path = std::path::PathBuf::from("/dev/full");
    if std::fs::OpenOptions::new().write(true).open(&path).is_ok() {
        Some(path)
    } else {
        eprintln!("skipped: no writable /dev/full on this system");
        None
    }
}

#[test]
fn a_dry_run_whose_log_start_cannot_be_written_finishes_with_the_error() {
    // The writer process writes the log's start: its failure comes back through the ring,
    // the run is not held up, and finish says what failed.
    let Some(full) = full_device() else { return };
    let mut recorder =
        McapRecorder::create(&full, &info(), LogOptions::default()).expect("creates");
    synthetic_run(&mut recorder, 1.0, 1000.0);
    let error = recorder.finish(&test_end()).expect_err("the disk is full");
    assert!(matches!(error, LogError::Writer(_)), "{error:?}");
    let text = error.to_string();
    assert!(text.contains("No space left"), "{text}");
}

#[test]
fn on_the_robot_a_log_whose_start_cannot_be_written_stops_the_run_before_it_starts() {
    let Some(full) = full_device() else { return };
    let mut robot = info();
    robot.plant = "robot".into();
    for writer in ["process", "thread"] {
        match file_recorder(&full, &robot, writer) {
            Ok(_) => panic!("{writer}: the robot's log was created on a full disk"),
            Err(e) => {
                let text = e.to_string();
                assert!(text.contains("No space left"), "{writer}: {text}");
            }
        }
    }
    // And a robot run with a writable log starts (its writer process said it is ready).
    let dir = test_dir("robot-start");
    let path = dir.join("robot.mcap");
    let mut recorder = McapRecorder::create(&path, &robot, LogOptions::default()).expect("creates");
    let ticks = synthetic_run(&mut recorder, 0.5, 1000.0);
    recorder.finish(&test_end()).expect("finishes");
    let log = LogReader::open(&path).expect("reads");
    assert_eq!(
        log.signals("/estimate").map(|s| s.len() as u64),
        Some(ticks)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A writer that keeps what it is given and the size of each write.
#[derive(Default)]
struct CountedWrites {
    bytes: Vec<u8>,
    writes: Vec<usize>,
}

impl std::io::Write for CountedWrites {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.bytes.extend_from_slice(buf);
        self.writes.push(buf.len());
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// 120 chunks of 20 messages of 1 kB each (2.4 MB) through an MCAP writer that holds
/// `hold` bytes;
/// the writer's output, and the bytes held after a flush half-way.
fn held_log(hold: usize, compression: LogCompression) -> (CountedWrites, usize) {
    use super::mcap_out::McapOut;
    let mut out = McapOut::new(CountedWrites::default(), "test", compression).expect("header");
    out.hold(hold);
    let schema = out.add_schema("s", "protobuf", b"").expect("schema");
    let channel = out
        .add_channel(schema, "/c", "protobuf", &Default::default())
        .expect("channel");
    let mut held_after_flush = usize::MAX;
    for chunk in 0..120u64 {
        for i in 0..20u64 {
            let t = chunk * 20 + i;
            // Pseudo-random bytes (xorshift), which no compression shrinks much.
            let mut x = t.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
            let data: Vec<u8> = (0..1000)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    x as u8
                })
                .collect();
            out.write_message(channel, t as u32, t * 1_000_000, &data)
                .expect("message");
        }
        out.close_chunk().expect("chunk");
        if chunk == 60 {
            out.flush().expect("flush");
            held_after_flush = out.held();
        }
    }
    out.finish().expect("finish");
    assert_eq!(out.held(), 0, "finish leaves nothing held");
    (out.into_inner(), held_after_flush)
}

#[test]
fn held_records_are_written_together_and_the_file_is_the_same() {
    for compression in LogCompression::ALL {
        let (each, _) = held_log(0, compression);
        let (held, after_flush) = held_log(256 * 1024, compression);
        assert!(
            each.bytes == held.bytes,
            "{compression:?}: holding changed the file"
        );
        assert_eq!(
            after_flush, 0,
            "{compression:?}: flush hands over what is held"
        );
        // Without holding, one write per record (chunks and their indexes are one);
        // holding, a write per 256 KiB or at a flush.
        assert!(
            each.writes.len() >= 120,
            "{compression:?}: {}",
            each.writes.len()
        );
        let bound = each.bytes.len() / (256 * 1024) + 4;
        assert!(
            held.writes.len() <= bound,
            "{compression:?}: {} writes for {} bytes",
            held.writes.len(),
            held.bytes.len()
        );
        // Small writes: the header (written before holding starts), the flush half-way,
        // and at the end what was held and the summary section.
        let small = held.writes.iter().filter(|&&n| n <= 128 * 1024).count();
        assert!(small <= 4, "{compression:?}: {:?}", held.writes);
        // The held file reads back whole.
        let log = LogReader::from_bytes(&held.bytes).expect("reads");
        assert!(log.recovery.complete, "{}", log.recovery.describe());
    }
}

#[test]
fn the_writer_process_keeps_off_the_core_the_run_was_on() {
    use super::cpus::{allowed, keep_to, two_or_more};
    let Some(cpus) = two_or_more() else { return };
    let dir = test_dir("cpus");
    // The run on two CPUs: its writer gets the one it was not on. The run on one: its
    // writer shares it (nothing is changed).
    for run in [&cpus[..2], &cpus[..1]] {
        let _kept = keep_to(run);
        let path = dir.join("cpus.mcap");
        let mut recorder =
            McapRecorder::create(&path, &info(), LogOptions::default()).expect("creates");
        let pid = recorder.writer_pid().expect("a writer process");
        // The writer sets its CPUs before it starts the log.
        recorder.wait_started().expect("the log starts");
        let writer = allowed(pid);
        synthetic_run(&mut recorder, 0.2, 1000.0);
        recorder.finish(&test_end()).expect("finishes");
        if run.len() == 2 {
            assert_eq!(writer.len(), 1, "{writer:?}");
            assert!(run.contains(&writer[0]), "{writer:?} not in {run:?}");
        } else {
            assert_eq!(writer, run, "a run on one CPU");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
