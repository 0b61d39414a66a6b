//! Checks of the wheelie plant (issue 7, "Plant tests: energy, equilibrium, events located
//! to 1e-6 s"). Every number's source is given beside it.

use draisine_engine::{Command, Plant};
use draisine_sim::ode::{Dopri5, Dopri5Options, OdeSystem, rk4_step};
use draisine_sim::wheelie::model::{NQ, NX, join, q, split, u};
use draisine_sim::wheelie::plant::{Flow, NXE, PlantFlow, extend, front_normal, mechanical};
use draisine_sim::wheelie::{
    Contact, ContactEvent, Inputs, WheelieModel, WheelieParams, WheeliePlant,
};

fn total_energy(m: &WheelieModel, x: &[f64; NX]) -> f64 {
    let (qv, uv) = split(x);
    let (t, v) = m.energy(&qv, &uv);
    t + v
}

/// A state near the wheelie with every coordinate and speed excited.
fn excited_wheelie(m: &WheelieModel) -> [f64; NX] {
    let mut qv = [0.0; NQ];
    qv[q::THETA] = 0.4;
    qv[q::ALPHA] = 0.05;
    qv[q::PSI] = m.wheelie_pitch(0.3);
    qv[q::BETA] = 0.2;
    qv[q::BETA2] = 0.3;
    let uv = [0.5, 0.1, -0.1, 4.0, 1.0, -1.0];
    join(&qv, &uv)
}

fn integrate_flow(flow: &Flow<'_>, x0: &[f64; NX], t_end: f64, opts: Dopri5Options) -> [f64; NX] {
    let mut ode = Dopri5::new(opts, 0.0, *x0);
    ode.advance_to(flow, t_end, |_, _| {}).expect("integrates");
    *ode.x()
}

#[test]
fn energy_is_conserved_without_inputs_or_scrub() {
    // With no inputs and no scrub, the only forces are gravity and the workless rolling
    // and contact constraints, so T + V is constant. Tolerance: Dormand-Prince at
    // rtol 1e-11 keeps the relative drift over 0.5 s below 1e-9 (measured ~1e-11);
    // RK4 at the runtime's 1 ms tick keeps it below 1e-6 (measured ~1e-8).
    let m = WheelieModel::nominal().without_scrub();
    let tight = Dopri5Options {
        rtol: 1e-11,
        atol: 1e-13,
        ..Dopri5Options::default()
    };
    for (contact, x0) in [
        (Contact::RearOnly, excited_wheelie(&m)),
        (Contact::BothWheels, {
            let mut x = [0.0; NX];
            x[q::ALPHA] = 0.05;
            x[q::BETA] = 0.2;
            x[q::BETA2] = 0.3;
            x[NQ + u::ALPHA] = 0.1;
            x[NQ + u::PHI] = 4.0;
            x[NQ + u::BETA] = 1.0;
            x[NQ + u::BETA2] = -1.0;
            x
        }),
    ] {
        let flow = Flow {
            model: &m,
            contact,
            inputs: Inputs::default(),
        };
        let e0 = total_energy(&m, &x0);
        let x1 = integrate_flow(&flow, &x0, 0.5, tight);
        let drift = ((total_energy(&m, &x1) - e0) / e0).abs();
        assert!(drift < 1e-9, "{contact:?}: Dormand-Prince drift {drift:e}");
        let mut x = x0;
        for i in 0..500 {
            rk4_step(&flow, i as f64 * 1e-3, &mut x, 1e-3);
        }
        let drift = ((total_energy(&m, &x) - e0) / e0).abs();
        assert!(drift < 1e-6, "{contact:?}: RK4 drift {drift:e}");
        // The motion was not trivial: the state moved.
        let moved = (x1[q::PSI] - x0[q::PSI]).abs() + (x1[q::BETA] - x0[q::BETA]).abs();
        assert!(moved > 1e-3);
    }
}

#[test]
fn the_robot_file_section_loads_and_bad_values_are_rejected() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../missions/robots/passol-wheelie.ron"
    ))
    .expect("file exists");
    let p = WheelieParams::from_ron_str(&text).expect("parses");
    assert_eq!(p, WheelieParams::default());
    let bad = text.replace("wheel_radius_m: 0.212", "wheel_radius_m: -0.212");
    let err = WheelieParams::from_ron_str(&bad).expect_err("negative radius");
    assert!(err.to_string().contains("wheel_radius_m"), "{err}");
    let typo = text.replace("wheel_mass_kg", "wheel_mas_kg");
    let err = WheelieParams::from_ron_str(&typo).expect_err("unknown field");
    assert!(err.to_string().contains("wheel_mas_kg"), "{err}");
}

