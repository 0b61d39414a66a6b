//! The review of a log: [`Review`] (what `draisine review` prints; `--json` gives the run's
//! [`Summary`] with the same keys as `draisine sim --summary-json`, then what only a log
//! tells), and the CSV export.

use std::io::Write;
use std::path::{Path, PathBuf};

use foxglove::Decode;
use foxglove::schemas::{FrameTransforms, Log, SceneUpdate};

use draisine_engine::automaton::Outcome;
use draisine_engine::record::EventKind;
use draisine_engine::runner::{EventEntry, ModeSpan, Summary};
use draisine_log::reader::{ChannelData, LogReader, SignalTable};
use draisine_log::signals::{COMMAND, ESTIMATE, LIMITS, STATE, STATE_TRACKING, TRACKING};
use draisine_log::writer::{
    END_METADATA, EVENTS_TOPIC, LogError, PLANNED_PATH_TOPIC, RUN_METADATA, TF_TOPIC,
};

/// Time each command channel spent clamped by the robot's limits, and its peak.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ActuatorSummary {
    /// The command field (`"tau_b"`, ...).
    pub name: String,
    /// Largest magnitude applied (N·m, N, m).
    pub peak_abs: f64,
    /// Largest magnitude requested before the limits.
    pub peak_abs_requested: f64,
    /// Time at the limit, s (recorded ticks clamped times the recorded period).
    pub time_at_limit_s: f64,
}

/// A gap in the recorded samples.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Gap {
    /// Last sample before the gap, s.
    pub from_s: f64,
    /// First sample after it, s.
    pub to_s: f64,
}

/// How regular the recorded samples are (from the `/estimate` channel).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Sampling {
    /// Samples.
    pub samples: u64,
    /// Median interval, s.
    pub median_dt_s: f64,
    /// Mean rate, Hz.
    pub mean_rate_hz: f64,
    /// Standard deviation of the interval, s.
    pub dt_std_s: f64,
    /// Largest interval, s.
    pub max_dt_s: f64,
    /// Intervals longer than 1.5 times the median.
    pub gaps: Vec<Gap>,
}

/// The log's own state: complete, or cut short and how much was lost.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LogHealth {
    /// The file was finished (footer present, no corrupt chunk).
    pub complete: bool,
    /// A sentence for people.
    pub description: String,
    /// Bytes that could not be read.
    pub lost_bytes: u64,
    /// Time span of a partial chunk that was lost, s.
    pub lost_span_s: Option<[f64; 2]>,
}

/// The review of a run, read from its log: the run's [`Summary`] (the same type, and so
/// the same keys in the same order, as `draisine sim --summary-json`), then what only a
/// log tells.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Review {
    /// The run's summary, from the log. Its largest |roll| is the true state's where the
    /// log has it (a dry run), else the estimate's.
    #[serde(flatten)]
    pub run: Summary,
    /// The robot's name.
    pub robot: String,
    /// The run's seed.
    pub seed: Option<u64>,
    /// Why the run ended, when the log says.
    pub reason: String,
    /// Failsafe, invariant and time-limit events only (with their causes).
    pub failsafes: Vec<EventEntry>,
    /// Peaks and time at the limits per command channel.
    pub actuators: Vec<ActuatorSummary>,
    /// Sample-rate regularity.
    pub sampling: Sampling,
    /// The log file's state.
    pub log: LogHealth,
    /// What the checks let through only because the operator asked for it (the run
    /// metadata's `warnings`: `draisine sim --untested-wheelie`), one sentence each.
    pub warnings: Vec<String>,
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// The mode timeline from the mode samples and the end of the log.
pub fn mode_spans(modes: &[(f64, String)], end_s: f64) -> Vec<ModeSpan> {
    let mut spans: Vec<ModeSpan> = Vec::new();
    for (t, name) in modes {
        if spans.last().is_some_and(|s| &s.name == name) {
            continue;
        }
        if let Some(last) = spans.last_mut() {
            last.exit_s = *t;
        }
        spans.push(ModeSpan {
            name: name.clone(),
            enter_s: *t,
            exit_s: end_s.max(*t),
        });
    }
    spans
}

