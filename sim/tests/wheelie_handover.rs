//! The wheelie handover of `SimPlant` (sim/src/plant.rs, "The wheelie handover"): the
//! state goes to the wheelie plant on the first tick after a wheelie mode is entered
//! (`Plant::enter_mode`, as the engine's runner calls it) and comes back on the first
//! tick with the front wheel down after another mode is entered. Open-loop inputs only (the controllers are
//! in draisine-behaviours; the closed loop through the engine is `tests/wheelie_sim.rs`
//! of the draisine crate). Numbers: the robot file (`missions/robots/passol.ron`), its
//! wheelie section (`passol-wheelie.ron` = `WheelieParams::default()`) and the
//! derivations stated in each test.

use draisine_engine::scenario::{Scenario, ScenarioItem, Trigger};
use draisine_engine::{Command, Measurement, Observation, Plant, PlantConfig};
use draisine_sim::full::{FullModel, ix};
use draisine_sim::robot::{Robot, load_str};
use draisine_sim::wheelie::model::split;
use draisine_sim::wheelie::{ContactEvent, WheelieParams};
use draisine_sim::{Configuration, ObservationSource, SimOptions, SimPlant};

const DT: f64 = 1e-3;

// The project's counting allocator: it counts the allocations of the threads that
// arm it, so the other tests, on threads of their own, do not count.
#[path = "../../engine/tests/common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{ALLOCATIONS, ARMED};
use std::sync::atomic::Ordering;

fn passol() -> Robot {
    load_str(
        include_str!("../../missions/robots/passol.ron"),
        "passol.ron",
    )
    .expect("passol.ron loads")
}

/// Riding straight at `v` m/s from (1, 2) on heading 0.3 rad, upright, the balancer's
/// mass at the centre (0 m: the flywheel "centre" of passol.ron, the wheelie section's
/// `balancer_shift_m`).
fn riding(v: f64, seed: u64, wheelie: bool) -> SimPlant {
    riding_in(v, seed, wheelie, Vec::new())
}

/// [`riding`] with these scenario items.
fn riding_in(v: f64, seed: u64, wheelie: bool, items: Vec<ScenarioItem>) -> SimPlant {
    riding_robot(&passol(), v, seed, wheelie, items)
}

/// [`riding_in`] on another robot.
fn riding_robot(
    robot: &Robot,
    v: f64,
    seed: u64,
    wheelie: bool,
    items: Vec<ScenarioItem>,
) -> SimPlant {
    let p = SimPlant::new(
        robot,
        &Scenario { items },
        SimOptions {
            seed,
            ..SimOptions::default()
        },
        ObservationSource::PerfectState,
    );
    let mut p = if wheelie {
        p.with_wheelie(&WheelieParams::default())
    } else {
        p
    };
    let mut x = [0.0; 10];
    x[ix::V_R] = v;
    x[ix::X] = 1.0;
    x[ix::Y] = 2.0;
    x[ix::THETA] = 0.3;
    p.set_state(x, 0.0);
    p
}

/// The plant configuration of a wheelie mode.
const WHEELIE: PlantConfig = PlantConfig { wheelie: true };
/// The plant configuration of every other mode.
const RIDING: PlantConfig = PlantConfig { wheelie: false };

/// The command of a wheelie mode's tick: the rear wheel force `f_r`, nothing else.
fn wheelie_command(f_r: f64) -> Command {
    Command {
        f_r,
        ..Command::default()
    }
}

fn tick(p: &mut SimPlant, c: &Command) {
    p.actuate(c);
    if let Err(e) = p.advance(DT) {
        panic!("advance: {e}");
    }
}

/// The full model's kinetic energy at the plant's state: its energy less that of the
/// same configuration at rest, J.
fn full_kinetic(p: &SimPlant) -> f64 {
    let m = FullModel::new(p.params());
    let x = *p.state();
    let mut rest = x;
    for i in [ix::ALPHA_DOT, ix::BETA_DOT, ix::SIGMA_DOT, ix::V_R] {
        rest[i] = 0.0;
    }
    m.energy(&x) - m.energy(&rest)
}

/// The wheelie plant's `(T, V)`, J.
fn wheelie_energy(p: &SimPlant) -> (f64, f64) {
    let wp = p.wheelie_plant().expect("in the wheelie");
    let (q, u) = split(wp.state());
    wp.model().energy(&q, &u)
}

