//! The controllers' own copy of the design model: case 1 of the thesis, (2.30), and the
//! constant-speed linearisation of (2.29).
//!
//! A model-based controller holds the model it was designed on, with the *nominal*
//! parameters of the robot file; the simulator (`draisine-sim`) runs the plant with its own
//! parameters, so a test can give the plant other values than the controller believes.
//!
//! Case 1 (steering locked, `v_r = 0`), (2.30):
//! `M11(beta) alpha_ddot + M12(beta) beta_ddot = K1`, `M12 alpha_ddot + M22 beta_ddot = K2 + tau_b` with
//! `M11 = I_b + m h² + m_b (h_b² + l²) + 2 h_b l m_b cos(beta)`,
//! `M12 = I_b + h_b m_b (h_b + l cos(beta))`, `M22 = I_b + m_b h_b²`,
//! `K1 = h m g sin(alpha) + m_b (g (l sin(alpha) + h_b sin(alpha + beta)) + h_b l beta_dot (2 alpha_dot + beta_dot) sin(beta))`,
//! `K2 = h_b m_b (g sin(alpha + beta) - l alpha_dot² sin(beta))`.
//! (The thesis writes `M_b11`, `M_b12`, `M_b22`, `K_b1`, `K_b2`; in (2.26) the same entries
//! are `M11`, `M13`, `M33`.)
//!
//! The kinetic energy does not depend on `alpha`, so the momentum
//! `p = M11 alpha_dot + M12 beta_dot` obeys `p_dot = G(alpha, beta)` exactly, with
//! `G = g ((m h + m_b l) sin(alpha) + m_b h_b sin(alpha + beta))` (CONTROL-NOTES; checked
//! below by differentiating `p` along the model).

use draisine_sim::flywheel::ShiftParams;

/// The physical parameters the controllers are designed on: the simulator's
/// [`draisine_sim::ModelParams`] (Table 2.1 symbols, SI), read from the same robot file,
/// with the nominal values.
pub type DesignParams = draisine_sim::ModelParams;

/// What the controllers derive from the design parameters.
pub trait DesignModel {
    /// The case-1 model with the balancer mass at distance `h_b` from the joint and the
    /// balancer's own inertia `i_b` (the flywheel balancer's linear motor changes both).
    fn case1_at(&self, h_b: f64, i_b: f64) -> Case1;
    /// The case-1 model at the nominal balancer geometry.
    fn case1(&self) -> Case1;
    /// Largest roll the balancer can hold statically (CONTROL-NOTES):
    /// `asin(m_b h_b / (m h + m_b l))`, rad (about 4.6° for Table 2.1).
    fn static_lean_limit(&self) -> f64;
}

impl DesignModel for DesignParams {
    fn case1_at(&self, h_b: f64, i_b: f64) -> Case1 {
        Case1::new(self.m, self.h, self.l, self.m_b, h_b, i_b, self.g)
    }
    fn case1(&self) -> Case1 {
        self.case1_at(self.h_b, self.i_b)
    }
    fn static_lean_limit(&self) -> f64 {
        (self.m_b * self.h_b / (self.m * self.h + self.m_b * self.l))
            .clamp(-1.0, 1.0)
            .asin()
    }
}

/// The flywheel balancer's geometry (robot file's `flywheel` section; CONTROL-NOTES): a
/// mass `m_s` moves along the arm, so the first moment `m_b h_b = S0 + m_s r` and the
/// inertia about the joint `I_b + m_b h_b² = J0 + m_s r²` change with the mass's distance
/// `r` from the joint (the observation's `shift`); `m_b` does not. `S0` and `J0` are fixed
/// so that at `shift_out` the balancer is Table 2.1's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalancerGeometry {
    m_b: f64,
    shift: ShiftParams,
    /// Position of the mass in balancer mode, m.
    pub shift_out: f64,
    /// Position of the mass in flywheel mode, m.
    pub shift_centre: f64,
}

impl BalancerGeometry {
    /// From the simulator's description of the same robot file's flywheel section.
    pub fn new(p: &DesignParams, shift: ShiftParams) -> Self {
        BalancerGeometry {
            m_b: p.m_b,
            shift,
            shift_out: shift.r_out,
            shift_centre: shift.r_centre,
        }
    }

