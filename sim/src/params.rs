//! The model's parameters in SI units, flat and `Copy` for the hot path.

use crate::robot::Robot;

/// The parameters the model equations use (Table 2.1 symbols, SI units, `eta` in rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelParams {
    /// `m`: bicycle total mass, kg.
    pub m: f64,
    /// `h`: height of the bicycle's centre of mass, m.
    pub h: f64,
    /// `l`: ground to balancer joint, m.
    pub l: f64,
    /// `c`: rear contact to centre of mass, horizontal, m.
    pub c: f64,
    /// `b`: wheelbase, m.
    pub b: f64,
    /// `eta`: head angle, rad.
    pub eta: f64,
    /// `Delta`: trail, m.
    pub delta: f64,
    /// `J_s`: steering inertia, kg·m².
    pub j_s: f64,
    /// `m_b`: balancer mass, kg.
    pub m_b: f64,
    /// `h_b`: balancer joint to balancer centre of mass, m.
    pub h_b: f64,
    /// `I_b`: balancer inertia about its centre of mass, kg·m².
    pub i_b: f64,
    /// Gravitational acceleration, m/s².
    pub g: f64,
}

impl ModelParams {
    /// Table 2.1's nominal values with g = 9.81 m/s² (MODEL-NOTES.md), the same numbers
    /// as `missions/robots/passol.ron`.
    pub const fn thesis() -> Self {
        ModelParams {
            m: 51.2,
            h: 0.42,
            l: 0.68,
            c: 0.35,
            b: 1.06,
            eta: 65.0 * std::f64::consts::PI / 180.0,
            delta: 0.12,
            j_s: 0.32,
            m_b: 10.39,
            h_b: 0.22,
            i_b: 0.18,
            g: 9.81,
        }
    }

    /// The nominal values of a robot file.
    pub fn from_robot(robot: &Robot) -> Self {
        Self::from_params(&robot.params, robot.g)
    }

    /// The nominal values of `p` (the head angle from degrees to radians), with gravity
    /// `g`, m/s².
    pub fn from_params(p: &crate::robot::Params, g: f64) -> Self {
        ModelParams {
            m: p.m.value,
            h: p.h.value,
            l: p.l.value,
            c: p.c.value,
            b: p.b.value,
            eta: p.eta_deg.value.to_radians(),
            delta: p.delta.value,
            j_s: p.j_s.value,
            m_b: p.m_b.value,
            h_b: p.h_b.value,
            i_b: p.i_b.value,
            g,
        }
    }

    /// A parameter set drawn uniformly from each parameter's adjustable range in the robot
    /// file (Table 2.1's ±%), for Monte Carlo sweeps; `g` stays the file's.
    pub fn sample(robot: &Robot, rng: &mut impl rand::Rng) -> Self {
        let p = &robot.params;
        let mut draw = |q: &crate::robot::Param| {
            let (lo, hi) = q.bounds();
            if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            }
        };
        ModelParams {
            m: draw(&p.m),
            h: draw(&p.h),
            l: draw(&p.l),
            c: draw(&p.c),
            b: draw(&p.b),
            eta: draw(&p.eta_deg).to_radians(),
            delta: draw(&p.delta),
            j_s: draw(&p.j_s),
            m_b: draw(&p.m_b),
            h_b: draw(&p.h_b),
            i_b: draw(&p.i_b),
            g: robot.g,
        }
    }

    /// The balancer's inertia about its joint, `I_b + m_b h_b²`, kg·m² (M33 of (2.26)).
    pub fn j_joint(&self) -> f64 {
        self.i_b + self.m_b * self.h_b * self.h_b
    }

    /// The critical speed of self-stabilisation, `V_c = sqrt(b g cos(eta) / sin(eta))`
    /// (the zero of the denominator `V_r² sin(eta) - b g cos(eta)` of (2.36)–(2.38);
    /// MODEL-NOTES.md: the printed (2.39) lost the `sin(eta)`), m/s.
    pub fn critical_speed(&self) -> f64 {
        (self.b * self.g * self.eta.cos() / self.eta.sin()).sqrt()
    }
}
