//! The scenario of disturbances and faults.

use crate::mission::ast::{self, Text};
use crate::mission::ctx::{Ctx, Loc};
use crate::mission::expand::Args;
use crate::mission::units::{self, Dim};
use crate::scenario::{self, Scenario, ScenarioItem, Trigger};

pub(crate) fn resolve_scenario(ctx: &mut Ctx<'_>) -> Scenario {
    let none = Args::new();
    let mut items = Vec::new();
    let decls = ctx.loaded.mission.scenario.clone();
    for d in &decls {
        let trig = |ctx: &mut Ctx<'_>, t: &Text| -> Option<Trigger> {
            let loc = Loc {
                file: ctx.scenario_file,
                span: t.span(),
            };
            match units::parse_quantity(t) {
                Ok(q) if q.dim == Dim::TIME && q.si >= 0.0 => Some(Trigger::AtTime(q.si)),
                Ok(q) if q.dim == Dim::LENGTH && q.si >= 0.0 => Some(Trigger::AtDistance(q.si)),
                Ok(_) => {
                    ctx.error(&loc, format!("`{}` is neither a time nor a distance ≥ 0", t.get()), "a scenario item starts at a time (`\"3 s\"`) or a distance travelled (`\"12 m\"`)");
                    None
                }
                Err(e) => {
                    ctx.error(&loc, e.to_string(), "");
                    None
                }
            }
        };
        let opt = |ctx: &mut Ctx<'_>, t: &Option<Text>, dim: Dim, default: f64| -> Option<f64> {
            match t {
                Some(t) => ctx.qty(ctx.scenario_file, t, dim, &none),
                None => Some(default),
            }
        };
        let impulse_dim = Dim::IMPULSE;
        let item = match d.get() {
            ast::ScenarioDecl::Push {
                at,
                impulse,
                height,
            } => {
                let at = trig(ctx, at);
                let imp = ctx.qty(ctx.scenario_file, impulse, impulse_dim, &none);
                let h = opt(ctx, height, Dim::LENGTH, 0.8);
                match (at, imp, h) {
                    (Some(at), Some(impulse_n_s), Some(height_m)) => Some(ScenarioItem::Push {
                        at,
                        impulse_n_s,
                        height_m,
                    }),
                    _ => None,
                }
            }
            ast::ScenarioDecl::Wind {
                mean,
                gust,
                from,
                until,
            } => {
                let mean = ctx.qty(ctx.scenario_file, mean, Dim::TORQUE, &none);
                let gust = opt(ctx, gust, Dim::TORQUE, 0.0);
                let from = ctx.qty(ctx.scenario_file, from, Dim::TIME, &none);
                let until = opt(ctx, until, Dim::TIME, f64::INFINITY);
                match (mean, gust, from, until) {
                    (Some(mean_nm), Some(gust_std_nm), Some(from_s), Some(until_s)) => {
                        Some(ScenarioItem::Wind {
                            mean_nm,
                            gust_std_nm,
                            from_s,
                            until_s,
                        })
                    }
                    _ => None,
                }
            }
            ast::ScenarioDecl::RoughGround {
                amplitude,
                wavelength,
                from,
                until,
            } => {
                let a = ctx.qty(ctx.scenario_file, amplitude, Dim::LENGTH, &none);
                let w = ctx.positive(
                    ctx.scenario_file,
                    wavelength,
                    Dim::LENGTH,
                    &none,
                    "the wavelength",
                );
                let f = ctx.qty(ctx.scenario_file, from, Dim::LENGTH, &none);
                let u = ctx.qty(ctx.scenario_file, until, Dim::LENGTH, &none);
                if let (Some(f), Some(u)) = (f, u)
                    && u <= f
                {
                    ctx.error(
                        &Loc {
                            file: ctx.scenario_file,
                            span: until.span(),
                        },
                        "rough ground must end after it starts",
                        "",
                    );
                }
                match (a, w, f, u) {
                    (Some(amplitude_m), Some(wavelength_m), Some(from_m), Some(until_m)) => {
                        Some(ScenarioItem::RoughGround {
                            amplitude_m,
                            wavelength_m,
                            from_m,
                            until_m,
                        })
                    }
                    _ => None,
                }
            }
            ast::ScenarioDecl::SensorFault {
                sensor,
                fault,
                at,
                duration,
            } => {
                let dim = match sensor {
                    scenario::Sensor::WheelEncoder => Dim::SPEED,
                    _ => Dim::ANGLE,
                };
                let fault = match fault {
                    ast::SensorFaultDecl::Dropout => Some(scenario::SensorFault::Dropout),
                    ast::SensorFaultDecl::Freeze => Some(scenario::SensorFault::Freeze),
                    ast::SensorFaultDecl::Bias(t) => ctx
                        .qty(ctx.scenario_file, t, dim, &none)
                        .map(scenario::SensorFault::Bias),
                    ast::SensorFaultDecl::Noise(t) => ctx
                        .qty(ctx.scenario_file, t, dim, &none)
                        .map(scenario::SensorFault::Noise),
                };
                let at = trig(ctx, at);
                let dur = opt(ctx, duration, Dim::TIME, f64::INFINITY);
                match (fault, at, dur) {
                    (Some(fault), Some(at), Some(duration_s)) => Some(ScenarioItem::Sensor {
                        sensor: *sensor,
                        fault,
                        at,
                        duration_s,
                    }),
                    _ => None,
                }
            }
            ast::ScenarioDecl::ActuatorFault {
                actuator,
                fault,
                at,
                duration,
            } => {
                let dim = match actuator {
                    scenario::Actuator::RearWheel => Dim::FORCE,
                    scenario::Actuator::Shift => Dim::LENGTH,
                    _ => Dim::TORQUE,
                };
                let fault = match fault {
                    ast::ActuatorFaultDecl::Stuck => Some(scenario::ActuatorFault::Stuck),
                    ast::ActuatorFaultDecl::DriveFault => Some(scenario::ActuatorFault::DriveFault),
                    ast::ActuatorFaultDecl::Weak(k) => {
                        let v = *k.get();
                        if v > 0.0 && v < 1.0 {
                            Some(scenario::ActuatorFault::Weak(v))
                        } else {
                            ctx.error(
                                &Loc {
                                    file: ctx.scenario_file,
                                    span: k.span(),
                                },
                                format!("a weak actuator's factor must lie in (0, 1), found {v}"),
                                "",
                            );
                            None
                        }
                    }
                    ast::ActuatorFaultDecl::Saturated(t) => ctx
                        .qty(ctx.scenario_file, t, dim, &none)
                        .map(scenario::ActuatorFault::Saturated),
                };
                let at = trig(ctx, at);
                let dur = opt(ctx, duration, Dim::TIME, f64::INFINITY);
                match (fault, at, dur) {
                    (Some(fault), Some(at), Some(duration_s)) => Some(ScenarioItem::Actuator {
                        actuator: *actuator,
                        fault,
                        at,
                        duration_s,
                    }),
                    _ => None,
                }
            }
            ast::ScenarioDecl::BusFault { kind, from, until } => {
                let kind = match kind.get() {
                    ast::BusFaultDecl::Loss { probability, node } => {
                        let p = probability_in(ctx, probability, "a frame loss");
                        let node = match node {
                            Some(n) => node_id(ctx, n).map(Some),
                            None => Some(None),
                        };
                        match (p, node) {
                            (Some(probability), Some(node)) => {
                                Some(scenario::BusFaultKind::Loss { probability, node })
                            }
                            _ => None,
                        }
                    }
                    ast::BusFaultDecl::Malformed { probability } => {
                        probability_in(ctx, probability, "a malformed-frame fault")
                            .map(|probability| scenario::BusFaultKind::Malformed { probability })
                    }
                    ast::BusFaultDecl::Delay { by } => ctx
                        .positive(ctx.scenario_file, by, Dim::TIME, &none, "a bus delay")
                        .map(|delay_s| scenario::BusFaultKind::Delay { delay_s }),
                    ast::BusFaultDecl::BusOff => Some(scenario::BusFaultKind::BusOff),
                };
                let window = fault_window(ctx, from, until);
                match (kind, window) {
                    (Some(kind), Some((from_s, until_s))) => Some(ScenarioItem::BusFault {
                        kind,
                        from_s,
                        until_s,
                    }),
                    _ => None,
                }
            }
            ast::ScenarioDecl::NodeFault { kind, from, until } => {
                let kind = match kind.get() {
                    ast::NodeFaultDecl::NoHeartbeat { node } => {
                        node_id(ctx, node).map(|node| scenario::NodeFaultKind::NoHeartbeat { node })
                    }
                    ast::NodeFaultDecl::Silent { node } => {
                        node_id(ctx, node).map(|node| scenario::NodeFaultKind::Silent { node })
                    }
                    ast::NodeFaultDecl::DriveFault { actuator, emcy } => {
                        if let Err(r) = ctx.faults.drive(*actuator) {
                            ctx.error(
                                &Loc {
                                    file: ctx.scenario_file,
                                    span: kind.span(),
                                },
                                r.reason,
                                r.help,
                            );
                        }
                        let span = emcy.as_ref().map_or(kind.span(), |c| c.span());
                        match ctx.faults.drive_fault_code(emcy.as_ref().map(|c| *c.get())) {
                            Ok(code) => Some(scenario::NodeFaultKind::DriveFault {
                                actuator: *actuator,
                                code,
                            }),
                            Err(r) => {
                                ctx.error(
                                    &Loc {
                                        file: ctx.scenario_file,
                                        span,
                                    },
                                    r.reason,
                                    r.help,
                                );
                                None
                            }
                        }
                    }
                };
                let window = fault_window(ctx, from, until);
                match (kind, window) {
                    (Some(kind), Some((from_s, until_s))) => Some(ScenarioItem::NodeFault {
                        kind,
                        from_s,
                        until_s,
                    }),
                    _ => None,
                }
            }
        };
        items.extend(item);
    }
    Scenario { items }
}

