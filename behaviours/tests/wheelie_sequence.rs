//! The wheelie's phases on the wheelie plant, without the turn (issue 7: "the front
//! wheel lifts, pitch is held within ±3° of its reference, the front wheel lands, and
//! the ride continues"). The robot starts upright, so roll is never excited: this checks
//! the sagittal sequence, not the frontal balance (docs/wheelie.md, "Status").

use draisine_behaviours::wheelie::balance::WheelieBalance;
use draisine_behaviours::wheelie::phases::{Phase, SequenceSettings, WheelieSequence};
use draisine_engine::{Behaviour, Plant, Reference};
use draisine_sim::wheelie::{ContactEvent, WheelieModel, WheeliePlant};

#[test]
fn lift_hold_set_down_land_ride_on() {
    let m = WheelieModel::nominal();
    let balance =
        WheelieBalance::new(m.without_scrub(), WheelieBalance::levelled_beta2(&m)).expect("design");
    let mut seq = WheelieSequence::new(balance, SequenceSettings::default());
    let pitch_ref = seq.pitch_ref();
    // The end of a straight at 1 m/s (issue 7).
    let mut plant = WheeliePlant::riding(m, 1.0, 0.0);
    seq.reset(&plant.observe());
    let reference = Reference {
        speed: 1.0,
        ..Reference::default()
    };
    let dt = 1e-3;
    let (mut worst_hold, mut worst_roll, mut worst_beta2, mut top_speed) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut phases_seen = [false; 5];
    let mut peak_by_phase = [0.0f64; 5];
    let mut speed_by_phase = [0.0f64; 5];
    for _ in 0..15_000 {
        let obs = plant.observe();
        let cmd = seq.update(&obs, &reference, dt);
        let k = match seq.phase() {
            Phase::Lift => 0,
            Phase::Hold => 1,
            Phase::SetDown => 2,
            Phase::Land => 3,
            Phase::RideOn => 4,
        };
        phases_seen[k] = true;
        if seq.phase() == Phase::Hold {
            worst_hold = worst_hold.max((obs.pitch - pitch_ref).abs());
        }
        worst_roll = worst_roll.max(obs.alpha.abs());
        worst_beta2 = worst_beta2.max(obs.beta2.abs());
        peak_by_phase[k] = peak_by_phase[k].max(obs.beta2.abs().to_degrees());
        speed_by_phase[k] = speed_by_phase[k].max(obs.v_r.abs());
        top_speed = top_speed.max(obs.v_r.abs());
        plant.actuate(&cmd);
        plant.advance(dt).expect("advances");
    }
    let obs = plant.observe();
    println!(
        "hold pitch error {:.2}°, beta2 peak {:.1}°, top speed {:.2} m/s, end x {:.2} m, \
         events {:?}",
        worst_hold.to_degrees(),
        worst_beta2.to_degrees(),
        top_speed,
        obs.x,
        plant.events().collect::<Vec<_>>()
    );
    println!("beta2 peak by phase {peak_by_phase:?} speed {speed_by_phase:?}");
    assert!(phases_seen.iter().all(|&s| s), "phases {phases_seen:?}");
    assert!(seq.front_wheel_lifted() && seq.landed());
    let mut events = plant.events();
    assert!(matches!(events.next(), Some(ContactEvent::LiftOff { .. })));
    assert!(matches!(events.next(), Some(ContactEvent::Landing { .. })));
    // Pitch held within ±3° of its reference throughout the hold (issue 7).
    assert!(
        worst_hold < 3f64.to_radians(),
        "{}",
        worst_hold.to_degrees()
    );
    // The second axis stays inside its mechanical stops (params: 1.2 rad).
    assert!(
        worst_beta2 < m.params.beta2_max_rad,
        "{}",
        worst_beta2.to_degrees()
    );
    // Rides on, on both wheels, at the reference speed and the same heading (no turn).
    assert!(obs.front_contact);
    assert!((obs.v_r - 1.0).abs() < 0.05, "speed {}", obs.v_r);
    assert!(obs.theta.abs() < 1e-9 && worst_roll < 1e-9);
    assert!(seq.status().segment_done);
}
