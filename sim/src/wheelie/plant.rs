//! [`WheeliePlant`]: the wheelie model as an engine [`Plant`], with the contact events.
//!
//! The plant's state is the model's `[q, u]` and the tyre's bristle deflection `z`
//! (the stick phase of the scrub, [`WheelieModel::stick_scrub`]); the balancer torques
//! pass through the drives' torque–speed envelope ([`WheelieModel::limited_inputs`],
//! [`crate::drive`]) at every evaluation, so the back-EMF line and the power limit act
//! within a tick. Each `advance` integrates with the adaptive Dormand–Prince integrator of
//! [`crate::ode`], watching the
//! active contact's event: with both wheels down, the front normal force falling to zero
//! (lift-off); with the front wheel up, its height falling to zero (landing, followed by
//! the plastic impact of [`WheelieModel::impact`]). Inputs are held constant over a
//! tick, so a step of the inputs that makes the front normal force negative lifts the
//! wheel at the tick's start.

use draisine_engine::{Command, Health, Observation, Plant, PlantError};

use super::model::NQ;
use super::model::{Contact, Inputs, NX, WheelieModel, join, q, split, u};
use crate::ode::{Dopri5, Dopri5Options, Event, OdeError, OdeSystem};

/// A contact event, as the plant saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ContactEvent {
    /// The front normal force reached zero at `t_s`.
    LiftOff {
        /// Event time, s.
        t_s: f64,
    },
    /// The front wheel touched down at `t_s`.
    Landing {
        /// Event time, s.
        t_s: f64,
        /// Normal impulse of the impact, N·s.
        normal_impulse_ns: f64,
        /// Kinetic energy lost in the impact, J.
        energy_loss_j: f64,
    },
}

impl ContactEvent {
    /// The event's time, s.
    pub fn t_s(&self) -> f64 {
        match *self {
            ContactEvent::LiftOff { t_s } | ContactEvent::Landing { t_s, .. } => t_s,
        }
    }
}

/// The right-hand side for one contact mode with held inputs.
pub struct Flow<'a> {
    /// The model.
    pub model: &'a WheelieModel,
    /// The active contact.
    pub contact: Contact,
    /// Held inputs.
    pub inputs: Inputs,
}

impl OdeSystem<NX> for Flow<'_> {
    fn rhs(&self, _t: f64, x: &[f64; NX]) -> [f64; NX] {
        self.model.state_derivative(self.contact, x, &self.inputs)
    }
}

/// Size of the plant's integrated state: `[q, u]` and the bristle deflection `z`.
pub const NXE: usize = NX + 1;

/// The plant's right-hand side: the model with the bristle scrub and the drives'
/// limits, over `[q, u, z]`.
pub struct PlantFlow<'a> {
    /// The model.
    pub model: &'a WheelieModel,
    /// The active contact.
    pub contact: Contact,
    /// Held inputs (as asked; the drives limit them at each state).
    pub inputs: Inputs,
}

/// The model's part `[q, u]` of a plant state.
pub fn mechanical(xe: &[f64; NXE]) -> [f64; NX] {
    let mut x = [0.0; NX];
    x.copy_from_slice(&xe[..NX]);
    x
}

impl PlantFlow<'_> {
    /// The inputs the drives give and the scrub torque at a plant state.
    pub fn forces(&self, xe: &[f64; NXE]) -> (Inputs, f64, f64) {
        let x = mechanical(xe);
        let (qv, uv) = split(&x);
        let w = self.model.limited_inputs(&uv, &self.inputs);
        let (tau_s, z_dot) = self.model.stick_scrub(&qv, &uv, xe[NX]);
        (w, tau_s, z_dot)
    }

    /// The front normal force at a plant state with both wheels down, N.
    pub fn front_normal(&self, xe: &[f64; NXE]) -> f64 {
        let x = mechanical(xe);
        let (qv, uv) = split(&x);
        let (w, tau_s, _) = self.forces(xe);
        self.model
            .accelerations_with_scrub(Contact::BothWheels, &qv, &uv, &w, tau_s)
            .map_or(f64::NAN, |a| a.front_normal_n)
    }
}

