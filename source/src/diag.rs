//! Located diagnostics: one error with its file, span, message and help, and a sorted
//! collection of them. Both render through miette and print as `path:line:col: message`.

use std::fmt;
use std::ops::Range;
use std::sync::Arc;

use miette::{LabeledSpan, NamedSource, Severity, SourceSpan};

use super::file::SourceFile;
use super::node::Node;

/// What kind of problem a [`Diagnostic`] reports; also its miette `code`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DiagnosticKind {
    /// The file could not be read.
    Io,
    /// The text is not valid RON.
    Syntax,
    /// A value has the wrong type (`expected a number, found a string`).
    Type,
    /// A value has the right type but is not allowed (an integer out of range).
    Value,
    /// A struct field that the type does not have.
    UnknownField,
    /// A struct field that the type needs and the file does not give.
    MissingField,
    /// A struct field given twice.
    DuplicateField,
    /// An enum variant that the type does not have.
    UnknownVariant,
    /// A struct or variant name in the file that differs from the one expected.
    WrongName,
    /// A list or tuple with the wrong number of elements.
    Length,
    /// A check done after loading (a negative mass, an unknown signal in a guard).
    Semantic,
    /// Anything else a `Deserialize` implementation reported.
    Other,
}

impl DiagnosticKind {
    /// The miette code of this kind, e.g. `ron::unknown_field`.
    pub fn code(self) -> &'static str {
        match self {
            DiagnosticKind::Io => "ron::io",
            DiagnosticKind::Syntax => "ron::syntax",
            DiagnosticKind::Type => "ron::type",
            DiagnosticKind::Value => "ron::value",
            DiagnosticKind::UnknownField => "ron::unknown_field",
            DiagnosticKind::MissingField => "ron::missing_field",
            DiagnosticKind::DuplicateField => "ron::duplicate_field",
            DiagnosticKind::UnknownVariant => "ron::unknown_variant",
            DiagnosticKind::WrongName => "ron::wrong_name",
            DiagnosticKind::Length => "ron::length",
            DiagnosticKind::Semantic => "check",
            DiagnosticKind::Other => "ron::other",
        }
    }
}

/// A labelled secondary span ("first given here", "opened here").
#[derive(Clone, Debug)]
struct Note {
    span: Range<usize>,
    label: String,
}

/// One error in one file, located at a byte span.
///
/// `Display` prints `path:line:col: message` (1-based line, column in characters), or
/// `path: message` for the rare diagnostic with no position (an unreadable file).
/// Through miette it renders the source line with the span underlined, the label, and
/// the help text.
#[derive(Clone, Debug, thiserror::Error)]
#[error("{0}")]
pub struct Diagnostic(Box<Repr>);

#[derive(Clone, Debug)]
struct Repr {
    kind: DiagnosticKind,
    code: Option<String>,
    message: String,
    file_name: Arc<str>,
    source: Option<NamedSource<Arc<str>>>,
    /// Primary span, its 1-based line and column, and its label.
    span: Option<Range<usize>>,
    line: usize,
    column: usize,
    label: Option<String>,
    notes: Vec<Note>,
    help: Option<String>,
    severity: Severity,
}

impl Diagnostic {
    /// A diagnostic at byte `span` of `file` (a semantic error found after loading, by
    /// default: change it with [`with_kind`](Self::with_kind)). The span is clamped to
    /// the file.
    pub fn at(file: &SourceFile, span: Range<usize>, message: impl Into<String>) -> Self {
        let span = file.clamp_span(span);
        let (line, column) = file.line_col(span.start);
        Diagnostic(Box::new(Repr {
            kind: DiagnosticKind::Semantic,
            code: None,
            message: message.into(),
            file_name: file.name().into(),
            source: Some(file.named_source()),
            span: Some(span),
            line,
            column,
            label: None,
            notes: Vec::new(),
            help: None,
            severity: Severity::Error,
        }))
    }

    /// A diagnostic at the value at dotted `path` below `root` (a node parsed from
    /// `file`), e.g. `"params.m.value"` from a validation pass that reports paths. When
    /// the file does not write that value (it took its default), the nearest written
    /// parent is pointed at and the label says which part is missing.
    pub fn at_path(file: &SourceFile, root: &Node, path: &str, message: impl Into<String>) -> Self {
        let (node, matched) = root.find_nearest(path);
        let total = if path.is_empty() {
            0
        } else {
            path.split('.').count()
        };
        let d = Diagnostic::at(file, node.short_span(file.text()), message);
        if matched < total {
            let missing: Vec<&str> = path.split('.').skip(matched).collect();
            d.with_label(format!(
                "`{}` is not written here (default used)",
                missing.join(".")
            ))
        } else {
            d
        }
    }

