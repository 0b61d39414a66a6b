//! Path segments, their joins and their behaviours' specs.

use std::ops::Range;
use std::sync::Arc;

use crate::mission::analyze::units::{quiet_speed, subst_quiet};
use crate::mission::ast::{BalanceChoice, Step, Text};
use crate::mission::ctx::{Ctx, Loc};
use crate::mission::expand::Raw;
use crate::mission::path::{Path, Pose, Shape, SpeedProfile, Turn};
use crate::mission::spec::{BalanceKind, BalanceSpec, BehaviourSpec, Controller, WheeliePhase};
use crate::mission::units::{self, Dim};

/// Standard gravity for the lean-step check, m/s².
pub(crate) const G: f64 = 9.81;

impl<'a> Ctx<'a> {
    pub(crate) fn balance_of(
        &mut self,
        file: usize,
        b: &Option<crate::source::Spanned<BalanceChoice>>,
    ) -> BalanceSpec {
        let Some(b) = b else { return self.balance };
        match resolve_balance(b.get(), self.balance.controller) {
            Ok(s) => s,
            Err(m) => {
                self.error(
                    &Loc {
                        file,
                        span: b.span(),
                    },
                    m,
                    "γ is a weighting gain ≥ 0 (the thesis' experiments used 1 and 2)",
                );
                self.balance
            }
        }
    }
}

