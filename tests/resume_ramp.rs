//! A segment resumed after a stop (`reset: Resume`) comes back to its cruise speed within
//! the mission's `accel` (issue 18 item 6; before the fix the resumed ride asked for its
//! 1 m/s at once and the robot accelerated at 1.97 m/s², above the mission's 0.4 and the
//! robot's 1.5).

use std::collections::BTreeMap;
use std::path::Path;

use draisine::dry_run::DryRun;
use draisine::inputs::{Inputs, Overrides};
use draisine_engine::record::{Recorder, TickRecord};
use draisine_engine::runner::RunConfig;

/// The true rear-wheel speed of every tick, with the mode.
#[derive(Default)]
struct Speeds(Vec<(f64, String, f64)>);

impl Recorder for Speeds {
    fn record(&mut self, tick: &TickRecord<'_>) {
        let v = tick.truth.as_ref().unwrap_or(&tick.observation).v_r;
        self.0.push((tick.t_s, tick.mode.to_string(), v));
    }
}

#[test]
fn a_resumed_ride_accelerates_within_the_mission_accel() {
    let mission =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/missions/resume-after-stop.ron");
    let inputs = Inputs::load(&mission, &Overrides::default()).expect("the mission loads");
    let dry = DryRun::new(&inputs, RunConfig::default());
    let mut speeds = Speeds::default();
    let summary = dry
        .simulate(1, &BTreeMap::new(), &mut speeds)
        .expect("the run is set up");
    let modes: Vec<&str> = summary.modes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(
        modes,
        ["start", "ride", "pause", "ride", "halt", "done"],
        "{}",
        summary.to_text()
    );
    assert!(summary.expected, "{}", summary.to_text());
    // The acceleration over 100 ms windows (the speed's sensor-free truth, smoothed over
    // the balance's wobble), in each ride.
    let s = &speeds.0;
    let window = 100;
    let accel_in = |from: f64, to: f64| -> f64 {
        s.windows(window + 1)
            .filter(|w| w[0].0 >= from && w[window].0 <= to && w.iter().all(|x| x.1 == "ride"))
            .map(|w| (w[window].2 - w[0].2) / (w[window].0 - w[0].0))
            .fold(0.0, f64::max)
    };
    let rides: Vec<_> = summary.modes.iter().filter(|m| m.name == "ride").collect();
    let first = accel_in(rides[0].enter_s, rides[0].exit_s);
    let resumed = accel_in(rides[1].enter_s, rides[1].exit_s);
    // The mission's 0.4 m/s², with 25 % for the speed loop's tracking of its ramp (the
    // first ride, which always ramped, peaks at the figure printed below).
    assert!(
        first <= 0.5 && resumed <= 0.5,
        "peak acceleration: first ride {first:.3} m/s², resumed ride {resumed:.3} m/s²"
    );
    // And it does come back up to speed.
    let top = s
        .iter()
        .filter(|x| x.0 >= rides[1].enter_s && x.0 <= rides[1].exit_s)
        .map(|x| x.2)
        .fold(0.0, f64::max);
    assert!(top > 0.9, "the resumed ride peaks at {top:.3} m/s");
    eprintln!(
        "peak acceleration: first ride {first:.3} m/s², resumed {resumed:.3} m/s²; resumed top speed {top:.3} m/s"
    );
}
