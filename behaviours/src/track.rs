//! The trajectory tracker (thesis chapter 4, reconstructed; CONTROL-NOTES "Trajectory
//! tracking"): input-output linearisation of a point ahead of the rear contact, with the
//! steering (through the curvature set-point of [`CooperativeBalance`]) and the rear wheel
//! as inputs.
//!
//! - The point `P = (x + L cos(theta), y + L sin(theta))` with `theta_dot = v_r sigma` (2.19) has
//!   `P_dot = R(theta) diag(1, L) [v_r, v_r sigma]`; the decoupling matrix has determinant `L v_r`.
//! - It tracks `r(s) + L t(s)` (the path point of the rear contact's projection `s` plus `L`
//!   along the tangent), so the rear wheel lies on the path in a steady turn.
//!   `P_d_dot = s_dot (t + L sigma_p n)`, `s_dot = v_r cos(theta - theta_p) / (1 - sigma_p d)`, and the
//!   yaw rate asked is `omega = n_body · (P_d_dot + k (P_d - P)) / L`, the curvature `sigma_cmd = omega / v_r`.
//! - Curvature preview: `sigma_cmd += sigma_p(s + v_r t_preview) - sigma_p(s)` anticipates the
//!   lag of leaning into a turn (added on our plant: without it the sinusoid's error was
//!   0.13 m RMS).
//! - The longitudinal channel follows the speed profile at the projection:
//!   `F_r = (m + m_b) (v_ref dv_ref/ds + k_speed (v_ref - v_r))`.
//! - The curvature command is clamped to `sigma_max`, low-passed (`sigma_filter_s`) and handed
//!   to the cooperative balance as its `sigma_ref`: there it sets the internal equilibrium
//!   lean and the steering servo's target, and the steering's share of the balancing is
//!   weighted by γ, so tracking and balance share the steering as the thesis says.
//! - Below `v_stationary` the determinant `L v_r` vanishes: the tracker asks for no
//!   curvature and the balance is the stationary one (γ fades out below `v_full`).
//!
//! Paths are the engine's [`Path`] (sampled at construction; `project` and `at` do not
//! allocate) and [`SpeedProfile`] (acceleration-limited). [`clothoid_path`] builds paths
//! from pieces of linearly varying curvature (clothoids), e.g. a figure eight of two
//! circles joined with continuous curvature.

use crate::cooperative::CooperativeBalance;
use crate::gains::TrackerGains;
use draisine_engine::mission::path::{DS, Path, PathPoint, Pose, SpeedProfile};
use draisine_engine::{Behaviour, BehaviourStatus, Channels, Command, Observation, Reference};
use std::sync::Arc;

/// Half-width of the closest-point search around the last projection, m.
pub const PROJECTION_WINDOW_M: f64 = 0.25;

/// The path tracker with cooperative balance (module docs). Drives every frontal channel
/// and the rear wheel.
pub struct Tracker {
    path: Arc<Path>,
    profile: SpeedProfile,
    balance: CooperativeBalance,
    gains: TrackerGains,
    gamma: f64,
    mass_kg: f64,
    rolling_n: f64,
    s: f64,
    sigma_f: f64,
    lateral: f64,
    done: bool,
}

impl Tracker {
    /// A tracker of `path` at `profile`, balancing with `balance` weighted by `gamma`.
    pub fn new(
        path: Arc<Path>,
        profile: SpeedProfile,
        balance: CooperativeBalance,
        gains: &TrackerGains,
        gamma: f64,
        mass_kg: f64,
    ) -> Tracker {
        Tracker {
            path,
            profile,
            balance,
            gains: *gains,
            gamma,
            mass_kg,
            rolling_n: 0.0,
            s: 0.0,
            sigma_f: 0.0,
            lateral: 0.0,
            done: false,
        }
    }

    /// The same tracker with the rolling resistance `c_rr (m + m_b) g` of the nominal
    /// robot (N) as a feed-forward: without it the speed loop (`k_speed`, 2 1/s) lags the
    /// profile by `c_rr g / k_speed`, 0.05 m/s at passol.ron's `c_rr` = 0.010.
    pub fn with_rolling_resistance(mut self, rolling_n: f64) -> Tracker {
        self.rolling_n = rolling_n;
        self
    }

