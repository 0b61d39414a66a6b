//! The registry builds the behaviours a mission asks for, and they balance the robot.

mod common;
use common::*;
use draisine_behaviours::Registry;
use draisine_behaviours::closed_loop::{RunSetup, run};
use draisine_engine::Reference;
use draisine_engine::limits::Limits;
use draisine_engine::mission::spec::{BalanceKind, BalanceSpec, BehaviourSpec, Controller};
use draisine_engine::registry::{BehaviourRegistry, BuildContext};

fn ctx_limits() -> Limits {
    let _ = robot();
    Limits::default()
}

#[test]
fn stationary_specs_build_and_balance() {
    let r = robot();
    let g = gains();
    let reg = Registry::new(&r, g.clone());
    let limits = ctx_limits();
    let ctx = BuildContext {
        mode: "hold",
        dt: 1e-3,
        limits: &limits,
    };
    for (kind, controller) in [
        (BalanceKind::Balancer, Controller::OutputZeroing),
        (BalanceKind::Balancer, Controller::Lqr),
        (BalanceKind::Switching, Controller::OutputZeroing),
    ] {
        let spec = BehaviourSpec::Stationary {
            balance: BalanceSpec {
                kind,
                controller,
                gamma: 0.0,
            },
        };
        let mut b = reg.build(&spec, &ctx).expect("builds");
        // The engine's runtime sends 0 on channels no behaviour drives: every balance
        // behaviour must hold the linear motor itself.
        assert!(
            b.drives().contains(draisine_engine::Channels::SHIFT),
            "{kind:?} {controller:?}"
        );
        let setup = RunSetup::standstill(&r, deg(1.0), 5.0);
        let t = run(&r, &g, &setup, b.as_mut(), &mut |_, _| Reference::default()).expect("runs");
        let last = t.last().expect("samples");
        assert!(
            t.upright() && last.alpha.abs() < deg(0.2),
            "{kind:?} {controller:?}: {last:?}"
        );
    }
    let lqr_flywheel = BehaviourSpec::Stationary {
        balance: BalanceSpec {
            kind: BalanceKind::Flywheel,
            controller: Controller::Lqr,
            gamma: 0.0,
        },
    };
    let err = reg.build(&lqr_flywheel, &ctx).err().expect("refused");
    assert!(err.contains("LQR"), "{err}");
}

#[test]
fn track_spec_builds_and_tracks() {
    use draisine_engine::mission::path::{Path, Pose, Shape, SpeedProfile};
    use draisine_sim::Configuration;
    use draisine_sim::full::{Locks, ix};
    let r = robot();
    let g = gains();
    let reg = Registry::new(&r, g.clone());
    let limits = ctx_limits();
    let ctx = BuildContext {
        mode: "go",
        dt: 1e-3,
        limits: &limits,
    };
    let path = std::sync::Arc::new(
        Path::new(&Shape::Straight { length: 30.0 }, Pose::default()).expect("path"),
    );
    let spec = BehaviourSpec::Track {
        balance: BalanceSpec {
            kind: BalanceKind::Balancer,
            controller: Controller::OutputZeroing,
            gamma: 1.0,
        },
        path,
        profile: SpeedProfile::constant(2.0, 30.0),
    };
    let mut b = reg.build(&spec, &ctx).expect("builds");
    let mut setup = RunSetup::standstill(&r, 0.0, 16.0);
    setup.configuration = Configuration::Full(Locks::default());
    setup.x0[ix::V_R] = 2.0;
    let t = run(&r, &g, &setup, b.as_mut(), &mut |_, _| Reference::default()).expect("runs");
    assert!(t.upright());
    // 30 m at 2 m/s: the segment is done within the 16 s.
    assert!(b.status().segment_done, "{:?}", b.status());
    assert!(reg.envelope().max_curvature_per_m <= 0.5);
}

#[test]
fn wheelie_specs_build_the_phases_and_the_envelope_holds_the_tested_turns() {
    use draisine_behaviours::wheelie::check::TurnEnvelope;
    use draisine_engine::mission::path::Turn;
    use draisine_engine::mission::spec::WheeliePhase;
    use draisine_engine::{Channels, Plant};
    use draisine_sim::wheelie::{WheelieModel, WheeliePlant};
    let r = robot();
    let reg = Registry::new(&r, gains());
    let limits = ctx_limits();
    let ctx = BuildContext {
        mode: "about.lift",
        dt: 1e-3,
        limits: &limits,
    };
    let spec = |phase| BehaviourSpec::Wheelie {
        balance: BalanceSpec::default(),
        phase,
        angle_rad: std::f64::consts::PI,
        turn: Turn::Left,
        speed_m_s: 1.0,
    };
    for phase in [WheeliePhase::Lift, WheeliePhase::Turn, WheeliePhase::Land] {
        let b = reg.build(&spec(phase), &ctx).expect("builds");
        assert!(b.drives().contains(Channels::TAU_B2), "{phase:?}");
        assert!(b.drives().contains(Channels::F_R) && b.drives().contains(Channels::TAU_B));
    }
    // The lift mode's behaviour lifts the front wheel on the wheelie plant (the mode
    // ends there, on `front_wheel_lifted`).
    let mut lift = reg.build(&spec(WheeliePhase::Lift), &ctx).expect("builds");
    let mut plant = WheeliePlant::riding(WheelieModel::nominal(), 1.0, 0.0);
    lift.reset(&plant.observe());
    let mut lifted = false;
    for _ in 0..200 {
        let obs = plant.observe();
        lifted |= !obs.front_contact;
        let c = lift.update(&obs, &Reference::default(), 1e-3);
        plant.actuate(&c);
        plant.advance(1e-3).expect("advances");
    }
    assert!(lifted);
    // The envelope: TurnEnvelope::TESTED, what passes through the sensors as `draisine
    // sim` runs it (the 1° hop and the narrow alley's U-turn at 1 m/s, not the turns
    // between; docs/wheelie.md §5.1), with the lift's measured roll-out for the plan.
    let e = reg.envelope();
    assert_eq!(e.max_wheelie_angle_rad, TurnEnvelope::TESTED.angle_max_rad);
    assert_eq!(e.max_wheelie_angle_rad, std::f64::consts::PI);
    let (lo, hi) = e.wheelie_angle_gap_rad;
    assert!((lo.to_degrees() - 1.0).abs() < 1e-9 && (hi.to_degrees() - 175.0).abs() < 1e-9);
    assert_eq!(e.wheelie_run_out_m, 24.5);
    assert_eq!(e.max_wheelie_speed_m_s, 1.0);
    assert_eq!(e.min_wheelie_speed_m_s, 1.0);
}
