//! Linear models: the analytic (2.31) (upright), (2.32) (downward), the steering frame model
//! (2.34) and self-stabilisation (2.36)–(2.39); a numerical Jacobian of any nonlinear model
//! at any state; eigenvalues.

use nalgebra::{Complex, SMatrix, SVector};
use serde::Serialize;

use crate::case1::BalancerOnly;
use crate::ode::OdeSystem;
use crate::params::ModelParams;

/// A linear model `x_dot = A x + B u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linear<const N: usize, const M: usize> {
    /// State matrix.
    pub a: SMatrix<f64, N, N>,
    /// Input matrix.
    pub b: SMatrix<f64, N, M>,
}

/// Which equilibrium of case 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum About {
    /// `alpha* = 0, beta* = 0`: (2.31).
    Upright,
    /// `alpha* = π, beta* = 0`: (2.32) (state `alpha - π`).
    Downward,
}

impl About {
    /// The equilibrium's roll, rad.
    pub fn alpha(self) -> f64 {
        match self {
            About::Upright => 0.0,
            About::Downward => std::f64::consts::PI,
        }
    }
}

/// (2.31) / (2.32): case 1 linearised about upright or downward, `X = [alpha (- π), beta,
/// alpha_dot, beta_dot]`, `u = tau_b`: `E X_dot = F X + G u`, `A = E⁻¹ F`, `B = E⁻¹ G`.
pub fn case1(p: &ModelParams, about: About) -> Linear<4, 1> {
    let (m, h, l, mb, hb, ib, g) = (p.m, p.h, p.l, p.m_b, p.h_b, p.i_b, p.g);
    let e11 = m * h * h + (hb + l).powi(2) * mb + ib;
    let e12 = hb * mb * (hb + l) + ib;
    let e22 = hb * hb * mb + ib;
    let sign = match about {
        About::Upright => 1.0,
        About::Downward => -1.0,
    };
    let f = SMatrix::<f64, 2, 2>::new(
        g * (h * m + mb * l + mb * hb),
        hb * mb * g,
        hb * mb * g,
        hb * mb * g,
    ) * sign;
    let det = e11 * e22 - e12 * e12;
    let einv = SMatrix::<f64, 2, 2>::new(e22, -e12, -e12, e11) / det;
    let a21 = einv * f;
    let b2 = einv * SVector::<f64, 2>::new(0.0, 1.0);
    let mut a = SMatrix::<f64, 4, 4>::zeros();
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    a.fixed_view_mut::<2, 2>(2, 0).copy_from(&a21);
    let mut b = SMatrix::<f64, 4, 1>::zeros();
    b[(2, 0)] = b2[0];
    b[(3, 0)] = b2[1];
    Linear { a, b }
}

/// (2.34): the frame of case 2 (balancer fixed, `M_s11 = m h²` as in (2.33)) at speed
/// `v_r`, upright and straight, with the steering as input: state `[alpha, alpha_dot]`,
/// inputs `[sigma, sigma_dot]`:
/// `alpha_ddot = (c g Δ sin(eta) / h² + v_r² / h) sigma + (g / h) alpha + (c v_r / h) sigma_dot`.
pub fn steering_frame(p: &ModelParams, v_r: f64) -> Linear<2, 2> {
    let (c, g, h) = (p.c, p.g, p.h);
    Linear {
        a: SMatrix::<f64, 2, 2>::new(0.0, 1.0, g / h, 0.0),
        b: SMatrix::<f64, 2, 2>::new(
            0.0,
            0.0,
            c * g * p.delta * p.eta.sin() / (h * h) + v_r * v_r / h,
            c * v_r / h,
        ),
    }
}

