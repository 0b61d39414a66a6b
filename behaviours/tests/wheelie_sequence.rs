//! The wheelie turn on the wheelie plant (issue 7, "Done means"): at the end of a
//! straight at 1 m/s the front wheel lifts, the pitch is held within ±3° of its
//! reference, the heading changes by the angle asked ±5°, the front wheel lands, |roll|
//! stays below 10°, and the ride continues at 1 m/s on the new heading. The plant has
//! the tyre's scrub with its stick phase (3.2 N·m kinetic) and the balancer drive's
//! limits; the balancer's mass is at the centre (docs/wheelie.md §3). The turn's margin
//! against a perturbed roll is a table of `examples/wheelie_tables.rs` (`turn-margin`).

use draisine_behaviours::wheelie::balance::WheelieBalance;
use draisine_behaviours::wheelie::check::{TurnEnvelope, footprint};
use draisine_behaviours::wheelie::phases::{Phase, SequenceSettings, WheelieSequence};
use draisine_engine::{Behaviour, Plant, Reference};
use draisine_sim::wheelie::{ContactEvent, WheelieModel, WheeliePlant};

/// What one run of the sequence showed.
#[derive(Debug)]
struct Run {
    phases_seen: [bool; 6],
    /// Largest pitch error from the reference in Hold and Turn, rad.
    worst_pitch: f64,
    /// Largest |roll| throughout, rad.
    worst_roll: f64,
    /// Largest |beta2|, rad.
    worst_beta2: f64,
    /// Largest balancer wheel rate, rad/s.
    worst_beta_rate: f64,
    /// Heading when the front wheel landed, rad.
    heading_at_landing: f64,
    /// Largest distance of the rear contact from where the front wheel lifted, m.
    contact_travel_m: f64,
    events: Vec<ContactEvent>,
    end: draisine_engine::Observation,
    turned: bool,
    segment_done: bool,
    /// Time in the Turn phase, s.
    turn_s: f64,
    /// Largest balancer drive power |tau_b beta'|, W.
    worst_power_w: f64,
    /// The ratchet's pulses.
    pulses: usize,
}

fn run(turn_rad: f64, seconds: f64) -> Run {
    let m = WheelieModel::nominal();
    let balance = WheelieBalance::nominal(m).expect("design");
    let settings = SequenceSettings {
        turn_rad,
        ..SequenceSettings::default()
    };
    let mut seq = WheelieSequence::new(balance, settings);
    let pitch_ref = seq.pitch_ref();
    // The end of a straight at 1 m/s (issue 7).
    let mut plant = WheeliePlant::riding(m, 1.0, 0.0);
    seq.reset(&plant.observe());
    let reference = Reference {
        speed: 1.0,
        ..Reference::default()
    };
    let dt = 1e-3;
    let mut r = Run {
        phases_seen: [false; 6],
        worst_pitch: 0.0,
        worst_roll: 0.0,
        worst_beta2: 0.0,
        worst_beta_rate: 0.0,
        heading_at_landing: f64::NAN,
        contact_travel_m: 0.0,
        events: Vec::new(),
        end: plant.observe(),
        turned: false,
        segment_done: false,
        turn_s: 0.0,
        worst_power_w: 0.0,
        pulses: 0,
    };
    let mut lift_point: Option<(f64, f64)> = None;
    for _ in 0..(seconds / dt) as usize {
        let obs = plant.observe();
        let cmd = seq.update(&obs, &reference, dt);
        let k = match seq.phase() {
            Phase::Lift => 0,
            Phase::Hold => 1,
            Phase::Turn => 2,
            Phase::SetDown => 3,
            Phase::Land => 4,
            Phase::RideOn => 5,
        };
        r.phases_seen[k] = true;
        if matches!(seq.phase(), Phase::Hold | Phase::Turn) {
            r.worst_pitch = r.worst_pitch.max((obs.pitch - pitch_ref).abs());
        }
        if seq.phase() != Phase::Turn {
            lift_point = None;
        } else if lift_point.is_none() {
            lift_point = Some((obs.x, obs.y));
        }
        if let Some((x0, y0)) = lift_point {
            r.contact_travel_m = r.contact_travel_m.max((obs.x - x0).hypot(obs.y - y0));
        }
        if seq.landed() && r.heading_at_landing.is_nan() {
            r.heading_at_landing = obs.theta;
        }
        r.worst_roll = r.worst_roll.max(obs.alpha.abs());
        r.worst_beta2 = r.worst_beta2.max(obs.beta2.abs());
        r.worst_beta_rate = r.worst_beta_rate.max(obs.beta_dot.abs());
        if seq.phase() == Phase::Turn {
            r.turn_s += dt;
        }
        plant.actuate(&cmd);
        let (tau_b, _) = plant.balancer_torques_nm();
        r.worst_power_w = r.worst_power_w.max((tau_b * obs.beta_dot).abs());
        plant.advance(dt).expect("advances");
    }
    r.end = plant.observe();
    r.events = plant.events().copied().collect();
    r.turned = seq.turned();
    r.pulses = seq.pulses();
    r.segment_done = seq.status().segment_done;
    r
}