/// The events of the log, decoded (an event whose kind this version does not know is
/// shown as `info`, with its text; an older log's events have no `cause`).
pub fn events(log: &LogReader) -> Vec<EventEntry> {
    log.raw(EVENTS_TOPIC)
        .iter()
        .filter_map(|m| {
            let l = <Log as Decode>::decode(&m.data[..]).ok()?;
            Some(EventEntry {
                t_s: m.log_time as f64 * 1e-9,
                kind: EventKind::from_name(&l.name).unwrap_or(EventKind::Info),
                detail: l.message,
                // The cause's name, where the writer put it (empty in older logs).
                cause: (!l.file.is_empty()).then_some(l.file),
            })
        })
        .collect()
}

/// The planned path in the plane, from the planned path scene entity.
pub fn planned_path(log: &LogReader) -> Vec<[f64; 2]> {
    let Some(first) = log.raw(PLANNED_PATH_TOPIC).first() else {
        return Vec::new();
    };
    let Ok(update) = <SceneUpdate as Decode>::decode(&first.data[..]) else {
        return Vec::new();
    };
    update
        .entities
        .iter()
        .flat_map(|e| e.lines.iter())
        .flat_map(|l| l.points.iter())
        .map(|p| [p.x, p.y])
        .collect()
}

fn sampling(t: &[f64]) -> Sampling {
    if t.len() < 2 {
        return Sampling {
            samples: t.len() as u64,
            ..Default::default()
        };
    }
    let dt: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mut sorted = dt.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let mean = dt.iter().sum::<f64>() / dt.len() as f64;
    let var = dt.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / dt.len() as f64;
    let gaps = t
        .windows(2)
        .filter(|w| w[1] - w[0] > 1.5 * median)
        .map(|w| Gap {
            from_s: w[0],
            to_s: w[1],
        })
        .collect();
    let span = t[t.len() - 1] - t[0];
    Sampling {
        samples: t.len() as u64,
        median_dt_s: median,
        mean_rate_hz: if span > 0.0 {
            dt.len() as f64 / span
        } else {
            0.0
        },
        dt_std_s: var.sqrt(),
        max_dt_s: sorted[sorted.len() - 1],
        gaps,
    }
}

fn actuators(command: Option<&SignalTable>, limits: Option<&SignalTable>) -> Vec<ActuatorSummary> {
    let Some(command) = command else {
        return Vec::new();
    };
    let period = limits
        .map(|l| sampling(&l.t_s).median_dt_s)
        .unwrap_or_default();
    LIMITS
        .fields
        .iter()
        .map(|name| {
            let applied = command.column(name).unwrap_or(&[]);
            let requested = command.column(&format!("{name}_requested")).unwrap_or(&[]);
            let clamped = limits
                .and_then(|l| l.column(name))
                .map(|c| c.iter().filter(|v| **v != 0.0).count())
                .unwrap_or(0);
            ActuatorSummary {
                name: (*name).to_string(),
                peak_abs: max_abs(applied),
                peak_abs_requested: max_abs(requested),
                time_at_limit_s: clamped as f64 * period,
            }
        })
        .collect()
}

