//! A deterministic, made-up run for the tests and benchmarks of the log tooling: it models
//! nothing, it only exercises every channel with signals whose statistics are known in
//! closed form (see each field below).

use draisine_engine::behaviour::{BehaviourStatus, Reference};
use draisine_engine::record::{Event, EventKind, Recorder, TickRecord};
use std::io::Cursor;

use crate::writer::{LogOptions, LogStats, McapRecorder, RunEnd, RunInfo};
use draisine_engine::plant::{Command, Observation};

/// A made-up run: a circle of radius 5 m at 2 m/s with a roll oscillation, three modes
/// (`balance` until 1 s, `track` until 3 s, `stop` after), a failsafe event at 3 s,
/// the balancer torque clamped at ±5 N·m. Deterministic, at `rate_hz`. Returns the number
/// of ticks recorded.
pub fn synthetic_run<R: Recorder>(recorder: &mut R, seconds: f64, rate_hz: f64) -> u64 {
    let n = (seconds * rate_hz).round() as u64;
    let dt = 1.0 / rate_hz;
    let failsafe = [Event {
        kind: EventKind::Failsafe,
        message: "abs(roll) > 8 deg for 50 ms",
        cause: Some("tilt"),
    }];
    let transition = [Event {
        kind: EventKind::Transition,
        message: "time_in_mode > 1 s",
        cause: None,
    }];
    for i in 0..n {
        let t = i as f64 * dt;
        let (mode, events): (&str, &[Event<'_>]) = match i {
            _ if t < 1.0 => ("balance", &[]),
            _ if i == (1.0 * rate_hz) as u64 => ("track", &transition),
            _ if t < 3.0 => ("track", &[]),
            _ if i == (3.0 * rate_hz) as u64 => ("stop", &failsafe),
            _ => ("stop", &[]),
        };
        let theta = 2.0 * t / 5.0;
        let alpha = 0.1 * (3.0 * t).sin();
        let truth = Observation {
            t_s: t,
            alpha,
            alpha_dot: 0.3 * (3.0 * t).cos(),
            beta: -0.2 * (3.0 * t).sin(),
            v_r: 2.0,
            theta,
            x: 5.0 * theta.sin(),
            y: 5.0 * (1.0 - theta.cos()),
            sigma: 0.2,
            front_contact: true,
            ..Default::default()
        };
        let observation = Observation {
            alpha: alpha + 0.001,
            ..truth
        };
        let requested = Command {
            tau_b: 8.0 * (3.0 * t).sin(),
            f_r: 10.0,
            ..Default::default()
        };
        let applied = Command {
            tau_b: requested.tau_b.clamp(-5.0, 5.0),
            ..requested
        };
        recorder.record(&TickRecord {
            t_s: t,
            mode,
            observation,
            truth: Some(truth),
            reference: Reference {
                time_in_mode_s: t,
                speed: 2.0,
                ..Default::default()
            },
            command_requested: requested,
            command_applied: applied,
            status: BehaviourStatus {
                lateral_error_m: 0.05 * (t).sin(),
                tracks_path: mode == "track",
                progress_m: 2.0 * t,
                segment_done: false,
            },
            distance_m: 2.0 * t,
            truth_track: Some(draisine_engine::record::TruthTrack {
                distance_m: 2.0 * t,
                tracks_path: mode == "track",
                lateral_error_m: 0.04 * (t).sin(),
            }),
            events,
        });
    }
    n
}

/// The [`RunInfo`] of the synthetic run (a circle mission on the Passol robot, seed
/// 1234, 1 kHz).
pub fn info() -> RunInfo {
    RunInfo {
        mission_name: "circle".into(),
        mission_path: "missions/circle.ron".into(),
        mission_source: "(name: \"circle\")".into(),
        robot_name: "passol".into(),
        robot_path: "missions/robots/passol.ron".into(),
        robot_source: "(name: \"passol\")".into(),
        seed: 1234,
        control_rate_hz: 1000.0,
        plant: "sim".into(),
        command_line: "draisine sim missions/circle.ron --seed 1234".into(),
        planned_path: (0..=100)
            .map(|k| {
                let a = k as f64 * 0.1;
                [5.0 * a.sin(), 5.0 * (1.0 - a.cos())]
            })
            .collect(),
        geometry: Default::default(),
        warnings: Vec::new(),
    }
}

/// The synthetic run of `seconds` at 1 kHz recorded in memory with `options`: the
/// finished log's bytes, the recorder's statistics and the number of ticks.
pub fn write_log(seconds: f64, options: LogOptions) -> (Vec<u8>, LogStats, u64) {
    let mut recorder =
        McapRecorder::new(Cursor::new(Vec::new()), &info(), options).expect("recorder starts");
    let ticks = synthetic_run(&mut recorder, seconds, 1000.0);
    let stats = {
        let r = &mut recorder;
        assert!(r.error().is_none());
        r.stats()
    };
    let bytes = finish_to_vec(recorder);
    (bytes, stats, ticks)
}

/// Finish an in-memory recorder as a run that ended in its expected failsafe, giving
/// the log's bytes.
pub fn finish_to_vec(recorder: McapRecorder<Cursor<Vec<u8>>>) -> Vec<u8> {
    let end = RunEnd {
        outcome: "failsafe".into(),
        reason: "abs(roll) > 8 deg for 50 ms".into(),
        expected: true,
        wall_time_s: 0.5,
    };
    let (_, cursor) = recorder.finish_into_inner(&end).expect("finishes");
    cursor.into_inner()
}
