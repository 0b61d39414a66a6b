//! A source file held in memory, with the line index used to turn byte offsets into
//! 1-based line and column numbers.

use std::path::Path;
use std::sync::Arc;

use miette::NamedSource;

use super::diag::{Diagnostic, DiagnosticKind};

/// The text of one RON file and the name it is reported under (normally its path).
///
/// Cloning is cheap: the text and the line index are shared.
#[derive(Clone, Debug)]
pub struct SourceFile {
    name: Arc<str>,
    text: Arc<str>,
    /// Byte offset of the first character of every line; `line_starts[0] == 0`.
    line_starts: Arc<[usize]>,
}

impl SourceFile {
    /// A source file named `name` (shown in diagnostics) holding `text`.
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Self {
        let name: String = name.into();
        let text: String = text.into();
        let line_starts: Vec<usize> = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        SourceFile {
            name: name.into(),
            text: text.into(),
            line_starts: line_starts.into(),
        }
    }

    /// Reads the file at `path`; an unreadable file or one that is not UTF-8 is a
    /// [`Diagnostic`] naming the path.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, Diagnostic> {
        let path = path.as_ref();
        let name = path.display().to_string();
        match std::fs::read(path) {
            Ok(bytes) => match String::from_utf8(bytes) {
                Ok(text) => Ok(SourceFile::new(name, text)),
                Err(err) => {
                    // Show the file up to the bad byte so the position can be reported.
                    let offset = err.utf8_error().valid_up_to();
                    let bytes = err.into_bytes();
                    let lossy = String::from_utf8_lossy(&bytes).into_owned();
                    let file = SourceFile::new(name, lossy);
                    Err(
                        Diagnostic::at(&file, offset..offset + 1, "the file is not valid UTF-8")
                            .with_kind(DiagnosticKind::Syntax)
                            .with_label("invalid byte here")
                            .with_help("RON files must be UTF-8 text"),
                    )
                }
            },
            Err(err) => Err(Diagnostic::without_position(
                name,
                DiagnosticKind::Io,
                format!("cannot read the file: {err}"),
            )),
        }
    }

    /// The name the file is reported under.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The whole text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The 1-based line and column of byte `offset`; the column counts characters, not
    /// bytes. An offset past the end is taken as the end; one inside a multi-byte
    /// character as that character.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = self.floor_char_boundary(offset);
        // `line_starts[0] == 0`, so the partition point is at least 1.
        let line_index = self.line_starts.partition_point(|&s| s <= offset) - 1;
        let line_start = self.line_starts[line_index];
        let column = self.text[line_start..offset].chars().count() + 1;
        (line_index + 1, column)
    }

    /// The text of 1-based line `line` without its line break, or `None` past the end.
    pub fn line_text(&self, line: usize) -> Option<&str> {
        let start = *self.line_starts.get(line.checked_sub(1)?)?;
        let end = self
            .line_starts
            .get(line)
            .map_or(self.text.len(), |&next| next - 1);
        let text = &self.text[start..end];
        Some(text.strip_suffix('\r').unwrap_or(text))
    }

    /// The number of lines (a final line break does not start a counted empty line
    /// unless text follows it).
    pub fn line_count(&self) -> usize {
        let n = self.line_starts.len();
        if n > 1 && self.line_starts[n - 1] == self.text.len() {
            n - 1
        } else {
            n
        }
    }

    /// The file as a miette source, for diagnostics.
    pub fn named_source(&self) -> NamedSource<Arc<str>> {
        NamedSource::new(&*self.name, Arc::clone(&self.text)).with_language("ron")
    }

    /// `offset` clamped to the text and moved back to the start of its character.
    pub(crate) fn floor_char_boundary(&self, offset: usize) -> usize {
        let mut offset = offset.min(self.text.len());
        while !self.text.is_char_boundary(offset) {
            offset -= 1;
        }
        offset
    }

    /// `span` clamped to the text, on character boundaries, and never inverted.
    pub(crate) fn clamp_span(&self, span: std::ops::Range<usize>) -> std::ops::Range<usize> {
        super::diag::clamp_to_chars(&self.text, span)
    }
}