impl Review {
    /// Review a log.
    pub fn of(log: &LogReader) -> Review {
        let estimate = log.signals(ESTIMATE.topic);
        let state = log.signals(STATE.topic).filter(|s| !s.is_empty());
        let roll_source = state.or(estimate);
        let tracking = log.signals(TRACKING.topic);
        let end_s = log.recovery.last_message_s;

        // As the run's summary: the true roll where the log has the true state, and the
        // estimate's beside it.
        let roll_of = |s: Option<&SignalTable>| {
            s.and_then(|s| s.column("alpha"))
                .map(|a| max_abs(a).to_degrees())
                .unwrap_or(0.0)
        };
        let max_abs_roll_deg = roll_of(roll_source);
        let max_abs_roll_est_deg = roll_of(estimate);
        // As the run's summary: distance and path error of the true contact where the log
        // has them (`/state/tracking`), the estimate's (`/tracking`) beside them.
        let path_of = |t: Option<&SignalTable>| -> (f64, f64, f64) {
            let Some(t) = t else {
                return (0.0, 0.0, 0.0);
            };
            let (mut sum_sq, mut n, mut err_max) = (0.0, 0usize, 0.0f64);
            if let (Some(e), Some(on)) = (t.column("lateral_error_m"), t.column("tracks_path")) {
                for (e, on) in e.iter().zip(on) {
                    if *on != 0.0 {
                        sum_sq += e * e;
                        n += 1;
                        err_max = err_max.max(e.abs());
                    }
                }
            }
            let rms = if n > 0 {
                (sum_sq / n as f64).sqrt()
            } else {
                0.0
            };
            let distance = t
                .column("distance_m")
                .and_then(|d| d.last().copied())
                .unwrap_or(0.0);
            (rms, err_max, distance)
        };
        let (rms_est, max_est, distance_est_m) = path_of(tracking);
        let true_tracking = log.signals(STATE_TRACKING.topic).filter(|s| !s.is_empty());
        let (path_error_rms_m, path_error_max_m, distance_m) = match true_tracking {
            Some(t) => path_of(Some(t)),
            None => (rms_est, max_est, distance_est_m),
        };
        let events = events(log);
        let failsafes = events
            .iter()
            .filter(|e| e.kind.is_failsafe())
            .cloned()
            .collect();
        let complete = log.recovery.complete && log.recovery.bad_chunks == 0;
        let end = log.metadata.get(END_METADATA);
        let outcome = end
            .and_then(|m| m.get("outcome"))
            .and_then(|o| Outcome::from_name(o))
            .unwrap_or(Outcome::Incomplete);
        let reason = end
            .and_then(|m| m.get("reason"))
            .cloned()
            .unwrap_or_else(|| {
                if complete {
                    String::new()
                } else {
                    "the log was cut short before the run ended".to_string()
                }
            });
        Review {
            run: Summary {
                mission: log.meta(RUN_METADATA, "mission").unwrap_or("").to_string(),
                outcome,
                expected: end.and_then(|m| m.get("expected")).map(String::as_str) == Some("true"),
                sim_time_s: end_s,
                wall_time_s: end
                    .and_then(|m| m.get("wall_time_s"))
                    .and_then(|w| w.parse().ok()),
                distance_m,
                distance_est_m,
                max_abs_roll_deg,
                max_abs_roll_est_deg,
                path_error_rms_m,
                path_error_max_m,
                path_error_rms_est_m: rms_est,
                path_error_max_est_m: max_est,
                modes: mode_spans(log.modes(), end_s),
                events,
            },
            robot: log.meta(RUN_METADATA, "robot").unwrap_or("").to_string(),
            seed: log.meta(RUN_METADATA, "seed").and_then(|s| s.parse().ok()),
            reason,
            failsafes,
            actuators: actuators(log.signals(COMMAND.topic), log.signals(LIMITS.topic)),
            sampling: sampling(estimate.map(|e| &e.t_s[..]).unwrap_or(&[])),
            log: LogHealth {
                complete,
                description: log.recovery.describe(),
                lost_bytes: log.recovery.lost_bytes(),
                lost_span_s: log.recovery.lost_span_s,
            },
            // A log written before the key existed, or a list that does not parse, has
            // none.
            warnings: log
                .meta(RUN_METADATA, "warnings")
                .and_then(|w| serde_json::from_str(w).ok())
                .unwrap_or_default(),
        }
    }

