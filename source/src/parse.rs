//! A RON parser that keeps byte spans. It accepts the RON that `ron` 0.10 reads and
//! writes: comments (nested block comments), named and unnamed structs and tuples,
//! lists, maps, unit, enum variants, `Some`/`None`, strings (escapes, raw strings),
//! byte strings, chars, integers (bases, underscores, suffixes), floats (exponents,
//! `inf`, `NaN`, suffixes), booleans, trailing commas and `#![enable(...)]` lines.

use std::ops::Range;

use super::diag::{Diagnostic, DiagnosticKind};
use super::file::SourceFile;
use super::node::{Field, Ident, Node, NodeKind};

/// Deepest nesting of brackets accepted; as `ron`'s default recursion limit. Deeper
/// input is an error, not a stack overflow.
pub const MAX_DEPTH: usize = 128;

/// The RON extensions a file enables with `#![enable(...)]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Extensions {
    /// `implicit_some`: an `Option` field may be written as the bare value.
    pub implicit_some: bool,
    /// `unwrap_newtypes`: a newtype struct is written as its inner value.
    pub unwrap_newtypes: bool,
    /// `unwrap_variant_newtypes`: `Variant(field: v)` for a newtype variant of a struct.
    pub unwrap_variant_newtypes: bool,
    /// `explicit_struct_names`: every struct must be written with its name.
    pub explicit_struct_names: bool,
}

const EXTENSION_NAMES: &[&str] = &[
    "implicit_some",
    "unwrap_newtypes",
    "unwrap_variant_newtypes",
    "explicit_struct_names",
];

impl Extensions {
    fn enable(&mut self, name: &str) -> bool {
        match name {
            "implicit_some" => self.implicit_some = true,
            "unwrap_newtypes" => self.unwrap_newtypes = true,
            "unwrap_variant_newtypes" => self.unwrap_variant_newtypes = true,
            "explicit_struct_names" => self.explicit_struct_names = true,
            _ => return false,
        }
        true
    }

    /// The extensions enabled at the top of `file` (an invalid header is a diagnostic).
    pub fn of(file: &SourceFile) -> Result<Extensions, Diagnostic> {
        let mut p = Parser::new(file);
        p.skip_ws()?;
        p.extensions()
    }
}

/// A parsed file: its extensions and its single top-level value.
#[derive(Clone, Debug, PartialEq)]
pub struct Document {
    /// Extensions enabled by `#![enable(...)]` lines.
    pub extensions: Extensions,
    /// The value.
    pub root: Node,
}

/// Parses `file` into its top-level value.
pub fn parse(file: &SourceFile) -> Result<Node, Diagnostic> {
    parse_document(file).map(|d| d.root)
}

/// Parses `file` into its extensions and top-level value.
pub fn parse_document(file: &SourceFile) -> Result<Document, Diagnostic> {
    let mut p = Parser::new(file);
    p.skip_ws()?;
    let extensions = p.extensions()?;
    if p.at_end() {
        return Err(p
            .error_here("expected a value, found end of file")
            .with_help("a RON file holds one value, e.g. `Mission(...)`"));
    }
    let root = p.value()?;
    p.skip_ws()?;
    if !p.at_end() {
        return Err(p
            .error_here(format!("unexpected {} after the value", p.describe_here()))
            .with_note(root.span.clone(), "the file's value ends here")
            .with_help("a RON file holds exactly one value; wrap several in a list `[...]`"));
    }
    Ok(Document { extensions, root })
}

/// Whitespace as `ron` defines it.
fn is_ws(c: char) -> bool {
    matches!(
        c,
        ' ' | '\t'
            | '\n'
            | '\r'
            | '\x0B'
            | '\x0C'
            | '\u{85}'
            | '\u{200E}'
            | '\u{200F}'
            | '\u{2028}'
            | '\u{2029}'
    )
}

/// First character of an identifier: `_` or XID start, as in `ron`.
fn is_ident_first(c: char) -> bool {
    c == '_' || unicode_ident::is_xid_start(c)
}

/// Further characters of an identifier: XID continue.
fn is_ident_continue(c: char) -> bool {
    unicode_ident::is_xid_continue(c)
}

/// Characters of a raw identifier `r#...`, which may also hold `.`, `+` and `-`.
fn is_ident_raw(c: char) -> bool {
    matches!(c, '.' | '+' | '-') || is_ident_continue(c)
}

struct Parser<'a> {
    file: &'a SourceFile,
    src: &'a str,
    pos: usize,
    depth: usize,
}