/// Position, heading, speed and roll jump by no more than one tick's motion at either
/// handover; the kinetic energy gains exactly the rear wheel's spin energy
/// `½ I_w (v/r)²` on the way in (the full model (2.26) has no wheel inertia) and loses it
/// on the way out; riding on both wheels with no input the wheelie plant conserves
/// `T + V` (no scrub while the front tyre holds the yaw).
#[test]
fn riding_in_and_out_is_continuous_and_only_the_wheel_spin_energy_changes() {
    let v = 1.0;
    // Frictionless, for the energy: passol.ron's rolling resistance would take
    // c_rr g = 0.098 m/s² off the coast on both wheels.
    let mut robot = passol();
    robot.wheels.rolling_resistance = 0.0;
    let mut p = riding_robot(&robot, v, 1, true, Vec::new());
    let before = p.truth();
    let t_full = full_kinetic(&p);
    // (2.26) with the steering straight and everything upright at rest: ½ (m + m_b) v².
    let m_tot = 51.2 + 10.39;
    assert!((t_full - 0.5 * m_tot * v * v).abs() < 1e-9, "{t_full}");
    p.enter_mode(&WHEELIE);
    tick(&mut p, &wheelie_command(0.0));
    assert!(p.in_wheelie());
    let after = p.truth();
    continuous(&before, &after, v);
    assert!(after.front_contact && after.pitch == 0.0 && after.beta2 == 0.0);
    let w = WheelieParams::default();
    let spin = 0.5 * w.wheel_spin_inertia_kg_m2 * (v / w.wheel_radius_m).powi(2);
    let (t_w, v_w) = wheelie_energy(&p);
    assert!(
        (t_w - t_full - spin).abs() < 1e-9 * t_full,
        "T wheelie {t_w}, full {t_full}, wheel spin {spin}"
    );
    for _ in 0..1000 {
        tick(&mut p, &wheelie_command(0.0));
    }
    let (t_1, v_1) = wheelie_energy(&p);
    // Dormand–Prince at rtol 1e-8 over 1 s.
    assert!(((t_1 + v_1) - (t_w + v_w)).abs() < 1e-6 * (t_w + v_w));
    let before = p.truth();
    p.enter_mode(&RIDING);
    tick(&mut p, &Command::default());
    assert!(!p.in_wheelie());
    let after = p.truth();
    continuous(&before, &after, v);
    assert!((full_kinetic(&p) - t_full).abs() < 1e-6 * t_full);
    // 1 s at 1 m/s along heading 0.3 rad, plus the two ticks.
    let d = 1.002 * v;
    assert!(
        (after.x - (1.0 + d * 0.3f64.cos())).abs() < 1e-6,
        "{}",
        after.x
    );
    assert!(
        (after.y - (2.0 + d * 0.3f64.sin())).abs() < 1e-6,
        "{}",
        after.y
    );
}

fn continuous(a: &Observation, b: &Observation, v: f64) {
    let step = v * DT * 1.0001;
    assert!((b.x - a.x).hypot(b.y - a.y) <= step, "{a:?} -> {b:?}");
    assert!((b.theta - a.theta).abs() < 1e-9, "{a:?} -> {b:?}");
    assert!((b.v_r - a.v_r).abs() < 1e-6, "{a:?} -> {b:?}");
    assert!((b.alpha - a.alpha).abs() < 1e-9, "{a:?} -> {b:?}");
}

/// What one open-loop hop showed: the observations and measurements of every tick.
struct Hop {
    obs: Vec<Observation>,
    meas: Vec<Measurement>,
    events: Vec<ContactEvent>,
    t_entry: f64,
}

/// At 1 m/s: 1 s of riding, then a wheelie mode with the rear wheel force at its limit
/// (480 N, above the 456 N the lift-off needs: docs/wheelie.md) for 0.25 s, then none
/// until the front wheel is down, then 1 s of riding again.
fn hop(seed: u64) -> Hop {
    let mut p = riding(1.0, seed, true);
    let mut h = Hop {
        obs: Vec::new(),
        meas: Vec::new(),
        events: Vec::new(),
        t_entry: 0.0,
    };
    let record = |p: &mut SimPlant, h: &mut Hop| {
        h.obs.push(p.observe());
        h.meas.push(*p.measurement());
    };
    for _ in 0..1000 {
        tick(&mut p, &Command::default());
        record(&mut p, &mut h);
    }
    h.t_entry = p.time();
    p.enter_mode(&WHEELIE);
    for _ in 0..250 {
        tick(&mut p, &wheelie_command(480.0));
        record(&mut p, &mut h);
    }
    for _ in 0..5000 {
        tick(&mut p, &wheelie_command(0.0));
        record(&mut p, &mut h);
        if p.observe().front_contact {
            break;
        }
    }
    p.enter_mode(&RIDING);
    for _ in 0..1000 {
        tick(&mut p, &Command::default());
        record(&mut p, &mut h);
    }
    assert!(!p.in_wheelie());
    h.events = p.wheelie_events().collect();
    h
}