#[test]
fn scrub_dissipates_yaw_motion() {
    // The scrub torque opposes the patch's pivot rate, so it only takes energy out.
    let m = WheelieModel::nominal();
    assert!(m.scrub_torque_max_nm > 0.0);
    let x0 = excited_wheelie(&m);
    let flow = Flow {
        model: &m,
        contact: Contact::RearOnly,
        inputs: Inputs::default(),
    };
    let x1 = integrate_flow(&flow, &x0, 0.3, WheeliePlant::default_options());
    assert!(total_energy(&m, &x1) < total_energy(&m, &x0) - 1e-3);
}

/// The robot with the balancer's mass out (Table 2.1's balancer, the robot file's
/// `flywheel.shift_out_m` = 0.25 m), where the balancer's angles move its weight: the
/// plant's mechanics are checked there (the nominal wheelie has the mass at the centre).
fn mass_out() -> WheelieModel {
    let w = draisine_sim::wheelie::WheelieParams {
        balancer_shift_m: 0.25,
        ..draisine_sim::wheelie::WheelieParams::default()
    };
    WheelieModel::new(&draisine_sim::params::ModelParams::thesis(), &w)
}

#[test]
fn the_shift_out_is_table_2_1s_balancer() {
    // At the robot file's shift_out the balancer is Table 2.1's (h_b = 0.22 m,
    // I_b = 0.18 kg m²); at the centre its centre of mass is on the joint and its
    // inertia about the joint is the fixed part's, 0.68288 - 9.1432 * 0.25² = 0.1114.
    let c = mass_out().consts;
    assert!((c.h_b - 0.22).abs() < 1e-12 && (c.i_b - 0.18).abs() < 1e-12);
    let c0 = WheelieModel::nominal().consts;
    assert_eq!(c0.h_b, 0.0);
    assert!((c0.i_b - 0.1114).abs() < 1e-4, "{}", c0.i_b);
}

#[test]
fn static_wheelie_puts_the_centre_of_mass_over_the_rear_contact() {
    let m = mass_out();
    // Symmetric case: the closed form tan(psi_e) = X / Z and the Newton solve agree.
    let (qe, w) = m.static_wheelie(0.0, 0.0).expect("equilibrium");
    assert!((qe[q::PSI] - m.wheelie_pitch(0.0)).abs() < 1e-9);
    assert!(qe[q::ALPHA].abs() < 1e-12);
    // Table 2.1 with the chosen wheel radius: about 55 degrees (module docs).
    let deg = qe[q::PSI].to_degrees();
    assert!((50.0..60.0).contains(&deg), "psi_e = {deg} deg");
    // The rear wheel need not push (the centre of mass is over the axle as well).
    assert!(w.f_r.abs() < 1e-9, "F_r = {}", w.f_r);
    // Asymmetric case: balancer out to the side and forward; roll compensates.
    for (beta, beta2) in [(0.0, 0.0), (0.3, 0.4), (-0.5, -0.2)] {
        let (qe, w) = m.static_wheelie(beta, beta2).expect("equilibrium");
        let com = m.com(&qe);
        assert!(com[0].abs() < 1e-12 && com[1].abs() < 1e-12);
        // With the holding inputs every acceleration is zero: an equilibrium of the
        // full nonlinear model, not only of the centre-of-mass condition.
        let acc = m
            .accelerations(Contact::RearOnly, &qe, &[0.0; 6], &w)
            .expect("regular");
        let worst = acc.u_dot.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        assert!(worst < 1e-9, "beta {beta}, beta2 {beta2}: |u'| = {worst:e}");
        if beta != 0.0 {
            // The frame rolls against the balancer.
            assert!(qe[q::ALPHA] * beta < 0.0);
        }
    }
    // The momentum about the contact changes by gravity's moment: at rest,
    // p_c' = -M g d exactly (module docs). Pitched up by 1 mrad the centre of mass is
    // behind the contact and the moment is nose-up.
    let (mut qp, w) = m.static_wheelie(0.0, 0.0).expect("equilibrium");
    qp[q::PSI] += 1e-3;
    let rate = m.contact_momentum_rate(&qp, &[0.0; 6]);
    let com = m.com(&qp);
    assert!(com[0] < 0.0);
    assert!((rate + m.total_mass() * m.consts.g * com[0]).abs() < 1e-9);
    assert!(rate > 0.0);
    // The equilibrium is unstable (an inverted pendulum about the contact): with the
    // holding inputs, the 1 mrad grows tenfold within 2 s.
    let flow = Flow {
        model: &m,
        contact: Contact::RearOnly,
        inputs: w,
    };
    let x1 = integrate_flow(
        &flow,
        &join(&qp, &[0.0; 6]),
        2.0,
        WheeliePlant::default_options(),
    );
    let qe = m.wheelie_pitch(0.0);
    assert!((x1[q::PSI] - qe).abs() > 1e-2, "pitch {}", x1[q::PSI]);
}