    /// The summary as text for a terminal.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let mut line = |l: String| {
            s.push_str(&l);
            s.push('\n');
        };
        for w in &self.warnings {
            line(format!("WARNING   {w}"));
        }
        line(format!("mission   {}", self.run.mission));
        line(format!("robot     {}", self.robot));
        line(format!(
            "seed      {}",
            self.seed
                .map(|s| s.to_string())
                .unwrap_or_else(|| "-".into())
        ));
        let why = if self.reason.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.reason)
        };
        line(format!("outcome   {}{why}", self.run.outcome.name()));
        let wall = self
            .run
            .wall_time_s
            .map(|w| format!(", wall {w:.2} s"))
            .unwrap_or_default();
        line(format!(
            "duration  {:.3} s simulated{wall}",
            self.run.sim_time_s
        ));
        line(format!(
            "distance  {:.2} m (estimate {:.2} m)",
            self.run.distance_m, self.run.distance_est_m
        ));
        line(format!(
            "max |roll| {:.2} deg (estimate {:.2} deg)",
            self.run.max_abs_roll_deg, self.run.max_abs_roll_est_deg
        ));
        line(format!(
            "path error rms {:.3} m, max {:.3} m (estimate {:.3} m, {:.3} m)",
            self.run.path_error_rms_m,
            self.run.path_error_max_m,
            self.run.path_error_rms_est_m,
            self.run.path_error_max_est_m
        ));
        line(format!("log       {}", self.log.description));
        line("modes".to_string());
        for m in &self.run.modes {
            line(format!(
                "  {:>9.3} s – {:>9.3} s  {:>8.3} s  {}",
                m.enter_s,
                m.exit_s,
                m.duration_s(),
                m.name
            ));
        }
        line("actuators (peak applied / requested, time at limit)".to_string());
        for a in &self.actuators {
            line(format!(
                "  {:<13} {:>9.3} / {:>9.3}  {:>8.3} s",
                a.name, a.peak_abs, a.peak_abs_requested, a.time_at_limit_s
            ));
        }
        if self.failsafes.is_empty() {
            line("failsafes none".to_string());
        } else {
            line("failsafes".to_string());
            for f in &self.failsafes {
                line(format!("  {:>9.3} s  {}", f.t_s, f.detail));
            }
        }
        let sm = &self.sampling;
        line(format!(
            "sampling  {} samples, {:.1} Hz mean, median dt {:.6} s, std {:.2e} s, max {:.6} s, {} gap(s)",
            sm.samples,
            sm.mean_rate_hz,
            sm.median_dt_s,
            sm.dt_std_s,
            sm.max_dt_s,
            sm.gaps.len()
        ));
        for g in sm.gaps.iter().take(10) {
            line(format!("  gap {:.3} s – {:.3} s", g.from_s, g.to_s));
        }
        if !self.run.events.is_empty() {
            line("events".to_string());
            for e in &self.run.events {
                line(format!("  {:>9.3} s  {:<12} {}", e.t_s, e.kind, e.detail));
            }
        }
        s
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn topic_file(dir: &Path, topic: &str) -> PathBuf {
    let name = topic.trim_start_matches('/').replace('/', "_");
    dir.join(format!("{name}.csv"))
}

/// Write one CSV file per channel into `dir` (numeric groups, modes, events, transforms;
/// scene channels are not tables and are skipped). Returns the files written.
pub fn write_csv(log: &LogReader, dir: &Path) -> Result<Vec<PathBuf>, LogError> {
    let io = |path: &Path| {
        let path = path.display().to_string();
        move |source| LogError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut written = Vec::new();
    for channel in log.channels.values() {
        let path = topic_file(dir, &channel.topic);
        let mut out = String::new();
        match &channel.data {
            ChannelData::Signals(t) => {
                out.push_str("t_s");
                for f in &t.fields {
                    out.push(',');
                    out.push_str(f);
                }
                out.push('\n');
                for i in 0..t.len() {
                    out.push_str(&t.t_s[i].to_string());
                    for c in &t.columns {
                        out.push(',');
                        out.push_str(&c[i].to_string());
                    }
                    out.push('\n');
                }
            }
            ChannelData::Modes(m) => {
                out.push_str("t_s,mode\n");
                for (t, mode) in m {
                    out.push_str(&format!("{t},{}\n", csv_field(mode)));
                }
            }
            ChannelData::Raw(_) if channel.topic == EVENTS_TOPIC => {
                out.push_str("t_s,kind,message\n");
                for e in events(log) {
                    out.push_str(&format!(
                        "{},{},{}\n",
                        e.t_s,
                        csv_field(e.kind.name()),
                        csv_field(&e.detail)
                    ));
                }
            }
            ChannelData::Raw(raw) if channel.topic == TF_TOPIC => {
                out.push_str("t_s,parent,child,x,y,z,qx,qy,qz,qw\n");
                for m in raw {
                    let Ok(tfs) = <FrameTransforms as Decode>::decode(&m.data[..]) else {
                        continue;
                    };
                    for tf in tfs.transforms {
                        let p = tf.translation.unwrap_or_default();
                        let q = tf.rotation.unwrap_or_default();
                        out.push_str(&format!(
                            "{},{},{},{},{},{},{},{},{},{}\n",
                            m.log_time as f64 * 1e-9,
                            csv_field(&tf.parent_frame_id),
                            csv_field(&tf.child_frame_id),
                            p.x,
                            p.y,
                            p.z,
                            q.x,
                            q.y,
                            q.z,
                            q.w
                        ));
                    }
                }
            }
            ChannelData::Raw(_) => continue,
        }
        let mut f = std::fs::File::create(&path).map_err(io(&path))?;
        f.write_all(out.as_bytes()).map_err(io(&path))?;
        written.push(path);
    }
    Ok(written)
}