impl OdeSystem<NXE> for PlantFlow<'_> {
    fn rhs(&self, _t: f64, xe: &[f64; NXE]) -> [f64; NXE] {
        let (w, tau_s, z_dot) = self.forces(xe);
        let dx = self
            .model
            .state_derivative_with_scrub(self.contact, &mechanical(xe), &w, tau_s);
        let mut d = [0.0; NXE];
        d[..NX].copy_from_slice(&dx);
        d[NX] = z_dot;
        d
    }
}

/// The front normal force at a state with both wheels down, N.
pub fn front_normal(model: &WheelieModel, x: &[f64; NX], inputs: &Inputs) -> f64 {
    let (qv, uv) = split(x);
    model
        .accelerations(Contact::BothWheels, &qv, &uv, inputs)
        .map_or(f64::NAN, |a| a.front_normal_n)
}

/// The most contact events kept (the oldest are dropped).
pub const EVENT_CAPACITY: usize = 16;

/// The wheelie plant.
#[derive(Debug, Clone)]
pub struct WheeliePlant {
    model: WheelieModel,
    t_s: f64,
    x: [f64; NX],
    z: f64,
    contact: Contact,
    inputs: Inputs,
    brake: bool,
    ode: Dopri5<NXE>,
    events: [Option<ContactEvent>; EVENT_CAPACITY],
    n_events: usize,
}

impl WheeliePlant {
    /// A plant at time 0 in the given state and contact.
    pub fn new(model: WheelieModel, x0: [f64; NX], contact: Contact) -> Self {
        Self::with_options(model, x0, contact, Self::default_options())
    }

    /// The integrator options of [`WheeliePlant::new`]: rtol 1e-8, atol 1e-10, steps of
    /// at most 10 ms, events located to 1e-9 s.
    pub fn default_options() -> Dopri5Options {
        Dopri5Options {
            rtol: 1e-8,
            atol: 1e-10,
            h_max: 0.01,
            event_tol: 1e-9,
            ..Dopri5Options::default()
        }
    }

    /// The same with explicit integrator options.
    pub fn with_options(
        model: WheelieModel,
        x0: [f64; NX],
        contact: Contact,
        opts: Dopri5Options,
    ) -> Self {
        WheeliePlant {
            model,
            t_s: 0.0,
            x: x0,
            z: 0.0,
            contact,
            inputs: Inputs::default(),
            brake: false,
            ode: Dopri5::new(opts, 0.0, extend(&x0, 0.0)),
            events: [None; EVENT_CAPACITY],
            n_events: 0,
        }
    }

    /// Riding straight on both wheels at `speed` m/s, heading `theta` rad, everything
    /// else upright and at rest.
    pub fn riding(model: WheelieModel, speed: f64, theta: f64) -> Self {
        let mut x = [0.0; NX];
        x[q::THETA] = theta;
        x[NQ + u::PHI] = speed / model.consts.r;
        Self::new(model, x, Contact::BothWheels)
    }

