//! The flywheel balancer of chapter 5 (not in our copy of the thesis; CONTROL-NOTES.md),
//! in the frontal plane of case 1 (standing, steering locked at `sigma = 0`).
//!
//! # Model
//! The balancer arm turns freely about its joint (whole turns: `beta` is unbounded). A
//! linear motor moves a point mass `m_s` along the arm to the distance `r` from the joint;
//! the rest of the balancer (arm, rotor, motor) is rigid with first moment `S0` and inertia
//! `J0` about the joint. Then
//! ```text
//! S(r) = m_b h_b(r)             = S0 + m_s r     (first moment about the joint)
//! J(r) = I_b(r) + m_b h_b(r)²   = J0 + m_s r²    (inertia about the joint)
//! ```
//! so `h_b` and `I_b` change with the shift and `m_b` does not. `S0` and `J0` are chosen so
//! that with the mass "out" (`r = shift_out_m`) the balancer is Table 2.1's (`h_b = 0.22 m`,
//! `I_b = 0.18 kg·m²`). With the frame a rigid body of mass `m` at height `h`, the joint at
//! height `l`, and the arm direction `e = (sin(alpha+beta), cos(alpha+beta))`, the Lagrangian
//! ```text
//! T = ½ M11 alpha_dot² + M12 alpha_dot beta_dot + ½ M22 beta_dot²
//!     + m_s l r_dot sin(beta) alpha_dot + ½ m_s r_dot²
//! M11 = m h² + m_b l² + J + 2 l S cos(beta),  M12 = J + l S cos(beta),  M22 = J
//! V = g ((m h + m_b l) cos(alpha) + S cos(alpha + beta))
//! ```
//! with `r(t)` driven by the servo (a prescribed coordinate) gives
//! ```text
//! M11 a_dd + M12 b_dd = g((m h + m_b l) sin a + S sin(a+b)) + l S sin(b) b_d (2 a_d + b_d)
//!                       - (J_dot + 2 l S_dot cos b) a_d - (J_dot + l S_dot cos b) b_d
//!                       - m_s l (r_dd sin b + r_d cos b b_d)
//! M12 a_dd + M22 b_dd = tau_b + g S sin(a+b) - l S sin(b) a_d² - J_dot (a_d + b_d)
//! ```
//! (`J_dot = 2 m_s r r_dot`, `S_dot = m_s r_dot`). With `r` fixed this is exactly (2.30) with
//! `m_b h_b = S`, `I_b + m_b h_b² = J`; at `S = 0` gravity no longer depends on `beta`: the
//! reaction-wheel pendulum.
//!
//! # The linear motor
//! A position servo, critically damped at `omega = 2π servo_bandwidth_hz`, with a speed
//! limit: `r_dd = 2 omega (v_c - r_dot)`, `v_c = clamp(omega/2 (r_target - r), ±shift_rate_max)`
//! (unsaturated this is `r_dd = omega² (r_target - r) - 2 omega r_dot`); the target is
//! clamped to the travel `[shift_min, shift_max]`, so a critically damped response stays in it.
//!
//! State `[alpha, beta, alpha_dot, beta_dot, r, r_dot]`.

use crate::robot::Robot;

use crate::ode::OdeSystem;
use crate::params::ModelParams;
use crate::trig::sin_cos;

/// The linear motor and the balancer's split into a fixed part and the moving mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftParams {
    /// The moving mass `m_s`, kg.
    pub m_s: f64,
    /// First moment of the fixed part about the joint, `S0`, kg·m.
    pub s0: f64,
    /// Inertia of the fixed part about the joint, `J0`, kg·m².
    pub j0: f64,
    /// Servo natural frequency `omega`, rad/s.
    pub omega: f64,
    /// Speed limit, m/s.
    pub rate_max: f64,
    /// Travel, m.
    pub r_min: f64,
    /// Travel, m.
    pub r_max: f64,
    /// The "centre" position (flywheel), m.
    pub r_centre: f64,
    /// The "out" position (balancer, Table 2.1), m.
    pub r_out: f64,
}