    /// From a robot file.
    pub fn from_robot(robot: &draisine_sim::robot::Robot, p: &DesignParams) -> Self {
        BalancerGeometry::new(p, ShiftParams::from_robot(robot, p))
    }

    /// A balancer without a linear motor: `h_b`, `I_b` fixed whatever the shift says.
    pub fn fixed(p: &DesignParams) -> Self {
        let shift = ShiftParams {
            m_s: 0.0,
            s0: p.m_b * p.h_b,
            j0: p.j_joint(),
            r_min: p.h_b,
            r_max: p.h_b,
            r_centre: p.h_b,
            r_out: p.h_b,
            ..ShiftParams::thesis()
        };
        BalancerGeometry::new(p, shift)
    }

    /// The thesis robot's flywheel balancer (`missions/robots/passol.ron`: 9.1432 kg moving
    /// between 0 and 0.25 m).
    pub fn passol() -> Self {
        BalancerGeometry::new(&DesignParams::thesis(), ShiftParams::thesis())
    }

    /// `(h_b, I_b)` with the mass at `shift` (clamped to the travel between centre and out).
    #[inline]
    pub fn at(&self, shift: f64) -> (f64, f64) {
        let lo = self.shift_centre.min(self.shift_out);
        let hi = self.shift_centre.max(self.shift_out);
        self.shift.h_b_i_b(shift.clamp(lo, hi), self.m_b)
    }

    /// How far the mass is out: 0 at the centre (flywheel), 1 out (balancer).
    #[inline]
    pub fn fraction_out(&self, shift: f64) -> f64 {
        let span = self.shift_out - self.shift_centre;
        if span.abs() < 1e-12 {
            1.0
        } else {
            ((shift - self.shift_centre) / span).clamp(0.0, 1.0)
        }
    }
}

/// Case 1, (2.30), with precomputed constants. Cheap to build (a handful of flops and one
/// square root), so a controller may rebuild it each tick when `h_b` moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case1 {
    /// `m_b h_b`, kg m.
    mbhb: f64,
    /// `m h + m_b l`, kg m.
    mh_mbl: f64,
    /// `m_b h_b l`, kg m².
    mbhbl: f64,
    /// Constant part of `M11`: `I_b + m h² + m_b (h_b² + l²)`.
    d: f64,
    /// Constant part of `M12` and `M22`: `I_b + m_b h_b²`.
    a: f64,
    g: f64,
    /// `2 / sqrt(d² - e²)` with `e = 2 m_b h_b l`, for the integral of `1 / M11`.
    inv_root: f64,
    /// `sqrt((d - e) / (d + e))`.
    k_tan: f64,
    /// `b(0)` of the chain law, `(G_beta M11 - G_alpha M12) / det M` at upright.
    upright_b: f64,
}

/// The entries of (2.30) and of `G` at one state, from its sines and cosines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    /// `M11`.
    pub m11: f64,
    /// `M12`.
    pub m12: f64,
    /// `M22`.
    pub m22: f64,
    /// `G`.
    pub g: f64,
    /// `∂G/∂alpha`.
    pub g_a: f64,
    /// `∂G/∂beta`.
    pub g_b: f64,
    /// `∂²G/∂alpha∂beta`.
    pub g_ab: f64,
    /// `m_b h_b l`.
    pub mbhbl: f64,
    /// The gravity part of `K2`, `m_b h_b g sin(alpha + beta)`.
    pub k2_gravity: f64,
}

impl Case1 {
    /// Build from the physical parameters (Table 2.1 symbols, SI).
    pub fn new(m: f64, h: f64, l: f64, m_b: f64, h_b: f64, i_b: f64, g: f64) -> Case1 {
        let d = i_b + m * h * h + m_b * (h_b * h_b + l * l);
        let e = 2.0 * m_b * h_b * l;
        let (m11, m12, m22) = (d + e, i_b + m_b * h_b * (h_b + l), i_b + m_b * h_b * h_b);
        let (g_a, g_b) = (g * (m * h + m_b * l + m_b * h_b), g * m_b * h_b);
        let upright_b = (g_b * m11 - g_a * m12) / (m11 * m22 - m12 * m12);
        Case1 {
            upright_b,
            mbhb: m_b * h_b,
            mh_mbl: m * h + m_b * l,
            mbhbl: m_b * h_b * l,
            d,
            a: i_b + m_b * h_b * h_b,
            g,
            inv_root: 2.0 / (d * d - e * e).sqrt(),
            k_tan: ((d - e) / (d + e)).sqrt(),
        }
    }

