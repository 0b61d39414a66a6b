//! # The wheelie plant (thesis chapter 6, reconstructed)
//!
//! The bicycle on its rear wheel: pitch about the rear axle, roll, yaw about the
//! vertical through the rear contact, the rear wheel driven, and a two-axis balancer
//! (the thesis' "2 D.O.F balancer": the roll axis `beta` of chapter 2 and a second,
//! sagittal axis `beta2` on a gimbal). Chapter 6 is missing from our copy: this model is
//! derived here and checked by its tests; `docs/wheelie.md` is the long version for a
//! reviewer and `docs/wheelie/derive.py` the symbolic derivation.
//!
//! ## Bodies and coordinates
//! Rear wheel (thin disc of radius `r`, mass `m_w`, spin inertia `I_w`), frame (the
//! bicycle without its rear wheel, front wheel and steering locked to it: mass
//! `m_f = m - m_w`, centre of mass `(c_f, h_f)` so that bicycle's stays at Table 2.1's
//! `(c, h)`, inertia `diag(I_fx, I_fy, I_fz)`), balancer arm (mass `m_b` at `h_b` from
//! the joint, which sits `a_b` ahead of the rear axle at height `l`; inertia
//! `diag(I_b, I_b, I_bz)`). Coordinates
//! `q = (x, y, theta, alpha, psi, phi, beta, beta2)`: rear contact, yaw, roll (about the
//! heading line on the ground, positive to the right seen from behind, as the thesis),
//! pitch of the frame about the rear axle (nose up; 0 with both wheels down), wheel spin
//! relative to the wheel plane, balancer roll axis (arm relative to the gimbal ring, same
//! sense as `alpha`), balancer sagittal axis (ring relative to the frame, arm forward).
//! Rotation sequence: yaw about Z, roll about the heading, pitch about the wheel plane's
//! lateral axis; the balancer is a gimbal whose ring turns about the frame's lateral axis
//! (`beta2`, on the frame) and whose arm turns about the ring's long axis (`beta`, the
//! thesis' roll axis). With `beta2 = psi` the roll axis is level in the wheelie and the
//! arm vertical, so the roll axis's reaction acts in roll alone (the other order, roll
//! axis on the frame, tilts it with the frame by about 55° and gives most of its
//! reaction to yaw: the frontal balance was then about twice as hard, see
//! `docs/wheelie.md`).
//!
//! ## Constraints
//! The rear wheel rolls without slipping. For a knife-edge disc the contact point's
//! material velocity is `P' + r C.z' - r (C.z' + phi' C.x) = P' - r phi' C.x`, so the
//! constraints are exactly `x' = r phi' cos(theta)`, `y' = r phi' sin(theta)`: the
//! independent speeds are `u = (theta', alpha', psi', phi', beta', beta2')`. Yaw is free
//! (a knife edge resists sliding, not pivoting); the tyre's scrub torque
//! `tau_s = -(2/3) mu N a tanh((theta' + phi' sin(alpha)) / omega_eps)` (a uniformly
//! pressed contact patch of radius `a`; `N` the whole weight) acts about the vertical.
//! With both wheels down, pitch is held at 0 by the front normal force `N_f` and, the
//! steering locked straight, yaw by the front tyre: `theta' = psi' = 0`.
//!
//! ## Equations (Lagrange–d'Alembert)
//! With `T = sum_i (1/2 m_i |v_i|² + 1/2 w_i^T I_i w_i)`, `V = g sum_i m_i z_i` and
//! `q' = S(q) u`, the equations are `S^T (d/dt dL/dq' - dL/dq - Q) = 0`, that is
//! `M(q) u' = f(q, u) + B w` (`M = S^T M_q S`, `f` the gravity, centrifugal, Coriolis
//! and constraint-curvature terms). `derive.py` generates `M` and `f` (by Kane's method,
//! which computes this projection) and checks them against the projected Euler–Lagrange
//! equations of the Lagrangian at random states (agreement 1e-15). The generalised
//! inputs (also checked there): the rear wheel torque `F_r r` acts on the wheel and,
//! reacted, on the frame: `+F_r r` on both the `phi` and `psi` rows; `tau_b` on `beta`,
//! `tau_b2` on `beta2`; the scrub torque on `theta` and `sin(alpha)` of it on `phi`.
//!
//! ## Contact forces, events and impact
//! With both wheels down the `theta` and `psi` rows are held: the free rows
//! `(alpha, phi, beta, beta2)` are solved and the held rows give the constraint forces;
//! `N_f = lambda_psi / (b cos(alpha))` since the front wheel's lowest point is at height
//! `b sin(psi) cos(alpha)`. Lift-off is the zero of `N_f`, landing the zero of that
//! height; [`plant::WheeliePlant`] locates both with the event-locating Dormand–Prince
//! integrator of [`crate::ode`]. Landing is a plastic impact on the two front constraints:
//! `u+ = u- - M^-1 J^T (J M^-1 J^T)^-1 J u-`, losing `(1/2) du^T M du` (Carnot).
//!
//! ## Momenta the controllers use
//! - About the rear contact, [`model::WheelieModel::contact_momentum`]: rotating the
//!   locked robot about the contact is `dpsi = -dphi`, so `p_c = (M u)_psi - (M u)_phi`.
//!   The rear wheel and balancer torques are internal to it: `p_c' = f_psi - f_phi`,
//!   which at rest is exactly `-M g d` with `d` the centre of mass's distance ahead of
//!   the contact (gravity's moment about the contact).
//! - About the vertical through the contact, [`model::WheelieModel::yaw_momentum`]:
//!   `H_z = (M u)_theta`, changed only by the scrub torque (and by the contact's motion
//!   when rolling): with the robot at rest on its rear wheel, a closed swing of the two
//!   balancer axes leaves a net yaw (a geometric phase), which is how the robot turns.
//!
//! ## Static wheelie
//! With the front wheel up and no motion, the unactuated rows (`theta`, `alpha`, and
//! the rotation about the contact) balance exactly when the centre of mass is over the
//! rear contact; for `alpha = beta = 0`, `tan(psi_e) = X / Z` with `(X, Z)` the frame's
//! and balancer's first moments about the axle
//! ([`model::WheelieModel::wheelie_pitch`]): about 55° for the nominal robot with the
//! balancer arm perpendicular to the frame (`beta2 = 0`) — steeper than the CONTROL-NOTES
//! sketch's `atan(c/h)` because pitch is about the axle, `r` above the contact.

mod generated;
pub mod model;
pub mod params;
pub mod plant;

pub use model::{Contact, Inputs, WheelieModel};
pub use params::{ScrubParams, StickParams, WheelieParams};
pub use plant::{ContactEvent, WheeliePlant};
