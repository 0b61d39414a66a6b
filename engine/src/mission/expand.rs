//! Stage 2, **expand**: the sequence and the detached modes of a [`Loaded`] mission, with
//! its sub-missions (its own and its includes') expanded in place, become one list of
//! named steps ([`Expanded`]), each with the file it was written in, its arguments and
//! where it goes. Checked here: sub-missions known, with known and complete arguments,
//! no recursion; `$param`s bound; mode names unique and not reserved.

use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use std::sync::Arc;

use crate::mission::ast::{self, Step, Text};
use crate::mission::ctx::{Ctx, Loc};
use crate::mission::spec::WheeliePhase;

/// A value of text after `$param` substitution, with where it came from.
#[derive(Debug, Clone)]
pub(crate) struct Val {
    pub(crate) text: String,
    pub(crate) loc: Loc,
    /// The text is the file's text verbatim (offsets inside it can be mapped).
    pub(crate) verbatim: bool,
}

/// Arguments in scope during expansion: name → value.
pub(crate) type Args = BTreeMap<String, Val>;

/// A step after expansion: one per mode to build.
pub(crate) struct Raw<'a> {
    pub(crate) name: String,
    pub(crate) name_loc: Loc,
    pub(crate) step: &'a Step,
    pub(crate) file: usize,
    pub(crate) args: Args,
    /// Names of the same sub-mission scope, for resolving local targets.
    pub(crate) scope: String,
    pub(crate) local_names: Arc<BTreeSet<String>>,
    pub(crate) in_sequence: bool,
    /// For wheelie turns: which phase this raw entry is.
    pub(crate) phase: Option<WheeliePhase>,
}

/// The mission with its sub-missions expanded: one [`Raw`] per mode to build, the
/// sequence first, then the detached modes; `done` and `safe_stop` follow them.
pub(crate) struct Expanded<'a> {
    /// The steps, one per mode.
    pub(crate) raws: Vec<Raw<'a>>,
    /// Mode names to their index (with `done` and `safe_stop`).
    pub(crate) index: BTreeMap<String, usize>,
    /// Index of `done`.
    pub(crate) done: usize,
    /// Index of `safe_stop`.
    pub(crate) safe_stop: usize,
}

/// Expand the mission of `ctx`: its sub-missions, then its sequence and detached modes,
/// then the names.
pub(crate) fn expand_mission<'a>(ctx: &mut Ctx<'a>) -> Expanded<'a> {
    let loaded = ctx.loaded;
    let m = &loaded.mission;
    let none = Args::new();
    // Sub-missions, from the mission and its includes.
    let mut all_subs: Vec<(usize, &ast::SubDecl)> = m.subs.iter().map(|s| (0, s)).collect();
    for (f, lib) in &loaded.libraries {
        all_subs.extend(lib.subs.iter().map(|s| (*f, s)));
    }
    for (f, s) in all_subs {
        if ctx.subs.contains_key(s.name.as_str()) {
            ctx.error(
                &Loc {
                    file: f,
                    span: s.name.span(),
                },
                format!("sub-mission `{}` is defined twice", s.name.get()),
                "",
            );
            continue;
        }
        let mut seen = BTreeSet::new();
        for p in &s.params {
            if !seen.insert(p.name.get().clone()) {
                ctx.error(
                    &Loc {
                        file: f,
                        span: p.name.span(),
                    },
                    format!("parameter `{}` is declared twice", p.name.get()),
                    "",
                );
            }
        }
        ctx.subs.insert(s.name.get().clone(), (f, s));
    }

    // Expand the sequence and the detached modes.
    let mut raws: Vec<Raw<'_>> = Vec::new();
    if m.steps.is_empty() {
        ctx.error(
            &Loc {
                file: 0,
                span: m.steps.span(),
            },
            "the mission has no steps",
            "a mission needs at least one step, e.g. `steps: [Balance(duration: \"5 s\")]`",
        );
    }
    let top_names = Arc::new(BTreeSet::new());
    let mut stack = Vec::new();
    expand(
        ctx, &m.steps, 0, "", &none, &top_names, &mut stack, true, &mut raws,
    );
    expand(
        ctx, &m.modes, 0, "", &none, &top_names, &mut stack, false, &mut raws,
    );

    // Unique names.
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    for (i, r) in raws.iter().enumerate() {
        if matches!(r.name.as_str(), "done" | "safe_stop") {
            ctx.error(
                &r.name_loc,
                format!("`{}` is a reserved mode name", r.name),
                "`done` is the mission's end and `safe_stop` its safe stop; choose another name",
            );
        } else if index.insert(r.name.clone(), i).is_some() {
            ctx.error(
                &r.name_loc,
                format!("two modes are named `{}`", r.name),
                "mode names must be unique",
            );
        }
    }
    let n = raws.len();
    let (done, safe_stop) = (n, n + 1);
    index.insert("done".into(), done);
    index.insert("safe_stop".into(), safe_stop);

    Expanded {
        raws,
        index,
        done,
        safe_stop,
    }
}

