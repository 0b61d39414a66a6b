//! Path geometry and speed profiles: what a tracking behaviour follows.
//!
//! A segment starts at the pose where the previous one ended (so positions and headings
//! join by construction) and is sampled into a table of [`PathPoint`]s every few
//! centimetres: position, heading `theta` and curvature `sigma` (1/m, positive turning
//! left, the same sign as the virtual steering `sigma = tan(phi)/b` of the thesis).
//! Tracking behaviours receive the table when they are built, never per tick.
//!
//! Shapes (local frame: x along the start heading, y to its left):
//! - straight: length `l`;
//! - arc: radius `r`, turn angle `psi`, left or right (`sigma = ±1/r`); a circle is an
//!   arc of `2π` per lap;
//! - sinusoid: lateral offset `A sin(2π u / λ)` about a base line of length `l`; the base
//!   line is turned by `-atan(2πA/λ)` so that the path leaves along the start heading
//!   with zero curvature (a whole number of wavelengths also ends that way);
//! - figure eight: the lemniscate of Bernoulli of half-width `a`, started and ended at its
//!   crossing point, where its curvature is zero; `|sigma| = 3 r / a²` (r: distance from
//!   the crossing), so the largest is `3/a` at the lobes' tips and the curvature is
//!   continuous everywhere (two tangent circles would step from `+1/r` to `-1/r`);
//! - polyline: waypoints in the local frame, corners rounded with arcs of a given radius.

use std::f64::consts::{PI, TAU};

/// A planar pose of the rear contact.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    /// Position x, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Heading (yaw `theta`), rad.
    pub theta: f64,
}

/// Which way a curve turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Turn {
    /// Counter-clockwise seen from above: heading increases, curvature positive.
    Left,
    /// Clockwise: heading decreases, curvature negative.
    Right,
}

impl Turn {
    /// +1 for left, -1 for right.
    pub fn sign(self) -> f64 {
        match self {
            Turn::Left => 1.0,
            Turn::Right => -1.0,
        }
    }
}

/// The shape of a segment, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A straight line.
    Straight {
        /// Length, m.
        length: f64,
    },
    /// A circular arc.
    Arc {
        /// Radius, m.
        radius: f64,
        /// Angle turned, rad (> 0).
        angle: f64,
        /// Direction.
        turn: Turn,
    },
    /// A sinusoidal weave.
    Sinusoid {
        /// Lateral amplitude `A`, m.
        amplitude: f64,
        /// Wavelength `λ`, m.
        wavelength: f64,
        /// Length of the base line, m.
        length: f64,
    },
    /// A lemniscate of Bernoulli, first lobe to the given side.
    FigureEight {
        /// Half-width `a` (crossing to a lobe's tip), m.
        half_width: f64,
        /// Side of the first lobe.
        turn: Turn,
    },
    /// Straight legs through waypoints (local frame), corners rounded.
    Polyline {
        /// Waypoints after the start, local frame, m.
        points: Vec<(f64, f64)>,
        /// Radius of the corner arcs, m.
        corner_radius: f64,
    },
}

/// One sample of a path.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PathPoint {
    /// Arc length from the segment's start, m.
    pub s: f64,
    /// Position, m.
    pub x: f64,
    /// Position, m.
    pub y: f64,
    /// Heading, rad (continuous, not wrapped).
    pub theta: f64,
    /// Curvature, 1/m.
    pub sigma: f64,
}

/// Why a shape cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShapeError {
    /// The segment is longer than a path table may be ([`MAX_SEGMENT_LENGTH_M`]).
    #[error("the segment is {length:.3e} m long; a segment may be at most {max} m", max = MAX_SEGMENT_LENGTH_M)]
    TooLong {
        /// Its length (or, for a sinusoid, the bound on it), m.
        length: f64,
    },
    /// A length, radius or angle is not positive.
    #[error("{what} must be positive, found {value}")]
    NotPositive {
        /// Which parameter.
        what: &'static str,
        /// Its value (SI).
        value: f64,
    },
    /// A polyline's legs are too short for its corner arcs.
    #[error(
        "polyline corner {index} needs {needed:.2} m of each leg for its {radius} m corner radius, but a leg is only {available:.2} m"
    )]
    CornerTooTight {
        /// Waypoint index (1 = first waypoint).
        index: usize,
        /// Radius, m.
        radius: f64,
        /// Leg length needed, m.
        needed: f64,
        /// Leg length there is, m.
        available: f64,
    },
    /// Two successive waypoints coincide.
    #[error("polyline waypoints {index} and {next} coincide")]
    RepeatedPoint {
        /// Index.
        index: usize,
        /// Next index.
        next: usize,
    },
}