/// A reference zero crossing: fixed-step RK4 with a small step, linear interpolation of
/// the event function across the bracketing step (error ~ h² g''/g', below 1e-8 s here).
fn reference_crossing(
    sys: &impl OdeSystem<NX>,
    x0: &[f64; NX],
    g: impl Fn(&[f64; NX]) -> f64,
    h: f64,
    t_max: f64,
) -> f64 {
    let mut x = *x0;
    let mut g0 = g(&x);
    let n = (t_max / h) as usize;
    for i in 0..n {
        let mut x1 = x;
        rk4_step(sys, i as f64 * h, &mut x1, h);
        let g1 = g(&x1);
        if g0 > 0.0 && g1 <= 0.0 {
            return i as f64 * h + h * g0 / (g0 - g1);
        }
        x = x1;
        g0 = g1;
    }
    panic!("no crossing before {t_max} s");
}

#[test]
fn lift_off_is_located_to_a_microsecond() {
    // Riding at 1 m/s, a constant rear force below the rigid lift-off threshold
    // (about 420 N, params.rs) with the balancer joints free: the arm swings back under
    // the acceleration, moving the centre of mass back, and the front normal force falls
    // through zero some time later.
    let m = mass_out();
    let inputs = Inputs {
        f_r: 380.0,
        ..Inputs::default()
    };
    let mut plant = WheeliePlant::riding(m, 1.0, 0.0);
    let n0 = front_normal(&m, plant.state(), &inputs);
    assert!(n0 > 0.0, "front wheel loaded at the start: {n0} N");
    plant.actuate(&Command {
        f_r: inputs.f_r,
        ..Command::default()
    });
    let mut t_event = None;
    for _ in 0..2000 {
        plant.advance(1e-3).expect("advances");
        if let Some(ContactEvent::LiftOff { t_s }) = plant.events().next() {
            t_event = Some(*t_s);
            break;
        }
    }
    let t_event = t_event.expect("the front wheel lifts within 2 s");
    let flow = Flow {
        model: &m,
        contact: Contact::BothWheels,
        inputs,
    };
    let x0 = *WheeliePlant::riding(m, 1.0, 0.0).state();
    let t_ref = reference_crossing(&flow, &x0, |x| front_normal(&m, x, &inputs), 1e-4, 2.0);
    assert!(
        (t_event - t_ref).abs() < 1e-6,
        "located {t_event} s, reference {t_ref} s"
    );
    let events: Vec<_> = plant.events().copied().collect();
    assert_eq!(plant.contact(), Contact::RearOnly, "{events:?}");
}

