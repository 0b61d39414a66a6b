//! Integrators, generic over a state-space system [`OdeSystem`] of fixed dimension `N`:
//! fixed-step RK4 ([`rk4_step`], [`rk4_step_from`], [`rk4_substeps`]) for the plant at the control rate, and
//! an adaptive Dormand–Prince 5(4) ([`Dopri5`]) with dense output and event location for
//! reference runs and contact events (the wheelie model reuses both).
//!
//! States are plain `[f64; N]` arrays: nothing here allocates.

// Index loops over the stages read like the Butcher tableau they implement.
#![allow(clippy::needless_range_loop)]

/// A system `x_dot = f(t, x)` of dimension `N`. Inputs are part of the system value (they
/// are held over a step, as a zero-order hold does).
pub trait OdeSystem<const N: usize> {
    /// The right-hand side `f(t, x)`.
    fn rhs(&self, t: f64, x: &[f64; N]) -> [f64; N];
}

#[inline(always)]
fn axpy<const N: usize>(x: &[f64; N], a: f64, k: &[f64; N]) -> [f64; N] {
    let mut out = *x;
    for i in 0..N {
        out[i] += a * k[i];
    }
    out
}

/// One classical Runge–Kutta step of size `h` from `(t, x)`; `x` is updated in place.
#[inline]
pub fn rk4_step<S: OdeSystem<N> + ?Sized, const N: usize>(
    sys: &S,
    t: f64,
    x: &mut [f64; N],
    h: f64,
) {
    let k1 = sys.rhs(t, x);
    rk4_step_from(sys, t, x, h, k1);
}

/// [`rk4_step`] with its first stage `k1 = f(t, x)` already evaluated (by a caller that
/// evaluates more than the right-hand side at `x`, as `draisine model response` its energy).
#[inline]
pub fn rk4_step_from<S: OdeSystem<N> + ?Sized, const N: usize>(
    sys: &S,
    t: f64,
    x: &mut [f64; N],
    h: f64,
    k1: [f64; N],
) {
    let k2 = sys.rhs(t + 0.5 * h, &axpy(x, 0.5 * h, &k1));
    let k3 = sys.rhs(t + 0.5 * h, &axpy(x, 0.5 * h, &k2));
    let k4 = sys.rhs(t + h, &axpy(x, h, &k3));
    let h6 = h / 6.0;
    for i in 0..N {
        x[i] += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    }
}

/// Advance by `dt` in `n` equal RK4 substeps (at least one).
pub fn rk4_substeps<S: OdeSystem<N> + ?Sized, const N: usize>(
    sys: &S,
    t: f64,
    x: &mut [f64; N],
    dt: f64,
    n: usize,
) {
    let n = n.max(1);
    let h = dt / n as f64;
    for i in 0..n {
        rk4_step(sys, t + i as f64 * h, x, h);
    }
}

/// Tolerances and limits of [`Dopri5`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dopri5Options {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Largest step, s.
    pub h_max: f64,
    /// First trial step, s (0: chosen from the tolerances).
    pub h_init: f64,
    /// Most steps (accepted and rejected) per [`Dopri5::advance_to`] call.
    pub max_steps: usize,
    /// Time tolerance of event location, s.
    pub event_tol: f64,
}

impl Default for Dopri5Options {
    fn default() -> Self {
        Dopri5Options {
            rtol: 1e-10,
            atol: 1e-12,
            h_max: 0.01,
            h_init: 0.0,
            max_steps: 10_000_000,
            event_tol: 1e-12,
        }
    }
}

impl Dopri5Options {
    /// Tight tolerances for reference runs and conservation checks (`rtol` 1e-12,
    /// `atol` 1e-13, steps of at most 10 ms).
    pub fn reference() -> Self {
        Dopri5Options {
            rtol: 1e-12,
            atol: 1e-13,
            h_max: 0.01,
            ..Dopri5Options::default()
        }
    }
}

/// Why an adaptive integration stopped early.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdeError {
    /// The step size fell below what the time's resolution allows.
    #[error("step size underflow at t = {t} s")]
    StepUnderflow {
        /// Time, s.
        t: f64,
    },
    /// Too many steps.
    #[error("more than {max_steps} steps before t = {t} s")]
    TooManySteps {
        /// Time reached, s.
        t: f64,
        /// The limit.
        max_steps: usize,
    },
    /// The state became NaN or infinite.
    #[error("non-finite state at t = {t} s")]
    NonFinite {
        /// Time, s.
        t: f64,
    },
}