/// Sample spacing of path tables, m.
pub const DS: f64 = 0.02;

/// Longest segment a mission may have, m. A bound on the path table
/// (`20 km / DS` = 10⁶ samples of 40 bytes, 40 MB), set so that a typing slip
/// (`"50000000 m"`) is a located error, not an allocation that exhausts memory (found by
/// fuzzing the loader). It is far beyond a field mission of this robot: 20 km is almost
/// two hours at the 3 m/s top speed of the thesis' experiments.
pub const MAX_SEGMENT_LENGTH_M: f64 = 20_000.0;

fn bounded(length: f64) -> Result<(), ShapeError> {
    if length <= MAX_SEGMENT_LENGTH_M {
        Ok(())
    } else {
        Err(ShapeError::TooLong { length })
    }
}

/// A sampled path segment in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    /// The samples, `s` increasing from 0.
    pub points: Vec<PathPoint>,
}

fn positive(what: &'static str, value: f64) -> Result<(), ShapeError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(ShapeError::NotPositive { what, value })
    }
}

enum Piece {
    Line {
        x: f64,
        y: f64,
        theta: f64,
        len: f64,
    },
    Arc {
        x: f64,
        y: f64,
        theta: f64,
        sigma: f64,
        len: f64,
    },
}

fn sample_pieces(pieces: &[Piece], out: &mut Vec<PathPoint>) {
    let mut s0 = 0.0;
    for p in pieces {
        let len = match p {
            Piece::Line { len, .. } | Piece::Arc { len, .. } => *len,
        };
        let n = ((len / DS).ceil() as usize).max(1);
        let start = if out.is_empty() { 0 } else { 1 };
        for i in start..=n {
            let d = len * i as f64 / n as f64;
            let pt = match *p {
                Piece::Line { x, y, theta, .. } => PathPoint {
                    s: s0 + d,
                    x: x + d * theta.cos(),
                    y: y + d * theta.sin(),
                    theta,
                    sigma: 0.0,
                },
                Piece::Arc {
                    x, y, theta, sigma, ..
                } => {
                    let th = theta + sigma * d;
                    PathPoint {
                        s: s0 + d,
                        x: x + (th.sin() - theta.sin()) / sigma,
                        y: y - (th.cos() - theta.cos()) / sigma,
                        theta: th,
                        sigma,
                    }
                }
            };
            out.push(pt);
        }
        s0 += len;
    }
}

/// Sample a parametric curve `p(t)`, `t` in `[t0, t1]`, with analytic-enough derivatives
/// from central differences; heading made continuous.
fn sample_parametric(f: &dyn Fn(f64) -> (f64, f64), t0: f64, t1: f64, n: usize) -> Vec<PathPoint> {
    let h = 1e-5 * (t1 - t0);
    let mut out = Vec::with_capacity(n + 1);
    let mut s = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    let mut theta_prev = 0.0;
    for i in 0..=n {
        let t = t0 + (t1 - t0) * i as f64 / n as f64;
        let (x, y) = f(t);
        let (xp, yp) = f(t + h);
        let (xm, ym) = f(t - h);
        let (dx, dy) = ((xp - xm) / (2.0 * h), (yp - ym) / (2.0 * h));
        let (ddx, ddy) = ((xp - 2.0 * x + xm) / (h * h), (yp - 2.0 * y + ym) / (h * h));
        let speed2 = dx * dx + dy * dy;
        let sigma = (dx * ddy - dy * ddx) / speed2.powf(1.5);
        let mut theta = dy.atan2(dx);
        if i > 0 {
            while theta - theta_prev > PI {
                theta -= TAU;
            }
            while theta - theta_prev < -PI {
                theta += TAU;
            }
        }
        theta_prev = theta;
        if let Some((px, py)) = prev {
            s += ((x - px).powi(2) + (y - py).powi(2)).sqrt();
        }
        prev = Some((x, y));
        out.push(PathPoint {
            s,
            x,
            y,
            theta,
            sigma,
        });
    }
    out
}

