//! Integrators for the wheelie plant: fixed-step RK4 and adaptive Dormand–Prince 5(4)
//! with event location.
//!
//! Local to the wheelie until branch `sim`'s generic integrators are merged (the same
//! methods: Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.4 and §II.6, table 5.2).
//! Everything works on fixed-size arrays: nothing allocates.

/// A first-order system `y' = f(t, y)` of dimension `N`.
pub trait OdeSystem<const N: usize> {
    /// The right-hand side at `(t, y)`.
    fn rhs(&self, t: f64, y: &[f64; N]) -> [f64; N];
}

fn axpy<const N: usize>(y: &[f64; N], h: f64, terms: &[(f64, &[f64; N])]) -> [f64; N] {
    let mut out = *y;
    for (c, k) in terms {
        for i in 0..N {
            out[i] += h * c * k[i];
        }
    }
    out
}

/// One classical Runge–Kutta step of length `h`.
pub fn rk4_step<S: OdeSystem<N>, const N: usize>(
    sys: &S,
    t: f64,
    y: &[f64; N],
    h: f64,
) -> [f64; N] {
    let k1 = sys.rhs(t, y);
    let k2 = sys.rhs(t + 0.5 * h, &axpy(y, h, &[(0.5, &k1)]));
    let k3 = sys.rhs(t + 0.5 * h, &axpy(y, h, &[(0.5, &k2)]));
    let k4 = sys.rhs(t + h, &axpy(y, h, &[(1.0, &k3)]));
    axpy(
        y,
        h,
        &[
            (1.0 / 6.0, &k1),
            (1.0 / 3.0, &k2),
            (1.0 / 3.0, &k3),
            (1.0 / 6.0, &k4),
        ],
    )
}

// Dormand–Prince 5(4) coefficients.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error coefficients: fifth-order weights minus the embedded fourth-order ones.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// One Dormand–Prince step: the fifth-order solution and its error estimate.
pub fn dopri5_step<S: OdeSystem<N>, const N: usize>(
    sys: &S,
    t: f64,
    y: &[f64; N],
    h: f64,
) -> ([f64; N], [f64; N]) {
    let k1 = sys.rhs(t, y);
    let k2 = sys.rhs(t + C2 * h, &axpy(y, h, &[(A21, &k1)]));
    let k3 = sys.rhs(t + C3 * h, &axpy(y, h, &[(A31, &k1), (A32, &k2)]));
    let k4 = sys.rhs(
        t + C4 * h,
        &axpy(y, h, &[(A41, &k1), (A42, &k2), (A43, &k3)]),
    );
    let k5 = sys.rhs(
        t + C5 * h,
        &axpy(y, h, &[(A51, &k1), (A52, &k2), (A53, &k3), (A54, &k4)]),
    );
    let k6 = sys.rhs(
        t + h,
        &axpy(
            y,
            h,
            &[(A61, &k1), (A62, &k2), (A63, &k3), (A64, &k4), (A65, &k5)],
        ),
    );
    let y5 = axpy(
        y,
        h,
        &[(B1, &k1), (B3, &k3), (B4, &k4), (B5, &k5), (B6, &k6)],
    );
    let k7 = sys.rhs(t + h, &y5);
    let mut err = [0.0; N];
    for i in 0..N {
        err[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
    }
    (y5, err)
}

/// Tolerances and step bounds of the adaptive integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance per component.
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: f64,
    /// Smallest step before the integration is declared failed, s.
    pub h_min: f64,
    /// Largest step, s.
    pub h_max: f64,
    /// Time tolerance of a located event, s.
    pub event_tol_s: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            rtol: 1e-8,
            atol: 1e-10,
            h_min: 1e-12,
            h_max: 0.01,
            event_tol_s: 1e-9,
        }
    }
}

/// How an adaptive integration ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome<const N: usize> {
    /// The end time was reached.
    Reached {
        /// The end time, s.
        t: f64,
        /// The state there.
        y: [f64; N],
    },
    /// The event function crossed zero in the watched direction first.
    Event {
        /// The located event time, s.
        t: f64,
        /// The state there.
        y: [f64; N],
    },
}

/// An integration failure.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IntegrationError {
    /// The step size fell below the minimum (stiffness or a singularity).
    #[error("step size underflow at t = {t_s} s")]
    StepUnderflow {
        /// Time of the failure, s.
        t_s: f64,
    },
    /// The state or its derivative became non-finite.
    #[error("non-finite state at t = {t_s} s")]
    NonFinite {
        /// Time of the failure, s.
        t_s: f64,
    },
}

/// Which zero crossings of an event function count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Crossing {
    /// From positive to zero or negative.
    Falling,
    /// From negative to zero or positive.
    Rising,
}

/// Adaptive Dormand–Prince 5(4) with step-size control (PI-free, the classic
/// `0.9 (1/err)^(1/5)` law) and event location by the Illinois method on the step length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dopri5 {
    /// Tolerances and step bounds.
    pub tol: Tolerances,
    /// The step size to try next, s (kept between calls).
    pub h: f64,
}

impl Dopri5 {
    /// A new integrator with the given tolerances.
    pub fn new(tol: Tolerances) -> Self {
        Dopri5 {
            tol,
            h: tol.h_max.min(1e-3),
        }
    }