/// A scalar function of the state whose zero crossing is an event (a contact, a crossing).
pub trait Event<const N: usize> {
    /// The event function; the event is where it changes sign.
    fn value(&self, t: f64, x: &[f64; N]) -> f64;
    /// Which crossings count: `1` rising only, `-1` falling only, `0` both.
    fn direction(&self) -> i8 {
        0
    }
}

impl<const N: usize, F: Fn(f64, &[f64; N]) -> f64> Event<N> for F {
    fn value(&self, t: f64, x: &[f64; N]) -> f64 {
        self(t, x)
    }
}

/// A located event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventHit<const N: usize> {
    /// Index of the event in the list given to [`Dopri5::advance_to_event`].
    pub index: usize,
    /// Time of the zero crossing, s (to [`Dopri5Options::event_tol`]).
    pub t: f64,
    /// State there (from the dense output).
    pub x: [f64; N],
}

// Dormand & Prince (1980) coefficients, and Hairer's dense output (DOPRI5, contd5).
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
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The adaptive Dormand–Prince 5(4) integrator with FSAL, PI-free standard step control
/// (Hairer, Nørsett & Wanner, *Solving ODEs I*, II.5), a 4th-order dense output over the
/// last accepted step, and event location on it (Illinois false position).
#[derive(Debug, Clone)]
pub struct Dopri5<const N: usize> {
    opts: Dopri5Options,
    t: f64,
    x: [f64; N],
    k1: [f64; N],
    h: f64,
    fresh: bool,
    // Dense output of the last accepted step [t_old, t_old + h_old].
    t_old: f64,
    h_old: f64,
    rcont: [[f64; N]; 5],
    /// Accepted steps so far.
    pub accepted: usize,
    /// Rejected steps so far.
    pub rejected: usize,
}

impl<const N: usize> Dopri5<N> {
    /// Start at `(t0, x0)`.
    pub fn new(opts: Dopri5Options, t0: f64, x0: [f64; N]) -> Self {
        Dopri5 {
            opts,
            t: t0,
            x: x0,
            k1: [0.0; N],
            h: opts.h_init,
            fresh: true,
            t_old: t0,
            h_old: 0.0,
            rcont: [x0, [0.0; N], [0.0; N], [0.0; N], [0.0; N]],
            accepted: 0,
            rejected: 0,
        }
    }

    /// Current time, s.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Current state.
    pub fn x(&self) -> &[f64; N] {
        &self.x
    }