impl Shape {
    /// Sample the shape in its local frame (start at the origin heading along +x).
    pub fn local(&self) -> Result<Vec<PathPoint>, ShapeError> {
        let mut out = Vec::new();
        match self {
            Shape::Straight { length } => {
                positive("length", *length)?;
                bounded(*length)?;
                sample_pieces(
                    &[Piece::Line {
                        x: 0.0,
                        y: 0.0,
                        theta: 0.0,
                        len: *length,
                    }],
                    &mut out,
                );
            }
            Shape::Arc {
                radius,
                angle,
                turn,
            } => {
                positive("radius", *radius)?;
                positive("angle", *angle)?;
                bounded(radius * angle)?;
                sample_pieces(
                    &[Piece::Arc {
                        x: 0.0,
                        y: 0.0,
                        theta: 0.0,
                        sigma: turn.sign() / radius,
                        len: radius * angle,
                    }],
                    &mut out,
                );
            }
            Shape::Sinusoid {
                amplitude,
                wavelength,
                length,
            } => {
                positive("amplitude", *amplitude)?;
                positive("wavelength", *wavelength)?;
                positive("length", *length)?;
                let (a, k) = (*amplitude, TAU / wavelength);
                // The weave's arc length is at most `length (1 + A k)`.
                bounded(length * (1.0 + a * k))?;
                let rot = -(a * k).atan();
                let (c, s) = (rot.cos(), rot.sin());
                let f = move |u: f64| {
                    let y = a * (k * u).sin();
                    (c * u - s * y, s * u + c * y)
                };
                let n = ((length * (1.0 + a * k) / DS * 2.0).ceil() as usize).max(16);
                out = sample_parametric(&f, 0.0, *length, n);
            }
            Shape::FigureEight { half_width, turn } => {
                positive("half width", *half_width)?;
                let a = *half_width;
                // The lemniscate's length is 5.2441 a (below).
                bounded(5.3 * a)?;
                // Bernoulli: (a cos t, a sin t cos t) / (1 + sin² t); the crossing is at
                // t = π/2, where the tangent points along (-1, -1)/√2: rotate it onto +x.
                let sign = turn.sign();
                let f = move |t: f64| {
                    let d = 1.0 + t.sin().powi(2);
                    let (x, y) = (a * t.cos() / d, a * t.sin() * t.cos() / d);
                    // rotate by +135° (the tangent (-1,-1) goes to (1,0)) and mirror for right.
                    let r = 0.75 * PI;
                    let (xr, yr) = (x * r.cos() - y * r.sin(), x * r.sin() + y * r.cos());
                    (xr, -sign * yr)
                };
                let n = ((5.3 * a / DS * 2.0).ceil() as usize).max(64);
                out = sample_parametric(&f, PI / 2.0, PI / 2.0 + TAU, n);
                // Make the first lobe turn to `turn`'s side.
                if out.len() > 2 && out[out.len() / 8].sigma.signum() != sign {
                    for p in &mut out {
                        p.y = -p.y;
                        p.theta = -p.theta;
                        p.sigma = -p.sigma;
                    }
                }
            }
            Shape::Polyline {
                points,
                corner_radius,
            } => {
                positive("corner radius", *corner_radius)?;
                let mut wp = vec![(0.0, 0.0)];
                wp.extend(points.iter().copied());
                if wp.len() < 2 {
                    return Err(ShapeError::NotPositive {
                        what: "number of waypoints",
                        value: 0.0,
                    });
                }
                let mut dirs = Vec::new();
                let mut lens = Vec::new();
                for i in 0..wp.len() - 1 {
                    let (dx, dy) = (wp[i + 1].0 - wp[i].0, wp[i + 1].1 - wp[i].1);
                    let l = (dx * dx + dy * dy).sqrt();
                    if l < 1e-9 {
                        return Err(ShapeError::RepeatedPoint {
                            index: i,
                            next: i + 1,
                        });
                    }
                    dirs.push(dy.atan2(dx));
                    lens.push(l);
                }
                bounded(lens.iter().sum())?;
                // Tangent length taken from each leg by each corner.
                let mut cut = vec![0.0; wp.len()];
                let mut turns = vec![0.0; wp.len()];
                for i in 1..wp.len() - 1 {
                    let mut d = dirs[i] - dirs[i - 1];
                    while d > PI {
                        d -= TAU;
                    }
                    while d < -PI {
                        d += TAU;
                    }
                    turns[i] = d;
                    cut[i] = corner_radius * (d.abs() / 2.0).tan();
                }
                for i in 0..lens.len() {
                    let need = cut[i] + cut[i + 1];
                    if need > lens[i] + 1e-9 {
                        return Err(ShapeError::CornerTooTight {
                            index: if cut[i + 1] > 0.0 { i + 1 } else { i },
                            radius: *corner_radius,
                            needed: need,
                            available: lens[i],
                        });
                    }
                }
                let mut pieces = Vec::new();
                for i in 0..lens.len() {
                    let th = dirs[i];
                    let (x0, y0) = (wp[i].0 + cut[i] * th.cos(), wp[i].1 + cut[i] * th.sin());
                    let len = lens[i] - cut[i] - cut[i + 1];
                    if len > 1e-9 {
                        pieces.push(Piece::Line {
                            x: x0,
                            y: y0,
                            theta: th,
                            len,
                        });
                    }
                    if i + 1 < wp.len() - 1 && turns[i + 1].abs() > 1e-12 {
                        let c = cut[i + 1];
                        let (xa, ya) = (wp[i + 1].0 - c * th.cos(), wp[i + 1].1 - c * th.sin());
                        pieces.push(Piece::Arc {
                            x: xa,
                            y: ya,
                            theta: th,
                            sigma: turns[i + 1].signum() / corner_radius,
                            len: corner_radius * turns[i + 1].abs(),
                        });
                    }
                }
                sample_pieces(&pieces, &mut out);
            }
        }
        Ok(out)
    }
}

