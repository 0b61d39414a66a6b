//! Guards: parsed, checked against the signals' ranges, compiled.

use crate::automaton::GuardCode;
use crate::mission::ast::Text;
use crate::mission::ctx::{Ctx, Loc};
use crate::mission::expand::Args;
use crate::mission::guard::Guard;
use crate::mission::signals::Signal;

impl<'a> Ctx<'a> {
    /// A guard, parsed, checked and compiled.
    pub(crate) fn guard(&mut self, file: usize, t: &Text, args: &Args) -> Option<GuardCode> {
        let v = self.val(file, t, args)?;
        let g = match Guard::parse(&v.text).and_then(|g| {
            let code = g.compile()?;
            Ok(GuardCode { guard: g, code })
        }) {
            Ok(g) => g,
            Err(e) => {
                let loc = if v.verbatim {
                    // Skip the opening quote of the string literal.
                    let start = v.loc.span.start + 1;
                    Loc {
                        file,
                        span: start + e.span.start..start + e.span.end.max(e.span.start + 1),
                    }
                } else {
                    v.loc.clone()
                };
                let via = if v.verbatim {
                    String::new()
                } else {
                    format!(" (in `{}`)", v.text)
                };
                self.error(&loc, format!("{}{via}", e.message), "guards are conditions over named signals, e.g. \"abs(roll) > 8 deg for 50 ms\"");
                return None;
            }
        };
        let bounds = |s: Signal| s.range();
        if !g.guard.can_hold(&bounds) {
            self.error(
                &v.loc,
                format!("the guard `{}` can never hold", v.text),
                "its bounds contradict each other or the signal's physical range (e.g. an absolute value below zero, a time before the start)",
            );
            return None;
        }
        Some(g)
    }
}