    /// The dense output at `t` inside the last accepted step (4th order).
    pub fn dense(&self, t: f64) -> [f64; N] {
        if self.h_old == 0.0 {
            return self.x;
        }
        let th = (t - self.t_old) / self.h_old;
        let th1 = 1.0 - th;
        let r = &self.rcont;
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = r[0][i] + th * (r[1][i] + th1 * (r[2][i] + th * (r[3][i] + th1 * r[4][i])));
        }
        out
    }

    fn err_norm(&self, x0: &[f64; N], x1: &[f64; N], err: &[f64; N]) -> f64 {
        let mut s = 0.0;
        for i in 0..N {
            let sc = self.opts.atol + self.opts.rtol * x0[i].abs().max(x1[i].abs());
            let e = err[i] / sc;
            s += e * e;
        }
        (s / N as f64).sqrt()
    }

    fn initial_step<S: OdeSystem<N> + ?Sized>(&self, sys: &S) -> f64 {
        // Hairer's starting step heuristic (II.4).
        let f0 = &self.k1;
        let mut d0 = 0.0;
        let mut d1 = 0.0;
        for i in 0..N {
            let sc = self.opts.atol + self.opts.rtol * self.x[i].abs();
            d0 += (self.x[i] / sc).powi(2);
            d1 += (f0[i] / sc).powi(2);
        }
        let (d0, d1) = ((d0 / N as f64).sqrt(), (d1 / N as f64).sqrt());
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let h0 = h0.min(self.opts.h_max);
        let x1 = axpy(&self.x, h0, f0);
        let f1 = sys.rhs(self.t + h0, &x1);
        let mut d2 = 0.0;
        for i in 0..N {
            let sc = self.opts.atol + self.opts.rtol * self.x[i].abs();
            d2 += ((f1[i] - f0[i]) / sc).powi(2);
        }
        let d2 = (d2 / N as f64).sqrt() / h0;
        let h1 = if d1.max(d2) <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(0.2)
        };
        (100.0 * h0).min(h1).min(self.opts.h_max)
    }

    /// Take one accepted step, not beyond `t_end`. Returns the new time.
    pub fn step<S: OdeSystem<N> + ?Sized>(&mut self, sys: &S, t_end: f64) -> Result<f64, OdeError> {
        if self.fresh {
            self.k1 = sys.rhs(self.t, &self.x);
            if self.h <= 0.0 {
                self.h = self.initial_step(sys);
            }
            self.fresh = false;
        }
        let mut tries = 0usize;
        loop {
            tries += 1;
            if tries > self.opts.max_steps {
                return Err(OdeError::TooManySteps {
                    t: self.t,
                    max_steps: self.opts.max_steps,
                });
            }
            let mut h = self.h.min(self.opts.h_max);
            let mut last = false;
            if self.t + h >= t_end {
                h = t_end - self.t;
                last = true;
            }
            if h.abs() <= 1e-15 * self.t.abs().max(1.0) {
                return Err(OdeError::StepUnderflow { t: self.t });
            }
            let t = self.t;
            let x = &self.x;
            let k1 = self.k1;
            let mut y = [0.0; N];
            for i in 0..N {
                y[i] = x[i] + h * A21 * k1[i];
            }
            let k2 = sys.rhs(t + C2 * h, &y);
            for i in 0..N {
                y[i] = x[i] + h * (A31 * k1[i] + A32 * k2[i]);
            }
            let k3 = sys.rhs(t + C3 * h, &y);
            for i in 0..N {
                y[i] = x[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
            }
            let k4 = sys.rhs(t + C4 * h, &y);
            for i in 0..N {
                y[i] = x[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
            }
            let k5 = sys.rhs(t + C5 * h, &y);
            for i in 0..N {
                y[i] = x[i]
                    + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
            }
            let k6 = sys.rhs(t + h, &y);
            let mut x1 = [0.0; N];
            for i in 0..N {
                x1[i] = x[i]
                    + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
            }
            let k7 = sys.rhs(t + h, &x1);
            let mut err = [0.0; N];
            for i in 0..N {
                err[i] = h
                    * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            }
            let e = self.err_norm(x, &x1, &err);
            if !e.is_finite() {
                // Treat as a failed step: shrink hard.
                self.h = h * 0.1;
                self.rejected += 1;
                continue;
            }
            let fac = if e == 0.0 {
                10.0
            } else {
                (0.9 * e.powf(-0.2)).clamp(0.2, 10.0)
            };
            if e <= 1.0 {
                // Dense output coefficients.
                let mut r = [[0.0; N]; 5];
                for i in 0..N {
                    let ydiff = x1[i] - x[i];
                    let bspl = h * k1[i] - ydiff;
                    r[0][i] = x[i];
                    r[1][i] = ydiff;
                    r[2][i] = bspl;
                    r[3][i] = ydiff - h * k7[i] - bspl;
                    r[4][i] = h
                        * (D1 * k1[i]
                            + D3 * k3[i]
                            + D4 * k4[i]
                            + D5 * k5[i]
                            + D6 * k6[i]
                            + D7 * k7[i]);
                }
                if x1.iter().any(|v| !v.is_finite()) {
                    return Err(OdeError::NonFinite { t: t + h });
                }
                self.rcont = r;
                self.t_old = t;
                self.h_old = h;
                self.t = if last { t_end } else { t + h };
                self.x = x1;
                self.k1 = k7;
                self.accepted += 1;
                if !last || fac < 1.0 {
                    self.h = h * fac.min(if tries > 1 { 1.0 } else { 10.0 });
                }
                return Ok(self.t);
            }
            self.rejected += 1;
            self.h = h * fac.min(1.0);
        }
    }

    /// Integrate to `t_end`, calling `observe(t, x)` after every accepted step.
    pub fn advance_to<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &S,
        t_end: f64,
        mut observe: impl FnMut(f64, &[f64; N]),
    ) -> Result<(), OdeError> {
        while self.t < t_end {
            self.step(sys, t_end)?;
            observe(self.t, &self.x);
        }
        Ok(())
    }

    /// Integrate towards `t_end`, stopping at the first zero crossing of any of `events`
    /// (in the allowed direction). On a hit the integrator is restarted at the event's time
    /// and state, so a caller can change the system (a contact) and continue.
    pub fn advance_to_event<S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &S,
        t_end: f64,
        events: &[&dyn Event<N>],
    ) -> Result<Option<EventHit<N>>, OdeError> {
        while self.t < t_end {
            let (t0, x0) = (self.t, self.x);
            self.step(sys, t_end)?;
            let mut best: Option<EventHit<N>> = None;
            for (index, ev) in events.iter().enumerate() {
                let g0 = ev.value(t0, &x0);
                let g1 = ev.value(self.t, &self.x);
                let dir = ev.direction();
                let crosses =
                    (g0 < 0.0 && g1 >= 0.0 && dir >= 0) || (g0 > 0.0 && g1 <= 0.0 && dir <= 0);
                if !crosses {
                    continue;
                }
                let t = self.locate(*ev, t0, g0, self.t, g1);
                if best.as_ref().is_none_or(|b| t < b.t) {
                    best = Some(EventHit {
                        index,
                        t,
                        x: self.dense(t),
                    });
                }
            }
            if let Some(hit) = best {
                self.restart(hit.t, hit.x);
                return Ok(Some(hit));
            }
        }
        Ok(None)
    }

    /// Restart at `(t, x)` (after an event or a change of the system); keeps the step size.
    pub fn restart(&mut self, t: f64, x: [f64; N]) {
        self.t = t;
        self.x = x;
        self.fresh = true;
        self.t_old = t;
        self.h_old = 0.0;
    }

    fn locate(&self, ev: &dyn Event<N>, mut a: f64, mut ga: f64, mut b: f64, mut gb: f64) -> f64 {
        // Illinois false position on the dense output, bracket kept.
        let mut side = 0i8;
        for _ in 0..200 {
            if (b - a).abs() <= self.opts.event_tol {
                break;
            }
            let mut c = (a * gb - b * ga) / (gb - ga);
            if !(c > a.min(b) && c < a.max(b)) {
                c = 0.5 * (a + b);
            }
            let gc = ev.value(c, &self.dense(c));
            if gc == 0.0 {
                return c;
            }
            if (gc < 0.0) == (ga < 0.0) {
                a = c;
                ga = gc;
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            } else {
                b = c;
                gb = gc;
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            }
        }
        // The crossing lies in [a, b]; report the end after it.
        b.max(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The harmonic oscillator `x'' = -w² x`: exact solution `cos(w t)`.
    struct Oscillator(f64);
    impl OdeSystem<2> for Oscillator {
        fn rhs(&self, _t: f64, x: &[f64; 2]) -> [f64; 2] {
            [x[1], -self.0 * self.0 * x[0]]
        }
    }

    #[test]
    fn rk4_is_fourth_order() {
        // Global error of RK4 scales as h^4: halving h divides it by ~16 (theory).
        let err = |n: usize| {
            let mut x = [1.0, 0.0];
            rk4_substeps(&Oscillator(2.0), 0.0, &mut x, 1.0, n);
            (x[0] - 2.0f64.cos()).abs()
        };
        let ratio = err(50) / err(100);
        assert!((ratio - 16.0).abs() < 1.0, "ratio {ratio}");
    }

    #[test]
    fn dopri5_meets_its_tolerance_and_dense_output_is_accurate() {
        let sys = Oscillator(3.0);
        let mut d = Dopri5::new(Dopri5Options::default(), 0.0, [1.0, 0.0]);
        let mut worst_dense = 0.0f64;
        while d.t() < 5.0 {
            d.step(&sys, 5.0).unwrap();
            let tm = d.t() - 0.37 * d.h_old;
            worst_dense = worst_dense.max((d.dense(tm)[0] - (3.0 * tm).cos()).abs());
        }
        assert!((d.x()[0] - 15.0f64.cos()).abs() < 1e-8);
        assert!(worst_dense < 1e-8, "dense error {worst_dense:e}");
    }

    #[test]
    fn events_are_located_to_better_than_a_nanosecond() {
        // cos(w t) first crosses zero downwards at t = π / (2 w) (analytic).
        let w = 2.5;
        let sys = Oscillator(w);
        let mut d = Dopri5::new(Dopri5Options::default(), 0.0, [1.0, 0.0]);
        let falling = |_t: f64, x: &[f64; 2]| x[0];
        let hit = d
            .advance_to_event(&sys, 10.0, &[&falling])
            .unwrap()
            .unwrap();
        let exact = std::f64::consts::PI / (2.0 * w);
        assert!((hit.t - exact).abs() < 1e-9, "{} vs {exact}", hit.t);
        // The next crossing (rising) at 3π/(2w), after a restart at the event.
        let hit2 = d
            .advance_to_event(&sys, 10.0, &[&falling])
            .unwrap()
            .unwrap();
        assert!((hit2.t - 3.0 * exact).abs() < 1e-9, "{}", hit2.t);
    }
}
