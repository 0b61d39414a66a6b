//! Property: randomly generated valid missions compile, validate, and run a few seconds
//! on the toy plant without panic.
//!
//! The generator keeps within what the checks allow for the passol robot file, so every
//! generated mission must pass: speeds ≤ 0.8 m/s and radii ≥ 4 m (a curvature step of
//! 0.25 1/m at 0.8 m/s tips the equilibrium lean by atan(0.64·0.25/9.81) = 0.9°, under
//! the 2.3° limit), figure eights of half-width ≥ 6.5 m (largest curvature 3/a ≤ 0.46
//! 1/m, under `sigma_max` 0.5), sinusoids with A k² ≤ 0.25 1/m, segments ≥ 2 m (the longest ramp, 0.8 m/s to rest at 0.75 m/s², takes
//! 0.43 m).

mod common;

use common::*;
use draisine_engine::plant::Plant;
use draisine_engine::record::NullRecorder;
use proptest::prelude::*;

fn step() -> impl Strategy<Value = String> {
    prop_oneof![
        (2.0f64..10.0, 0.3f64..0.8).prop_map(|(l, v)| format!(r#"Straight(length: "{l:.2} m", speed: "{v:.2} m/s")"#)),
        (4.0f64..20.0, 10.0f64..180.0, any::<bool>(), 0.3f64..0.8).prop_map(|(r, a, left, v)| format!(
            r#"Arc(radius: "{r:.2} m", angle: "{a:.1} deg", turn: {}, speed: "{v:.2} m/s")"#,
            if left { "Left" } else { "Right" }
        )),
        (0.2f64..2.0).prop_map(|d| format!(r#"Balance(duration: "{d:.2} s")"#)),
        Just("Stop()".to_string()),
        (8.0f64..16.0, 0.1f64..0.4, 0.3f64..0.6).prop_map(|(w, a, v)| format!(
            r#"Sinusoid(length: "{:.2} m", amplitude: "{a:.2} m", wavelength: "{w:.2} m", speed: "{v:.2} m/s")"#,
            2.0 * w
        )),
        (6.5f64..12.0, 0.3f64..0.6).prop_map(|(s, v)| format!(r#"FigureEight(size: "{s:.2} m", turn: Left, speed: "{v:.2} m/s")"#)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn random_valid_missions_run(steps in prop::collection::vec(step(), 1..8), guard_s in 0.5f64..3.0) {
        // Sprinkle an explicit transition on the first step (to the end, after a while).
        let mut steps = steps;
        if let Some(first) = steps.first_mut()
            && first.ends_with(')')
        {
            first.pop();
            let sep = if first.ends_with('(') { "" } else { ", " };
            first.push_str(sep);
            first.push_str(&format!(r#"on: [On(when: "time_in_mode > {guard_s:.2} s and abs(roll) < 10 deg", goto: "done", priority: 200)])"#));
        }
        let text = mission(&steps.join(",\n"), "");
        let mut rt = runtime_for(&text, &TestRegistry::default());
        let mut plant = ToyPlant::new();
        for _ in 0..3000 {
            let o = plant.observe();
            let out = rt.tick(&o, None, &mut NullRecorder);
            if out.finished.is_some() {
                break;
            }
            plant.actuate(&out.command);
            plant.advance(1e-3).unwrap();
        }
    }
}
