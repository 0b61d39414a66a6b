//! The wheelie plant's equations: mass matrix, forcing, contact forces, energy, the static
//! wheelie equilibrium and the landing impact. See the module docs of [`super`] for the
//! derivation and `docs/wheelie.md` for the reviewer's version.

use nalgebra::{Matrix2, Matrix4, Matrix6, Vector2, Vector4, Vector6};

use super::generated;
use super::params::WheelieParams;
use crate::params::ModelParams;

/// Number of generalised coordinates `q = (x, y, theta, alpha, psi, phi, beta, beta2)`.
pub const NQ: usize = 8;
/// Number of independent speeds `u = (theta', alpha', psi', phi', beta', beta2')`.
pub const NU: usize = 6;
/// Dimension of the state `[q, u]`.
pub const NX: usize = NQ + NU;

/// Indices into `q` (and, minus [`q::THETA`], into `u`).
pub mod q {
    /// Rear contact east, m.
    pub const X: usize = 0;
    /// Rear contact north, m.
    pub const Y: usize = 1;
    /// Yaw `theta`, rad.
    pub const THETA: usize = 2;
    /// Roll `alpha`, rad.
    pub const ALPHA: usize = 3;
    /// Pitch `psi` about the rear axle, nose up, rad.
    pub const PSI: usize = 4;
    /// Rear wheel spin `phi`, rad.
    pub const PHI: usize = 5;
    /// Balancer roll axis `beta`, rad.
    pub const BETA: usize = 6;
    /// Balancer sagittal axis `beta2`, rad.
    pub const BETA2: usize = 7;
}

/// Indices into `u`.
pub mod u {
    /// Yaw rate.
    pub const THETA: usize = 0;
    /// Roll rate.
    pub const ALPHA: usize = 1;
    /// Pitch rate.
    pub const PSI: usize = 2;
    /// Rear wheel spin rate (`v_r = r u[PHI]`).
    pub const PHI: usize = 3;
    /// Balancer roll axis rate.
    pub const BETA: usize = 4;
    /// Balancer sagittal axis rate.
    pub const BETA2: usize = 5;
}

/// The constants of the generated equations (symbols of `docs/wheelie/derive.py`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Consts {
    /// Rear wheel radius, m.
    pub r: f64,
    /// Rear wheel mass, kg.
    pub m_w: f64,
    /// Rear wheel spin inertia, kg m².
    pub i_w: f64,
    /// Rear wheel diametral inertia, kg m².
    pub i_wd: f64,
    /// Frame mass (bicycle without rear wheel), kg.
    pub m_f: f64,
    /// Frame centre of mass ahead of the rear axle (both wheels down), m.
    pub c_f: f64,
    /// Frame centre of mass height (both wheels down), m.
    pub h_f: f64,
    /// Frame inertia about its centre of mass, roll axis, kg m².
    pub i_fx: f64,
    /// Frame inertia, pitch axis, kg m².
    pub i_fy: f64,
    /// Frame inertia, yaw axis, kg m².
    pub i_fz: f64,
    /// Balancer joint ahead of the rear axle, m.
    pub a_b: f64,
    /// Balancer joint height `l`, m.
    pub l: f64,
    /// Balancer mass `m_b`, kg.
    pub m_b: f64,
    /// Balancer joint to balancer centre of mass `h_b`, m.
    pub h_b: f64,
    /// Balancer inertia about its centre of mass, perpendicular to its arm, kg m².
    pub i_b: f64,
    /// Balancer inertia about its arm, kg m².
    pub i_bz: f64,
    /// Gravity, m/s².
    pub g: f64,
}

/// Which wheels touch the ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contact {
    /// Both wheels down, steering locked straight: pitch is held at 0 by the front normal
    /// force and yaw by the front tyre's lateral force (`theta' = 0`).
    BothWheels,
    /// Front wheel lifted: pitch and yaw are free.
    RearOnly,
}

/// Actuator inputs of the wheelie plant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Rear wheel force `F_r` (wheel torque over radius), N.
    pub f_r: f64,
    /// Balancer roll axis torque `tau_b`, N·m.
    pub tau_b: f64,
    /// Balancer sagittal axis torque `tau_b2`, N·m.
    pub tau_b2: f64,
}