fn check_turn(turn_rad: f64, seconds: f64) {
    let r = run(turn_rad, seconds);
    let m = WheelieModel::nominal();
    let fp = footprint(&m, 1.0, &TurnEnvelope::TESTED);
    println!(
        "turn {:.0}°: heading at landing {:.2}°, end {:.2}°, pitch error {:.2}°, roll {:.2}°, \
         beta2 {:.1}°, balancer wheel {:.1} rad/s, drive power {:.0} W, turn {:.1} s in {} \
         pulses, contact travel {:.3} m, footprint {:.2} m vs turning circle {:.2} m, end \
         speed {:.2} m/s, events {:?}",
        turn_rad.to_degrees(),
        r.heading_at_landing.to_degrees(),
        r.end.theta.to_degrees(),
        r.worst_pitch.to_degrees(),
        r.worst_roll.to_degrees(),
        r.worst_beta2.to_degrees(),
        r.worst_beta_rate,
        r.worst_power_w,
        r.turn_s,
        r.pulses,
        r.contact_travel_m,
        fp.radius_m + r.contact_travel_m,
        fp.turning_circle_radius_m,
        r.end.v_r,
        r.events
    );
    assert!(
        r.phases_seen.iter().all(|&s| s),
        "phases {:?}",
        r.phases_seen
    );
    assert!(r.turned && r.segment_done);
    assert!(matches!(
        r.events.first(),
        Some(ContactEvent::LiftOff { .. })
    ));
    assert!(
        r.events
            .iter()
            .any(|e| matches!(e, ContactEvent::Landing { .. }))
    );
    // Issue 7: pitch within ±3° of its reference, |roll| < 10°, heading ±5°.
    assert!(
        r.worst_pitch < 3f64.to_radians(),
        "{}",
        r.worst_pitch.to_degrees()
    );
    assert!(
        r.worst_roll < 10f64.to_radians(),
        "{}",
        r.worst_roll.to_degrees()
    );
    assert!(
        (r.heading_at_landing - turn_rad).abs() < 5f64.to_radians(),
        "{}",
        r.heading_at_landing.to_degrees()
    );
    // The second axis inside its stops (params: 1.2 rad).
    assert!(r.worst_beta2 < m.params.beta2_max_rad);
    // Rides on, on both wheels, at the reference speed, on the new heading.
    assert!(r.end.front_contact);
    assert!((r.end.v_r - 1.0).abs() < 0.05, "speed {}", r.end.v_r);
    assert!((r.end.theta - turn_rad).abs() < 5f64.to_radians());
    // The swept region (the footprint about the rear contact, widened by how far the
    // contact travelled while up) is smaller than the smallest turning circle at 1 m/s.
    assert!(fp.radius_m + r.contact_travel_m < fp.turning_circle_radius_m);
}

#[test]
fn wheelie_u_turn_to_the_left() {
    // The ratchet turns about 0.33°/s (docs/wheelie.md §3.3): 180° in about 9 minutes.
    check_turn(std::f64::consts::PI, 1100.0);
}

#[test]
fn wheelie_quarter_turn_to_the_right() {
    check_turn(-std::f64::consts::FRAC_PI_2, 600.0);
}

#[test]
fn lift_hold_set_down_land_ride_on() {
    // No turn: lift at the end of a 1 m/s straight, hold, set down, land, ride on.
    let r = run(0.0, 20.0);
    println!("{r:?}");
    assert!(r.phases_seen[0] && r.phases_seen[1] && r.phases_seen[3] && r.phases_seen[5]);
    assert!(!r.phases_seen[2], "no turn asked for");
    assert!(matches!(
        r.events.first(),
        Some(ContactEvent::LiftOff { .. })
    ));
    assert!(
        r.worst_pitch < 3f64.to_radians(),
        "{}",
        r.worst_pitch.to_degrees()
    );
    assert!(r.end.front_contact);
    assert!((r.end.v_r - 1.0).abs() < 0.05, "speed {}", r.end.v_r);
    assert!(r.end.theta.abs() < 1e-6 && r.worst_roll < 1e-6);
    assert!(r.segment_done);
}