    fn error_norm<const N: usize>(&self, y0: &[f64; N], y1: &[f64; N], err: &[f64; N]) -> f64 {
        let mut s = 0.0;
        for i in 0..N {
            let sc = self.tol.atol + self.tol.rtol * y0[i].abs().max(y1[i].abs());
            s += (err[i] / sc).powi(2);
        }
        (s / N as f64).sqrt()
    }

    /// Integrate from `(t0, y0)` to `t_end`, stopping early at the first crossing of
    /// `event` in the direction `crossing`, located to `tol.event_tol_s`.
    pub fn integrate<S, G, const N: usize>(
        &mut self,
        sys: &S,
        t0: f64,
        y0: &[f64; N],
        t_end: f64,
        event: Option<(&G, Crossing)>,
    ) -> Result<Outcome<N>, IntegrationError>
    where
        S: OdeSystem<N>,
        G: Fn(f64, &[f64; N]) -> f64,
    {
        let mut t = t0;
        let mut y = *y0;
        let mut g_prev = event.map(|(g, _)| g(t, &y));
        while t < t_end {
            let mut h = self.h.min(self.tol.h_max).min(t_end - t);
            let last = h >= t_end - t;
            if last {
                h = t_end - t;
            }
            let (y1, err) = dopri5_step(sys, t, &y, h);
            if y1.iter().any(|v| !v.is_finite()) {
                if h <= self.tol.h_min {
                    return Err(IntegrationError::NonFinite { t_s: t });
                }
                self.h = 0.25 * h;
                continue;
            }
            let e = self.error_norm(&y, &y1, &err);
            if e > 1.0 {
                self.h = h * (0.9 * e.powf(-0.2)).max(0.2);
                if self.h < self.tol.h_min {
                    return Err(IntegrationError::StepUnderflow { t_s: t });
                }
                continue;
            }
            // Accepted.
            if let (Some((g, crossing)), Some(g0)) = (event, g_prev) {
                let g1 = g(t + h, &y1);
                let crossed = match crossing {
                    Crossing::Falling => g0 > 0.0 && g1 <= 0.0,
                    Crossing::Rising => g0 < 0.0 && g1 >= 0.0,
                };
                if crossed {
                    let (te, ye) = self.locate(sys, g, t, &y, h, g0, g1);
                    self.h = h;
                    return Ok(Outcome::Event { t: te, y: ye });
                }
                g_prev = Some(g1);
            }
            t = if last { t_end } else { t + h };
            y = y1;
            let grow = if e > 0.0 { 0.9 * e.powf(-0.2) } else { 5.0 };
            if !last {
                self.h = h * grow.clamp(0.2, 5.0);
            }
        }
        Ok(Outcome::Reached { t: t_end, y })
    }

    /// Illinois (modified regula falsi) on the step length `s` in `[0, h]`, each trial a
    /// Dormand–Prince step of length `s` from the accepted start.
    #[allow(clippy::too_many_arguments)]
    fn locate<S, G, const N: usize>(
        &self,
        sys: &S,
        g: &G,
        t: f64,
        y: &[f64; N],
        h: f64,
        g0: f64,
        g1: f64,
    ) -> (f64, [f64; N])
    where
        S: OdeSystem<N>,
        G: Fn(f64, &[f64; N]) -> f64,
    {
        let (mut a, mut ga) = (0.0, g0);
        let (mut b, mut gb) = (h, g1);
        let mut yb = dopri5_step(sys, t, y, h).0;
        let mut side = 0i8;
        for _ in 0..100 {
            if (b - a).abs() <= self.tol.event_tol_s {
                break;
            }
            let s = (a * gb - b * ga) / (gb - ga);
            let s = if s.is_finite() && s > a && s < b {
                s
            } else {
                0.5 * (a + b)
            };
            let ys = dopri5_step(sys, t, y, s).0;
            let gs = g(t + s, &ys);
            if gs == 0.0 {
                return (t + s, ys);
            }
            if (gs > 0.0) == (ga > 0.0) {
                a = s;
                ga = gs;
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            } else {
                b = s;
                gb = gs;
                yb = ys;
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            }
        }
        // The end of the bracket on the far side of the crossing: the event has happened.
        (t + b, yb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Oscillator;
    impl OdeSystem<2> for Oscillator {
        fn rhs(&self, _t: f64, y: &[f64; 2]) -> [f64; 2] {
            [y[1], -y[0]]
        }
    }

    #[test]
    fn dopri5_locates_the_first_zero_of_cos() {
        // y = cos t: the first falling zero is at pi/2 (exact).
        let mut ode = Dopri5::new(Tolerances::default());
        let g = |_t: f64, y: &[f64; 2]| y[0];
        let out = ode
            .integrate(
                &Oscillator,
                0.0,
                &[1.0, 0.0],
                5.0,
                Some((&g, Crossing::Falling)),
            )
            .expect("integrates");
        match out {
            Outcome::Event { t, .. } => assert!((t - std::f64::consts::FRAC_PI_2).abs() < 1e-8),
            Outcome::Reached { .. } => panic!("missed the event"),
        }
    }

    #[test]
    fn rk4_is_fourth_order() {
        // Halving the step divides the error by about 2^4 = 16.
        let run = |h: f64| {
            let mut y = [1.0, 0.0];
            let n = (1.0 / h).round() as usize;
            for i in 0..n {
                y = rk4_step(&Oscillator, i as f64 * h, &y, h);
            }
            (y[0] - 1.0f64.cos()).abs()
        };
        let ratio = run(0.1) / run(0.05);
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
    }
}
