//! What the stages share: the loaded files and the limits they check against, the
//! diagnostics they collect ([`Ctx`]), and a place in the files ([`Loc`]).

use std::collections::BTreeMap;
use std::ops::Range;

use crate::limits::Limits;
use crate::mission::ast::{self, Text};
use crate::mission::parse::Loaded;
use crate::mission::spec::BalanceSpec;
use crate::scenario::FaultTarget;
use crate::source::{Diagnostic, SourceFile};

/// A place in one of the loaded files.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Loc {
    /// Index into [`Loaded::files`].
    pub file: usize,
    /// Byte range.
    pub span: Range<usize>,
}

/// The state the expand and analyze stages share: the mission, the limits, the
/// sub-missions in scope, the mission-wide balance and acceleration, and every problem
/// found so far.
pub(crate) struct Ctx<'a> {
    pub(crate) loaded: &'a Loaded,
    pub(crate) limits: &'a Limits,
    /// What the plant side can inject (bus and node faults are checked against it).
    pub(crate) faults: &'a dyn FaultTarget,
    pub(crate) diags: Vec<Diagnostic>,
    pub(crate) subs: BTreeMap<String, (usize, &'a ast::SubDecl)>,
    pub(crate) balance: BalanceSpec,
    pub(crate) accel: f64,
    /// The file the scenario items being resolved are in ([`Loaded::files`]): the
    /// mission's own (0), or a fault campaign's ([`crate::mission::check::fault_scenario`]).
    pub(crate) scenario_file: usize,
}

impl<'a> Ctx<'a> {
    /// A context for checking `loaded` against `limits` and `faults`.
    pub(crate) fn new(
        loaded: &'a Loaded,
        limits: &'a Limits,
        faults: &'a dyn FaultTarget,
    ) -> Ctx<'a> {
        Ctx {
            loaded,
            limits,
            faults,
            diags: Vec::new(),
            subs: BTreeMap::new(),
            balance: BalanceSpec {
                controller: loaded.mission.controller.unwrap_or_default(),
                ..BalanceSpec::default()
            },
            accel: limits.default_accel_m_s2,
            scenario_file: 0,
        }
    }

    pub(crate) fn file(&self, i: usize) -> &SourceFile {
        &self.loaded.files[i]
    }

    pub(crate) fn error(&mut self, loc: &Loc, msg: impl Into<String>, help: impl Into<String>) {
        let help = help.into();
        let mut d = Diagnostic::at(self.file(loc.file), loc.span.clone(), msg);
        if !help.is_empty() {
            d = d.with_help(help);
        }
        self.diags.push(d);
    }

    pub(crate) fn loc(&self, file: usize, t: &Text) -> Loc {
        Loc {
            file,
            span: t.span(),
        }
    }
}