/// The lift-off and the landing are the wheelie plant's events, in run time; the
/// observation's `front_contact` (what the engine's `front_wheel_lifted` and `landed`
/// are edges of) is false exactly between them, and the contact switch the sensors
/// report follows it; the landing loses energy (a plastic impact, docs/wheelie.md §1).
#[test]
fn a_hop_flags_the_front_contact_between_the_lift_off_and_the_landing() {
    let h = hop(3);
    let [
        ContactEvent::LiftOff { t_s: t_up },
        ContactEvent::Landing {
            t_s: t_down,
            normal_impulse_ns,
            energy_loss_j,
        },
    ] = h.events[..]
    else {
        panic!("{:?}", h.events);
    };
    // 480 N > 456 N: the front normal force is negative at once, so the wheel lifts at
    // the start of the first wheelie tick (sim/src/wheelie/plant.rs).
    assert!((t_up - h.t_entry).abs() < 1e-9, "{t_up} vs {}", h.t_entry);
    assert!(t_down > t_up + 0.25, "{t_down}");
    assert!(normal_impulse_ns > 0.0 && energy_loss_j > 0.0);
    let mut max_pitch = 0.0f64;
    for (o, m) in h.obs.iter().zip(&h.meas) {
        let up = o.t_s > t_up && o.t_s <= t_down;
        assert_eq!(!o.front_contact, up, "t = {}", o.t_s);
        assert_eq!(m.front_contact, o.front_contact, "t = {}", o.t_s);
        assert!(up || o.pitch == 0.0);
        max_pitch = max_pitch.max(o.pitch);
    }
    assert!(max_pitch > 1f64.to_radians(), "{}", max_pitch.to_degrees());
}

/// The IMU measures the wheelie's pitch and pitch rate: each sample within the robot
/// file's bias plus four standard deviations of its noise (angle 0.1° + 4 × 0.05°, rate
/// 0.2°/s + 4 × 0.1°/s) of the truth 2 ms (its latency) earlier.
#[test]
fn the_imu_measures_the_pitch_in_the_wheelie() {
    let h = hop(5);
    let lag = 2; // ticks of 1 ms
    let mut checked = 0;
    for k in lag..h.obs.len() {
        let (m, late) = (&h.meas[k], &h.obs[k - lag]);
        // The first IMU sample after an edge may be older than `late`: skip 2 ms there.
        if h.obs[k - lag].front_contact == h.obs[k].front_contact && m.health.imu_age_s < 3e-3 {
            let a = (m.imu_pitch - late.pitch).abs();
            let r = (m.imu_pitch_rate - late.pitch_dot).abs();
            if a < 0.3f64.to_radians() && r < 0.6f64.to_radians() {
                checked += 1;
            } else if (h.meas[k - 1].t_s - m.t_s).abs() > 0.0 {
                // A sample repeated from the tick before (500 Hz IMU, 1 kHz ticks) may
                // lag one tick more.
                let late = &h.obs[k - lag - 1];
                assert!(
                    (m.imu_pitch - late.pitch).abs() < 0.3f64.to_radians()
                        && (m.imu_pitch_rate - late.pitch_dot).abs() < 0.6f64.to_radians(),
                    "t = {}: {m:?} vs {late:?}",
                    m.t_s
                );
                checked += 1;
            }
        }
    }
    assert!(checked > h.obs.len() / 2, "{checked} of {}", h.obs.len());
}

/// The same seed gives the same hop bit for bit (observations, sensor noise, events);
/// another seed changes the measurements (the noise) and not the true motion.
#[test]
fn the_same_seed_gives_the_same_hop_bit_for_bit() {
    let (a, b, c) = (hop(11), hop(11), hop(12));
    assert_eq!(a.obs, b.obs);
    assert_eq!(a.meas, b.meas);
    assert_eq!(a.events, b.events);
    assert_ne!(a.meas, c.meas);
    assert_eq!(a.events, c.events);
}

/// A handover with the balancer's mass out (where `SimPlant::new` puts it) is refused
/// with a run error that says why; so is one on a plant without a wheelie section and
/// one from a standing-only configuration.
#[test]
fn the_handover_is_refused_with_the_reason() {
    let robot = passol();
    let mut out = SimPlant::new(
        &robot,
        &Scenario::default(),
        SimOptions::default(),
        ObservationSource::PerfectState,
    )
    .with_wheelie(&WheelieParams::default());
    out.enter_mode(&WHEELIE);
    out.actuate(&wheelie_command(0.0));
    let e = out.advance(DT).expect_err("mass out").to_string();
    assert!(
        e.contains("wheelie handover refused") && e.contains("0.250 m from the joint"),
        "{e}"
    );
    let mut none = riding(1.0, 0, false);
    none.enter_mode(&WHEELIE);
    none.actuate(&wheelie_command(0.0));
    let e = none.advance(DT).expect_err("no section").to_string();
    assert!(e.contains("no wheelie section"), "{e}");
    let mut standing = riding(0.0, 0, true);
    standing.set_configuration(Configuration::BalancerOnly);
    standing.enter_mode(&WHEELIE);
    standing.actuate(&wheelie_command(0.0));
    let e = standing.advance(DT).expect_err("standing").to_string();
    assert!(e.contains("BalancerOnly"), "{e}");
}