    /// `M11(beta)`.
    #[inline]
    pub fn m11(&self, beta: f64) -> f64 {
        self.d + 2.0 * self.mbhbl * beta.cos()
    }
    /// `M12(beta)` (the thesis' `M_b12`, `M13` of (2.26)).
    #[inline]
    pub fn m12(&self, beta: f64) -> f64 {
        self.a + self.mbhbl * beta.cos()
    }
    /// `M22` (constant).
    #[inline]
    pub fn m22(&self) -> f64 {
        self.a
    }

    /// Gravity term `G(alpha, beta) = g ((m h + m_b l) sin(alpha) + m_b h_b sin(alpha + beta))`.
    #[inline]
    pub fn gravity(&self, alpha: f64, beta: f64) -> f64 {
        self.g * (self.mh_mbl * alpha.sin() + self.mbhb * (alpha + beta).sin())
    }

    /// `(∂G/∂alpha, ∂G/∂beta)`.
    #[inline]
    pub fn gravity_gradient(&self, alpha: f64, beta: f64) -> (f64, f64) {
        let gb = self.g * self.mbhb * (alpha + beta).cos();
        (self.g * self.mh_mbl * alpha.cos() + gb, gb)
    }

    /// The entries at a state given by `sin`/`cos` of `alpha`, `beta`, `alpha + beta`.
    #[inline]
    pub fn terms(&self, sa: f64, ca: f64, _sb: f64, cb: f64, sab: f64, cab: f64) -> Terms {
        let gb = self.g * self.mbhb;
        Terms {
            m11: self.d + 2.0 * self.mbhbl * cb,
            m12: self.a + self.mbhbl * cb,
            m22: self.a,
            g: self.g * self.mh_mbl * sa + gb * sab,
            g_a: self.g * self.mh_mbl * ca + gb * cab,
            g_b: gb * cab,
            g_ab: -gb * sab,
            mbhbl: self.mbhbl,
            k2_gravity: gb * sab,
        }
    }

    /// How much `chi` grows when the arm makes one whole turn (`beta → beta + 2π`).
    #[inline]
    pub fn chi_per_turn(&self) -> f64 {
        std::f64::consts::PI * (1.0 + (self.a - 0.5 * self.d) * self.inv_root)
    }

    /// `b(0)` of the chain law at upright.
    #[inline]
    pub fn upright_b(&self) -> f64 {
        self.upright_b
    }

    /// `∂G/∂alpha` at upright, `g (m h + m_b l + m_b h_b)`.
    #[inline]
    pub fn upright_g_alpha(&self) -> f64 {
        self.g * (self.mh_mbl + self.mbhb)
    }

    /// [`Case1::chi`] from `sin(beta)`, `cos(beta)` already known (`tan(beta/2) = sin/(1 + cos)`).
    #[inline]
    pub fn chi_trig(&self, alpha: f64, beta: f64, sb: f64, cb: f64) -> f64 {
        use std::f64::consts::PI;
        let turns = ((beta + PI) / (2.0 * PI)).floor();
        let r = beta - turns * 2.0 * PI;
        let inner = if 1.0 + cb < 1e-12 {
            r.signum() * PI / 2.0
        } else {
            (self.k_tan * sb / (1.0 + cb)).atan()
        };
        alpha + 0.5 * beta + (self.a - 0.5 * self.d) * self.inv_root * (inner + turns * PI)
    }

    /// `∂²G/∂alpha∂beta = ∂²G/∂beta² = -g m_b h_b sin(alpha + beta)`.
    #[inline]
    pub fn gravity_cross(&self, alpha: f64, beta: f64) -> f64 {
        -self.g * self.mbhb * (alpha + beta).sin()
    }