impl ShiftParams {
    /// From a robot file: `S0`, `J0` such that at `shift_out_m` the balancer is `p`'s.
    ///
    /// When `p` is not the file's nominal balancer (a sweep's draw), the moving mass scales
    /// with `m_b` and the positions with `h_b`, so a balancer whose arm was balanced at the
    /// centre stays so; the fixed part's inertia `J0` is kept at least a tenth of the
    /// nominal one (a rare draw of a small `I_b` with a large `h_b` would make it negative).
    pub fn from_robot(robot: &Robot, p: &ModelParams) -> Self {
        let f = &robot.flywheel;
        let l = &robot.limits;
        let km = p.m_b / robot.params.m_b.value;
        let kh = p.h_b / robot.params.h_b.value;
        let nominal = ModelParams::from_robot(robot);
        let j0_nominal = nominal.j_joint() - f.moving_mass_kg * f.shift_out_m * f.shift_out_m;
        let mut sp = Self::derive(
            p,
            f.moving_mass_kg * km,
            f.shift_out_m * kh,
            f.shift_centre_m * kh,
            f.servo_bandwidth_hz,
            l.shift_rate_max,
            l.shift_min,
            l.shift_max,
        );
        sp.j0 = sp.j0.max(0.1 * j0_nominal);
        sp
    }

    /// The thesis robot's flywheel balancer (the numbers of `missions/robots/passol.ron`).
    pub fn thesis() -> Self {
        Self::derive(
            &ModelParams::thesis(),
            9.1432,
            0.25,
            0.0,
            10.0,
            0.5,
            0.0,
            0.26,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn derive(
        p: &ModelParams,
        m_s: f64,
        r_out: f64,
        r_centre: f64,
        bw_hz: f64,
        rate_max: f64,
        r_min: f64,
        r_max: f64,
    ) -> Self {
        ShiftParams {
            m_s,
            s0: p.m_b * p.h_b - m_s * r_out,
            j0: p.j_joint() - m_s * r_out * r_out,
            omega: 2.0 * std::f64::consts::PI * bw_hz,
            rate_max,
            r_min,
            r_max,
            r_centre,
            r_out,
        }
    }

    /// `(S, J)` at shift `r`: first moment and inertia of the balancer about its joint.
    #[inline(always)]
    pub fn moments(&self, r: f64) -> (f64, f64) {
        (self.s0 + self.m_s * r, self.j0 + self.m_s * r * r)
    }

    /// `(h_b, I_b)` at shift `r` for a balancer of mass `m_b`.
    pub fn h_b_i_b(&self, r: f64, m_b: f64) -> (f64, f64) {
        let (s, j) = self.moments(r);
        let h_b = s / m_b;
        (h_b, j - m_b * h_b * h_b)
    }

    /// The servo's acceleration towards `target` (clamped to the travel).
    #[inline(always)]
    pub fn servo(&self, target: f64, r: f64, r_dot: f64) -> f64 {
        let t = target.clamp(self.r_min, self.r_max);
        let v_c = (0.5 * self.omega * (t - r)).clamp(-self.rate_max, self.rate_max);
        2.0 * self.omega * (v_c - r_dot)
    }
}

/// The flywheel balancer with its inputs held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlywheelBalancer {
    /// Frame and balancer parameters (`h_b`, `I_b` are replaced by the shift's).
    pub p: ModelParams,
    /// Linear motor.
    pub shift: ShiftParams,
    /// Balancer torque `tau_b`, N·m.
    pub tau_b: f64,
    /// Linear motor target, m from the joint.
    pub shift_target: f64,
    /// External roll torque (disturbance), N·m.
    pub tau_alpha: f64,
}

impl FlywheelBalancer {
    /// Unforced, the target at the current "out" position.
    pub fn new(p: ModelParams, shift: ShiftParams) -> Self {
        FlywheelBalancer {
            p,
            shift,
            tau_b: 0.0,
            shift_target: shift.r_out,
            tau_alpha: 0.0,
        }
    }