/// Accelerations and contact forces at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accelerations {
    /// `u'`.
    pub u_dot: [f64; NU],
    /// Front wheel normal force, N (0 with the front wheel up).
    pub front_normal_n: f64,
    /// Generalised yaw force from the front tyre's lateral force, N·m (0 when up).
    pub front_yaw_nm: f64,
}

/// A plastic landing impact of the front wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    /// Speeds after the impact.
    pub u_plus: [f64; NU],
    /// Front normal impulse, N·s (non-negative for a true landing).
    pub normal_impulse_ns: f64,
    /// Kinetic energy lost, J.
    pub energy_loss_j: f64,
}

/// The wheelie plant's model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelieModel {
    /// Constants of the equations.
    pub consts: Consts,
    /// Wheelbase `b`, m (front contact geometry).
    pub wheelbase_m: f64,
    /// Scrub torque limit `(2/3) mu N a` with `N` the whole weight, N·m.
    pub scrub_torque_max_nm: f64,
    /// Scrub regularisation rate, rad/s.
    pub scrub_rate_eps: f64,
    /// The wheelie section the model was built from.
    pub params: WheelieParams,
    /// The thesis parameters the model was built from.
    pub thesis: ModelParams,
}

impl WheelieModel {
    /// Build the model from Table 2.1 and the wheelie section.
    ///
    /// Table 2.1's `m` includes the rear wheel; its `(c, h)` is the centre of mass of the
    /// whole bicycle. The frame gets `m_f = m - m_w` with `c_f = m c / m_f` and
    /// `h_f = (m h - m_w r) / m_f`, so the bicycle's centre of mass stays where Table 2.1
    /// puts it.
    ///
    /// The balancer's moving mass sits at `wheelie.balancer_shift_m` from the joint.
    /// Table 2.1's `(h_b, I_b)` is the balancer with the mass out, at
    /// `s_out = m_b h_b / m_s` (`m_s` the moving mass; the fixed part balanced on the
    /// joint, as the robot file's flywheel section): at shift `s` the balancer's centre
    /// of mass is `m_s s / m_b` from the joint and its inertia about the joint
    /// `I_fixed + m_s s²` with `I_fixed = I_b + m_b h_b² - m_s s_out²` (0.1114 kg m²).
    pub fn new(thesis: &ModelParams, wheelie: &WheelieParams) -> Self {
        let r = wheelie.wheel_radius_m;
        let m_w = wheelie.wheel_mass_kg;
        let m_f = thesis.m - m_w;
        let (h_b, i_b) = balancer_at_shift(thesis, wheelie);
        let consts = Consts {
            r,
            m_w,
            i_w: wheelie.wheel_spin_inertia_kg_m2,
            i_wd: wheelie.wheel_diametral_inertia_kg_m2,
            m_f,
            c_f: thesis.m * thesis.c / m_f,
            h_f: (thesis.m * thesis.h - m_w * r) / m_f,
            i_fx: wheelie.frame_inertia_kg_m2[0],
            i_fy: wheelie.frame_inertia_kg_m2[1],
            i_fz: wheelie.frame_inertia_kg_m2[2],
            a_b: wheelie.balancer_joint_forward_m,
            l: thesis.l,
            m_b: thesis.m_b,
            h_b,
            i_b,
            i_bz: wheelie.balancer_axial_inertia_kg_m2,
            g: thesis.g,
        };
        let weight = (thesis.m + thesis.m_b) * thesis.g;
        WheelieModel {
            consts,
            wheelbase_m: thesis.b,
            scrub_torque_max_nm: 2.0 / 3.0
                * wheelie.scrub.mu
                * weight
                * wheelie.scrub.patch_radius_m,
            scrub_rate_eps: wheelie.scrub.rate_eps_rad_s,
            params: *wheelie,
            thesis: *thesis,
        }
    }

    /// The nominal model: Table 2.1 and [`WheelieParams::default`].
    pub fn nominal() -> Self {
        Self::new(&ModelParams::thesis(), &WheelieParams::default())
    }

    /// The same model without tyre scrub (a knife-edge contact).
    pub fn without_scrub(mut self) -> Self {
        self.scrub_torque_max_nm = 0.0;
        self
    }