    /// Right-hand sides `(K1, K2)` of (2.30).
    #[inline]
    pub fn k(&self, alpha: f64, beta: f64, alpha_dot: f64, beta_dot: f64) -> (f64, f64) {
        let sab = (alpha + beta).sin();
        let sb = beta.sin();
        let k1 =
            self.gravity(alpha, beta) + self.mbhbl * beta_dot * (2.0 * alpha_dot + beta_dot) * sb;
        let k2 = self.mbhb * self.g * sab - self.mbhbl * alpha_dot * alpha_dot * sb;
        (k1, k2)
    }

    /// Accelerations `(alpha_ddot, beta_ddot)` of (2.30) under balancer torque `tau_b`.
    #[inline]
    pub fn accel(
        &self,
        alpha: f64,
        beta: f64,
        alpha_dot: f64,
        beta_dot: f64,
        tau_b: f64,
    ) -> (f64, f64) {
        let (k1, k2) = self.k(alpha, beta, alpha_dot, beta_dot);
        let m11 = self.m11(beta);
        let m12 = self.m12(beta);
        let m22 = self.a;
        let det = m11 * m22 - m12 * m12;
        let k2t = k2 + tau_b;
        ((m22 * k1 - m12 * k2t) / det, (m11 * k2t - m12 * k1) / det)
    }

    /// Momentum about the contact line `p = M11 alpha_dot + M12 beta_dot`.
    #[inline]
    pub fn momentum(&self, beta: f64, alpha_dot: f64, beta_dot: f64) -> f64 {
        self.m11(beta) * alpha_dot + self.m12(beta) * beta_dot
    }

    /// `∫_0^beta M12(s) / M11(s) ds`, in closed form and continuous through whole turns of
    /// the balancer. With `M12/M11 = 1/2 + (a - d/2) / (d + e cos s)` and
    /// `∫_0^r ds / (d + e cos s) = 2 / sqrt(d² - e²) atan(sqrt((d - e)/(d + e)) tan(r/2))` for
    /// `|r| < π`, each whole turn adds `2π / sqrt(d² - e²)`.
    #[inline]
    pub fn momentum_angle_integral(&self, beta: f64) -> f64 {
        use std::f64::consts::PI;
        let turns = ((beta + PI) / (2.0 * PI)).floor();
        let r = beta - turns * 2.0 * PI;
        let half = 0.5 * r;
        // atan(k tan(r/2)) is continuous on (-π, π); at r = -π it tends to -π/2.
        let inner = if half.cos().abs() < 1e-15 {
            half.signum() * PI / 2.0
        } else {
            (self.k_tan * half.tan()).atan()
        };
        let int_inv = self.inv_root * (inner + turns * PI);
        0.5 * beta + (self.a - 0.5 * self.d) * int_inv
    }

    /// The normal-form position `chi = alpha + ∫_0^beta M12/M11` (so `chi_dot = p / M11`).
    #[inline]
    pub fn chi(&self, alpha: f64, beta: f64) -> f64 {
        alpha + self.momentum_angle_integral(beta)
    }

    /// The balancer angle that holds the frame statically at roll `alpha` (`G = 0`), or
    /// `None` beyond the static limit `asin(m_b h_b / (m h + m_b l))`.
    pub fn static_beta(&self, alpha: f64) -> Option<f64> {
        if self.mbhb <= 0.0 {
            return (alpha == 0.0).then_some(0.0);
        }
        let s = -self.mh_mbl * alpha.sin() / self.mbhb;
        (s.abs() <= 1.0).then(|| s.asin() - alpha)
    }

    /// `m_b h_b`, kg m.
    pub fn mbhb(&self) -> f64 {
        self.mbhb
    }
    /// `m h + m_b l`, kg m.
    pub fn mh_mbl(&self) -> f64 {
        self.mh_mbl
    }