    /// A diagnostic about a whole file, with no position (an unreadable file).
    pub fn without_position(
        file_name: impl Into<String>,
        kind: DiagnosticKind,
        message: impl Into<String>,
    ) -> Self {
        let file_name: String = file_name.into();
        Diagnostic(Box::new(Repr {
            kind,
            code: None,
            message: message.into(),
            file_name: file_name.into(),
            source: None,
            span: None,
            line: 0,
            column: 0,
            label: None,
            notes: Vec::new(),
            help: None,
            severity: Severity::Error,
        }))
    }

    /// Adds a help text ("expected one of: ...").
    #[must_use]
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.0.help = Some(help.into());
        self
    }

    /// Sets the label written under the span (the message itself by default).
    #[must_use]
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.0.label = Some(label.into());
        self
    }

    /// Adds a secondary span with its own label, e.g. where a duplicate was first given.
    /// The span must be in the same file; it is ignored on a diagnostic without position.
    #[must_use]
    pub fn with_note(mut self, span: Range<usize>, label: impl Into<String>) -> Self {
        if let Some(source) = &self.0.source {
            let span = clamp_to_chars(source.inner(), span);
            self.0.notes.push(Note {
                span,
                label: label.into(),
            });
        }
        self
    }

    /// Sets the kind (and so the default code).
    #[must_use]
    pub fn with_kind(mut self, kind: DiagnosticKind) -> Self {
        self.0.kind = kind;
        self
    }

    /// Overrides the miette code (e.g. `check::unknown_signal`).
    #[must_use]
    pub fn with_code(mut self, code: impl Into<String>) -> Self {
        self.0.code = Some(code.into());
        self
    }

    /// Sets the severity (an error by default; a check may report warnings or advice).
    #[must_use]
    pub fn with_severity(mut self, severity: Severity) -> Self {
        self.0.severity = severity;
        self
    }

    /// The severity.
    pub fn severity(&self) -> Severity {
        self.0.severity
    }

    /// The kind of problem.
    pub fn kind(&self) -> DiagnosticKind {
        self.0.kind
    }

    /// The message, without the location.
    pub fn message(&self) -> &str {
        &self.0.message
    }

    /// The help text, if any.
    pub fn help_text(&self) -> Option<&str> {
        self.0.help.as_deref()
    }

    /// The label under the span, if one was set.
    pub fn label(&self) -> Option<&str> {
        self.0.label.as_deref()
    }

    /// The name of the file (its path).
    pub fn file_name(&self) -> &str {
        &self.0.file_name
    }

    /// The primary byte span, if the diagnostic has a position.
    pub fn span(&self) -> Option<Range<usize>> {
        self.0.span.clone()
    }

    /// The 1-based line and column of the primary span's start, if it has one.
    pub fn line_col(&self) -> Option<(usize, usize)> {
        self.0.span.as_ref().map(|_| (self.0.line, self.0.column))
    }

    /// Adds `prefix` before the message (e.g. "in step 3: ").
    #[must_use]
    pub fn with_message_prefix(mut self, prefix: &str) -> Self {
        self.0.message.insert_str(0, prefix);
        self
    }
}

impl fmt::Display for Repr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.span {
            Some(_) => write!(
                f,
                "{}:{}:{}: {}",
                self.file_name, self.line, self.column, self.message
            ),
            None => write!(f, "{}: {}", self.file_name, self.message),
        }
    }
}

impl miette::Diagnostic for Diagnostic {
    fn severity(&self) -> Option<Severity> {
        Some(self.0.severity)
    }

    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        match &self.0.code {
            Some(code) => Some(Box::new(code)),
            None => Some(Box::new(self.0.kind.code())),
        }
    }

    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        self.0
            .help
            .as_ref()
            .map(|h| Box::new(h) as Box<dyn fmt::Display>)
    }

    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        self.0.source.as_ref().map(|s| s as &dyn miette::SourceCode)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let span = self.0.span.as_ref()?;
        let label = self
            .0
            .label
            .clone()
            .unwrap_or_else(|| self.0.message.clone());
        let primary = LabeledSpan::new_primary_with_span(Some(label), to_source_span(span));
        let notes =
            self.0.notes.iter().map(|n| {
                LabeledSpan::new_with_span(Some(n.label.clone()), to_source_span(&n.span))
            });
        Some(Box::new(std::iter::once(primary).chain(notes)))
    }
}