    /// The model.
    pub fn model(&self) -> &WheelieModel {
        &self.model
    }
    /// The current time, s.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }
    /// The current state `[q, u]`.
    pub fn state(&self) -> &[f64; NX] {
        &self.x
    }
    /// The tyre's bristle deflection `z`, rad (the stick phase of the scrub).
    pub fn bristle_rad(&self) -> f64 {
        self.z
    }
    /// Set the bristle deflection, rad (a plant started in a stuck, loaded state).
    pub fn set_bristle_rad(&mut self, z: f64) {
        self.z = z;
    }
    /// The tyre's scrub torque about the vertical now, N·m.
    pub fn scrub_torque_nm(&self) -> f64 {
        self.flow().forces(&extend(&self.x, self.z)).1
    }
    /// The balancer torques the drives give now for the held inputs, N·m
    /// (`(tau_b, tau_b2)`).
    pub fn balancer_torques_nm(&self) -> (f64, f64) {
        let w = self.flow().forces(&extend(&self.x, self.z)).0;
        (w.tau_b, w.tau_b2)
    }
    fn flow(&self) -> PlantFlow<'_> {
        PlantFlow {
            model: &self.model,
            contact: self.contact,
            inputs: self.effective_inputs(),
        }
    }
    /// The active contact.
    pub fn contact(&self) -> Contact {
        self.contact
    }
    /// The held inputs (after the brake).
    pub fn inputs(&self) -> Inputs {
        self.effective_inputs()
    }
    /// Contact events so far, oldest first (at most [`EVENT_CAPACITY`], the newest kept).
    pub fn events(&self) -> impl Iterator<Item = &ContactEvent> {
        let n = self.n_events.min(EVENT_CAPACITY);
        let start = self.n_events - n;
        (start..self.n_events).filter_map(move |i| self.events[i % EVENT_CAPACITY].as_ref())
    }

    /// Add `du` to the speeds `u` (an impulse from outside, resolved by the caller through
    /// the mass matrix: `SimPlant`'s pushes and wind). The integrator restarts from the new
    /// state at the next `advance`.
    pub fn add_to_speeds(&mut self, du: &[f64; super::model::NU]) {
        for (x, d) in self.x[NQ..].iter_mut().zip(du) {
            *x += d;
        }
    }

    fn push_event(&mut self, e: ContactEvent) {
        self.events[self.n_events % EVENT_CAPACITY] = Some(e);
        self.n_events += 1;
    }

    fn effective_inputs(&self) -> Inputs {
        let mut w = self.inputs;
        if self.brake {
            // A brake holds the wheel against the frame: modelled as a stiff damper on the
            // wheel's speed, bounded by the drive's force limit.
            let lim = self.model.params.rear_force_max_n;
            let v = self.model.consts.r * self.x[NQ + u::PHI];
            w.f_r = (-2000.0 * v).clamp(-lim, lim);
        }
        w
    }

    fn land(&mut self) -> Result<(), PlantError> {
        let (mut qv, uv) = split(&self.x);
        qv[q::PSI] = 0.0;
        let imp = self
            .model
            .impact(&qv, &uv)
            .ok_or_else(|| PlantError::Diverged {
                t_s: self.t_s,
                reason: "singular mass matrix at landing".into(),
            })?;
        self.x = join(&qv, &imp.u_plus);
        self.contact = Contact::BothWheels;
        self.push_event(ContactEvent::Landing {
            t_s: self.t_s,
            normal_impulse_ns: imp.normal_impulse_ns,
            energy_loss_j: imp.energy_loss_j,
        });
        Ok(())
    }

    fn check_switch(&mut self) -> Result<(), PlantError> {
        let w = self.effective_inputs();
        let flow = PlantFlow {
            model: &self.model,
            contact: Contact::BothWheels,
            inputs: w,
        };
        match self.contact {
            Contact::BothWheels => {
                if flow.front_normal(&extend(&self.x, self.z)) < 0.0 {
                    self.contact = Contact::RearOnly;
                    self.push_event(ContactEvent::LiftOff { t_s: self.t_s });
                }
            }
            Contact::RearOnly => {
                // Land when the front wheel is at or below the ground and moving down, or
                // resting on it and accelerating down. At the instant of a lift-off the
                // rear-only pitch acceleration is zero to rounding: the threshold keeps
                // rounding from landing it again (a true slow fall is caught a tick later
                // by the first condition).
                let (qv, uv) = split(&self.x);
                let h = self.model.front_height(&qv);
                let (wl, tau_s, _) = flow.forces(&extend(&self.x, self.z));
                let falling = uv[u::PSI] < 0.0
                    || (uv[u::PSI] == 0.0
                        && self
                            .model
                            .accelerations_with_scrub(Contact::RearOnly, &qv, &uv, &wl, tau_s)
                            .is_some_and(|a| a.u_dot[u::PSI] < -1e-6));
                if (h < 0.0 && uv[u::PSI] < 0.0) || (h <= 0.0 && falling) {
                    self.land()?;
                }
            }
        }
        Ok(())
    }
}