type PResult<T> = Result<T, Diagnostic>;

impl<'a> Parser<'a> {
    fn new(file: &'a SourceFile) -> Self {
        let src = file.text();
        // A byte order mark, as some editors write, is not content.
        let pos = if src.starts_with('\u{FEFF}') { 3 } else { 0 };
        Parser {
            file,
            src,
            pos,
            depth: 0,
        }
    }

    fn rest(&self) -> &'a str {
        &self.src[self.pos..]
    }

    fn at_end(&self) -> bool {
        self.pos >= self.src.len()
    }

    fn peek(&self) -> Option<char> {
        self.rest().chars().next()
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.peek()?;
        self.pos += c.len_utf8();
        Some(c)
    }

    fn eat(&mut self, s: &str) -> bool {
        if self.rest().starts_with(s) {
            self.pos += s.len();
            true
        } else {
            false
        }
    }

    fn error(&self, span: Range<usize>, message: impl Into<String>) -> Diagnostic {
        Diagnostic::at(self.file, span, message).with_kind(DiagnosticKind::Syntax)
    }

    /// An error at the current character (or the end of the file).
    fn error_here(&self, message: impl Into<String>) -> Diagnostic {
        let len = self.peek().map_or(0, char::len_utf8);
        self.error(self.pos..self.pos + len, message)
    }

    /// What is at the current position, for "found ..." in messages.
    fn describe_here(&self) -> String {
        match self.peek() {
            None => "end of file".to_string(),
            Some(c) if is_ident_first(c) => {
                let len = self
                    .rest()
                    .find(|c| !is_ident_continue(c))
                    .unwrap_or(self.rest().len());
                format!("`{}`", &self.rest()[..len])
            }
            Some(c) if c.is_control() => format!("the character {c:?}"),
            Some(c) => format!("`{c}`"),
        }
    }

    /// Skips whitespace and comments (`//` to the end of the line, nested `/* */`).
    fn skip_ws(&mut self) -> PResult<()> {
        loop {
            let rest = self.rest();
            let trimmed = rest.trim_start_matches(is_ws);
            self.pos += rest.len() - trimmed.len();
            if self.rest().starts_with("//") {
                let len = self.rest().find('\n').unwrap_or(self.rest().len());
                self.pos += len;
            } else if self.rest().starts_with("/*") {
                let start = self.pos;
                self.pos += 2;
                let mut level = 1usize;
                while level > 0 {
                    let rest = self.rest();
                    match rest.find(['/', '*']) {
                        None => {
                            return Err(self
                                .error(start..start + 2, "unterminated block comment")
                                .with_label("this comment is never closed")
                                .with_help("close it with `*/` (block comments nest)"));
                        }
                        Some(i) => {
                            self.pos += i;
                            if self.eat("/*") {
                                level += 1;
                            } else if self.eat("*/") {
                                level -= 1;
                            } else {
                                self.pos += 1;
                            }
                        }
                    }
                }
            } else {
                return Ok(());
            }
        }
    }

    /// `#![enable(a, b)]` lines at the top of the file.
    fn extensions(&mut self) -> PResult<Extensions> {
        let mut exts = Extensions::default();
        while self.peek() == Some('#') {
            let start = self.pos;
            for token in ["#", "!", "[", "enable", "("] {
                if !self.eat(token) {
                    return Err(self
                        .error_here(format!(
                            "expected `{token}` in the attribute, found {}",
                            self.describe_here()
                        ))
                        .with_note(start..start + 1, "attribute starts here")
                        .with_help("the only attribute is `#![enable(extension, ...)]`"));
                }
                self.skip_ws()?;
            }
            loop {
                let ident = self.ident().ok_or_else(|| {
                    self.error_here(format!(
                        "expected an extension name, found {}",
                        self.describe_here()
                    ))
                    .with_help(format!("extensions: {}", EXTENSION_NAMES.join(", ")))
                })?;
                if !exts.enable(&ident.name) {
                    return Err(self
                        .error(
                            ident.span.clone(),
                            format!("unknown extension `{}`", ident.name),
                        )
                        .with_label("unknown extension")
                        .with_help(format!(
                            "{}known extensions: {}",
                            did_you_mean(&ident.name, EXTENSION_NAMES),
                            EXTENSION_NAMES.join(", ")
                        )));
                }
                self.skip_ws()?;
                if self.eat(",") {
                    self.skip_ws()?;
                    if self.peek() == Some(')') {
                        break;
                    }
                } else {
                    break;
                }
            }
            for token in [")", "]"] {
                if !self.eat(token) {
                    return Err(self.error_here(format!(
                        "expected `{token}` closing the attribute, found {}",
                        self.describe_here()
                    )));
                }
                self.skip_ws()?;
            }
        }
        Ok(exts)
    }

    /// An identifier, `r#raw` or plain; `None` (and nothing consumed) if there is none.
    fn ident(&mut self) -> Option<Ident> {
        let start = self.pos;
        let rest = self.rest();
        if let Some(raw) = rest.strip_prefix("r#") {
            let len = raw.find(|c| !is_ident_raw(c)).unwrap_or(raw.len());
            if len == 0 {
                return None;
            }
            self.pos += 2 + len;
            return Some(Ident {
                name: raw[..len].to_string(),
                span: start..self.pos,
            });
        }
        let first = rest.chars().next().filter(|&c| is_ident_first(c))?;
        let len = first.len_utf8()
            + rest[first.len_utf8()..]
                .find(|c| !is_ident_continue(c))
                .unwrap_or(rest.len() - first.len_utf8());
        self.pos += len;
        Some(Ident {
            name: rest[..len].to_string(),
            span: start..self.pos,
        })
    }

    /// Skips an identifier as [`ident`](Self::ident) reads it, without allocating.
    fn skip_ident(&mut self) -> bool {
        let rest = self.rest();
        if let Some(raw) = rest.strip_prefix("r#") {
            let len = raw.find(|c| !is_ident_raw(c)).unwrap_or(raw.len());
            self.pos += if len == 0 { 0 } else { 2 + len };
            return len > 0;
        }
        match rest.chars().next() {
            Some(first) if is_ident_first(first) => {
                let after = &rest[first.len_utf8()..];
                let len = after.find(|c| !is_ident_continue(c)).unwrap_or(after.len());
                self.pos += first.len_utf8() + len;
                true
            }
            _ => false,
        }
    }

    fn enter(&mut self, open: usize) -> PResult<()> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(self
                .error(
                    open..open + 1,
                    format!("nesting deeper than {MAX_DEPTH} levels"),
                )
                .with_label("too deeply nested"));
        }
        Ok(())
    }

    fn node(&self, kind: NodeKind, start: usize) -> Node {
        Node {
            kind,
            span: start..self.pos,
        }
    }

    fn value(&mut self) -> PResult<Node> {
        let start = self.pos;
        let Some(c) = self.peek() else {
            return Err(self.error_here("expected a value, found end of file"));
        };
        match c {
            '(' => self.parens(None, start),
            '[' => self.list(),
            '{' => self.map(),
            '"' => {
                let s = self.quoted_string(false)?;
                Ok(self.node(NodeKind::Str(s), start))
            }
            '\'' => self.char_literal(),
            '+' | '-' | '.' | '0'..='9' => self.number(),
            'b' if self.rest().starts_with("b'") => self.byte_literal(),
            'b' if self.rest().starts_with("b\"") => {
                self.pos += 1;
                let bytes = self.quoted_bytes()?;
                Ok(self.node(NodeKind::Bytes(bytes), start))
            }
            'b' if self.raw_string_follows(1) => {
                self.pos += 2;
                let s = self.raw_string_body(start)?;
                Ok(self.node(NodeKind::Bytes(s.into_bytes()), start))
            }
            'r' if self.raw_string_follows(0) => {
                self.pos += 1;
                let s = self.raw_string_body(start)?;
                Ok(self.node(NodeKind::Str(s), start))
            }
            _ => match self.ident() {
                Some(ident) => self.after_ident(ident, start),
                None => Err(self
                    .error_here(format!("expected a value, found {}", self.describe_here()))
                    .with_label("not a value")),
            },
        }
    }

    /// Whether `r"`, `r#"`, `r##"`... follows at `offset` bytes from here.
    fn raw_string_follows(&self, offset: usize) -> bool {
        let Some(rest) = self.rest().get(offset..) else {
            return false;
        };
        match rest.strip_prefix('r') {
            Some(after) => after.trim_start_matches('#').starts_with('"'),
            None => false,
        }
    }

    fn after_ident(&mut self, ident: Ident, start: usize) -> PResult<Node> {
        let raw = self.src[ident.span.clone()].starts_with("r#");
        if !raw {
            let literal = match ident.name.as_str() {
                "true" => Some(NodeKind::Bool(true)),
                "false" => Some(NodeKind::Bool(false)),
                "inf" | "inff64" => Some(NodeKind::Float(f64::INFINITY)),
                "inff32" => Some(NodeKind::Float(f64::from(f32::INFINITY))),
                "NaN" | "NaNf64" | "NaNf32" => Some(NodeKind::Float(f64::NAN)),
                "None" => Some(NodeKind::None),
                _ => None,
            };
            if let Some(kind) = literal {
                return Ok(self.node(kind, start));
            }
        }
        let after = self.pos;
        self.skip_ws()?;
        if self.peek() == Some('(') {
            return self.parens(Some(ident), start);
        }
        self.pos = after;
        Ok(self.node(NodeKind::Ident(ident), start))
    }

    /// `(...)` after an optional name: unit, tuple or struct.
    fn parens(&mut self, name: Option<Ident>, start: usize) -> PResult<Node> {
        let open = self.pos;
        self.enter(open)?;
        self.pos += 1;
        self.skip_ws()?;
        let kind = if self.eat(")") {
            match name {
                None => NodeKind::Unit,
                Some(name) => NodeKind::Tuple {
                    name: Some(name),
                    items: Vec::new(),
                },
            }
        } else if self.field_follows()? {
            let fields = self.fields(open)?;
            NodeKind::Struct { name, fields }
        } else {
            let mut items = self.items(open, ')', "tuple")?;
            match name {
                Some(n) if n.name == "Some" && items.len() == 1 && !self.is_raw(&n) => {
                    match items.pop() {
                        Some(inner) => NodeKind::Some(Box::new(inner)),
                        None => NodeKind::Tuple {
                            name: Some(n),
                            items,
                        },
                    }
                }
                name => NodeKind::Tuple { name, items },
            }
        };
        self.depth -= 1;
        Ok(self.node(kind, start))
    }

    fn is_raw(&self, ident: &Ident) -> bool {
        self.src[ident.span.clone()].starts_with("r#")
    }

    /// Whether `identifier :` follows (a struct field), consuming nothing.
    fn field_follows(&mut self) -> PResult<bool> {
        let save = self.pos;
        let found = if self.skip_ident() {
            self.skip_ws()?;
            self.peek() == Some(':')
        } else {
            false
        };
        self.pos = save;
        Ok(found)
    }

    fn fields(&mut self, open: usize) -> PResult<Vec<Field>> {
        let mut fields = Vec::new();
        loop {
            // At a field name (or `)` after a trailing comma).
            if self.eat(")") {
                return Ok(fields);
            }
            let Some(name) = self.ident() else {
                return Err(self
                    .error_here(format!(
                        "expected a field name, found {}",
                        self.describe_here()
                    ))
                    .with_note(open..open + 1, "struct opened here")
                    .with_help("struct fields are written `name: value`"));
            };
            self.skip_ws()?;
            if !self.eat(":") {
                return Err(self
                    .error_here(format!(
                        "expected `:` after field `{}`, found {}",
                        name.name,
                        self.describe_here()
                    ))
                    .with_help("struct fields are written `name: value`; a struct cannot mix named and unnamed items"));
            }
            self.skip_ws()?;
            let value = self.value()?;
            fields.push(Field { name, value });
            self.skip_ws()?;
            if self.eat(",") {
                self.skip_ws()?;
            } else if self.eat(")") {
                return Ok(fields);
            } else {
                return Err(self.missing_separator(open, ')', "struct"));
            }
        }
    }

    fn missing_separator(&self, open: usize, close: char, what: &str) -> Diagnostic {
        let (line, col) = self.file.line_col(open);
        let mut d = self
            .error_here(format!(
                "expected `,` or `{close}`, found {}",
                self.describe_here()
            ))
            .with_note(open..open + 1, format!("{what} opened here"));
        if self.at_end() {
            d = d.with_help(format!(
                "the {what} opened at line {line}, column {col} is never closed"
            ));
        } else {
            d = d.with_help(format!(
                "separate the items with commas, and close the {what} with `{close}`"
            ));
        }
        d
    }

    /// Comma-separated values up to `close` (the opener already consumed).
    fn items(&mut self, open: usize, close: char, what: &str) -> PResult<Vec<Node>> {
        let mut items = Vec::new();
        loop {
            if self.peek() == Some(close) {
                self.pos += 1;
                return Ok(items);
            }
            if self.at_end() {
                return Err(self.missing_separator(open, close, what));
            }
            items.push(self.value()?);
            self.skip_ws()?;
            if self.eat(",") {
                self.skip_ws()?;
            } else if self.peek() == Some(close) {
                self.pos += 1;
                return Ok(items);
            } else {
                return Err(self.missing_separator(open, close, what));
            }
        }
    }

    fn list(&mut self) -> PResult<Node> {
        let start = self.pos;
        self.enter(start)?;
        self.pos += 1;
        self.skip_ws()?;
        let items = self.items(start, ']', "list")?;
        self.depth -= 1;
        Ok(self.node(NodeKind::List(items), start))
    }

    fn map(&mut self) -> PResult<Node> {
        let start = self.pos;
        self.enter(start)?;
        self.pos += 1;
        self.skip_ws()?;
        let mut entries = Vec::new();
        loop {
            if self.eat("}") {
                break;
            }
            if self.at_end() {
                return Err(self.missing_separator(start, '}', "map"));
            }
            let key = self.value()?;
            self.skip_ws()?;
            if !self.eat(":") {
                return Err(self
                    .error_here(format!(
                        "expected `:` after the map key, found {}",
                        self.describe_here()
                    ))
                    .with_help("map entries are written `key: value`"));
            }
            self.skip_ws()?;
            let value = self.value()?;
            entries.push((key, value));
            self.skip_ws()?;
            if self.eat(",") {
                self.skip_ws()?;
            } else if self.eat("}") {
                break;
            } else {
                return Err(self.missing_separator(start, '}', "map"));
            }
        }
        self.depth -= 1;
        Ok(self.node(NodeKind::Map(entries), start))
    }

    /// A `"..."` string with escapes; at the opening quote. `bytes` allows `\x80`-`\xFF`.
    fn quoted_string(&mut self, bytes: bool) -> PResult<String> {
        let buf = self.quoted_buf(bytes)?;
        String::from_utf8(buf).map_err(|_| {
            // Only reachable through byte escapes, which strings reject; keep a message.
            self.error_here("the string is not valid UTF-8")
        })
    }

    fn quoted_bytes(&mut self) -> PResult<Vec<u8>> {
        self.quoted_buf(true)
    }

    fn quoted_buf(&mut self, bytes: bool) -> PResult<Vec<u8>> {
        let open = self.pos;
        self.pos += 1;
        let mut out = Vec::new();
        loop {
            let rest = self.rest();
            let Some(i) = rest.find(['"', '\\']) else {
                return Err(self
                    .error(open..open + 1, "unterminated string")
                    .with_label("this string is never closed")
                    .with_help("close it with `\"`"));
            };
            out.extend_from_slice(&rest.as_bytes()[..i]);
            self.pos += i;
            if self.eat("\"") {
                return Ok(out);
            }
            // A backslash.
            self.escape(&mut out, bytes, false)?;
        }
    }

    /// An escape sequence at the backslash, appended to `out` as UTF-8 (or a raw byte
    /// when `bytes`).
    fn escape(&mut self, out: &mut Vec<u8>, bytes: bool, is_char: bool) -> PResult<()> {
        let start = self.pos;
        self.pos += 1;
        let bad = |p: &Self, message: &str| {
            p.error(
                start..p.pos.max(start + 1),
                format!("invalid escape: {message}"),
            )
            .with_help(r#"escapes are \n \r \t \0 \\ \" \' \xHH and \u{HHHHHH}"#)
        };
        let Some(c) = self.bump() else {
            return Err(bad(self, "the file ends inside it"));
        };
        let simple = match c {
            '\'' => Some(b'\''),
            '"' => Some(b'"'),
            '\\' => Some(b'\\'),
            'n' => Some(b'\n'),
            'r' => Some(b'\r'),
            't' => Some(b'\t'),
            '0' => Some(b'\0'),
            _ => None,
        };
        if let Some(b) = simple {
            out.push(b);
            return Ok(());
        }
        match c {
            'x' => {
                let b = self
                    .hex_byte()
                    .ok_or_else(|| bad(self, "`\\x` needs two hex digits"))?;
                if bytes || b.is_ascii() {
                    out.push(b);
                    return Ok(());
                }
                if is_char {
                    return Err(bad(self, "not a valid byte-escaped Unicode character"));
                }
                // Up to three more `\xHH` forming one UTF-8 character, as `ron` allows.
                let mut buf = vec![b];
                for _ in 0..3 {
                    if !self.eat("\\x") {
                        break;
                    }
                    let b = self
                        .hex_byte()
                        .ok_or_else(|| bad(self, "`\\x` needs two hex digits"))?;
                    buf.push(b);
                    if std::str::from_utf8(&buf).is_ok() {
                        out.extend_from_slice(&buf);
                        return Ok(());
                    }
                }
                Err(bad(self, "not a valid byte-escaped Unicode character"))
            }
            'u' => {
                if !self.eat("{") {
                    return Err(bad(self, "expected `{` after `\\u`"));
                }
                let digits_start = self.pos;
                let len = self
                    .rest()
                    .find(|c: char| !c.is_ascii_hexdigit())
                    .unwrap_or(self.rest().len());
                if len == 0 || len > 6 {
                    self.pos += len;
                    return Err(bad(self, "expected 1 to 6 hex digits in `\\u{...}`"));
                }
                self.pos += len;
                if !self.eat("}") {
                    return Err(bad(self, "expected `}` closing `\\u{...}`"));
                }
                let value = u32::from_str_radix(&self.src[digits_start..digits_start + len], 16)
                    .ok()
                    .and_then(char::from_u32)
                    .ok_or_else(|| bad(self, "not a Unicode scalar value"))?;
                let mut buf = [0u8; 4];
                out.extend_from_slice(value.encode_utf8(&mut buf).as_bytes());
                Ok(())
            }
            _ => Err(bad(self, &format!("unknown escape `\\{c}`"))),
        }
    }

    fn hex_byte(&mut self) -> Option<u8> {
        let digits = self.rest().get(..2)?;
        if !digits.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        let b = u8::from_str_radix(digits, 16).ok()?;
        self.pos += 2;
        Some(b)
    }

    /// The rest of a raw string after its `r` (at the first `#` or `"`).
    fn raw_string_body(&mut self, start: usize) -> PResult<String> {
        let hashes = self.rest().len() - self.rest().trim_start_matches('#').len();
        self.pos += hashes + 1; // the hashes and the quote
        let mut closing = String::from("\"");
        closing.extend(std::iter::repeat_n('#', hashes));
        match self.rest().find(&closing) {
            Some(i) => {
                let s = self.rest()[..i].to_string();
                self.pos += i + closing.len();
                Ok(s)
            }
            None => Err(self
                .error(start..start + 1, "unterminated raw string")
                .with_label("this raw string is never closed")
                .with_help(format!("close it with `{closing}`"))),
        }
    }

    fn char_literal(&mut self) -> PResult<Node> {
        let start = self.pos;
        self.pos += 1;
        let c = match self.peek() {
            None => return Err(self.error(start..start + 1, "unterminated character literal")),
            Some('\\') => {
                let mut buf = Vec::new();
                self.escape(&mut buf, false, true)?;
                // One escape yields exactly one character.
                std::str::from_utf8(&buf)
                    .ok()
                    .and_then(|s| s.chars().next())
                    .ok_or_else(|| self.error(start..self.pos, "invalid character escape"))?
            }
            // `'''` is the character `'`, as `ron` reads it.
            Some('\'') if self.rest().starts_with("''") => {
                self.pos += 1;
                '\''
            }
            Some('\'') => {
                return Err(self
                    .error(start..start + 2, "empty character literal")
                    .with_help("a character literal holds one character: 'a'"));
            }
            Some(c) => {
                self.pos += c.len_utf8();
                c
            }
        };
        if !self.eat("'") {
            let mut d = self.error(
                start..self.pos,
                "expected `'` closing the character literal",
            );
            if self.rest().contains('\'') {
                d = d.with_help("a character literal holds one character; write strings in double quotes: \"text\"");
            }
            return Err(d);
        }
        Ok(self.node(NodeKind::Char(c), start))
    }

    fn byte_literal(&mut self) -> PResult<Node> {
        let start = self.pos;
        self.pos += 2;
        let b = match self.peek() {
            Some('\\') => {
                let mut buf = Vec::new();
                self.escape(&mut buf, true, true)?;
                match buf.as_slice() {
                    [b] => *b,
                    _ => {
                        return Err(
                            self.error(start..self.pos, "a byte literal holds one ASCII byte")
                        );
                    }
                }
            }
            Some(c) if c.is_ascii() && c != '\'' => {
                self.pos += 1;
                c as u8
            }
            _ => return Err(self.error(start..self.pos + 1, "a byte literal holds one ASCII byte")),
        };
        if !self.eat("'") {
            return Err(self.error(start..self.pos, "expected `'` closing the byte literal"));
        }
        Ok(self.node(NodeKind::Int(i128::from(b)), start))
    }

    fn number(&mut self) -> PResult<Node> {
        let start = self.pos;
        let negative = match self.peek() {
            Some('-') => {
                self.pos += 1;
                true
            }
            Some('+') => {
                self.pos += 1;
                false
            }
            _ => false,
        };
        // `+inf`, `-inf`, `+NaN`, `-NaN` (with optional suffix).
        for (word, value) in [("inf", f64::INFINITY), ("NaN", f64::NAN)] {
            if self.rest().starts_with(word) {
                let save = self.pos;
                if let Some(ident) = self.ident() {
                    let suffix = &ident.name[word.len()..];
                    if matches!(suffix, "" | "f32" | "f64") {
                        let v = if negative { -value } else { value };
                        return Ok(self.node(NodeKind::Float(v), start));
                    }
                }
                self.pos = save;
            }
        }
        let radix = if self.rest().starts_with("0x") {
            16
        } else if self.rest().starts_with("0b") {
            2
        } else if self.rest().starts_with("0o") {
            8
        } else {
            10
        };
        if radix != 10 {
            self.pos += 2;
            let digits_start = self.pos;
            let len = self
                .rest()
                .find(|c: char| !(c.is_ascii_hexdigit() || c == '_'))
                .unwrap_or(self.rest().len());
            let digits = &self.src[digits_start..digits_start + len];
            self.pos += len;
            return self.finish_integer(start, digits_start, digits, radix, negative);
        }
        // Decimal: `ron` reads the run of float characters and decides by its content.
        let digits_start = self.pos;
        let len = self
            .rest()
            .find(|c: char| !(c.is_ascii_digit() || matches!(c, 'e' | 'E' | '.' | '+' | '-' | '_')))
            .unwrap_or(self.rest().len());
        let mut run = &self.src[digits_start..digits_start + len];
        // An exponent sign belongs to the run only right after `e`; a sign elsewhere
        // ends the number (and is then a syntax error after it).
        if let Some(cut) = sign_cut(run) {
            run = &run[..cut];
        }
        if run.is_empty() {
            return Err(self
                .error(
                    start..self.pos + self.peek().map_or(0, char::len_utf8),
                    "expected a number",
                )
                .with_label("not a number"));
        }
        self.pos = digits_start + run.len();
        let is_float = run.contains(['.', 'e', 'E']);
        let suffix_is_float = self.rest().starts_with("f32") || self.rest().starts_with("f64");
        if is_float || suffix_is_float {
            self.finish_float(start, digits_start, run, negative)
        } else {
            self.finish_integer(start, digits_start, run, 10, negative)
        }
    }

    /// Reads an optional suffix identifier directly after a number.
    fn number_suffix(&mut self) -> Option<Ident> {
        match self.peek() {
            Some(c) if is_ident_continue(c) => {
                let start = self.pos;
                let len = self
                    .rest()
                    .find(|c| !is_ident_continue(c))
                    .unwrap_or(self.rest().len());
                self.pos += len;
                Some(Ident {
                    name: self.src[start..self.pos].to_string(),
                    span: start..self.pos,
                })
            }
            _ => None,
        }
    }

    fn finish_integer(
        &mut self,
        start: usize,
        digits_start: usize,
        digits: &str,
        radix: u32,
        negative: bool,
    ) -> PResult<Node> {
        if digits.is_empty() {
            return Err(self.error(
                start..self.pos.max(start + 1),
                "expected digits in the integer",
            ));
        }
        if digits.starts_with('_') {
            return Err(self.error(
                digits_start..digits_start + 1,
                "an integer cannot start with `_`",
            ));
        }
        let mut value: i128 = 0;
        let mut overflow = false;
        for (i, c) in digits.char_indices() {
            if c == '_' {
                continue;
            }
            let Some(d) = c.to_digit(radix) else {
                let at = digits_start + i;
                return Err(self
                    .error(
                        at..at + 1,
                        format!("invalid digit `{c}` in a base-{radix} integer"),
                    )
                    .with_label("invalid digit"));
            };
            let d = i128::from(d);
            let r = i128::from(radix);
            match value.checked_mul(r).and_then(|v| {
                if negative {
                    v.checked_sub(d)
                } else {
                    v.checked_add(d)
                }
            }) {
                Some(v) => value = v,
                None => {
                    overflow = true;
                    break;
                }
            }
        }
        let suffix = self.number_suffix();
        let span = start..self.pos;
        if let Some(suffix) = &suffix {
            let range: Option<(i128, i128)> = match suffix.name.as_str() {
                "i8" => Some((i8::MIN.into(), i8::MAX.into())),
                "i16" => Some((i16::MIN.into(), i16::MAX.into())),
                "i32" => Some((i32::MIN.into(), i32::MAX.into())),
                "i64" => Some((i64::MIN.into(), i64::MAX.into())),
                "i128" => Some((i128::MIN, i128::MAX)),
                "u8" => Some((0, u8::MAX.into())),
                "u16" => Some((0, u16::MAX.into())),
                "u32" => Some((0, u32::MAX.into())),
                "u64" => Some((0, u64::MAX.into())),
                "u128" => Some((0, i128::MAX)),
                _ => None,
            };
            let Some((lo, hi)) = range else {
                return Err(self
                    .error(
                        suffix.span.clone(),
                        format!("invalid suffix `{}` on an integer", suffix.name),
                    )
                    .with_help("integer suffixes are i8 i16 i32 i64 i128 u8 u16 u32 u64 u128"));
            };
            if overflow || value < lo || value > hi {
                return Err(self
                    .error(span, format!("integer out of range for `{}`", suffix.name))
                    .with_kind(DiagnosticKind::Value));
            }
        } else if overflow {
            if radix == 10 {
                // As `ron`, an integer too large for any integer type reads as a float.
                let text: String = digits.chars().filter(|&c| c != '_').collect();
                let v: f64 = text.parse().unwrap_or(f64::INFINITY);
                return Ok(self.node(NodeKind::Float(if negative { -v } else { v }), start));
            }
            return Err(self
                .error(span, "integer literal too large")
                .with_kind(DiagnosticKind::Value));
        }
        Ok(self.node(NodeKind::Int(value), start))
    }

    fn finish_float(
        &mut self,
        start: usize,
        digits_start: usize,
        run: &str,
        negative: bool,
    ) -> PResult<Node> {
        let mut text = String::with_capacity(run.len() + 1);
        if negative {
            text.push('-');
        }
        let mut allow_underscore = false;
        for (i, c) in run.char_indices() {
            match c {
                '_' if allow_underscore => continue,
                '_' => {
                    let at = digits_start + i;
                    return Err(self.error(at..at + 1, "unexpected `_` in a float"));
                }
                '0'..='9' | 'e' | 'E' => allow_underscore = true,
                '.' => allow_underscore = false,
                _ => {}
            }
            text.push(c);
        }
        let suffix = self.number_suffix();
        let span = start..self.pos;
        let parsed: Option<f64> = match suffix.as_ref().map(|s| s.name.as_str()) {
            None | Some("f64") => text.parse::<f64>().ok(),
            Some("f32") => text.parse::<f32>().ok().map(f64::from),
            Some(other) => {
                let span = suffix.as_ref().map_or(span.clone(), |s| s.span.clone());
                return Err(self
                    .error(span, format!("invalid suffix `{other}` on a float"))
                    .with_help("float suffixes are f32 and f64"));
            }
        };
        match parsed {
            Some(v) => Ok(self.node(NodeKind::Float(v), start)),
            None => Err(self
                .error(
                    span,
                    format!("invalid number `{}`", &self.src[start..self.pos]),
                )
                .with_label("not a number")
                .with_help("numbers look like 12, -3, 0x1F, 1.5, 2e-3, inf or NaN")),
        }
    }
}

/// Where a `+`/`-` that does not follow `e`/`E` cuts a float run, if anywhere.
fn sign_cut(run: &str) -> Option<usize> {
    let bytes = run.as_bytes();
    (0..bytes.len()).find(|&i| {
        matches!(bytes[i], b'+' | b'-') && (i == 0 || !matches!(bytes[i - 1], b'e' | b'E'))
    })
}

/// "did you mean `x`? " when a candidate is close to `found`, else "".
pub(crate) fn did_you_mean(found: &str, candidates: &[&str]) -> String {
    let best = candidates
        .iter()
        .map(|c| (edit_distance(found, c), *c))
        .filter(|(d, c)| *d <= (c.chars().count().max(found.chars().count()) / 3).max(1))
        .min_by_key(|(d, _)| *d);
    match best {
        Some((_, c)) => format!("did you mean `{c}`? "),
        None => String::new(),
    }
}

/// Levenshtein distance over characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cost = usize::from(ca != cb);
            cur[j + 1] = (prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}
