//! Standstill balance with the plant's parameters at the ends of Table 2.1's ranges while
//! the controller keeps the nominal ones (issue 3).

mod common;
use common::*;
use draisine_behaviours::closed_loop::{RunSetup, run};
use draisine_behaviours::flywheel::{FlywheelBalance, ShiftPolicy};
use draisine_behaviours::model::{BalancerGeometry, DesignParams};
use draisine_engine::Reference;
use draisine_sim::robot::{Param, Robot};

/// Which end of a parameter's range.
#[derive(Clone, Copy, Debug)]
enum End {
    Lo,
    Hi,
}

fn set(p: &mut Param, end: End) {
    let (lo, hi) = p.bounds();
    p.value = match end {
        End::Lo => lo,
        End::Hi => hi,
    };
}

/// A plant robot with (m, h, l, m_b, h_b, I_b) at the given ends.
fn corner(ends: [End; 6]) -> Robot {
    let mut r = robot();
    let p = &mut r.params;
    for (param, end) in [
        &mut p.m, &mut p.h, &mut p.l, &mut p.m_b, &mut p.h_b, &mut p.i_b,
    ]
    .into_iter()
    .zip(ends)
    {
        set(param, end);
    }
    r
}

/// The outcome of a standstill run from 1°.
#[derive(Debug, PartialEq)]
enum Outcome {
    /// Inside |alpha| < 0.2° from `settle_s` ≤ 3 s on.
    Holds { settle_s: f64 },
    /// Upright at the end but slower than 3 s into the 0.2° band.
    Slow { settle_s: f64 },
    /// Fell (roll beyond 60°) at this time.
    Falls { at_s: f64 },
}

fn outcome(plant: &Robot) -> (Outcome, f64) {
    let nominal = robot();
    let g = gains();
    let p = DesignParams::from_robot(&nominal);
    let geo = BalancerGeometry::from_robot(&nominal, &p);
    let mut b = FlywheelBalance::new(
        p,
        geo,
        &g.output_zeroing,
        &g.flywheel,
        ShiftPolicy::Balancer,
    );
    let setup = RunSetup::standstill(plant, deg(1.0), 8.0);
    let t = run(plant, &g, &setup, &mut b, &mut |_, _| Reference::default()).expect("runs");
    let tau = t.peak(0.0, |s| s.applied.tau_b);
    if let Some(at_s) = t.fell_at_s {
        return (Outcome::Falls { at_s }, tau);
    }
    let settle_s = t.settle_time(deg(0.2), |s| s.truth.alpha);
    if settle_s <= 3.0 {
        (Outcome::Holds { settle_s }, tau)
    } else {
        (Outcome::Slow { settle_s }, tau)
    }
}

fn single(which: usize, end: End) -> Robot {
    let mut r = robot();
    let p = &mut r.params;
    let params = [
        &mut p.m, &mut p.h, &mut p.l, &mut p.m_b, &mut p.h_b, &mut p.i_b,
    ];
    for (i, param) in params.into_iter().enumerate() {
        if i == which {
            set(param, end);
        }
    }
    r
}

const NAMES: [&str; 6] = ["m", "h", "l", "m_b", "h_b", "I_b"];

/// The kind of an outcome, for the table of expected results.
fn kind(o: &Outcome) -> &'static str {
    match o {
        Outcome::Holds { .. } => "holds",
        Outcome::Slow { .. } => "slow",
        Outcome::Falls { .. } => "falls",
    }
}

/// One parameter at a time at either end of its range (the others nominal), the
/// controller nominal. What we measured (and the test holds the law to): the model-based
/// chain law tolerates the balancer's inertia and the joint height, but not ±30 % of the
/// frame's mass or height or of the balancer's mass or arm: it cancels the gravity terms
/// (`G_alpha` ≈ 300 N·m/rad) with the nominal model, so a 30 % error leaves an uncancelled
/// unstable term the 80 N·m limit cannot overcome ("falls"), or an equilibrium the law
/// holds off upright ("slow": upright, but not inside 0.2° within 3 s).
#[test]
fn table_2_1_single_parameter_ends() {
    use End::*;
    // "fails": slow or falls. Which of the two is marginal (it changed with the last
    // digits of the plant's arithmetic), so the test names the failure without pinning it.
    let expected = [
        (0, Lo, "fails"),
        (0, Hi, "fails"),
        (1, Lo, "fails"),
        (1, Hi, "fails"),
        (2, Lo, "fails"),
        (2, Hi, "holds"),
        (3, Lo, "fails"),
        (3, Hi, "fails"),
        (4, Lo, "fails"),
        (4, Hi, "fails"),
        (5, Lo, "holds"),
        (5, Hi, "holds"),
    ];
    let mut mismatches = Vec::new();
    for (which, end, want) in expected {
        let (o, tau) = outcome(&single(which, end));
        eprintln!("{} {end:?}: {o:?}, peak tau_b {tau:.1} N·m", NAMES[which]);
        let got = if kind(&o) == "holds" {
            "holds"
        } else {
            "fails"
        };
        if got != want {
            mismatches.push(format!("{} {end:?}: {o:?}, expected {want}", NAMES[which]));
        }
    }
    assert!(mismatches.is_empty(), "{mismatches:#?}");
}

/// Everything at once at the ends of Table 2.1: the extreme corners. None holds: the
/// uniform corners stay up off upright ("slow"), the lopsided two fall.
#[test]
fn table_2_1_corners() {
    use End::*;
    let corners = [
        ("all low", [Lo, Lo, Lo, Lo, Lo, Lo], "slow"),
        ("all high", [Hi, Hi, Hi, Hi, Hi, Hi], "slow"),
        // The lopsided corners: the balancer is too weak (or too strong) for the frame.
        (
            "heavy high frame, light short balancer",
            [Hi, Hi, Hi, Lo, Lo, Lo],
            "falls",
        ),
        (
            "light low frame, heavy long balancer",
            [Lo, Lo, Lo, Hi, Hi, Hi],
            "falls",
        ),
    ];
    for (name, ends, want) in corners {
        let (o, tau) = outcome(&corner(ends));
        eprintln!("{name}: {o:?}, peak tau_b {tau:.1} N·m");
        assert_eq!(kind(&o), want, "{name}: {o:?}");
    }
}
