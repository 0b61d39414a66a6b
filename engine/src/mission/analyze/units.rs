//! Quantities with units, speeds and their limits.

use crate::mission::ast::{Step, Text};
use crate::mission::ctx::{Ctx, Loc};
use crate::mission::expand::{Args, Raw};
use crate::mission::spec::WheeliePhase;
use crate::mission::units::{self, Dim};

impl<'a> Ctx<'a> {
    /// A quantity of one dimension.
    pub(crate) fn qty(&mut self, file: usize, t: &Text, dim: Dim, args: &Args) -> Option<f64> {
        let v = self.val(file, t, args)?;
        match units::parse_dim(&v.text, dim) {
            Ok(x) => Some(x),
            Err(e) => {
                let via = if v.verbatim {
                    String::new()
                } else {
                    format!(" (after substitution: `{}`)", v.text)
                };
                self.error(
                    &v.loc,
                    format!("{e}{via}"),
                    format!(
                        "expected {dim}, e.g. `\"1.5 {}\"`",
                        units::example_unit(dim)
                    ),
                );
                None
            }
        }
    }

    pub(crate) fn positive(
        &mut self,
        file: usize,
        t: &Text,
        dim: Dim,
        args: &Args,
        what: &str,
    ) -> Option<f64> {
        let x = self.qty(file, t, dim, args)?;
        if x > 0.0 {
            Some(x)
        } else {
            self.error(
                &self.loc(file, t),
                format!("{what} must be positive, found `{}`", t.get()),
                "",
            );
            None
        }
    }
}

pub(crate) fn cruise_of(ctx: &mut Ctx<'_>, r: &Raw<'_>) -> Option<f64> {
    let (f, a) = (r.file, &r.args);
    let speed = match r.step {
        Step::Straight(s) => &s.speed,
        Step::Arc(s) => &s.speed,
        Step::Circle(s) => &s.speed,
        Step::Sinusoid(s) => &s.speed,
        Step::FigureEight(s) => &s.speed,
        Step::Polyline(s) => &s.speed,
        Step::WheelieTurn(s) => {
            if r.phase != Some(WheeliePhase::Turn) {
                return Some(0.0)
                    .filter(|_| false)
                    .or(Some(quiet_speed(ctx, f, &s.speed, a)));
            }
            let v = ctx.positive(f, &s.speed, Dim::SPEED, a, "the wheelie-turn speed")?;
            let lim = ctx.limits.max_wheelie_speed_m_s;
            if v > lim {
                ctx.error(
                    &Loc {
                        file: f,
                        span: s.speed.span(),
                    },
                    format!("wheelie-turn speed {v} m/s exceeds the limit of {lim} m/s"),
                    "the robot file and the wheelie controller bound the speed of a wheelie turn",
                );
            }
            let min = ctx.limits.min_wheelie_speed_m_s;
            if v < min {
                ctx.error(
                        &Loc { file: f, span: s.speed.span() },
                        format!(
                            "wheelie-turn speed {v} m/s is below the slowest tested approach speed of {min} m/s"
                        ),
                        "the lift-off was tested only over the wheelie controller's envelope of approach speeds",
                    );
            }
            return Some(v);
        }
        _ => return Some(0.0),
    };
    let v = ctx.positive(f, speed, Dim::SPEED, a, "the speed")?;
    let lim = ctx.limits.max_speed_m_s;
    if v > lim {
        ctx.error(
            &Loc {
                file: f,
                span: speed.span(),
            },
            format!("speed {v} m/s exceeds the limit of {lim} m/s"),
            "the robot file's `v_max`, narrowed by the controllers' envelope",
        );
    }
    Some(v)
}

/// The speed of a wheelie step without reporting (the turn phase reports).
pub(crate) fn quiet_speed(_ctx: &mut Ctx<'_>, _f: usize, t: &Text, a: &Args) -> f64 {
    let mut s = t.get().clone();
    for (k, v) in a {
        s = s.replace(&format!("${k}"), &v.text);
    }
    units::parse_dim(&s, Dim::SPEED).unwrap_or(0.0)
}

pub(crate) fn subst_quiet(t: &Text, a: &Args) -> String {
    let mut s = t.get().clone();
    for (k, v) in a {
        s = s.replace(&format!("${k}"), &v.text);
    }
    s
}

/// The safe stop's deceleration, hold and timeout, s.
pub(crate) fn safe_stop_params(ctx: &mut Ctx<'_>) -> (f64, f64, f64) {
    let none = Args::new();
    let mut decel = ctx.limits.max_accel_m_s2;
    let mut hold = 1.0;
    if let Some(s) = &ctx.loaded.mission.safe_stop {
        if let Some(d) = &s.decel
            && let Some(x) = ctx.positive(0, d, Dim::ACCEL, &none, "the safe stop's deceleration")
        {
            if x > ctx.limits.max_accel_m_s2 {
                ctx.error(
                    &Loc {
                        file: 0,
                        span: d.span(),
                    },
                    format!(
                        "deceleration {x} m/s² exceeds the limit of {} m/s²",
                        ctx.limits.max_accel_m_s2
                    ),
                    "the robot file's `a_max`",
                );
            }
            decel = x;
        }
        if let Some(h) = &s.hold
            && let Some(x) = ctx.qty(0, h, Dim::TIME, &none)
        {
            if x < 0.0 {
                ctx.error(
                    &Loc {
                        file: 0,
                        span: h.span(),
                    },
                    "the hold time must not be negative",
                    "",
                );
            }
            hold = x.max(0.0);
        }
    }
    let mut timeout = super::default_safe_stop_timeout_s(ctx.limits.max_speed_m_s, decel, hold);
    if let Some(s) = &ctx.loaded.mission.safe_stop
        && let Some(t) = &s.timeout
        && let Some(x) = ctx.positive(0, t, Dim::TIME, &none, "the safe stop's timeout")
    {
        if x <= hold {
            ctx.error(
                &Loc {
                    file: 0,
                    span: t.span(),
                },
                format!("the safe stop's timeout ({x} s) must be longer than its hold ({hold} s)"),
                "the timeout counts from the safe stop's entry to the end of its hold",
            );
        }
        timeout = x;
    }
    (decel, hold, timeout)
}
