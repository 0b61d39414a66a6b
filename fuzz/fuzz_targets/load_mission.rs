//! Fuzz the mission loader and checker: any bytes must give a mission or diagnostics,
//! never a panic. `cargo +nightly fuzz run load_mission -- -max_total_time=600`
#![no_main]

use draisine_engine::limits::Limits;
use draisine_engine::mission::{check, parse};
use draisine_engine::registry::NoBehaviours;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    // Includes resolve next to a path that does not exist, so only the text is read.
    let path = std::path::Path::new("/nonexistent/fuzz/mission.ron");
    if let Ok(loaded) = parse::load_str(path, text)
        && let Ok(checked) = check::check(&loaded, &Limits::default(), &NoBehaviours)
    {
        let _ = checked.automaton.to_dot();
    }
});
