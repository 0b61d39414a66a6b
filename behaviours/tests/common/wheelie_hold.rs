//! The wheelie's hold at rest from a perturbed static wheelie, and the designs it runs:
//! shared by `tests/wheelie_balance.rs` and `examples/wheelie_tables.rs`.

use draisine_behaviours::wheelie::balance::WheelieBalance;
use draisine_behaviours::wheelie::hold::WheelieHold;
use draisine_engine::{Behaviour, Plant, Reference};
use draisine_sim::wheelie::model::{join, q};
use draisine_sim::wheelie::{Contact, WheelieModel, WheeliePlant};

/// The wheelie's design on the nominal plant (balancer mass at the centre, roll axis
/// 60° up, tyre scrub on).
pub fn balance() -> WheelieBalance {
    WheelieBalance::nominal(WheelieModel::nominal()).expect("design")
}

/// The robot with the balancer's mass out (Table 2.1's balancer): where the balancer
/// moves weight, so the geometric phase of a swing is large.
pub fn mass_out() -> WheelieModel {
    let w = draisine_sim::wheelie::WheelieParams {
        balancer_shift_m: 0.25,
        ..draisine_sim::wheelie::WheelieParams::default()
    };
    WheelieModel::new(&draisine_sim::params::ModelParams::thesis(), &w)
}

/// Run the hold behaviour on the plant from the static wheelie plus a perturbation;
/// returns the largest pitch error after `settle_s`, the final pitch error and the
/// largest roll, rad.
pub fn hold_from(d_psi: f64, d_alpha: f64, seconds: f64, settle_s: f64) -> (f64, f64, f64) {
    hold_with(balance(), d_psi, d_alpha, seconds, settle_s)
}

/// [`hold_from`] with the balance design `b`.
pub fn hold_with(
    b: WheelieBalance,
    d_psi: f64,
    d_alpha: f64,
    seconds: f64,
    settle_s: f64,
) -> (f64, f64, f64) {
    let (mut q0, _) = b.model.static_wheelie(0.0, b.beta2_0).expect("equilibrium");
    let psi_ref = q0[q::PSI];
    q0[q::PSI] += d_psi;
    q0[q::ALPHA] += d_alpha;
    let mut plant = WheeliePlant::new(b.model, join(&q0, &[0.0; 6]), Contact::RearOnly);
    let mut hold = WheelieHold::new(b);
    let dt = 1e-3;
    let obs = plant.observe();
    hold.reset(&obs);
    let reference = Reference::default();
    let (mut worst, mut roll) = (0.0f64, 0.0f64);
    let n = (seconds / dt) as usize;
    for i in 0..n {
        let obs = plant.observe();
        if obs.front_contact {
            // The wheelie was lost: report it as a roll beyond any limit.
            return (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        }
        if i as f64 * dt >= settle_s {
            worst = worst.max((obs.pitch - psi_ref).abs());
        }
        roll = roll.max(obs.alpha.abs());
        let cmd = hold.update(&obs, &reference, dt);
        plant.actuate(&cmd);
        plant.advance(dt).expect("advances");
    }
    let last = (plant.observe().pitch - psi_ref).abs();
    (worst, last, roll)
}