/// Nothing allocates in a tick through the wheelie: the handover in, the lift-off, the
/// flight, the landing and the handover out (the wheelie plant lives in the `SimPlant`).
#[test]
fn wheelie_ticks_do_not_allocate() {
    let mut p = riding(1.0, 2, true);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    ARMED.with(|a| a.set(true));
    let mut mode = RIDING;
    for k in 0..3000 {
        let (config, c) = match k {
            0..250 => (WHEELIE, wheelie_command(480.0)),
            _ if p.in_wheelie() && !p.observe().front_contact => (WHEELIE, wheelie_command(0.0)),
            _ if k < 2000 => (WHEELIE, wheelie_command(0.0)),
            _ => (RIDING, Command::default()),
        };
        if config != mode {
            mode = config;
            p.enter_mode(&mode);
        }
        tick(&mut p, &c);
    }
    ARMED.with(|a| a.set(false));
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert!(!p.in_wheelie());
    assert_eq!(p.wheelie_events().count(), 2);
    assert_eq!(after - before, 0);
}

/// The generalised roll momentum `(M u)_alpha` of the wheelie plant's state, N·m·s, and
/// the other free rows' momenta with both wheels down (wheel, both balancer axes).
fn momenta(p: &SimPlant) -> (f64, [f64; 3]) {
    let wp = p.wheelie_plant().expect("in the wheelie");
    let (q, u) = split(wp.state());
    let pm = wp.model().mass_matrix(&q) * nalgebra::Vector6::from_column_slice(&u);
    (pm[1], [pm[3], pm[4], pm[5]])
}

/// A push in the wheelie changes the roll's generalised momentum by its impulse moment
/// (2 N·s at 0.8 m: 1.6 N·m·s, upright so `cos(alpha)` = 1) and leaves the other free
/// rows' momenta as they were (impulse–momentum; the tick's own motion upright at rest
/// adds gravity's moment over 1 ms of a roll that starts at 0: below 1e-3 of it).
#[test]
fn a_push_in_the_wheelie_changes_the_roll_momentum_by_its_impulse() {
    let items = vec![ScenarioItem::Push {
        at: Trigger::AtTime(0.0105),
        impulse_n_s: 2.0,
        height_m: 0.8,
    }];
    let mut p = riding_in(0.0, 1, true, items);
    p.enter_mode(&WHEELIE);
    for _ in 0..10 {
        tick(&mut p, &wheelie_command(0.0));
    }
    // The push fires in the tick whose start is the first at or after 10.5 ms.
    let (mut a0, mut r0) = momenta(&p);
    assert_eq!(a0, 0.0);
    let (mut a1, mut r1) = (a0, r0);
    for _ in 0..3 {
        (a0, r0) = (a1, r1);
        tick(&mut p, &wheelie_command(0.0));
        (a1, r1) = momenta(&p);
        if a1 != a0 {
            break;
        }
    }
    assert!((a1 - a0 - 1.6).abs() < 1.6e-3, "{a0} -> {a1}");
    for (x, y) in r0.iter().zip(&r1) {
        assert!((x - y).abs() < 1e-3, "{r0:?} -> {r1:?}");
    }
    assert!(p.truth().alpha_dot > 0.0);
}

/// A steady wind of 5 N·m on the wheelie (both wheels down, upright at rest) adds 5 N·m·s
/// of roll momentum per second: over 20 ms, 0.1 N·m·s, to 2 % (gravity's moment grows
/// with the roll it starts, 0.3 % of it by then).
#[test]
fn wind_in_the_wheelie_adds_its_torque_to_the_roll_momentum() {
    let items = vec![ScenarioItem::Wind {
        mean_nm: 5.0,
        gust_std_nm: 0.0,
        from_s: 0.0,
        until_s: f64::INFINITY,
    }];
    let mut p = riding_in(0.0, 1, true, items);
    p.enter_mode(&WHEELIE);
    tick(&mut p, &wheelie_command(0.0));
    let (a0, _) = momenta(&p);
    for _ in 0..20 {
        tick(&mut p, &wheelie_command(0.0));
    }
    let (a1, _) = momenta(&p);
    assert!(((a1 - a0) - 0.1).abs() < 2e-3, "{}", a1 - a0);
}