pub(crate) fn resolve_balance(
    b: &BalanceChoice,
    controller: Controller,
) -> Result<BalanceSpec, String> {
    Ok(match *b {
        BalanceChoice::Balancer => BalanceSpec {
            kind: BalanceKind::Balancer,
            controller,
            gamma: 0.0,
        },
        BalanceChoice::Flywheel => BalanceSpec {
            kind: BalanceKind::Flywheel,
            controller,
            gamma: 0.0,
        },
        BalanceChoice::Switching => BalanceSpec {
            kind: BalanceKind::Switching,
            controller,
            gamma: 0.0,
        },
        BalanceChoice::Cooperative { gamma } => {
            if !(gamma.is_finite() && (0.0..=10.0).contains(&gamma)) {
                return Err(format!("γ must lie in [0, 10], found {gamma}"));
            }
            BalanceSpec {
                kind: BalanceKind::Balancer,
                controller,
                gamma,
            }
        }
    })
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn build_spec(
    ctx: &mut Ctx<'_>,
    r: &Raw<'_>,
    pose: &mut Pose,
    v_in: f64,
    v_out: f64,
    prev_track: &mut Option<(usize, f64, f64)>,
    index: usize,
) -> BehaviourSpec {
    let (f, a) = (r.file, &r.args);
    let balance = ctx.balance_of(f, &r.step.common().balance);
    let track = |ctx: &mut Ctx<'_>,
                 shape: Option<Shape>,
                 speed: &Text,
                 accel: &Option<Text>,
                 span: Range<usize>,
                 pose: &mut Pose,
                 prev: &mut Option<(usize, f64, f64)>| {
        let cruise = units::parse_dim(&subst_quiet(speed, a), Dim::SPEED).unwrap_or(0.0);
        let accel = match accel {
            Some(t) => {
                let x = ctx
                    .positive(f, t, Dim::ACCEL, a, "the acceleration")
                    .unwrap_or(ctx.accel);
                if x > ctx.limits.max_accel_m_s2 {
                    ctx.error(
                        &Loc {
                            file: f,
                            span: t.span(),
                        },
                        format!(
                            "acceleration {x} m/s² exceeds the limit of {} m/s²",
                            ctx.limits.max_accel_m_s2
                        ),
                        "the robot file's `a_max`",
                    );
                }
                x
            }
            None => ctx.accel,
        };
        let Some(shape) = shape else {
            return BehaviourSpec::Stationary { balance };
        };
        if !r.in_sequence {
            ctx.error(
                &Loc { file: f, span: span.clone() },
                format!("mode `{}` follows a path but is outside the sequence", r.name),
                "a mode in `modes: [...]` is entered from anywhere, so its path has no known start; such modes balance, stop or wheelie-turn",
            );
        }
        let path = match Path::new(&shape, *pose) {
            Ok(p) => p,
            Err(e) => {
                ctx.error(
                    &Loc {
                        file: f,
                        span: span.clone(),
                    },
                    e.to_string(),
                    "",
                );
                return BehaviourSpec::Stationary { balance };
            }
        };
        let lim = ctx.limits.max_curvature_per_m;
        let k = path.max_abs_sigma();
        if k > lim * (1.0 + 1e-6) {
            ctx.error(
                &Loc { file: f, span: span.clone() },
                format!("the path's curvature reaches {k:.3} 1/m (radius {:.2} m), beyond the limit of {lim} 1/m (radius {:.2} m)", 1.0 / k, 1.0 / lim),
                "the robot file's `sigma_max`, narrowed by the controllers' envelope",
            );
        }
        // Heading continuity: the path must leave along the incoming heading.
        let dth = path.points.get(1).map_or(0.0, |p| p.theta) - pose.theta;
        if dth.abs() > 1f64.to_radians() {
            ctx.error(
                &Loc { file: f, span: span.clone() },
                format!("discontinuous join: the path leaves at {:.1}° to the incoming heading", dth.to_degrees()),
                "segments must join with a continuous heading; make the first leg point straight ahead (along +x of the step's frame)",
            );
        }
        let lean_lim = ctx.limits.max_lean_step_rad;
        let start_sigma = path.start().sigma;
        if let Some((pm, end_sigma, v)) = *prev {
            let step = (v * v * (start_sigma - end_sigma).abs() / G).atan();
            if step > lean_lim {
                ctx.error(
                    &Loc { file: f, span: span.clone() },
                    format!(
                        "discontinuous join after mode {}: the curvature steps from {end_sigma:.3} to {start_sigma:.3} 1/m at {v:.2} m/s, a jump of {:.1}° in the equilibrium lean (limit {:.1}°)",
                        pm + 1,
                        step.to_degrees(),
                        lean_lim.to_degrees()
                    ),
                    "join with continuous curvature: add a transition segment, or slow down at the join",
                );
            }
        }
        let (jump, at) = path.max_sigma_step();
        let step = (cruise * cruise * jump / G).atan();
        if step > lean_lim {
            ctx.error(
                &Loc { file: f, span: span.clone() },
                format!(
                    "the curvature steps by {jump:.3} 1/m at {at:.1} m into the segment at up to {cruise:.2} m/s, a jump of {:.1}° in the equilibrium lean (limit {:.1}°)",
                    step.to_degrees(),
                    lean_lim.to_degrees()
                ),
                "use a larger corner radius or a lower speed",
            );
        }
        let profile = SpeedProfile {
            v_start: v_in,
            v_cruise: cruise,
            v_end: v_out,
            accel,
            length: path.length(),
        };
        if !profile.feasible() {
            let need = (v_out * v_out - v_in * v_in).abs() / (2.0 * accel);
            ctx.error(
                &Loc { file: f, span: speed.span() },
                format!(
                    "the segment is {:.2} m long, but going from {v_in} to {v_out} m/s at {accel} m/s² takes {need:.2} m",
                    path.length()
                ),
                "lengthen the segment, raise `accel`, or change the speeds around it",
            );
        }
        *prev = Some((index, path.end().sigma, v_out));
        *pose = path.end_pose();
        BehaviourSpec::Track {
            balance,
            path: Arc::new(path),
            profile,
        }
    };
    match r.step {
        Step::Straight(s) => {
            let shape = ctx
                .positive(f, &s.length, Dim::LENGTH, a, "the length")
                .map(|length| Shape::Straight { length });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.length.span(),
                pose,
                prev_track,
            )
        }
        Step::Arc(s) => {
            let radius = ctx.positive(f, &s.radius, Dim::LENGTH, a, "the radius");
            let angle = ctx.positive(f, &s.angle, Dim::ANGLE, a, "the angle");
            let shape = radius.zip(angle).map(|(radius, angle)| Shape::Arc {
                radius,
                angle,
                turn: s.turn,
            });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.radius.span(),
                pose,
                prev_track,
            )
        }
        Step::Circle(s) => {
            let radius = ctx.positive(f, &s.radius, Dim::LENGTH, a, "the radius");
            let laps = s.laps.as_ref().map_or(1.0, |l| *l.get());
            if !(laps > 0.0 && laps.is_finite()) {
                let span = s.laps.as_ref().map_or(s.radius.span(), |l| l.span());
                ctx.error(
                    &Loc { file: f, span },
                    format!("laps must be positive, found {laps}"),
                    "",
                );
            }
            let shape = radius.map(|radius| Shape::Arc {
                radius,
                angle: std::f64::consts::TAU * laps.max(1e-3),
                turn: s.turn,
            });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.radius.span(),
                pose,
                prev_track,
            )
        }
        Step::Sinusoid(s) => {
            let l = ctx.positive(f, &s.length, Dim::LENGTH, a, "the length");
            let amp = ctx.positive(f, &s.amplitude, Dim::LENGTH, a, "the amplitude");
            let wl = ctx.positive(f, &s.wavelength, Dim::LENGTH, a, "the wavelength");
            let shape = match (l, amp, wl) {
                (Some(length), Some(amplitude), Some(wavelength)) => Some(Shape::Sinusoid {
                    amplitude,
                    wavelength,
                    length,
                }),
                _ => None,
            };
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.amplitude.span(),
                pose,
                prev_track,
            )
        }
        Step::FigureEight(s) => {
            let shape = ctx
                .positive(f, &s.size, Dim::LENGTH, a, "the size")
                .map(|half_width| Shape::FigureEight {
                    half_width,
                    turn: s.turn,
                });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.size.span(),
                pose,
                prev_track,
            )
        }
        Step::Polyline(s) => {
            let shape = ctx
                .positive(f, &s.corner_radius, Dim::LENGTH, a, "the corner radius")
                .map(|corner_radius| Shape::Polyline {
                    points: s.points_m.get().clone(),
                    corner_radius,
                });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.points_m.span(),
                pose,
                prev_track,
            )
        }
        Step::Balance(s) => {
            if let Some(d) = &s.duration {
                ctx.positive(f, d, Dim::TIME, a, "the duration");
            }
            *prev_track = None;
            BehaviourSpec::Stationary { balance }
        }
        Step::Stop(s) => {
            let decel = match &s.decel {
                Some(d) => ctx
                    .positive(f, d, Dim::ACCEL, a, "the deceleration")
                    .unwrap_or(ctx.accel),
                None => ctx.accel,
            };
            if decel > ctx.limits.max_accel_m_s2 {
                let span = s.decel.as_ref().map_or(0..0, |d| d.span());
                ctx.error(
                    &Loc { file: f, span },
                    format!(
                        "deceleration {decel} m/s² exceeds the limit of {} m/s²",
                        ctx.limits.max_accel_m_s2
                    ),
                    "the robot file's `a_max`",
                );
            }
            *prev_track = None;
            BehaviourSpec::Stop {
                balance,
                decel_m_s2: decel,
            }
        }
        Step::WheelieTurn(s) => {
            let angle = if r.phase == Some(WheeliePhase::Turn) {
                let angle = ctx
                    .positive(f, &s.angle, Dim::ANGLE, a, "the turn angle")
                    .unwrap_or(0.0);
                let lim = ctx.limits.max_wheelie_angle_rad;
                let (gap_lo, gap_hi) = ctx.limits.wheelie_angle_gap_rad;
                let deg = angle.to_degrees();
                let untested = if angle > gap_lo && angle < gap_hi && angle <= lim {
                    Some(format!(
                        "wheelie turn of {deg:.0}° is outside the tested envelope: turns of up \
                         to {:.0}° and from {:.0}° to {:.0}° are tested, not between",
                        gap_lo.to_degrees(),
                        gap_hi.to_degrees(),
                        lim.to_degrees()
                    ))
                } else if angle > lim && lim == 0.0 {
                    Some(format!(
                        "wheelie turn of {deg:.0}°: no wheelie turn is inside the wheelie \
                         controller's tested envelope"
                    ))
                } else if angle > lim {
                    Some(format!(
                        "wheelie turn of {deg:.0}° exceeds the largest tested turn, {:.0}°",
                        lim.to_degrees()
                    ))
                } else {
                    None
                };
                if let Some(message) = untested {
                    ctx.error(
                        &Loc {
                            file: f,
                            span: s.angle.span(),
                        },
                        message,
                        "the registry's envelope holds the turns its closed-loop tests \
                         validate (lift, turn, landing and ride on); docs/wheelie.md says \
                         what works and what does not",
                    );
                }
                angle
            } else {
                units::parse_dim(&subst_quiet(&s.angle, a), Dim::ANGLE).unwrap_or(0.0)
            };
            let speed = quiet_speed(ctx, f, &s.speed, a);
            if r.phase == Some(WheeliePhase::Land) {
                // The lift carries the robot on along its heading before it turns on the
                // rear wheel (the controller's measured roll-out): the turn, and the path
                // after it, are planned there.
                let run_out = ctx.limits.wheelie_run_out_m;
                pose.x += run_out * pose.theta.cos();
                pose.y += run_out * pose.theta.sin();
                pose.theta += s.direction.sign() * angle;
            }
            *prev_track = None;
            let _ = Turn::Left;
            BehaviourSpec::Wheelie {
                balance,
                phase: r.phase.unwrap_or(WheeliePhase::Turn),
                angle_rad: angle,
                turn: s.direction,
                speed_m_s: speed,
            }
        }
        Step::Use(_) => BehaviourSpec::Stationary { balance },
    }
}