/// Self-stabilisation (2.36)–(2.38): with the front fork in quasi-static torque balance
/// and no steering torque, `sigma = -g alpha / D` with `D = v_r² sin(eta) - b g cos(eta)`
/// (2.37), and the roll obeys `alpha_ddot + damping alpha_dot + stiffness alpha = 0` (2.38).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SelfStability {
    /// Speed, m/s.
    pub v_r: f64,
    /// `D = v_r² sin(eta) - b g cos(eta)`, m²/s².
    pub denominator: f64,
    /// Stiffness of (2.38), 1/s²: `g² (h b cos(eta) - c Δ sin(eta)) / (h² D)` as printed
    /// (its sign for `D > 0` is condition (2.40)).
    pub stiffness: f64,
    /// Damping of (2.38), 1/s: `c g v_r sin(eta) / (h D)` (the fourth term of (2.34) with
    /// the effective steering angle `sigma sin(eta)`, as the text says).
    pub damping: f64,
    /// `V_c = sqrt(b g cos(eta) / sin(eta))` (2.39 with MODEL-NOTES' correction), m/s.
    pub critical_speed: f64,
}

/// (2.38) at speed `v_r`.
pub fn self_stability(p: &ModelParams, v_r: f64) -> SelfStability {
    let (se, ce) = p.eta.sin_cos();
    let d = v_r * v_r * se - p.b * p.g * ce;
    SelfStability {
        v_r,
        denominator: d,
        stiffness: p.g * p.g * (p.h * p.b * ce - p.c * p.delta * se) / (p.h * p.h * d),
        damping: p.c * p.g * v_r * se / (p.h * d),
        critical_speed: p.critical_speed(),
    }
}

impl SelfStability {
    /// Eigenvalues of (2.38).
    pub fn eigenvalues(&self) -> [Complex<f64>; 2] {
        let m = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -self.stiffness, -self.damping);
        sorted(m.complex_eigenvalues().iter().copied())
    }
}

/// `∂f/∂x` of `f: R^M -> R^N` at `x` by central differences with relative step `h`
/// (per component `h max(1, |x_i|)`).
pub fn jacobian_fn<const N: usize, const M: usize>(
    f: impl Fn(&[f64; M]) -> [f64; N],
    x: &[f64; M],
    h: f64,
) -> SMatrix<f64, N, M> {
    let mut j = SMatrix::<f64, N, M>::zeros();
    for k in 0..M {
        let d = h * x[k].abs().max(1.0);
        let (mut xp, mut xm) = (*x, *x);
        xp[k] += d;
        xm[k] -= d;
        let (fp, fm) = (f(&xp), f(&xm));
        for i in 0..N {
            j[(i, k)] = (fp[i] - fm[i]) / (2.0 * d);
        }
    }
    j
}

/// The numerical Jacobian `∂f/∂x` of a system at `(t, x)`.
pub fn jacobian<S: OdeSystem<N>, const N: usize>(
    sys: &S,
    t: f64,
    x: &[f64; N],
) -> SMatrix<f64, N, N> {
    jacobian_fn(|y| sys.rhs(t, y), x, 1e-6)
}

/// Case 1 linearised numerically at any state `x` (with `tau_b = tau_b0`): `(A, B)`.
pub fn case1_numerical(p: &ModelParams, x: &[f64; 4], tau_b0: f64) -> Linear<4, 1> {
    let sys = BalancerOnly {
        tau_b: tau_b0,
        ..BalancerOnly::new(*p)
    };
    let a = jacobian(&sys, 0.0, x);
    let b = jacobian_fn(
        |u: &[f64; 1]| BalancerOnly { tau_b: u[0], ..sys }.rhs(0.0, x),
        &[tau_b0],
        1e-6,
    );
    Linear { a, b }
}

/// Eigenvalues of a 4×4 matrix, sorted by real part then imaginary part, descending.
pub fn eigenvalues(a: &SMatrix<f64, 4, 4>) -> [Complex<f64>; 4] {
    sorted(a.complex_eigenvalues().iter().copied())
}

