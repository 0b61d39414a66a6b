//! The progress bar of `sim` and `run --emulate`: simulated time against the run's time
//! bound, the ETA, the current mode.
//!
//! It is a [`Recorder`] wrapped around the run's log (the recorder sees every tick's time
//! and mode), so the engine's runner knows nothing of it. It draws only when stderr is a
//! terminal and the run has lasted a few seconds of wall time; it never writes to the log,
//! the summary or stdout. Its work in a tick is one comparison: every
//! [`UPDATE_EVERY_S`] of simulated time it hands the position to indicatif (which limits
//! its own drawing rate), and the mode's name only when the mode changed.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use draisine_engine::record::{Recorder, TickRecord};
use draisine_log::McapRecorder;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// Wall time before the bar appears: a shorter run shows none.
pub const SHOW_AFTER: Duration = Duration::from_secs(2);
/// Simulated time between two updates of the bar, s.
pub const UPDATE_EVERY_S: f64 = 0.05;

/// The run's recorder (its log, if any) with a progress bar.
pub struct Progress<'a> {
    log: Option<&'a mut McapRecorder>,
    bar: Option<ProgressBar>,
    shown: bool,
    start: Instant,
    next_update_s: f64,
    mode: String,
    trace: bool,
    flushes: u64,
}

impl<'a> Progress<'a> {
    /// Record into `log` (when there is one) and show progress against `bound_s` of
    /// simulated time, unless `quiet` or stderr is not a terminal. With `trace`, print a
    /// line to stderr each time a chunk of the log is handed to its writer (what
    /// the kill test reads: see `--progress-trace`).
    pub fn new(log: Option<&'a mut McapRecorder>, bound_s: f64, quiet: bool, trace: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let len = (bound_s.max(0.0) * 1000.0) as u64;
            let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
            let style = ProgressStyle::with_template(
                "{bar:30} {sim_s} of {bound_s} simulated, {elapsed} elapsed, ETA {eta}  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .with_key("sim_s", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.1} s", s.pos() as f64 / 1000.0);
            })
            .with_key(
                "bound_s",
                |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = write!(w, "{:.0} s", s.len().unwrap_or(0) as f64 / 1000.0);
                },
            );
            bar.set_style(style);
            bar
        });
        Progress {
            log,
            bar,
            shown: false,
            start: Instant::now(),
            next_update_s: 0.0,
            mode: String::new(),
            trace,
            flushes: 0,
        }
    }

    /// Take the bar off the terminal (the summary follows on stdout).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }

    fn update(&mut self, tick: &TickRecord<'_>) {
        let Some(bar) = &self.bar else {
            return;
        };
        if !self.shown && self.start.elapsed() < SHOW_AFTER {
            return;
        }
        bar.set_position((tick.t_s.max(0.0) * 1000.0) as u64);
        if self.mode != tick.mode {
            self.mode.clear();
            self.mode.push_str(tick.mode);
            bar.set_message(self.mode.clone());
        }
        if !self.shown {
            bar.set_draw_target(ProgressDrawTarget::stderr());
            self.shown = true;
        }
    }
}

impl Recorder for Progress<'_> {
    fn record(&mut self, tick: &TickRecord<'_>) {
        if let Some(log) = self.log.as_deref_mut() {
            log.record_tick(tick);
            if self.trace {
                let stats = log.stats();
                if stats.flushes != self.flushes {
                    self.flushes = stats.flushes;
                    eprintln!("progress: handed over t = {:.6} s", stats.last_t_s);
                }
            }
        }
        if tick.t_s >= self.next_update_s {
            self.next_update_s = tick.t_s + UPDATE_EVERY_S;
            self.update(tick);
        }
    }
}