impl Path {
    /// Build a path: the shape placed at `start`.
    pub fn new(shape: &Shape, start: Pose) -> Result<Path, ShapeError> {
        let local = shape.local()?;
        let (c, s) = (start.theta.cos(), start.theta.sin());
        let points = local
            .into_iter()
            .map(|p| PathPoint {
                s: p.s,
                x: start.x + c * p.x - s * p.y,
                y: start.y + s * p.x + c * p.y,
                theta: start.theta + p.theta,
                sigma: p.sigma,
            })
            .collect();
        Ok(Path { points })
    }

    /// Length, m.
    pub fn length(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.s)
    }

    /// First sample.
    pub fn start(&self) -> PathPoint {
        self.points.first().copied().unwrap_or_default()
    }

    /// Last sample.
    pub fn end(&self) -> PathPoint {
        self.points.last().copied().unwrap_or_default()
    }

    /// The pose at the end.
    pub fn end_pose(&self) -> Pose {
        let e = self.end();
        Pose {
            x: e.x,
            y: e.y,
            theta: e.theta,
        }
    }

    /// Largest |curvature|, 1/m.
    pub fn max_abs_sigma(&self) -> f64 {
        self.points
            .iter()
            .map(|p| p.sigma.abs())
            .fold(0.0, f64::max)
    }

    /// Largest curvature step between two neighbouring samples, 1/m, and where (s).
    pub fn max_sigma_step(&self) -> (f64, f64) {
        self.points
            .windows(2)
            .map(|w| ((w[1].sigma - w[0].sigma).abs(), w[1].s))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
    }

    /// The sample at arc length `s` (clamped to the path), linearly interpolated.
    /// Does not allocate.
    pub fn at(&self, s: f64) -> PathPoint {
        let pts = &self.points;
        if pts.is_empty() {
            return PathPoint::default();
        }
        if s <= 0.0 {
            return pts[0];
        }
        let i = pts.partition_point(|p| p.s < s);
        if i >= pts.len() {
            return pts[pts.len() - 1];
        }
        let (a, b) = (pts[i - 1], pts[i]);
        let w = if b.s > a.s {
            (s - a.s) / (b.s - a.s)
        } else {
            0.0
        };
        PathPoint {
            s,
            x: a.x + w * (b.x - a.x),
            y: a.y + w * (b.y - a.y),
            theta: a.theta + w * (b.theta - a.theta),
            sigma: a.sigma + w * (b.sigma - a.sigma),
        }
    }

    /// The nearest point to `(x, y)` searched in a window of `window` m around `s_hint`:
    /// its arc length and the signed lateral offset (positive to the left of the path).
    /// Does not allocate.
    ///
    /// The search starts at the sample nearest to `s_hint` and walks downhill in distance
    /// (to either side) without leaving the window: the nearest sample of the window when
    /// the distance has one minimum there, which holds where the path's radius of curvature
    /// exceeds the distance to it (always, for a tracked robot within its tracking bounds).
    /// A tracker calls this every tick with the last projection as the hint, so the walk is
    /// a step or two instead of a scan of the window.
    pub fn project(&self, x: f64, y: f64, s_hint: f64, window: f64) -> (f64, f64) {
        let pts = &self.points;
        if pts.is_empty() {
            return (0.0, 0.0);
        }
        let d2 = |p: &PathPoint| (p.x - x).powi(2) + (p.y - y).powi(2);
        let (s_lo, s_hi) = (s_hint - window, s_hint + window);
        let mut i = pts.partition_point(|p| p.s < s_hint).min(pts.len() - 1);
        let mut best = d2(&pts[i]);
        // Downhill forward, else backward, staying inside the window.
        while i + 1 < pts.len() && pts[i + 1].s <= s_hi {
            let d = d2(&pts[i + 1]);
            if d >= best {
                break;
            }
            (i, best) = (i + 1, d);
        }
        while i > 0 && pts[i - 1].s >= s_lo {
            let d = d2(&pts[i - 1]);
            if d >= best {
                break;
            }
            (i, best) = (i - 1, d);
        }
        let p = pts[i];
        let (dx, dy) = (x - p.x, y - p.y);
        let (sin, cos) = p.theta.sin_cos();
        let along = dx * cos + dy * sin;
        let lateral = -dx * sin + dy * cos;
        ((p.s + along).clamp(0.0, self.length()), lateral)
    }
}