/// `span` clamped to `text`, widened to whole characters, never inverted.
pub(crate) fn clamp_to_chars(text: &str, span: Range<usize>) -> Range<usize> {
    let floor = |mut i: usize| {
        i = i.min(text.len());
        while !text.is_char_boundary(i) {
            i -= 1;
        }
        i
    };
    let start = floor(span.start);
    let mut end = floor(span.end.max(start));
    if end < span.end.min(text.len()) {
        end += text[end..].chars().next().map_or(0, char::len_utf8);
    }
    start..end
}

fn to_source_span(span: &Range<usize>) -> SourceSpan {
    SourceSpan::new(span.start.into(), span.end - span.start)
}

/// Several diagnostics from one check pass, kept sorted by file and position.
///
/// `Display` prints one `path:line:col: message` line per diagnostic (so a caller
/// that shows `{err}` or matches `err.to_string()` sees every location); through
/// miette each diagnostic is also rendered in full as a related one.
#[derive(Clone, Debug, Default, thiserror::Error)]
#[error("{}", Lines(.items))]
pub struct Diagnostics {
    items: Vec<Diagnostic>,
}

impl Diagnostics {
    /// An empty collection.
    pub fn new() -> Self {
        Diagnostics::default()
    }

    /// Adds a diagnostic at its place in the order (file name, then start offset; a
    /// diagnostic without position first; equal positions keep insertion order).
    pub fn push(&mut self, diagnostic: Diagnostic) {
        let key = sort_key(&diagnostic);
        let at = self.items.partition_point(|d| sort_key(d) <= key);
        self.items.insert(at, diagnostic);
    }

    /// Adds every diagnostic of `other`.
    pub fn extend(&mut self, other: impl IntoIterator<Item = Diagnostic>) {
        for d in other {
            self.push(d);
        }
    }

    /// Whether any diagnostic is an error (not a warning or advice).
    pub fn has_errors(&self) -> bool {
        self.items.iter().any(|d| d.severity() == Severity::Error)
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// How many there are.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// The diagnostics in order.
    pub fn iter(&self) -> std::slice::Iter<'_, Diagnostic> {
        self.items.iter()
    }

    /// `Ok(())` if empty, else `Err(self)`.
    pub fn into_result(self) -> Result<(), Diagnostics> {
        if self.is_empty() { Ok(()) } else { Err(self) }
    }
}

fn sort_key(d: &Diagnostic) -> (&str, usize, usize) {
    match &d.0.span {
        None => (d.file_name(), 0, 0),
        Some(span) => (d.file_name(), 1, span.start),
    }
}

impl From<Diagnostic> for Diagnostics {
    fn from(d: Diagnostic) -> Self {
        Diagnostics { items: vec![d] }
    }
}

impl IntoIterator for Diagnostics {
    type Item = Diagnostic;
    type IntoIter = std::vec::IntoIter<Diagnostic>;
    fn into_iter(self) -> Self::IntoIter {
        self.items.into_iter()
    }
}

impl<'a> IntoIterator for &'a Diagnostics {
    type Item = &'a Diagnostic;
    type IntoIter = std::slice::Iter<'a, Diagnostic>;
    fn into_iter(self) -> Self::IntoIter {
        self.items.iter()
    }
}

impl FromIterator<Diagnostic> for Diagnostics {
    fn from_iter<I: IntoIterator<Item = Diagnostic>>(iter: I) -> Self {
        let mut all = Diagnostics::new();
        all.extend(iter);
        all
    }
}

impl Diagnostics {
    /// One `path:line:col: message` line per diagnostic, in order (the same text as
    /// `Display`): the plain-text form for logs, tests and tools that read locations.
    pub fn to_lines(&self) -> String {
        Lines(&self.items).to_string()
    }
}

/// The `Display` of [`Diagnostics`]: one `path:line:col: message` line each.
struct Lines<'a>(&'a [Diagnostic]);

impl fmt::Display for Lines<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

impl miette::Diagnostic for Diagnostics {
    fn related<'a>(&'a self) -> Option<Box<dyn Iterator<Item = &'a dyn miette::Diagnostic> + 'a>> {
        Some(Box::new(
            self.items.iter().map(|d| d as &dyn miette::Diagnostic),
        ))
    }
}