    /// The filtered curvature command of the last update, 1/m.
    pub fn sigma_command(&self) -> f64 {
        self.sigma_f
    }
}

impl Behaviour for Tracker {
    fn name(&self) -> &str {
        "track"
    }
    fn drives(&self) -> Channels {
        self.balance.drives() | Channels::F_R
    }
    fn reset(&mut self, o: &Observation) {
        self.balance.reset(o);
        let (s, lat) = self.path.project(o.x, o.y, 0.0, 5.0);
        self.s = s;
        self.lateral = lat;
        self.sigma_f = o.sigma;
        self.done = false;
    }
    fn update(&mut self, o: &Observation, r: &Reference, dt: f64) -> Command {
        let g = self.gains;
        // The projection moves at most v_r dt per tick: a 0.25 m window is plenty and keeps
        // the search to ~25 samples.
        let (s, lat) = self.path.project(o.x, o.y, self.s, PROJECTION_WINDOW_M);
        self.s = s;
        self.lateral = lat;
        let p = self.path.at(s);
        let v = o.v_r;
        // Longitudinal: the profile at the projection, with its acceleration as feed-forward.
        // The acceleration is taken as d(v²/2)/ds, not v dv/ds: from rest the profile is
        // v = sqrt(2 a s), whose v dv/ds is a everywhere but 0·∞ at s = 0, which would
        // leave a robot standing at the start of a segment with no force to start it.
        let (v_ref, a_ff) = if r.ramping {
            // Resumed after a stop: the engine's set-point ramps back to the profile at its
            // acceleration, which is the feed-forward.
            let a = self.profile.accel * (self.profile.at(s) - r.speed).signum();
            (r.speed, a)
        } else {
            let h = 0.1;
            let (lo, hi) = ((s - h).max(0.0), s + h);
            let (v_lo, v_hi) = (self.profile.at(lo), self.profile.at(hi));
            (
                self.profile.at(s),
                (v_hi * v_hi - v_lo * v_lo) / (2.0 * (hi - lo)),
            )
        };
        // The rolling resistance against the profile's direction (the plant's law, at the
        // reference speed: sim/src/plant.rs's 0.05 m/s ramp).
        let rolling =
            self.rolling_n * (v_ref / draisine_sim::plant::BRAKE_SPEED_M_S).clamp(-1.0, 1.0);
        let f_r = self.mass_kg * (a_ff + g.k_speed * (v_ref - v)) + rolling;
        // Lateral: the point ahead.
        let l = g.look_ahead_m;
        let (ct, st) = (o.theta.cos(), o.theta.sin());
        let (cp, sp) = (p.theta.cos(), p.theta.sin());
        let z = (o.x + l * ct, o.y + l * st);
        let zd = (p.x + l * cp, p.y + l * sp);
        let s_dot = v * (o.theta - p.theta).cos() / (1.0 - p.sigma * lat).max(0.2);
        let zd_dot = (
            s_dot * (cp - l * p.sigma * sp),
            s_dot * (sp + l * p.sigma * cp),
        );
        let w = (
            zd_dot.0 + g.k_lateral * (zd.0 - z.0),
            zd_dot.1 + g.k_lateral * (zd.1 - z.1),
        );
        let omega = (-st * w.0 + ct * w.1) / l;
        let preview = self.path.at(s + v.abs() * g.preview_s).sigma - p.sigma;
        let sigma_cmd = if v.abs() < g.v_stationary {
            0.0
        } else {
            (omega / v + preview).clamp(-g.sigma_max, g.sigma_max)
        };
        self.sigma_f = if g.sigma_filter_s > 0.0 {
            self.sigma_f + (sigma_cmd - self.sigma_f) * dt / (g.sigma_filter_s + dt)
        } else {
            sigma_cmd
        };
        self.balance.set_sigma_ref(self.sigma_f);
        let mut c = self.balance.command(o, self.gamma, dt);
        c.f_r = f_r;
        self.done = s >= self.path.length() - 0.05;
        c
    }
    fn status(&self) -> BehaviourStatus {
        BehaviourStatus {
            segment_done: self.done,
            progress_m: self.s,
            lateral_error_m: self.lateral,
            tracks_path: true,
        }
    }
}