/// `[q, u]` and `z` as a plant state.
pub fn extend(x: &[f64; NX], z: f64) -> [f64; NXE] {
    let mut xe = [0.0; NXE];
    xe[..NX].copy_from_slice(x);
    xe[NX] = z;
    xe
}

fn diverged(e: OdeError, t_s: f64) -> PlantError {
    PlantError::Diverged {
        t_s,
        reason: format!("wheelie plant: {e}"),
    }
}

/// A falling zero crossing of `f` (the contact events only count one way).
struct Falling<F>(F);

impl<F: Fn(f64, &[f64; NXE]) -> f64> Event<NXE> for Falling<F> {
    fn value(&self, t: f64, x: &[f64; NXE]) -> f64 {
        (self.0)(t, x)
    }
    fn direction(&self) -> i8 {
        -1
    }
}

impl Plant for WheeliePlant {
    fn observe(&mut self) -> Observation {
        let (qv, uv) = split(&self.x);
        let health = Health {
            drives: [draisine_engine::DriveState::OperationEnabled; 5],
            ..Health::default()
        };
        Observation {
            t_s: self.t_s,
            alpha: qv[q::ALPHA],
            alpha_dot: uv[u::ALPHA],
            beta: qv[q::BETA],
            beta_dot: uv[u::BETA],
            sigma: 0.0,
            sigma_dot: 0.0,
            v_r: self.model.consts.r * uv[u::PHI],
            theta: qv[q::THETA],
            x: qv[q::X],
            y: qv[q::Y],
            pitch: qv[q::PSI],
            pitch_dot: uv[u::PSI],
            beta2: qv[q::BETA2],
            beta2_dot: uv[u::BETA2],
            shift: self.model.consts.h_b,
            front_contact: self.contact == Contact::BothWheels,
            health,
        }
    }

    fn actuate(&mut self, command: &Command) {
        self.inputs = Inputs {
            f_r: command.f_r,
            tau_b: command.tau_b,
            tau_b2: command.tau_b2,
        };
        self.brake = command.brake;
    }

    fn advance(&mut self, dt: f64) -> Result<(), PlantError> {
        let t_end = self.t_s + dt;
        // A bounded number of contact switches per tick (a chattering contact is
        // reported as divergence rather than looped on).
        for _ in 0..8 {
            self.check_switch()?;
            // A sliver left after an event at the tick's end (rounding of t_s + dt at a
            // large t) is below the integrator's smallest step: the tick is done.
            if self.t_s >= t_end - 1e-12 * t_end.abs().max(1.0) {
                self.t_s = t_end;
                return Ok(());
            }
            let w = self.effective_inputs();
            let flow = PlantFlow {
                model: &self.model,
                contact: self.contact,
                inputs: w,
            };
            let model = self.model;
            let contact = self.contact;
            let normal = PlantFlow {
                model: &model,
                contact: Contact::BothWheels,
                inputs: w,
            };
            // The active contact's event: the front normal force falling to zero with
            // both wheels down, the front wheel's height falling to zero with it up.
            let g = move |_t: f64, xe: &[f64; NXE]| match contact {
                Contact::BothWheels => normal.front_normal(xe),
                Contact::RearOnly => model.front_height(&split(&mechanical(xe)).0),
            };
            let event = Falling(g);
            // The inputs (and maybe the contact) changed since the last call: restart.
            self.ode.restart(self.t_s, extend(&self.x, self.z));
            let hit = self
                .ode
                .advance_to_event(&flow, t_end, &[&event])
                .map_err(|e| diverged(e, self.t_s))?;
            self.t_s = self.ode.t();
            self.x = mechanical(self.ode.x());
            self.z = self.ode.x()[NX];
            match hit {
                None => return Ok(()),
                Some(_) => match self.contact {
                    Contact::BothWheels => {
                        self.contact = Contact::RearOnly;
                        self.push_event(ContactEvent::LiftOff { t_s: self.t_s });
                    }
                    Contact::RearOnly => self.land()?,
                },
            }
        }
        Err(PlantError::Diverged {
            t_s: self.t_s,
            reason: "wheelie plant: the front contact chattered (more than 8 switches in one tick)"
                .into(),
        })
    }
}