/// A speed profile along a segment: accelerate from `v_start`, cruise at `v_cruise`,
/// decelerate to `v_end`, with `|dv/dt| <= accel`: `v(s) = min(v_cruise,
/// sqrt(v_start² + 2 a s), sqrt(v_end² + 2 a (L - s)))`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SpeedProfile {
    /// Speed at the start, m/s.
    pub v_start: f64,
    /// Cruise speed, m/s.
    pub v_cruise: f64,
    /// Speed at the end, m/s.
    pub v_end: f64,
    /// Acceleration and deceleration, m/s² (> 0).
    pub accel: f64,
    /// Segment length, m.
    pub length: f64,
}

impl SpeedProfile {
    /// A constant speed.
    pub fn constant(v: f64, length: f64) -> SpeedProfile {
        SpeedProfile {
            v_start: v,
            v_cruise: v,
            v_end: v,
            accel: 1.0,
            length,
        }
    }

    /// The speed set-point at arc length `s`, m/s. Does not allocate.
    pub fn at(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.length);
        let a = self.accel.max(1e-9);
        let up = (self.v_start * self.v_start + 2.0 * a * s).sqrt();
        let down = (self.v_end * self.v_end + 2.0 * a * (self.length - s)).sqrt();
        self.v_cruise.min(up).min(down)
    }

    /// True when the end speed can be reached from the start speed within the length.
    pub fn feasible(&self) -> bool {
        (self.v_end * self.v_end - self.v_start * self.v_start).abs()
            <= 2.0 * self.accel * self.length + 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn arc_ends_where_geometry_says() {
        // A quarter circle of radius 4 m turning left from the origin ends at (4, 4)
        // heading π/2; its length is 2π·4/4.
        let p = Path::new(
            &Shape::Arc {
                radius: 4.0,
                angle: PI / 2.0,
                turn: Turn::Left,
            },
            Pose::default(),
        )
        .unwrap();
        let e = p.end();
        assert!(close(e.x, 4.0, 1e-9) && close(e.y, 4.0, 1e-9), "{e:?}");
        assert!(close(e.theta, PI / 2.0, 1e-12));
        assert!(close(p.length(), TAU, 1e-9));
        assert!(close(p.max_abs_sigma(), 0.25, 1e-12));
    }

    #[test]
    fn sinusoid_leaves_tangent_with_zero_curvature() {
        let p = Path::new(
            &Shape::Sinusoid {
                amplitude: 0.5,
                wavelength: 8.0,
                length: 16.0,
            },
            Pose::default(),
        )
        .unwrap();
        let (s, e) = (p.start(), p.end());
        assert!(
            close(s.theta, 0.0, 1e-6) && close(s.sigma, 0.0, 1e-4),
            "{s:?}"
        );
        // Two whole wavelengths: the end tangent is the start tangent again.
        assert!(
            close(e.theta, 0.0, 1e-6) && close(e.sigma, 0.0, 1e-3),
            "{e:?}"
        );
        // Largest curvature at the crests: A k² = 0.5 (2π/8)² = 0.308 1/m.
        assert!(close(p.max_abs_sigma(), 0.5 * (TAU / 8.0).powi(2), 2e-3));
    }

    #[test]
    fn figure_eight_is_curvature_continuous() {
        let a = 5.0;
        let p = Path::new(
            &Shape::FigureEight {
                half_width: a,
                turn: Turn::Left,
            },
            Pose::default(),
        )
        .unwrap();
        let (s, e) = (p.start(), p.end());
        assert!(close(s.x, 0.0, 1e-9) && close(s.y, 0.0, 1e-9));
        assert!(close(s.theta, 0.0, 1e-6), "{s:?}");
        assert!(close(s.sigma, 0.0, 1e-4));
        assert!(close(e.x, 0.0, 1e-6) && close(e.y, 0.0, 1e-6));
        // Heading returns to the start direction (the two lobes turn opposite ways).
        assert!(close(e.theta, s.theta, 1e-5), "{e:?}");
        // |sigma|max = 3/a at the tips; the lemniscate's length is
        // 4a∫₀¹ dt/√(1-t⁴) = 2ϖa ≈ 5.2441 a (ϖ = 2.622057, the lemniscate constant).
        assert!(
            close(p.max_abs_sigma(), 3.0 / a, 2e-3),
            "{}",
            p.max_abs_sigma()
        );
        assert!(
            close(p.length(), 2.0 * 2.622_057_5 * a, 1e-3 * a),
            "{}",
            p.length()
        );
        assert!(p.max_sigma_step().0 < 0.01);
        assert!(p.at(p.length() / 8.0).sigma > 0.0);
    }

    #[test]
    fn polyline_rounds_corners() {
        // Square corner of radius 1 m: legs of 5 m lose 1 m each; the arc is π/2 m long.
        let p = Path::new(
            &Shape::Polyline {
                points: vec![(5.0, 0.0), (5.0, 5.0)],
                corner_radius: 1.0,
            },
            Pose::default(),
        )
        .unwrap();
        assert!(close(p.length(), 8.0 + PI / 2.0, 1e-9), "{}", p.length());
        let e = p.end();
        assert!(close(e.x, 5.0, 1e-9) && close(e.y, 5.0, 1e-9));
        assert!(matches!(
            Shape::Polyline {
                points: vec![(1.0, 0.0), (1.0, 1.0)],
                corner_radius: 2.0
            }
            .local(),
            Err(ShapeError::CornerTooTight { .. })
        ));
    }

    #[test]
    fn projection_and_profile() {
        let p = Path::new(
            &Shape::Straight { length: 10.0 },
            Pose {
                x: 1.0,
                y: 2.0,
                theta: PI / 2.0,
            },
        )
        .unwrap();
        let (s, lat) = p.project(0.5, 5.0, 3.0, 2.0);
        assert!(close(s, 3.0, 1e-9) && close(lat, 0.5, 1e-9));
        // v² = v0² + 2 a s: from rest at 0.5 m/s² the speed after 1 m is 1 m/s.
        let prof = SpeedProfile {
            v_start: 0.0,
            v_cruise: 2.0,
            v_end: 0.0,
            accel: 0.5,
            length: 10.0,
        };
        assert!(close(prof.at(1.0), 1.0, 1e-12));
        assert!(close(prof.at(3.0), 3f64.sqrt(), 1e-12));
        assert_eq!(prof.at(5.0), 2.0, "capped at the cruise speed");
        assert!(close(prof.at(9.0), 1.0, 1e-12));
        assert!(prof.feasible());
        let bad = SpeedProfile {
            v_start: 0.0,
            v_cruise: 3.0,
            v_end: 3.0,
            accel: 0.5,
            length: 2.0,
        };
        assert!(!bad.feasible());
    }
}