    /// Total mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.consts.m_w + self.consts.m_f + self.consts.m_b
    }

    /// Mass matrix `M(q)` of the reduced equations `M u' = f(q, u) + B w`.
    pub fn mass_matrix(&self, q: &[f64; NQ]) -> Matrix6<f64> {
        let m = generated::mass_matrix(&self.consts, q, &[0.0; NU]);
        Matrix6::from_row_slice(&m)
    }

    /// Forcing `f(q, u)`: gravity, centrifugal and gyroscopic terms, no inputs.
    pub fn forcing(&self, q: &[f64; NQ], u: &[f64; NU]) -> Vector6<f64> {
        Vector6::from_row_slice(&generated::forcing(&self.consts, q, u))
    }

    /// Pivot rate of the rear tyre's contact patch about the vertical, rad/s: yaw rate
    /// plus the vertical part of the wheel's spin, `theta' + phi' sin(alpha)`.
    pub fn pivot_rate(&self, q: &[f64; NQ], u: &[f64; NU]) -> f64 {
        u[u::THETA] + u[u::PHI] * q[q::ALPHA].sin()
    }

    /// Tyre scrub torque about the vertical, N·m.
    pub fn scrub_torque(&self, q: &[f64; NQ], u: &[f64; NU]) -> f64 {
        if self.scrub_torque_max_nm == 0.0 {
            return 0.0;
        }
        -self.scrub_torque_max_nm * (self.pivot_rate(q, u) / self.scrub_rate_eps).tanh()
    }

    /// The tyre's scrub torque with the stick phase and the bristle's rate `z'`, at
    /// deflection `z` (rad): `tau_s = -(sigma_0 z + sigma_1 z')`,
    /// `z' = w - |w| sigma_0 z / g(w)`, `g(w) = tau_k + (tau_b - tau_k) e^{-(w/w_s)^2}`
    /// ([`super::params::StickParams`], `docs/wheelie.md` §1), `w` the pivot rate. Without
    /// a stick section it is the stateless slip law ([`WheelieModel::scrub_torque`]) and
    /// `z' = 0`; without scrub, `(0, 0)`.
    pub fn stick_scrub(&self, q: &[f64; NQ], u: &[f64; NU], z: f64) -> (f64, f64) {
        if self.scrub_torque_max_nm == 0.0 {
            return (0.0, 0.0);
        }
        let Some(st) = self.params.scrub.stick else {
            return (self.scrub_torque(q, u), 0.0);
        };
        let w = self.pivot_rate(q, u);
        let tau_k = self.scrub_torque_max_nm;
        let fade = (-(w / st.stribeck_rate_rad_s).powi(2)).exp();
        let g = tau_k + (st.breakaway_ratio - 1.0) * tau_k * fade;
        let sigma0 = st.torsional_stiffness_nm_rad;
        let z_dot = w - w.abs() * sigma0 * z / g;
        (-(sigma0 * z + st.damping_nm_s_rad * z_dot), z_dot)
    }

    /// The bristle deflection at which the stuck tyre holds a torque `tau` about the
    /// vertical, rad (`tau / sigma_0`; 0 without a stick section).
    pub fn bristle_for(&self, tau: f64) -> f64 {
        match self.params.scrub.stick {
            Some(st) if self.scrub_torque_max_nm > 0.0 => tau / st.torsional_stiffness_nm_rad,
            _ => 0.0,
        }
    }

    /// The inputs the drives give when `w` is asked for at speeds `u`: the balancer
    /// torques through [`crate::drive::DriveLimits::limit`] at their joints' speeds (the
    /// rear wheel force is not limited here: the behaviours clamp it to the section's
    /// `rear_force_max_n`).
    pub fn limited_inputs(&self, u: &[f64; NU], w: &Inputs) -> Inputs {
        Inputs {
            f_r: w.f_r,
            tau_b: self.params.beta_drive().limit(w.tau_b, u[u::BETA]),
            tau_b2: self.params.beta2_drive().limit(w.tau_b2, u[u::BETA2]),
        }
    }

    /// Generalised forces `B w` of the inputs and the scrub torque (derive.py checks the
    /// map): `F_r r` on pitch and on the wheel, `tau_b`, `tau_b2` on their axes, the scrub
    /// torque on yaw and `sin(alpha)` of it on the wheel.
    pub fn input_forces(&self, q: &[f64; NQ], u: &[f64; NU], w: &Inputs) -> Vector6<f64> {
        self.input_forces_with_scrub(q, w, self.scrub_torque(q, u))
    }

    /// [`WheelieModel::input_forces`] with a given scrub torque `tau_s` about the vertical
    /// (the plant's, from the bristle state), N·m.
    pub fn input_forces_with_scrub(&self, q: &[f64; NQ], w: &Inputs, tau_s: f64) -> Vector6<f64> {
        let tau_w = w.f_r * self.consts.r;
        Vector6::new(
            tau_s,
            0.0,
            tau_w,
            tau_w + tau_s * q[q::ALPHA].sin(),
            w.tau_b,
            w.tau_b2,
        )
    }

    /// Accelerations under the given contact, and the front wheel's contact forces.
    /// `None` when the mass matrix is singular (never for physical parameters).
    pub fn accelerations(
        &self,
        contact: Contact,
        q: &[f64; NQ],
        u: &[f64; NU],
        w: &Inputs,
    ) -> Option<Accelerations> {
        self.accelerations_with_scrub(contact, q, u, w, self.scrub_torque(q, u))
    }

    /// [`WheelieModel::accelerations`] with a given scrub torque `tau_s`, N·m (the plant
    /// passes the bristle model's, [`WheelieModel::stick_scrub`]).
    pub fn accelerations_with_scrub(
        &self,
        contact: Contact,
        q: &[f64; NQ],
        u: &[f64; NU],
        w: &Inputs,
        tau_s: f64,
    ) -> Option<Accelerations> {
        let m = self.mass_matrix(q);
        let rhs = self.forcing(q, u) + self.input_forces_with_scrub(q, w, tau_s);
        match contact {
            Contact::RearOnly => {
                let u_dot = m.lu().solve(&rhs)?;
                Some(Accelerations {
                    u_dot: u_dot.into(),
                    front_normal_n: 0.0,
                    front_yaw_nm: 0.0,
                })
            }
            Contact::BothWheels => {
                // theta' and psi' are held at zero: solve the free rows, then read the
                // constraint forces off the held rows.
                const FREE: [usize; 4] = [u::ALPHA, u::PHI, u::BETA, u::BETA2];
                let mf = Matrix4::from_fn(|i, j| m[(FREE[i], FREE[j])]);
                let rf = Vector4::from_fn(|i, _| rhs[FREE[i]]);
                let af = mf.lu().solve(&rf)?;
                let mut u_dot = [0.0; NU];
                for (i, &k) in FREE.iter().enumerate() {
                    u_dot[k] = af[i];
                }
                let held = |row: usize| -> f64 {
                    let mut s = -rhs[row];
                    for (i, &k) in FREE.iter().enumerate() {
                        s += m[(row, k)] * af[i];
                    }
                    s
                };
                // The normal force N acts on psi through d(front height)/d(psi) =
                // b cos(psi) cos(alpha).
                let arm = self.wheelbase_m * q[q::PSI].cos() * q[q::ALPHA].cos();
                Some(Accelerations {
                    u_dot,
                    front_normal_n: held(u::PSI) / arm,
                    front_yaw_nm: held(u::THETA),
                })
            }
        }
    }

    /// The state derivative `[q', u']` (kinematics `x' = r phi' cos(theta)`,
    /// `y' = r phi' sin(theta)`).
    pub fn state_derivative(&self, contact: Contact, x: &[f64; NX], w: &Inputs) -> [f64; NX] {
        let (qv, uv) = split(x);
        self.state_derivative_with_scrub(contact, x, w, self.scrub_torque(&qv, &uv))
    }

    /// [`WheelieModel::state_derivative`] with a given scrub torque `tau_s`, N·m.
    pub fn state_derivative_with_scrub(
        &self,
        contact: Contact,
        x: &[f64; NX],
        w: &Inputs,
        tau_s: f64,
    ) -> [f64; NX] {
        let (qv, uv) = split(x);
        let mut dx = [f64::NAN; NX];
        let Some(acc) = self.accelerations_with_scrub(contact, &qv, &uv, w, tau_s) else {
            return dx;
        };
        let v = self.consts.r * uv[u::PHI];
        dx[q::X] = v * qv[q::THETA].cos();
        dx[q::Y] = v * qv[q::THETA].sin();
        dx[2..NQ].copy_from_slice(&uv);
        dx[NQ..].copy_from_slice(&acc.u_dot);
        dx
    }

    /// Kinetic and potential energy `(T, V)`, J (V = 0 with all masses at the ground).
    pub fn energy(&self, q: &[f64; NQ], u: &[f64; NU]) -> (f64, f64) {
        let e = generated::energy(&self.consts, q, u);
        (e[0], e[1])
    }

    /// Centre of mass relative to the rear contact: ahead along the heading, to the
    /// left, and up, m.
    pub fn com(&self, q: &[f64; NQ]) -> [f64; 3] {
        generated::com(&self.consts, q, &[0.0; NU])
    }

    /// Height of the front wheel's lowest point above the ground, m: `b sin(psi) cos(alpha)`
    /// (the wheels have the same radius; the lowest point of a tilted disc lies below
    /// its axle in the wheel plane).
    pub fn front_height(&self, q: &[f64; NQ]) -> f64 {
        self.wheelbase_m * q[q::PSI].sin() * q[q::ALPHA].cos()
    }

    /// The generalised momentum about the rear contact, N·m·s: the momentum conjugate to
    /// a rotation of the locked robot about the contact (pitch up by `dpsi` while the
    /// wheel rolls back by `dphi = -dpsi`), `p_c = (M u)_psi - (M u)_phi`. Neither the rear
    /// wheel torque nor the balancer torques enter its derivative (internal torques).
    pub fn contact_momentum(&self, q: &[f64; NQ], u: &[f64; NU]) -> f64 {
        let mu = self.mass_matrix(q) * Vector6::from_row_slice(u);
        mu[u::PSI] - mu[u::PHI]
    }

    /// Its derivative, `(f)_psi - (f)_phi`: at rest, the total weight times the centre of
    /// mass's distance behind the rear contact (exactly `-M g com_forward`).
    pub fn contact_momentum_rate(&self, q: &[f64; NQ], u: &[f64; NU]) -> f64 {
        let f = self.forcing(q, u);
        f[u::PSI] - f[u::PHI]
    }

    /// Angular momentum about the vertical through the rear contact, N·m·s: the momentum
    /// conjugate to yaw, `(M u)_theta`. Changed only by the scrub torque (and, when the
    /// robot rolls, by the contact's motion).
    pub fn yaw_momentum(&self, q: &[f64; NQ], u: &[f64; NU]) -> f64 {
        (self.mass_matrix(q) * Vector6::from_row_slice(u))[u::THETA]
    }

    /// Closed form of the wheelie pitch with `alpha = beta = 0` and the given `beta2`:
    /// the centre of mass over the rear contact. With the frame and balancer centres of
    /// mass at `(X, Z)` from the axle in frame axes, `tan(psi_e) = X / Z`.
    pub fn wheelie_pitch(&self, beta2: f64) -> f64 {
        let c = &self.consts;
        let x = c.m_f * c.c_f + c.m_b * (c.a_b + c.h_b * beta2.sin());
        let z = c.m_f * (c.h_f - c.r) + c.m_b * (c.l - c.r + c.h_b * beta2.cos());
        x.atan2(z)
    }

    /// The static equilibrium with the front wheel up for given balancer angles: the
    /// roll and pitch that put the centre of mass over the rear contact (Newton on the
    /// two horizontal offsets), and the inputs that hold it. `None` if Newton fails.
    pub fn static_wheelie(&self, beta: f64, beta2: f64) -> Option<([f64; NQ], Inputs)> {
        let mut qv = [0.0; NQ];
        qv[q::BETA] = beta;
        qv[q::BETA2] = beta2;
        qv[q::PSI] = self.wheelie_pitch(beta2);
        for _ in 0..30 {
            let c0 = self.com(&qv);
            let res = Vector2::new(c0[0], c0[1]);
            if res.norm() < 1e-13 {
                return Some((qv, self.holding_inputs(&qv)));
            }
            let hstep = 1e-7;
            let mut jac = Matrix2::zeros();
            for (j, k) in [q::PSI, q::ALPHA].into_iter().enumerate() {
                let mut qp = qv;
                qp[k] += hstep;
                let cp = self.com(&qp);
                jac[(0, j)] = (cp[0] - c0[0]) / hstep;
                jac[(1, j)] = (cp[1] - c0[1]) / hstep;
            }
            let d = jac.lu().solve(&res)?;
            qv[q::PSI] -= d[0];
            qv[q::ALPHA] -= d[1];
        }
        None
    }

    /// The inputs that hold a configuration at rest: `B w = -f(q, 0)` on the actuated
    /// rows (the rear wheel force from the wheel row, the balancer torques from theirs).
    /// The configuration is an equilibrium when the unactuated residuals vanish.
    pub fn holding_inputs(&self, qv: &[f64; NQ]) -> Inputs {
        let f = self.forcing(qv, &[0.0; NU]);
        Inputs {
            f_r: -f[u::PHI] / self.consts.r,
            tau_b: -f[u::BETA],
            tau_b2: -f[u::BETA2],
        }
    }

    /// The front wheel lands: a plastic impact that stops its vertical motion
    /// (`psi' = 0`) and, the tyre gripping, the yaw (`theta' = 0`):
    /// `u+ = u- - M^-1 J^T (J M^-1 J^T)^-1 J u-` with `J` the two selector rows.
    /// The kinetic energy lost is `(1/2) (u- - u+)^T M (u- - u+)` (Carnot).
    pub fn impact(&self, qv: &[f64; NQ], u_minus: &[f64; NU]) -> Option<Impact> {
        let m = self.mass_matrix(qv);
        let minv = m.try_inverse()?;
        let rows = [u::THETA, u::PSI];
        let a = Matrix2::from_fn(|i, j| minv[(rows[i], rows[j])]);
        let ju = Vector2::new(u_minus[rows[0]], u_minus[rows[1]]);
        let lambda = a.lu().solve(&ju)?;
        let um = Vector6::from_row_slice(u_minus);
        let mut up = um;
        for k in 0..NU {
            up[k] -= minv[(k, rows[0])] * lambda[0] + minv[(k, rows[1])] * lambda[1];
        }
        up[u::THETA] = 0.0;
        up[u::PSI] = 0.0;
        let du = um - up;
        let arm = self.wheelbase_m * qv[q::PSI].cos() * qv[q::ALPHA].cos();
        Some(Impact {
            u_plus: up.into(),
            normal_impulse_ns: -lambda[1] / arm,
            energy_loss_j: 0.5 * (du.transpose() * m * du)[0],
        })
    }
}

