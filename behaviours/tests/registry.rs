//! The registry builds the behaviours a mission asks for, and they balance the robot.

mod common;
use common::*;
use draisine_behaviours::Registry;
use draisine_behaviours::closed_loop::{RunSetup, run};
use draisine_engine::Reference;
use draisine_engine::limits::Limits;
use draisine_engine::registry::{
    BalanceKind, BalanceSpec, BehaviourRegistry, BehaviourSpec, BuildContext, Controller,
};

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
