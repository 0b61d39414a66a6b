//! The lift at the end of a straight and the hold at rest under a roll bias, on the
//! wheelie plant: shared by `tests/wheelie_lift.rs` and `examples/wheelie_tables.rs`.

use draisine_behaviours::wheelie::balance::WheelieBalance;
use draisine_behaviours::wheelie::phases::{Phase, SequenceSettings, WheelieSequence};
use draisine_engine::{Behaviour, Plant, Reference};
use draisine_sim::wheelie::model::{NQ, NU, join, q, u};
use draisine_sim::wheelie::{Contact, WheelieModel, WheeliePlant};

/// What one lift showed.
#[derive(Debug)]
pub struct Lift {
    /// Largest pitch, rad.
    pub max_pitch: f64,
    /// Largest |rear wheel speed|, m/s.
    pub max_speed: f64,
    /// Largest |roll|, rad.
    pub max_roll: f64,
    /// Largest |balancer wheel rate|, rad/s.
    pub max_beta_rate: f64,
    /// The phase at the end.
    pub end_phase: Phase,
    /// |roll| at the end, rad.
    pub end_roll: f64,
    /// Pitch error at the end, rad.
    pub end_pitch_err: f64,
    /// The robot fell (roll beyond 10° or the pitch beyond recovery).
    pub fell: bool,
}

/// Lift at the end of a straight at 1 m/s with the roll `roll0` rad and hold for
/// `seconds` (no turn asked for; the sequence holds `hold_s`).
pub fn lift(roll0: f64, seconds: f64) -> Lift {
    let m = WheelieModel::nominal();
    lift_with(WheelieBalance::nominal(m).expect("design"), roll0, seconds)
}

/// [`lift`] with the balance design `balance`.
pub fn lift_with(balance: WheelieBalance, roll0: f64, seconds: f64) -> Lift {
    let m = balance.model;
    let settings = SequenceSettings {
        hold_s: seconds,
        last_phase: Phase::Hold,
        ..SequenceSettings::default()
    };
    let mut seq = WheelieSequence::new(balance, settings);
    let pitch_ref = seq.pitch_ref();
    let mut qv = [0.0; NQ];
    qv[q::ALPHA] = roll0;
    let mut uv = [0.0; NU];
    uv[u::PHI] = 1.0 / m.consts.r;
    let mut plant = WheeliePlant::new(m, join(&qv, &uv), Contact::BothWheels);
    seq.reset(&plant.observe());
    let reference = Reference::default();
    let dt = 1e-3;
    let mut r = Lift {
        max_pitch: 0.0,
        max_speed: 0.0,
        max_roll: 0.0,
        max_beta_rate: 0.0,
        end_phase: Phase::Lift,
        end_roll: 0.0,
        end_pitch_err: 0.0,
        fell: false,
    };
    for _ in 0..(seconds / dt) as usize {
        let obs = plant.observe();
        r.max_pitch = r.max_pitch.max(obs.pitch);
        r.max_speed = r.max_speed.max(obs.v_r.abs());
        r.max_roll = r.max_roll.max(obs.alpha.abs());
        r.max_beta_rate = r.max_beta_rate.max(obs.beta_dot.abs());
        if obs.alpha.abs() > 10f64.to_radians()
            || (obs.pitch - pitch_ref).abs() > 0.5 && seq.phase() == Phase::Hold
        {
            r.fell = true;
            break;
        }
        let c = seq.update(&obs, &reference, dt);
        plant.actuate(&c);
        plant.advance(dt).expect("advances");
    }
    let obs = plant.observe();
    r.end_phase = seq.phase();
    r.end_roll = obs.alpha.abs();
    r.end_pitch_err = (obs.pitch - pitch_ref).abs();
    r
}

/// The hold at rest for `seconds` with the roll observed `bias` rad off: the largest
/// |roll|, the largest and the last |balancer wheel rate|, and whether it was lost.
pub fn hold_with_bias(balance: WheelieBalance, bias: f64, seconds: f64) -> (f64, f64, f64, bool) {
    let m = balance.model;
    let (q0, _) = m.static_wheelie(0.0, balance.beta2_0).expect("equilibrium");
    let mut plant = WheeliePlant::new(m, join(&q0, &[0.0; NU]), Contact::RearOnly);
    let mut hold = draisine_behaviours::wheelie::hold::WheelieHold::new(balance);
    hold.reset(&plant.observe());
    let (mut roll, mut wheel) = (0.0f64, 0.0f64);
    for _ in 0..(seconds / 1e-3) as usize {
        let mut obs = plant.observe();
        roll = roll.max(obs.alpha.abs());
        wheel = wheel.max(obs.beta_dot.abs());
        if obs.alpha.abs() > 10f64.to_radians() {
            return (roll, wheel, obs.beta_dot.abs(), true);
        }
        obs.alpha += bias;
        let c = hold.update(&obs, &Reference::default(), 1e-3);
        plant.actuate(&c);
        plant.advance(1e-3).expect("advances");
    }
    (roll, wheel, plant.observe().beta_dot.abs(), false)
}