impl<'a> Ctx<'a> {
    /// Substitute `$param`s of the scope into a text.
    pub(crate) fn val(&mut self, file: usize, t: &Text, args: &Args) -> Option<Val> {
        let loc = self.loc(file, t);
        if !t.contains('$') {
            return Some(Val {
                text: t.get().clone(),
                loc,
                verbatim: true,
            });
        }
        let mut out = String::new();
        let mut rest = t.as_str();
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let name: String = rest[i + 1..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            match args.get(&name) {
                Some(v) => out.push_str(&v.text),
                None => {
                    let known: Vec<&str> = args.keys().map(String::as_str).collect();
                    self.error(
                        &loc,
                        format!("unknown parameter `${name}`"),
                        if known.is_empty() {
                            "`$name` refers to a sub-mission's parameter; this text is not inside a sub-mission with parameters".to_string()
                        } else {
                            format!("the parameters in scope are: {}", known.join(", "))
                        },
                    );
                    return None;
                }
            }
            rest = &rest[i + 1 + name.len()..];
        }
        out.push_str(rest);
        Some(Val {
            text: out,
            loc,
            verbatim: false,
        })
    }
}

pub(crate) fn step_span(step: &Step) -> Option<Range<usize>> {
    let c = step.common();
    c.name.map(|n| n.span())
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn expand<'a>(
    ctx: &mut Ctx<'a>,
    steps: &'a [Step],
    file: usize,
    prefix: &str,
    args: &Args,
    parent_names: &Arc<BTreeSet<String>>,
    stack: &mut Vec<String>,
    in_sequence: bool,
    out: &mut Vec<Raw<'a>>,
) {
    // Names of this scope (for resolving local goto targets).
    let mut local = BTreeSet::new();
    for (k, s) in steps.iter().enumerate() {
        local.insert(default_name(s, k));
    }
    let local = if prefix.is_empty() {
        parent_names.clone()
    } else {
        Arc::new(local)
    };
    for (k, s) in steps.iter().enumerate() {
        let c = s.common();
        let base = default_name(s, k);
        let name = format!("{prefix}{base}");
        let name_loc = Loc {
            file,
            span: step_span(s).unwrap_or_else(|| first_span(s)),
        };
        if let Step::Use(u) = s {
            let Some(&(sf, sub)) = ctx.subs.get(u.sub.as_str()) else {
                let known: Vec<&str> = ctx.subs.keys().map(String::as_str).collect();
                ctx.error(
                    &Loc {
                        file,
                        span: u.sub.span(),
                    },
                    format!("no sub-mission named `{}`", u.sub.get()),
                    if known.is_empty() {
                        "define it in `subs: [...]` here or in an included file".to_string()
                    } else {
                        format!("sub-missions are: {}", known.join(", "))
                    },
                );
                continue;
            };
            if stack.iter().any(|x| x == u.sub.get()) {
                ctx.error(
                    &Loc {
                        file,
                        span: u.sub.span(),
                    },
                    format!(
                        "sub-mission `{}` uses itself: {} → {}",
                        u.sub.get(),
                        stack.join(" → "),
                        u.sub.get()
                    ),
                    "sub-missions cannot recurse",
                );
                continue;
            }
            // Arguments: each must be a parameter; missing ones take their default.
            let mut sub_args = Args::new();
            for (k2, v) in &u.args {
                if !sub.params.iter().any(|p| p.name.get() == k2) {
                    let known: Vec<&str> = sub.params.iter().map(|p| p.name.as_str()).collect();
                    ctx.error(
                        &Loc {
                            file,
                            span: v.span(),
                        },
                        format!("sub-mission `{}` has no parameter `{k2}`", u.sub.get()),
                        if known.is_empty() {
                            "it takes no parameters".to_string()
                        } else {
                            format!("its parameters are: {}", known.join(", "))
                        },
                    );
                    continue;
                }
                if let Some(val) = ctx.val(file, v, args) {
                    sub_args.insert(k2.clone(), val);
                }
            }
            let mut complete = true;
            for p in &sub.params {
                if sub_args.contains_key(p.name.get()) {
                    continue;
                }
                match &p.default {
                    Some(d) => {
                        let val = Val {
                            text: d.get().clone(),
                            loc: Loc {
                                file: sf,
                                span: d.span(),
                            },
                            verbatim: true,
                        };
                        sub_args.insert(p.name.get().clone(), val);
                    }
                    None => {
                        complete = false;
                        ctx.error(
                            &Loc {
                                file,
                                span: u.sub.span(),
                            },
                            format!(
                                "sub-mission `{}` needs its parameter `{}`",
                                u.sub.get(),
                                p.name.get()
                            ),
                            format!("pass it: `args: {{\"{}\": \"...\"}}`", p.name.get()),
                        );
                    }
                }
            }
            if !complete {
                continue;
            }
            stack.push(u.sub.get().clone());
            let sub_prefix = format!("{name}.");
            let _ = c;
            expand(
                ctx,
                &sub.steps,
                sf,
                &sub_prefix,
                &sub_args,
                &Arc::new(BTreeSet::new()),
                stack,
                in_sequence,
                out,
            );
            stack.pop();
            continue;
        }
        let phases: &[Option<WheeliePhase>] = if matches!(s, Step::WheelieTurn(_)) {
            &[
                Some(WheeliePhase::Lift),
                Some(WheeliePhase::Turn),
                Some(WheeliePhase::Land),
            ]
        } else {
            &[None]
        };
        for ph in phases {
            let pname = match ph {
                Some(WheeliePhase::Lift) => format!("{name}.lift"),
                Some(WheeliePhase::Turn) => format!("{name}.turn"),
                Some(WheeliePhase::Land) => format!("{name}.land"),
                None => name.clone(),
            };
            out.push(Raw {
                name: pname,
                name_loc: name_loc.clone(),
                step: s,
                file,
                args: args.clone(),
                scope: prefix.to_string(),
                local_names: local.clone(),
                in_sequence,
                phase: *ph,
            });
        }
    }
}

pub(crate) fn first_span(s: &Step) -> Range<usize> {
    let t = match s {
        Step::Straight(x) => Some(&x.length),
        Step::Arc(x) => Some(&x.radius),
        Step::Circle(x) => Some(&x.radius),
        Step::Sinusoid(x) => Some(&x.length),
        Step::FigureEight(x) => Some(&x.size),
        Step::Polyline(x) => Some(&x.corner_radius),
        Step::Balance(x) => x.duration.as_ref(),
        Step::Stop(x) => x.decel.as_ref(),
        Step::WheelieTurn(x) => Some(&x.angle),
        Step::Use(x) => Some(&x.sub),
    };
    if let Some(t) = t {
        return t.span();
    }
    let c = s.common();
    c.until
        .map(|u| u.span())
        .or_else(|| c.on.first().map(|o| o.when.span()))
        .unwrap_or(0..0)
}

pub(crate) fn default_name(s: &Step, k: usize) -> String {
    match s.common().name {
        Some(n) => n.get().clone(),
        None => match s {
            Step::Use(u) => format!("{}-{}", u.sub.get(), k + 1),
            _ => format!("{}-{}", s.kind(), k + 1),
        },
    }
}
