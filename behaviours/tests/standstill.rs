//! Standstill balance on the simulator (issue 3's "done means"): RK4 at 1 kHz, the robot
//! file's torque limits, IMU noise and bias through the estimator.

mod common;
use common::*;
use draisine_behaviours::balance::{LqrBalance, OutputZeroingBalance};
use draisine_behaviours::closed_loop::{RunSetup, run};
use draisine_engine::Reference;

/// Issue 3: from alpha0 = 1°, |alpha| < 0.2° within 3 s, balancer back within 2°,
/// torques inside the limits.
#[test]
fn output_zeroing_from_one_degree() {
    let (r, p, geo) = design();
    let g = gains();
    let mut b = OutputZeroingBalance::with_geometry(p, geo, &g.output_zeroing);
    let setup = RunSetup::standstill(&r, deg(1.0), 6.0);
    let trace = run(&r, &g, &setup, &mut b, &mut |_, _| Reference::default()).expect("runs");
    assert!(trace.upright());
    let settle = trace.settle_time(deg(0.2), |s| s.truth.alpha);
    let peak_tau = trace.peak(0.0, |s| s.applied.tau_b);
    let peak_alpha = trace.peak(0.0, |s| s.truth.alpha);
    let peak_beta = trace.peak(0.0, |s| s.truth.beta);
    let last = trace.last().expect("samples");
    eprintln!(
        "output zeroing 1°: settle {settle:.2} s, peak tau_b {peak_tau:.1} N·m, peak alpha {:.2}°, peak beta {:.1}°, final alpha {:.3}°, beta {:.3}°",
        peak_alpha.to_degrees(),
        peak_beta.to_degrees(),
        last.alpha.to_degrees(),
        last.beta.to_degrees()
    );
    assert!(settle <= 3.0, "settles in {settle} s");
    assert!(last.beta.abs() < deg(2.0));
    assert!(peak_tau <= r.limits.tau_b_max);
}

#[test]
fn lqr_from_one_degree() {
    let (r, p, _) = design();
    let g = gains();
    let mut b = LqrBalance::new(p, &g.lqr, &g.output_zeroing).expect("lqr");
    let setup = RunSetup::standstill(&r, deg(1.0), 6.0);
    let trace = run(&r, &g, &setup, &mut b, &mut |_, _| Reference::default()).expect("runs");
    assert!(trace.upright());
    let settle = trace.settle_time(deg(0.2), |s| s.truth.alpha);
    let peak_tau = trace.peak(0.0, |s| s.applied.tau_b);
    let last = trace.last().expect("samples");
    eprintln!(
        "lqr 1°: settle {settle:.2} s, peak tau_b {peak_tau:.1} N·m, peak alpha {:.2}°, peak beta {:.1}°, final alpha {:.3}°",
        trace.peak(0.0, |s| s.truth.alpha).to_degrees(),
        trace.peak(0.0, |s| s.truth.beta).to_degrees(),
        last.alpha.to_degrees()
    );
    assert!(settle <= 3.0);
}

/// A behaviour that sees the roll `offset` too high (an IMU roll bias).
struct Biased<B: draisine_engine::Behaviour>(B, f64);
impl<B: draisine_engine::Behaviour> draisine_engine::Behaviour for Biased<B> {
    fn name(&self) -> &str {
        "biased"
    }
    fn drives(&self) -> draisine_engine::Channels {
        self.0.drives()
    }
    fn reset(&mut self, o: &draisine_engine::Observation) {
        self.0.reset(o)
    }
    fn update(
        &mut self,
        o: &draisine_engine::Observation,
        r: &Reference,
        dt: f64,
    ) -> draisine_engine::Command {
        let mut o2 = *o;
        o2.alpha += self.1;
        self.0.update(&o2, r, dt)
    }
}

/// The roll-bias observer (balance module docs): with the true state plus a 0.3° roll
/// offset, the law without the observer settles off upright by about 10× the offset
/// (k2 G_alpha / (k0 M11) along G = 0); with it the robot ends within 0.05° of upright.
#[test]
fn roll_bias_observer_removes_imu_bias() {
    let (r, p, geo) = design();
    let mut g = gains();
    let mut finals = Vec::new();
    for observer in [0.0, g.output_zeroing.bias_observer_omega] {
        g.output_zeroing.bias_observer_omega = observer;
        let inner = OutputZeroingBalance::with_geometry(p, geo, &g.output_zeroing);
        let mut b = Biased(inner, deg(0.3));
        let mut setup = RunSetup::standstill(&r, deg(1.0), 10.0);
        setup.use_estimator = false;
        let t = run(&r, &g, &setup, &mut b, &mut |_, _| Reference::default()).expect("runs");
        let a = t.last().expect("samples").alpha;
        eprintln!(
            "observer {observer} rad/s: final alpha {:.3}°",
            a.to_degrees()
        );
        finals.push(a.abs());
    }
    assert!(
        finals[0] > deg(1.0),
        "without the observer: {}",
        finals[0].to_degrees()
    );
    assert!(
        finals[1] < deg(0.05),
        "with the observer: {}",
        finals[1].to_degrees()
    );
}

/// CONTROL-NOTES' hard limit: statically the balancer holds a lean only up to
/// asin(m_b h_b / (m h + m_b l)) ≈ 4.6°. A 3° set-point is held (the arm at the static
/// angle of `G = 0`); an 8° set-point is clamped inside the limit (less the table's margin).
#[test]
fn held_lean_respects_static_limit() {
    use draisine_behaviours::model::DesignModel;
    let (r, p, geo) = design();
    let g = gains();
    let limit = p.static_lean_limit();
    assert!((limit.to_degrees() - 4.59).abs() < 0.01);
    for (ask, expect) in [(3.0, deg(3.0)), (8.0, limit - g.output_zeroing.lean_margin)] {
        let mut b = OutputZeroingBalance::with_geometry(p, geo, &g.output_zeroing);
        let setup = RunSetup::standstill(&r, 0.0, 10.0);
        let reference = Reference {
            alpha_ref: deg(ask),
            ..Reference::default()
        };
        let t = run(&r, &g, &setup, &mut b, &mut |_, _| reference).expect("runs");
        let last = t.last().expect("samples");
        eprintln!(
            "asked {ask}°: held {:.2}° with the arm at {:.1}°",
            last.alpha.to_degrees(),
            last.beta.to_degrees()
        );
        assert!(t.upright());
        assert!(
            (last.alpha - expect).abs() < deg(0.2),
            "asked {ask}°: {:.2}°",
            last.alpha.to_degrees()
        );
        assert!(last.alpha.abs() <= limit);
    }
}