/// The balancer's `(h_b, I_b)` (centre of mass from the joint, inertia about it
/// perpendicular to the arm) with its moving mass at `wheelie.balancer_shift_m` (see
/// [`WheelieModel::new`]). At the robot file's `shift_out` it is Table 2.1's.
pub fn balancer_at_shift(thesis: &ModelParams, wheelie: &WheelieParams) -> (f64, f64) {
    let m_s = wheelie.balancer_moving_mass_kg;
    let s_out = thesis.m_b * thesis.h_b / m_s;
    let i_fixed = thesis.i_b + thesis.m_b * thesis.h_b * thesis.h_b - m_s * s_out * s_out;
    let s = wheelie.balancer_shift_m;
    let h_b = m_s * s / thesis.m_b;
    (h_b, i_fixed + m_s * s * s - thesis.m_b * h_b * h_b)
}

/// Split a state into `(q, u)`.
pub fn split(x: &[f64; NX]) -> ([f64; NQ], [f64; NU]) {
    let mut qv = [0.0; NQ];
    let mut uv = [0.0; NU];
    qv.copy_from_slice(&x[..NQ]);
    uv.copy_from_slice(&x[NQ..]);
    (qv, uv)
}

/// Join `(q, u)` into a state.
pub fn join(qv: &[f64; NQ], uv: &[f64; NU]) -> [f64; NX] {
    let mut x = [0.0; NX];
    x[..NQ].copy_from_slice(qv);
    x[NQ..].copy_from_slice(uv);
    x
}