/// Eigenvalues of a square matrix of any size (not for the hot path), sorted as
/// [`eigenvalues`].
pub fn eigenvalues_dyn(a: nalgebra::DMatrix<f64>) -> Vec<Complex<f64>> {
    let mut v: Vec<_> = a.complex_eigenvalues().iter().copied().collect();
    v.sort_by(|a, b| b.re.total_cmp(&a.re).then(b.im.total_cmp(&a.im)));
    v
}

fn sorted<const N: usize>(it: impl Iterator<Item = Complex<f64>>) -> [Complex<f64>; N] {
    let mut out = [Complex::new(0.0, 0.0); N];
    for (o, v) in out.iter_mut().zip(it) {
        *o = v;
    }
    out.sort_by(|a, b| b.re.total_cmp(&a.re).then(b.im.total_cmp(&a.im)));
    out
}

/// What `draisine model linearize` reports (serialised as its JSON).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinearReport {
    /// The equilibrium.
    pub about: About,
    /// State names, in the order of `A`'s rows.
    pub states: [&'static str; 4],
    /// The input's name.
    pub input: &'static str,
    /// `A` (4×4, rows), (2.31) or (2.32).
    #[serde(rename = "A")]
    pub a: [[f64; 4]; 4],
    /// `B` (4 entries).
    #[serde(rename = "B")]
    pub b: [f64; 4],
    /// Eigenvalues of `A` as `[re, im]`, sorted by real part, descending.
    pub eigenvalues: [[f64; 2]; 4],
    /// Largest difference between `A`, `B` and the numerical Jacobian of (2.30).
    pub numerical_jacobian_max_diff: f64,
    /// At a speed: the steering frame model (2.34) and self-stabilisation (2.38).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at_speed: Option<SpeedReport>,
}

/// The speed-dependent part of [`LinearReport`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpeedReport {
    /// Speed, m/s.
    pub v_r: f64,
    /// (2.34): `A` for `[alpha, alpha_dot]`.
    #[serde(rename = "steering_A")]
    pub steering_a: [[f64; 2]; 2],
    /// (2.34): `B` for inputs `[sigma, sigma_dot]`.
    #[serde(rename = "steering_B")]
    pub steering_b: [[f64; 2]; 2],
    /// (2.38).
    pub self_stability: SelfStability,
    /// Eigenvalues of (2.38) as `[re, im]`.
    pub self_stability_eigenvalues: [[f64; 2]; 2],
}

fn rows<const N: usize, const M: usize>(m: &SMatrix<f64, N, M>) -> [[f64; M]; N] {
    let mut out = [[0.0; M]; N];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = m[(i, j)];
        }
    }
    out
}

fn pairs<const N: usize>(e: &[Complex<f64>; N]) -> [[f64; 2]; N] {
    let mut out = [[0.0; 2]; N];
    for (o, v) in out.iter_mut().zip(e) {
        // Print -0.0 as 0.0.
        *o = [v.re + 0.0, v.im + 0.0];
    }
    out
}

/// The report of `draisine model linearize`.
pub fn report(p: &ModelParams, about: About, speed: Option<f64>) -> LinearReport {
    let lin = case1(p, about);
    let num = case1_numerical(p, &[about.alpha(), 0.0, 0.0, 0.0], 0.0);
    let diff = (lin.a - num.a).amax().max((lin.b - num.b).amax());
    LinearReport {
        about,
        states: crate::case1::STATE_NAMES,
        input: "tau_b",
        a: rows(&lin.a),
        b: [lin.b[0], lin.b[1], lin.b[2], lin.b[3]],
        eigenvalues: pairs(&eigenvalues(&lin.a)),
        numerical_jacobian_max_diff: diff,
        at_speed: speed.map(|v| {
            let s = steering_frame(p, v);
            let st = self_stability(p, v);
            SpeedReport {
                v_r: v,
                steering_a: rows(&s.a),
                steering_b: rows(&s.b),
                self_stability: st,
                self_stability_eigenvalues: pairs(&st.eigenvalues()),
            }
        }),
    }
}