    /// The linearisation (2.31) about upright, `X = [alpha, beta, alpha_dot, beta_dot]`:
    /// returns `(A, B)` of `X_dot = A X + B tau_b`.
    pub fn linear_upright(&self) -> ([[f64; 4]; 4], [f64; 4]) {
        let m11 = self.m11(0.0);
        let m12 = self.m12(0.0);
        let m22 = self.a;
        let det = m11 * m22 - m12 * m12;
        let (f11, f12) = (self.g * (self.mh_mbl + self.mbhb), self.g * self.mbhb);
        let (f21, f22) = (self.g * self.mbhb, self.g * self.mbhb);
        // E^-1 for the lower block.
        let (i11, i12, i22) = (m22 / det, -m12 / det, m11 / det);
        let a21 = [
            [i11 * f11 + i12 * f21, i11 * f12 + i12 * f22],
            [i12 * f11 + i22 * f21, i12 * f12 + i22 * f22],
        ];
        let a = [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [a21[0][0], a21[0][1], 0.0, 0.0],
            [a21[1][0], a21[1][1], 0.0, 0.0],
        ];
        (a, [0.0, 0.0, i12, i22])
    }
}

/// The linearisation of (2.29) about upright and straight running at constant speed `v`:
/// state `[alpha, beta, sigma, alpha_dot, beta_dot, sigma_dot]`, inputs `[tau_b, tau_sigma]`.
///
/// From (2.29) with `sin x ≈ x`, `cos x ≈ 1` and products of small quantities dropped:
/// `K1 ≈ g (m h + m_b (l + h_b)) alpha + g m_b h_b beta + (c m g Delta sin(eta) + v² (m h + m_b (l + h_b))) sigma + c h m v sigma_dot`,
/// `K3 ≈ h_b m_b (g (alpha + beta) + v² sigma)`, `K4 ≈ c Delta g m sin(eta) alpha`, and
/// `M44 = J_s b² / sin²(eta)` at `sigma = 0`.
pub fn linear_at_speed(p: &DesignParams, v: f64) -> ([[f64; 6]; 6], [[f64; 2]; 6]) {
    let c1 = p.case1();
    let m11 = c1.m11(0.0);
    let m13 = c1.m12(0.0);
    let m33 = c1.m22();
    let det = m11 * m33 - m13 * m13;
    let (i11, i13, i33) = (m33 / det, -m13 / det, m11 / det);
    let se = p.eta.sin();
    let m44 = p.j_s * p.b * p.b / (se * se);
    let mass_height = p.m * p.h + p.m_b * (p.l + p.h_b);
    let trail = p.c * p.m * p.g * p.delta * se;
    // K1 and K3 rows as coefficients of [alpha, beta, sigma, alpha_dot, beta_dot, sigma_dot].
    let k1 = [
        p.g * mass_height,
        p.g * p.m_b * p.h_b,
        trail + v * v * mass_height,
        0.0,
        0.0,
        p.c * p.h * p.m * v,
    ];
    let k3 = [
        p.g * p.m_b * p.h_b,
        p.g * p.m_b * p.h_b,
        p.m_b * p.h_b * v * v,
        0.0,
        0.0,
        0.0,
    ];
    let mut a = [[0.0; 6]; 6];
    a[0][3] = 1.0;
    a[1][4] = 1.0;
    a[2][5] = 1.0;
    for j in 0..6 {
        a[3][j] = i11 * k1[j] + i13 * k3[j];
        a[4][j] = i13 * k1[j] + i33 * k3[j];
    }
    a[5][0] = trail / m44;
    let mut b = [[0.0; 2]; 6];
    b[3][0] = i13;
    b[4][0] = i33;
    b[5][1] = 1.0 / m44;
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: DesignParams = DesignParams::thesis();

    /// MODEL-NOTES: (2.41) with Table 2.1 and g = 9.81.
    #[test]
    fn reproduces_2_41() {
        let (a, b) = P.case1().linear_upright();
        let want = [[22.2589, -4.9563], [-40.0869, 49.0748]];
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (a[2 + i][j] - want[i][j]).abs() < 1e-4,
                    "A21[{i}][{j}] = {}",
                    a[2 + i][j]
                );
            }
        }
        assert!(
            (b[2] + 0.3181).abs() < 1e-4 && (b[3] - 2.5067).abs() < 1e-4,
            "{b:?}"
        );
    }

    /// `p_dot = G` along the model (CONTROL-NOTES' symmetry claim), by finite differences.
    #[test]
    fn momentum_derivative_is_gravity() {
        let c = P.case1();
        let (al, be, ad, bd, tau) = (0.3, -0.7, 0.9, -2.1, 3.0);
        let (add, bdd) = c.accel(al, be, ad, bd, tau);
        let h = 1e-6;
        let p0 = c.momentum(be, ad, bd);
        let p1 = c.momentum(be + h * bd, ad + h * add, bd + h * bdd);
        let p_dot = (p1 - p0) / h;
        assert!(
            (p_dot - c.gravity(al, be)).abs() < 1e-4,
            "{p_dot} vs {}",
            c.gravity(al, be)
        );
    }

    /// The trigonometric shortcut gives the same `chi` and entries.
    #[test]
    fn chi_trig_matches() {
        let c = P.case1();
        for k in -30..30 {
            let (al, be) = (0.1 * k as f64, 0.41 * k as f64);
            let (sb, cb) = be.sin_cos();
            assert!(
                (c.chi_trig(al, be, sb, cb) - c.chi(al, be)).abs() < 1e-12,
                "{be}"
            );
            let (sa, ca) = al.sin_cos();
            let (sab, cab) = (al + be).sin_cos();
            let t = c.terms(sa, ca, sb, cb, sab, cab);
            assert!((t.g - c.gravity(al, be)).abs() < 1e-9 && (t.m11 - c.m11(be)).abs() < 1e-12);
        }
    }

    /// `d chi / d beta = M12 / M11` everywhere, also across whole turns.
    #[test]
    fn chi_integral_derivative() {
        let c = P.case1();
        let h = 1e-6;
        for k in -40..40 {
            let beta = k as f64 * 0.37;
            let d = (c.momentum_angle_integral(beta + h) - c.momentum_angle_integral(beta - h))
                / (2.0 * h);
            assert!(
                (d - c.m12(beta) / c.m11(beta)).abs() < 1e-6,
                "beta {beta}: {d}"
            );
        }
        assert_eq!(c.momentum_angle_integral(0.0), 0.0);
        let turn = c.momentum_angle_integral(0.3 + 2.0 * std::f64::consts::PI)
            - c.momentum_angle_integral(0.3);
        assert!((turn - c.chi_per_turn()).abs() < 1e-12);
    }

    /// CONTROL-NOTES: about 4.6° for Table 2.1.
    #[test]
    fn static_limit() {
        let deg = P.static_lean_limit().to_degrees();
        assert!((deg - 4.59).abs() < 0.01, "{deg}");
        let c = P.case1();
        let beta = c.static_beta(0.03).expect("inside the limit");
        assert!(c.gravity(0.03, beta).abs() < 1e-9);
        assert!(c.static_beta(0.09).is_none());
    }

    /// At the out position the flywheel geometry is Table 2.1's; at the centre gravity no
    /// longer depends on beta (robot file's derivation: S0 = 0, J0 = 0.1114 kg m²).
    #[test]
    fn flywheel_geometry() {
        let g = BalancerGeometry::passol();
        let (h_b, i_b) = g.at(0.25);
        assert!(
            (h_b - 0.22).abs() < 1e-4 && (i_b - 0.18).abs() < 1e-4,
            "{h_b} {i_b}"
        );
        let (h0, i0) = g.at(0.0);
        assert!(h0.abs() < 1e-4 && (i0 - 0.1114).abs() < 1e-3, "{h0} {i0}");
    }

    /// At `v = 0` the linear model's roll/balancer block is (2.41)'s (plus the trail term).
    #[test]
    fn speed_model_reduces_to_case1() {
        let (a6, b6) = linear_at_speed(&P, 0.0);
        let (a4, b4) = P.case1().linear_upright();
        for i in 0..2 {
            for j in 0..2 {
                assert!((a6[3 + i][j] - a4[2 + i][j]).abs() < 1e-4);
            }
        }
        assert!((b6[3][0] - b4[2]).abs() < 1e-12 && (b6[4][0] - b4[3]).abs() < 1e-12);
    }
}