/// One piece of a curvature profile: `length` m over which the curvature goes linearly
/// from `sigma_start` to `sigma_end` (equal: an arc or a straight; different: a clothoid).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvaturePiece {
    /// Length, m.
    pub length: f64,
    /// Curvature at the start, 1/m.
    pub sigma_start: f64,
    /// Curvature at the end, 1/m.
    pub sigma_end: f64,
}

/// A path from pieces of linearly varying curvature, sampled every [`DS`] m by
/// integrating `theta' = sigma`, `x' = cos(theta)`, `y' = sin(theta)` (midpoint rule), from `start`.
pub fn clothoid_path(pieces: &[CurvaturePiece], start: Pose) -> Path {
    let mut points = vec![PathPoint {
        s: 0.0,
        x: start.x,
        y: start.y,
        theta: start.theta,
        sigma: pieces.first().map_or(0.0, |p| p.sigma_start),
    }];
    let (mut s, mut x, mut y, mut th) = (0.0, start.x, start.y, start.theta);
    for piece in pieces {
        let n = (piece.length / DS).ceil().max(1.0) as usize;
        let ds = piece.length / n as f64;
        for i in 0..n {
            let k0 =
                piece.sigma_start + (piece.sigma_end - piece.sigma_start) * (i as f64 / n as f64);
            let k1 = piece.sigma_start
                + (piece.sigma_end - piece.sigma_start) * ((i + 1) as f64 / n as f64);
            let th_mid = th + 0.25 * ds * (k0 + k1) * 0.5 + 0.25 * ds * k0;
            x += ds * th_mid.cos();
            y += ds * th_mid.sin();
            th += 0.5 * ds * (k0 + k1);
            s += ds;
            points.push(PathPoint {
                s,
                x,
                y,
                theta: th,
                sigma: k1,
            });
        }
    }
    Path { points }
}

/// A figure eight of two circles of radius `radius` (left loop, then right loop), joined
/// at the crossing by clothoids of length `clothoid_m` (curvature `+1/R → -1/R` and back), the
/// whole repeated `laps` times.
pub fn figure_eight(radius: f64, clothoid_m: f64, laps: usize, start: Pose) -> Path {
    let k = 1.0 / radius;
    // The clothoid turns by (k/2) * L/2 on each half; the arcs make up a full turn each.
    let arc = 2.0 * std::f64::consts::PI * radius - clothoid_m;
    let mut pieces = vec![CurvaturePiece {
        length: clothoid_m / 2.0,
        sigma_start: 0.0,
        sigma_end: k,
    }];
    for _ in 0..laps {
        pieces.push(CurvaturePiece {
            length: arc,
            sigma_start: k,
            sigma_end: k,
        });
        pieces.push(CurvaturePiece {
            length: clothoid_m,
            sigma_start: k,
            sigma_end: -k,
        });
        pieces.push(CurvaturePiece {
            length: arc,
            sigma_start: -k,
            sigma_end: -k,
        });
        pieces.push(CurvaturePiece {
            length: clothoid_m,
            sigma_start: -k,
            sigma_end: k,
        });
    }
    clothoid_path(&pieces, start)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A full circle of curvature 1/5 built from pieces closes on itself (2π·5 m long).
    #[test]
    fn circle_closes() {
        let r = 5.0;
        let p = clothoid_path(
            &[CurvaturePiece {
                length: 2.0 * std::f64::consts::PI * r,
                sigma_start: 1.0 / r,
                sigma_end: 1.0 / r,
            }],
            Pose::default(),
        );
        let e = p.end();
        assert!(e.x.abs() < 1e-3 && e.y.abs() < 1e-3, "{e:?}");
        assert!((e.theta - 2.0 * std::f64::consts::PI).abs() < 1e-9);
    }

    /// The figure eight's curvature is continuous (steps no larger than one sample's share
    /// of the clothoid ramp).
    #[test]
    fn figure_eight_curvature_continuous() {
        let p = figure_eight(6.0, 4.0, 1, Pose::default());
        let (step, _) = p.max_sigma_step();
        assert!(step <= 2.0 / 6.0 / 4.0 * DS * 1.01, "{step}");
    }
}