/// A probability in [0, 1] of a bus fault.
pub(crate) fn probability_in(
    ctx: &mut Ctx<'_>,
    p: &crate::source::Spanned<f64>,
    what: &str,
) -> Option<f64> {
    let v = *p.get();
    if (0.0..=1.0).contains(&v) {
        Some(v)
    } else {
        ctx.error(
            &Loc {
                file: ctx.scenario_file,
                span: p.span(),
            },
            format!("the probability of {what} must lie in [0, 1], found {v}"),
            "a probability per frame, e.g. `0.3`",
        );
        None
    }
}

/// The node a fault names, as the plant side accepts it ([`crate::scenario::FaultTarget::node`]).
pub(crate) fn node_id(ctx: &mut Ctx<'_>, n: &crate::source::Spanned<i64>) -> Option<u8> {
    match ctx.faults.node(*n.get()) {
        Ok(v) => Some(v),
        Err(r) => {
            let help = if r.help.is_empty() {
                "the node ids are in the robot file's `bus` section".to_string()
            } else {
                r.help
            };
            ctx.error(
                &Loc {
                    file: ctx.scenario_file,
                    span: n.span(),
                },
                r.reason,
                help,
            );
            None
        }
    }
}

/// The `from`/`until` times of a bus or node fault: times ≥ 0, `until` after `from`
/// (default: the rest of the run).
pub(crate) fn fault_window(
    ctx: &mut Ctx<'_>,
    from: &Text,
    until: &Option<Text>,
) -> Option<(f64, f64)> {
    let none = Args::new();
    let f = ctx.qty(ctx.scenario_file, from, Dim::TIME, &none);
    if let Some(v) = f
        && v < 0.0
    {
        ctx.error(
            &Loc {
                file: ctx.scenario_file,
                span: from.span(),
            },
            format!("a fault starts at a time ≥ 0, found `{}`", from.get()),
            "",
        );
        return None;
    }
    let u = match until {
        Some(t) => {
            let u = ctx.qty(ctx.scenario_file, t, Dim::TIME, &none)?;
            if let Some(f) = f
                && u <= f
            {
                ctx.error(
                    &Loc {
                        file: ctx.scenario_file,
                        span: t.span(),
                    },
                    format!(
                        "a fault must end after it starts (from `{}`, until `{}`)",
                        from.get(),
                        t.get()
                    ),
                    "",
                );
                return None;
            }
            u
        }
        None => f64::INFINITY,
    };
    Some((f?, u))
}