    /// `(alpha_ddot, beta_ddot, r_ddot)`.
    #[inline(always)]
    pub fn accelerations(&self, x: &[f64; 6]) -> (f64, f64, f64) {
        let p = &self.p;
        let sh = &self.shift;
        let (sa, ca) = sin_cos(x[0]);
        let (sb, cb) = sin_cos(x[1]);
        let sab = sa * cb + ca * sb;
        let (ad, bd, r, rd) = (x[2], x[3], x[4], x[5]);
        let rdd = sh.servo(self.shift_target, r, rd);
        let (s, j) = sh.moments(r);
        let s_dot = sh.m_s * rd;
        let j_dot = 2.0 * sh.m_s * r * rd;
        let l = p.l;
        let m11 = p.m * p.h * p.h + p.m_b * l * l + j + 2.0 * l * s * cb;
        let m12 = j + l * s * cb;
        let m22 = j;
        let k1 = p.g * ((p.m * p.h + p.m_b * l) * sa + s * sab) + l * s * sb * bd * (2.0 * ad + bd)
            - (j_dot + 2.0 * l * s_dot * cb) * ad
            - (j_dot + l * s_dot * cb) * bd
            - sh.m_s * l * (rdd * sb + rd * cb * bd)
            + self.tau_alpha;
        let k2 = self.tau_b + p.g * s * sab - l * s * sb * ad * ad - j_dot * (ad + bd);
        let det = m11 * m22 - m12 * m12;
        (
            (m22 * k1 - m12 * k2) / det,
            (m11 * k2 - m12 * k1) / det,
            rdd,
        )
    }

    /// `T + V` of the frame and balancer (the servo's work changes it while `r` moves), J.
    pub fn energy(&self, x: &[f64; 6]) -> f64 {
        let p = &self.p;
        let sh = &self.shift;
        let (a, b, ad, bd, r, rd) = (x[0], x[1], x[2], x[3], x[4], x[5]);
        let (s, j) = sh.moments(r);
        let l = p.l;
        let m11 = p.m * p.h * p.h + p.m_b * l * l + j + 2.0 * l * s * b.cos();
        let m12 = j + l * s * b.cos();
        let t = 0.5 * m11 * ad * ad
            + m12 * ad * bd
            + 0.5 * j * bd * bd
            + sh.m_s * l * rd * b.sin() * ad
            + 0.5 * sh.m_s * rd * rd;
        let v = p.g * ((p.m * p.h + p.m_b * l) * a.cos() + s * (a + b).cos());
        t + v
    }

    /// The force the linear motor exerts on the moving mass along the arm, N (the `r` row
    /// of the Euler–Lagrange equations with `r` as a coordinate): its power `F r_dot` is the
    /// rate at which the servo changes [`FlywheelBalancer::energy`].
    pub fn servo_force(&self, x: &[f64; 6]) -> f64 {
        let p = &self.p;
        let sh = &self.shift;
        let (add, _bdd, rdd) = self.accelerations(x);
        let (a, b, ad, bd, r) = (x[0], x[1], x[2], x[3], x[4]);
        let w = ad + bd;
        // d/dt(m_s r_dot + m_s l sin(b) a_dot) - m_s (r w² + l cos(b) a_dot w) + m_s g cos(a+b)
        sh.m_s * (rdd + p.l * (b.cos() * bd * ad + b.sin() * add))
            - sh.m_s * (r * w * w + p.l * b.cos() * ad * w)
            + sh.m_s * p.g * (a + b).cos()
    }
}

impl OdeSystem<6> for FlywheelBalancer {
    #[inline(always)]
    fn rhs(&self, _t: f64, x: &[f64; 6]) -> [f64; 6] {
        let (add, bdd, rdd) = self.accelerations(x);
        [x[2], x[3], add, bdd, x[5], rdd]
    }
}