#[test]
fn landing_is_located_to_a_microsecond_and_the_impact_is_plastic() {
    // From a low wheelie with no inputs the robot falls forward onto its front wheel.
    // The reference integrates the model's flow, whose scrub is the stateless slip law:
    // the plant is given that law alone here (the bristle's stick phase is checked in
    // `the_stuck_tyre_*`).
    let mut p = WheelieParams::default();
    p.scrub.stick = None;
    let m = WheelieModel::new(&draisine_sim::params::ModelParams::thesis(), &p);
    let mut qv = [0.0; NQ];
    qv[q::PSI] = 0.3;
    qv[q::ALPHA] = 0.02;
    let uv = [0.2, 0.0, 0.0, 1.0 / m.consts.r, 0.0, 0.0];
    let x0 = join(&qv, &uv);
    let mut plant = WheeliePlant::new(m, x0, Contact::RearOnly);
    let mut landed = None;
    for _ in 0..3000 {
        plant.advance(1e-3).expect("advances");
        if let Some(ContactEvent::Landing {
            t_s,
            normal_impulse_ns,
            energy_loss_j,
        }) = plant.events().next()
        {
            landed = Some((*t_s, *normal_impulse_ns, *energy_loss_j));
            break;
        }
    }
    let (t_event, impulse, loss) = landed.expect("lands within 3 s");
    let flow = Flow {
        model: &m,
        contact: Contact::RearOnly,
        inputs: Inputs::default(),
    };
    let t_ref = reference_crossing(&flow, &x0, |x| m.front_height(&split(x).0), 1e-4, 3.0);
    assert!(
        (t_event - t_ref).abs() < 1e-6,
        "located {t_event} s, reference {t_ref} s"
    );
    // Plastic impact: a compressive impulse, front speeds killed, energy lost >= 0 and
    // equal to the drop in kinetic energy (Carnot's theorem).
    assert!(impulse > 0.0, "impulse {impulse}");
    assert!(loss > 0.0);
    let (_, u_after) = split(plant.state());
    assert_eq!(u_after[u::PSI], 0.0);
    assert_eq!(u_after[u::THETA], 0.0);
    assert_eq!(plant.contact(), Contact::BothWheels);
    // Integrate to the event again to get the pre-impact state.
    let mut ode = Dopri5::new(WheeliePlant::default_options(), 0.0, x0);
    let g = |_t: f64, x: &[f64; NX]| m.front_height(&split(x).0);
    let hit = ode
        .advance_to_event(&flow, 3.0, &[&g])
        .expect("integrates")
        .expect("lands");
    let pre = hit.x;
    let (mut q_pre, u_pre) = split(&pre);
    q_pre[q::PSI] = 0.0;
    let imp = m.impact(&q_pre, &u_pre).expect("regular");
    let t_minus = m.energy(&q_pre, &u_pre).0;
    let t_plus = m.energy(&q_pre, &imp.u_plus).0;
    assert!(
        ((t_minus - t_plus) - imp.energy_loss_j).abs() < 1e-9 * t_minus,
        "T- - T+ = {}, Carnot {}",
        t_minus - t_plus,
        imp.energy_loss_j
    );
}

/// The plant's energy with the bristle's: `T + V + sigma_0 z^2 / 2`.
fn plant_energy(m: &WheelieModel, xe: &[f64; NXE]) -> f64 {
    let sigma0 = m
        .params
        .scrub
        .stick
        .expect("stick")
        .torsional_stiffness_nm_rad;
    total_energy(m, &mechanical(xe)) + 0.5 * sigma0 * xe[NX] * xe[NX]
}

#[test]
fn the_stick_scrub_only_dissipates() {
    // docs/wheelie.md §1: with no inputs, T + V + sigma_0 z^2 / 2 never grows (the
    // bristle's flow and the damping on the pivot rate both take energy out), from an
    // excited state (yaw rate 0.5 rad/s: sliding, then stuck and ringing).
    let m = WheelieModel::nominal();
    let flow = PlantFlow {
        model: &m,
        contact: Contact::RearOnly,
        inputs: Inputs::default(),
    };
    let mut ode = Dopri5::new(
        Dopri5Options::reference(),
        0.0,
        extend(&excited_wheelie(&m), 0.0),
    );
    let e0 = plant_energy(&m, ode.x());
    let mut e_prev = e0;
    let mut grew = None;
    ode.advance_to(&flow, 0.3, |t, x| {
        let e = plant_energy(&m, x);
        // Integration error at rtol 1e-12 is far below 1e-9 J.
        if e > e_prev + 1e-9 && grew.is_none() {
            grew = Some((t, e_prev, e));
        }
        e_prev = e;
    })
    .expect("integrates");
    assert!(grew.is_none(), "energy grew: {grew:?}");
    assert!(
        e_prev < e0 - 1e-3,
        "the scrub took energy out: {e0} -> {e_prev}"
    );
}

/// A rigid body of yaw inertia `i_zz` on the tyre, under a yaw torque `t(time)`:
/// returns (yaw at `seconds - 3`, yaw at `seconds`, final yaw rate), rad, rad/s.
fn yaw_under_torque(
    m: &WheelieModel,
    i_zz: f64,
    t: impl Fn(f64) -> f64,
    seconds: f64,
) -> (f64, f64, f64) {
    struct Rotor<'a, F>(&'a WheelieModel, f64, F);
    impl<F: Fn(f64) -> f64> OdeSystem<3> for Rotor<'_, F> {
        fn rhs(&self, time: f64, x: &[f64; 3]) -> [f64; 3] {
            let mut uv = [0.0; 6];
            uv[u::THETA] = x[1];
            let (tau_s, z_dot) = self.0.stick_scrub(&[0.0; NQ], &uv, x[2]);
            [x[1], ((self.2)(time) + tau_s) / self.1, z_dot]
        }
    }
    let sys = Rotor(m, i_zz, t);
    let mut ode = Dopri5::new(WheeliePlant::default_options(), 0.0, [0.0; 3]);
    ode.advance_to(&sys, seconds - 3.0, |_, _| {})
        .expect("integrates");
    let early = ode.x()[0];
    ode.advance_to(&sys, seconds, |_, _| {})
        .expect("integrates");
    (early, ode.x()[0], ode.x()[1])
}

#[test]
fn the_stuck_tyre_holds_below_the_breakaway_and_slides_above() {
    // The wheelie's yaw inertia M_theta,theta = 2.37 kg m^2 (docs/wheelie.md §3.1).
    let m = WheelieModel::nominal();
    let st = m.params.scrub.stick.expect("nominal has a stick phase");
    let tau_k = m.scrub_torque_max_nm;
    let tau_b = st.breakaway_ratio * tau_k;
    // A step of 90 % of the kinetic torque: the tyre twists (about t / sigma_0 of
    // bristle and the LuGre model's pre-sliding, together a few degrees) and then holds:
    // no creep over the last 3 of 5 s. The tanh slip law alone creeps at
    // 0.05 atanh(0.9) = 0.074 rad/s under it (12.7° in 3 s).
    let t = 0.9 * tau_k;
    let (early, end, rate) = yaw_under_torque(&m, 2.37, |_| t, 5.0);
    assert!(end < 5f64.to_radians(), "twist {end} rad");
    assert!((end - early).abs() < 1e-4, "crept {} rad", end - early);
    assert!(rate.abs() < 1e-4, "still turning at {rate} rad/s");
    // Ramped up over 2 s to 97 % of the kinetic torque and held to 7 s (the turn's slow
    // phases load the tyre so): it stays stuck. (Between the kinetic and breakaway
    // torques the LuGre bristle holds a quick step, not a slow ramp: a slow load creeps
    // enough to fall onto the kinetic branch, docs/wheelie.md §1.)
    let t = 0.97 * tau_k;
    let (early, end, rate) = yaw_under_torque(&m, 2.37, |s| t * (s / 2.0).min(1.0), 7.0);
    assert!(end < 5f64.to_radians(), "twist {end} rad");
    assert!((end - early).abs() < 1e-4, "crept {} rad", end - early);
    assert!(rate.abs() < 1e-4, "still turning at {rate} rad/s");
    // 120 % of the breakaway: it breaks loose and accelerates at about (t - tau_k) / I.
    let t = 1.2 * tau_b;
    let (_, _, rate) = yaw_under_torque(&m, 2.37, |_| t, 5.0);
    let expect = (t - tau_k) / 2.37 * 5.0;
    assert!(
        (rate - expect).abs() < 0.1 * expect,
        "rate {rate} rad/s, Coulomb sliding {expect} rad/s"
    );
}

#[test]
fn the_balancer_drives_keep_to_their_speed_and_power() {
    // Full torque asked on both axes from the static wheelie: the drives (80 N·m,
    // 400 W, 25 rad/s no-load, passol.ron's limits) never push a joint past its
    // no-load speed nor pass the power limit.
    let m = WheelieModel::nominal();
    let (q0, _) = m.static_wheelie(0.0, 0.0).expect("equilibrium");
    let mut plant = WheeliePlant::new(m, join(&q0, &[0.0; 6]), Contact::RearOnly);
    plant.actuate(&Command {
        tau_b: 80.0,
        tau_b2: -80.0,
        ..Command::default()
    });
    let d = m.params.beta_drive();
    let mut fastest = 0.0f64;
    for _ in 0..600 {
        plant.advance(1e-3).expect("advances");
        let (_, uv) = split(plant.state());
        let (tb, tb2) = plant.balancer_torques_nm();
        assert!((tb * uv[u::BETA]).abs() <= d.power_max_w + 1e-9);
        assert!((tb2 * uv[u::BETA2]).abs() <= d.power_max_w + 1e-9);
        // Past the no-load speed the drive gives no more push (the frame rolling back
        // under the reaction can still carry the joint's relative speed beyond it).
        if uv[u::BETA].abs() >= d.no_load_speed_rad_s {
            assert!(tb * uv[u::BETA] <= 0.0, "pushing at {} rad/s", uv[u::BETA]);
        }
        fastest = fastest.max(uv[u::BETA].abs());
    }
    // It does get close: the wheel (0.111 kg m^2) passes 20 rad/s within 0.6 s.
    assert!(fastest > 20.0, "{fastest}");
}
