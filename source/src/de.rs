//! A serde `Deserializer` over a parsed [`Node`], so that every error is located at the
//! innermost value being read.

use std::fmt;
use std::ops::Range;
use std::sync::OnceLock;

use serde::de::{
    self, DeserializeOwned, DeserializeSeed, EnumAccess, Expected, MapAccess, SeqAccess,
    Unexpected, VariantAccess, Visitor,
};
use serde::forward_to_deserialize_any;

use super::diag::{Diagnostic, DiagnosticKind};
use super::file::SourceFile;
use super::node::{Field, Node, NodeKind, shorten};
use super::parse::{Document, Extensions, did_you_mean, parse_document};
use super::spanned;

/// Reads a `T` from `node`, a value parsed from `file`, with the extensions the file
/// enables. Errors name the innermost value at fault.
pub fn from_node<T: DeserializeOwned>(
    node: &Node,
    file: &SourceFile,
) -> std::result::Result<T, Diagnostic> {
    let extensions = Extensions::of(file)?;
    from_node_with(node, file, extensions)
}

/// As [`from_node`], with the extensions given instead of read from the file.
pub fn from_node_with<T: DeserializeOwned>(
    node: &Node,
    file: &SourceFile,
    extensions: Extensions,
) -> std::result::Result<T, Diagnostic> {
    T::deserialize(NodeDeserializer::new(node, file, extensions))
        .map_err(|e| e.into_diagnostic(file, node))
}

/// Reads a value with a `DeserializeSeed` from `node`, a value parsed from `file`.
pub fn seed_from_node<'de, S: DeserializeSeed<'de>>(
    seed: S,
    node: &'de Node,
    file: &'de SourceFile,
) -> std::result::Result<S::Value, Diagnostic> {
    let extensions = Extensions::of(file)?;
    seed.deserialize(NodeDeserializer::new(node, file, extensions))
        .map_err(|e| e.into_diagnostic(file, node))
}

/// Reads a `T` from a parsed document of `file`.
pub fn from_document<T: DeserializeOwned>(
    document: &Document,
    file: &SourceFile,
) -> std::result::Result<T, Diagnostic> {
    from_node_with(&document.root, file, document.extensions)
}

/// Parses and reads a `T` from `file`.
pub fn from_file<T: DeserializeOwned>(file: &SourceFile) -> std::result::Result<T, Diagnostic> {
    let document = parse_document(file)?;
    from_document(&document, file)
}

/// Parses and reads a `T` from `text`, reported under `name`.
pub fn from_str<T: DeserializeOwned>(
    name: impl Into<String>,
    text: impl Into<String>,
) -> std::result::Result<T, Diagnostic> {
    from_file(&SourceFile::new(name, text))
}

/// Reads the file at `path` and a `T` from it; returns the file too, for diagnostics of
/// later checks. An unreadable file is a diagnostic like any other.
pub fn load_file<T: DeserializeOwned>(
    path: impl AsRef<std::path::Path>,
) -> std::result::Result<(T, SourceFile), Diagnostic> {
    let file = SourceFile::read(path)?;
    let value = from_file(&file)?;
    Ok((value, file))
}

fn short_span(node: &Node, src: &str) -> Range<usize> {
    node.short_span(src)
}

/// The error of [`NodeDeserializer`]: a message, its kind, and (once known) the span at
/// fault. Turn it into a [`Diagnostic`] with [`into_diagnostic`](Self::into_diagnostic).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Error(Box<ErrorRepr>);

#[derive(Debug)]
struct ErrorRepr {
    kind: DiagnosticKind,
    message: String,
    context: Option<String>,
    help: Option<String>,
    label: Option<String>,
    span: Option<Range<usize>>,
    note: Option<(Range<usize>, String)>,
}

impl Error {
    fn new(kind: DiagnosticKind, message: impl Into<String>) -> Self {
        Error(Box::new(ErrorRepr {
            kind,
            message: message.into(),
            context: None,
            help: None,
            label: None,
            span: None,
            note: None,
        }))
    }

    fn help(mut self, help: impl Into<String>) -> Self {
        self.0.help = Some(help.into());
        self
    }

    fn label(mut self, label: impl Into<String>) -> Self {
        self.0.label = Some(label.into());
        self
    }

    /// Locates the error at `span` unless an inner value already located it.
    fn at(mut self, span: Range<usize>) -> Self {
        if self.0.span.is_none() {
            self.0.span = Some(span);
        }
        self
    }

    fn in_context(mut self, kinds: &[DiagnosticKind], context: impl FnOnce() -> String) -> Self {
        if self.0.context.is_none() && kinds.contains(&self.0.kind) {
            self.0.context = Some(context());
        }
        self
    }

    /// The located diagnostic: at the value the error was found in, or at `root` (the
    /// node deserialization started from) if no value claimed it.
    pub fn into_diagnostic(self, file: &SourceFile, root: &Node) -> Diagnostic {
        let fallback = root.short_span(file.text());
        let repr = *self.0;
        let mut message = repr.message;
        if let Some(context) = &repr.context {
            message.push_str(context);
        }
        let mut d =
            Diagnostic::at(file, repr.span.unwrap_or(fallback), message).with_kind(repr.kind);
        if let Some(label) = repr.label {
            d = d.with_label(label);
        }
        if let Some(help) = repr.help {
            d = d.with_help(help);
        }
        if let Some((span, label)) = repr.note {
            d = d.with_note(span, label);
        }
        d
    }
}

impl fmt::Display for ErrorRepr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)?;
        if let Some(context) = &self.context {
            f.write_str(context)?;
        }
        Ok(())
    }
}

/// Integer types and their ranges, for "expected an integer" help.
fn integer_range(ty: &str) -> Option<(&'static str, &'static str)> {
    Some(match ty {
        "i8" => ("-128", "127"),
        "i16" => ("-32768", "32767"),
        "i32" => ("-2147483648", "2147483647"),
        "i64" => ("-9223372036854775808", "9223372036854775807"),
        "i128" => ("-2^127", "2^127 - 1"),
        "u8" => ("0", "255"),
        "u16" => ("0", "65535"),
        "u32" => ("0", "4294967295"),
        "u64" => ("0", "18446744073709551615"),
        "u128" => ("0", "2^128 - 1"),
        _ => return None,
    })
}

/// What serde's "expected" text means to someone writing RON.
fn human_expected(exp: &str) -> String {
    if integer_range(exp).is_some() {
        return "an integer".to_string();
    }
    match exp {
        "f32" | "f64" => "a number".to_string(),
        "a boolean" => "a boolean (`true` or `false`)".to_string(),
        "a string" => "a string in double quotes".to_string(),
        "a character" | "a char" => "a character in single quotes".to_string(),
        "a sequence" => "a list `[...]`".to_string(),
        "a map" => "a map `{...}`".to_string(),
        "option" => "an optional value (`Some(...)` or `None`)".to_string(),
        "unit" => "`()`".to_string(),
        _ => {
            for (prefix, article) in [
                ("struct variant ", "struct variant"),
                ("tuple variant ", "tuple variant"),
                ("tuple struct ", "tuple struct"),
                ("unit struct ", "unit struct"),
                ("struct ", "struct"),
                ("enum ", "enum"),
            ] {
                if let Some(name) = exp.strip_prefix(prefix) {
                    return format!("{article} `{name}`");
                }
            }
            exp.to_string()
        }
    }
}

fn human_unexpected(unexp: &Unexpected<'_>) -> String {
    match unexp {
        Unexpected::Bool(b) => format!("the boolean `{b}`"),
        Unexpected::Unsigned(n) => format!("the integer {n}"),
        Unexpected::Signed(n) => format!("the integer {n}"),
        Unexpected::Float(x) => format!("the number {x}"),
        Unexpected::Char(c) => format!("the character {c:?}"),
        Unexpected::Str(s) => format!("a string {}", shorten(&format!("{s:?}"))),
        Unexpected::Bytes(_) => "a byte string".to_string(),
        Unexpected::Unit => "`()`".to_string(),
        Unexpected::Option => "an optional value".to_string(),
        Unexpected::NewtypeStruct => "a newtype struct".to_string(),
        Unexpected::Seq => "a list".to_string(),
        Unexpected::Map => "a map".to_string(),
        Unexpected::Enum => "an enum".to_string(),
        Unexpected::UnitVariant => "a unit variant".to_string(),
        Unexpected::NewtypeVariant => "a newtype variant".to_string(),
        Unexpected::TupleVariant => "a tuple variant".to_string(),
        Unexpected::StructVariant => "a struct variant".to_string(),
        Unexpected::Other(s) => (*s).to_string(),
    }
}

fn type_help(exp: &str) -> Option<String> {
    integer_range(exp).map(|(lo, hi)| format!("a `{exp}`: a whole number from {lo} to {hi}"))
}

fn one_of(expected: &[&str]) -> String {
    let list: Vec<String> = expected.iter().map(|e| format!("`{e}`")).collect();
    list.join(", ")
}

impl de::Error for Error {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Error::new(DiagnosticKind::Other, msg.to_string())
    }

    fn invalid_type(unexp: Unexpected<'_>, exp: &dyn Expected) -> Self {
        let exp = exp.to_string();
        let mut e = Error::new(
            DiagnosticKind::Type,
            format!(
                "expected {}, found {}",
                human_expected(&exp),
                human_unexpected(&unexp)
            ),
        )
        .label(format!("expected {}", human_expected(&exp)));
        e.0.help = type_help(&exp);
        e
    }

    fn invalid_value(unexp: Unexpected<'_>, exp: &dyn Expected) -> Self {
        let exp = exp.to_string();
        let mut e = Error::new(
            DiagnosticKind::Value,
            format!(
                "invalid value: expected {}, found {}",
                human_expected(&exp),
                human_unexpected(&unexp)
            ),
        );
        e.0.help = type_help(&exp);
        e
    }

    fn invalid_length(len: usize, exp: &dyn Expected) -> Self {
        let plural = if len == 1 { "" } else { "s" };
        Error::new(
            DiagnosticKind::Length,
            format!("expected {exp}, found {len} element{plural}"),
        )
    }

    fn unknown_variant(variant: &str, expected: &'static [&'static str]) -> Self {
        let help = if expected.is_empty() {
            "this enum has no variants".to_string()
        } else {
            format!(
                "{}expected one of: {}",
                did_you_mean(variant, expected),
                one_of(expected)
            )
        };
        Error::new(
            DiagnosticKind::UnknownVariant,
            format!("unknown variant `{variant}`"),
        )
        .label("unknown variant")
        .help(help)
    }

    fn unknown_field(field: &str, expected: &'static [&'static str]) -> Self {
        let help = if expected.is_empty() {
            "this struct has no fields".to_string()
        } else {
            format!(
                "{}expected one of: {}",
                did_you_mean(field, expected),
                one_of(expected)
            )
        };
        Error::new(
            DiagnosticKind::UnknownField,
            format!("unknown field `{field}`"),
        )
        .label("unknown field")
        .help(help)
    }

    fn missing_field(field: &'static str) -> Self {
        Error::new(
            DiagnosticKind::MissingField,
            format!("missing field `{field}`"),
        )
        .label(format!("`{field}` is not given"))
        .help(format!("add `{field}: ...`"))
    }

    fn duplicate_field(field: &'static str) -> Self {
        Error::new(
            DiagnosticKind::DuplicateField,
            format!("duplicate field `{field}`"),
        )
        .label("given again here")
    }
}

type Result<T> = std::result::Result<T, Error>;

/// The type name of serde's internal `Content` buffer, found once by asking serde to
/// deserialize an untagged enum from a probe. Values buffered for `#[serde(flatten)]`
/// and `#[serde(untagged)]` need enum-like RON (`Name(...)`, `Unit`) shown as maps and
/// strings, as `ron` does.
fn content_type_name() -> &'static str {
    static NAME: OnceLock<&'static str> = OnceLock::new();
    NAME.get_or_init(|| {
        use std::cell::Cell;
        struct Probe<'a>(&'a Cell<&'static str>);
        impl<'de> de::Deserializer<'de> for Probe<'_> {
            type Error = de::value::Error;
            fn deserialize_any<V: Visitor<'de>>(
                self,
                _visitor: V,
            ) -> std::result::Result<V::Value, Self::Error> {
                self.0.set(std::any::type_name::<V::Value>());
                Err(de::Error::custom("probe"))
            }
            forward_to_deserialize_any! {
                bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
                bytes byte_buf option unit unit_struct newtype_struct seq tuple
                tuple_struct map struct enum identifier ignored_any
            }
        }
        #[derive(serde::Deserialize)]
        #[serde(untagged)]
        enum Untagged {
            _A(#[allow(dead_code)] u8),
        }
        let found = Cell::new("");
        let _ = <Untagged as de::Deserialize>::deserialize(Probe(&found));
        found.get()
    })
}

fn is_content<T>() -> bool {
    let name = content_type_name();
    !name.is_empty() && std::any::type_name::<T>() == name
}

/// A serde deserializer over one parsed [`Node`]. [`from_node`] and its friends use it;
/// use it directly with a `DeserializeSeed` (e.g. one that carries a registry), then
/// turn its [`Error`] into a located [`Diagnostic`] with [`Error::into_diagnostic`].
#[derive(Clone, Copy)]
pub struct NodeDeserializer<'de> {
    node: &'de Node,
    exts: Extensions,
    /// The node is the parenthesised payload of a newtype variant written with
    /// `unwrap_variant_newtypes`: its name is the variant's, and its parentheses
    /// belong to the inner value.
    anon: bool,
    src: &'de str,
}

impl<'de> NodeDeserializer<'de> {
    /// A deserializer over `node`, a value parsed from `file`, with the given extensions
    /// (the file's own are [`Extensions::of`]).
    pub fn new(node: &'de Node, file: &'de SourceFile, extensions: Extensions) -> Self {
        NodeDeserializer {
            node,
            exts: extensions,
            anon: false,
            src: file.text(),
        }
    }
}

fn visit_int<'de, V: Visitor<'de>>(i: i128, visitor: V) -> Result<V::Value> {
    if let Ok(v) = i64::try_from(i) {
        visitor.visit_i64(v)
    } else if let Ok(v) = u64::try_from(i) {
        visitor.visit_u64(v)
    } else {
        visitor.visit_i128(i)
    }
}

impl<'de> NodeDeserializer<'de> {
    fn child(&self, node: &'de Node) -> NodeDeserializer<'de> {
        NodeDeserializer {
            node,
            exts: self.exts,
            anon: false,
            src: self.src,
        }
    }

    fn span(&self) -> Range<usize> {
        short_span(self.node, self.src)
    }

    /// This deserializer without the `anon` marker; a single-item payload becomes the
    /// item itself.
    fn plain(self) -> NodeDeserializer<'de> {
        if self.anon
            && let NodeKind::Tuple { items, .. } = &self.node.kind
            && let [item] = items.as_slice()
        {
            return self.child(item);
        }
        NodeDeserializer {
            anon: false,
            ..self
        }
    }

    fn type_error(&self, visitor: &dyn Expected) -> Error {
        let found = self.node.describe();
        de::Error::invalid_type(Unexpected::Other(&found), visitor)
    }

    fn scalar<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let this = self.plain();
        let result = match &this.node.kind {
            NodeKind::Bool(b) => visitor.visit_bool(*b),
            NodeKind::Int(i) => visit_int(*i, visitor),
            NodeKind::Float(x) => visitor.visit_f64(*x),
            NodeKind::Char(c) => visitor.visit_char(*c),
            NodeKind::Str(s) => visitor.visit_borrowed_str(s),
            NodeKind::Bytes(b) => visitor.visit_borrowed_bytes(b),
            NodeKind::Ident(_) => {
                let name = this.node.name().map_or("", |i| i.name.as_str());
                let e = this.type_error(&visitor);
                let help = if self.src.get(this.node.span.clone()) == Some("Null") || name == "null"
                {
                    "RON has no null; an optional value is written `None` or `Some(...)`"
                        .to_string()
                } else {
                    format!("if this is text, quote it: \"{name}\"")
                };
                Err(e.help(help))
            }
            _ => Err(this.type_error(&visitor)),
        };
        result.map_err(|e| e.at(this.span()))
    }

    fn visit_items<V: Visitor<'de>>(&self, items: &'de [Node], visitor: V) -> Result<V::Value> {
        let mut access = Items {
            de: *self,
            items,
            next: 0,
        };
        let value = visitor
            .visit_seq(&mut access)
            .map_err(|e| e.at(self.span()))?;
        if let Some(extra) = items.get(access.next) {
            return Err(Error::new(
                DiagnosticKind::Length,
                format!(
                    "too many elements: expected {}, found {}",
                    access.next,
                    items.len()
                ),
            )
            .label("extra element")
            .at(short_span(extra, self.src)));
        }
        Ok(value)
    }

    fn visit_fields<V: Visitor<'de>>(
        &self,
        fields: &'de [Field],
        visitor: V,
        context: Option<&str>,
    ) -> Result<V::Value> {
        let access = Fields {
            de: *self,
            fields,
            next: 0,
            context,
        };
        visitor.visit_map(access).map_err(|e| {
            e.in_context(&[DiagnosticKind::MissingField], || match context {
                Some(name) => format!(" in `{name}`"),
                None => String::new(),
            })
            .at(self.span())
        })
    }

    fn wrong_name(&self, expected: &str, found: &super::node::Ident) -> Error {
        Error::new(
            DiagnosticKind::WrongName,
            format!("expected `{expected}`, found `{}`", found.name),
        )
        .label(format!("should be `{expected}`"))
        .help(format!(
            "the name is optional; if given, it must be `{expected}`"
        ))
        .at(found.span.clone())
    }

    fn spanned<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let span = self.plain().node.span.clone();
        visitor.visit_map(SpannedAccess {
            de: self,
            span,
            state: 0,
        })
    }
}

impl<'de> de::Deserializer<'de> for NodeDeserializer<'de> {
    type Error = Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let content = is_content::<V::Value>();
        let span = self.span();
        let node = self.node;
        let result = match &node.kind {
            NodeKind::Unit => visitor.visit_unit(),
            NodeKind::None => visitor.visit_none(),
            NodeKind::Some(inner) => visitor.visit_some(self.child(inner)),
            NodeKind::List(items) => self.visit_items(items, visitor),
            NodeKind::Map(entries) => visitor.visit_map(Entries {
                de: self,
                entries,
                next: 0,
            }),
            NodeKind::Ident(ident) if content => visitor.visit_borrowed_str(&ident.name),
            NodeKind::Ident(_) => visitor.visit_unit(),
            NodeKind::Tuple { items, .. } if self.anon => match items.as_slice() {
                [item] => self.child(item).deserialize_any(visitor),
                [] => visitor.visit_unit(),
                _ => self.visit_items(items, visitor),
            },
            NodeKind::Tuple {
                name: Some(name), ..
            }
            | NodeKind::Struct {
                name: Some(name), ..
            } if content && !self.anon => visitor.visit_map(SingleEntry {
                key: Some(name),
                value: NodeDeserializer { anon: true, ..self },
            }),
            NodeKind::Tuple { items, .. } => self.visit_items(items, visitor),
            NodeKind::Struct { fields, .. } => self.visit_fields(fields, visitor, None),
            _ => return self.scalar(visitor),
        };
        result.map_err(|e| e.at(span))
    }

    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_i8<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_i16<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_i32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_i64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_i128<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_u8<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_u16<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_u32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_u64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_u128<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_char<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }
    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.scalar(visitor)
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        self.deserialize_byte_buf(visitor)
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let this = self.plain();
        let NodeKind::List(items) = &this.node.kind else {
            return this.scalar(visitor);
        };
        let mut bytes = Vec::with_capacity(items.len());
        for item in items {
            match &item.kind {
                NodeKind::Int(i) => match u8::try_from(*i) {
                    Ok(b) => bytes.push(b),
                    Err(_) => {
                        return Err(Error::new(
                            DiagnosticKind::Value,
                            format!("expected a byte (0 to 255), found the integer {i}"),
                        )
                        .at(item.span.clone()));
                    }
                },
                _ => {
                    return Err(Error::new(
                        DiagnosticKind::Type,
                        format!("expected a byte (0 to 255), found {}", item.describe()),
                    )
                    .at(short_span(item, self.src)));
                }
            }
        }
        visitor
            .visit_byte_buf(bytes)
            .map_err(|e: Error| e.at(this.span()))
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let span = self.span();
        let this = self.plain();
        let result = match &this.node.kind {
            NodeKind::None => visitor.visit_none(),
            NodeKind::Some(inner) => visitor.visit_some(this.child(inner)),
            NodeKind::Tuple { name: Some(n), .. } | NodeKind::Struct { name: Some(n), .. }
                if n.name == "Some" && self.exts.unwrap_variant_newtypes =>
            {
                visitor.visit_some(NodeDeserializer { anon: true, ..this })
            }
            _ if self.exts.implicit_some => visitor.visit_some(this),
            _ => {
                return Err(Error::new(
                    DiagnosticKind::Type,
                    format!(
                        "expected an optional value (`Some(...)` or `None`), found {}",
                        this.node.describe()
                    ),
                )
                .label("write `Some(...)` around this")
                .help(
                    "write `Some(value)`, or enable bare values for every option with \
                     `#![enable(implicit_some)]` at the top of the file",
                )
                .at(this.span()));
            }
        };
        result.map_err(|e| e.at(span))
    }

    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let unit = match &self.node.kind {
            NodeKind::Unit => true,
            NodeKind::Tuple { items, .. } => self.anon && items.is_empty(),
            _ => false,
        };
        if unit {
            visitor.visit_unit().map_err(|e: Error| e.at(self.span()))
        } else {
            let this = self.plain();
            Err(this.type_error(&visitor).at(this.span()))
        }
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        visitor: V,
    ) -> Result<V::Value> {
        match &self.node.kind {
            NodeKind::Ident(ident) if ident.name == name => {
                visitor.visit_unit().map_err(|e: Error| e.at(self.span()))
            }
            NodeKind::Ident(ident) => Err(self.wrong_name(name, ident)),
            _ => self.deserialize_unit(visitor),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        visitor: V,
    ) -> Result<V::Value> {
        let span = self.span();
        if self.exts.unwrap_newtypes && !self.anon {
            return visitor.visit_newtype_struct(self).map_err(|e| e.at(span));
        }
        match &self.node.kind {
            NodeKind::Tuple {
                name: node_name,
                items,
            } if items.len() == 1 => {
                if let (Some(found), false) = (node_name, self.anon)
                    && found.name != name
                {
                    return Err(self.wrong_name(name, found));
                }
                let inner = self.child(&items[0]);
                visitor.visit_newtype_struct(inner).map_err(|e| e.at(span))
            }
            _ => {
                let this = self.plain();
                Err(this
                    .type_error(&visitor)
                    .help(format!(
                        "a `{name}` is written `{name}(value)` or `(value)`; \
                         `#![enable(unwrap_newtypes)]` allows the bare value"
                    ))
                    .at(this.span()))
            }
        }
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let this = self.plain();
        match &this.node.kind {
            NodeKind::List(items) => this.visit_items(items, visitor),
            NodeKind::Tuple { .. } | NodeKind::Unit => Err(this
                .type_error(&visitor)
                .help("lists are written in square brackets: `[a, b, c]`")
                .at(this.span())),
            _ => Err(this.type_error(&visitor).at(this.span())),
        }
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, visitor: V) -> Result<V::Value> {
        match &self.node.kind {
            NodeKind::Tuple { items, .. } if self.anon => self.visit_items(items, visitor),
            NodeKind::Tuple { name: None, items } => self.visit_items(items, visitor),
            NodeKind::Unit if len == 0 => self.visit_items(&[], visitor),
            NodeKind::List(_) => Err(self
                .type_error(&visitor)
                .help("tuples are written in parentheses: `(a, b)`")
                .at(self.span())),
            _ => {
                let this = self.plain();
                Err(this.type_error(&visitor).at(this.span()))
            }
        }
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value> {
        match &self.node.kind {
            NodeKind::Tuple { items, .. } if self.anon => self.visit_items(items, visitor),
            NodeKind::Tuple {
                name: node_name,
                items,
            } => {
                if let Some(found) = node_name
                    && found.name != name
                {
                    return Err(self.wrong_name(name, found));
                }
                self.visit_items(items, visitor)
            }
            NodeKind::Unit if len == 0 => self.visit_items(&[], visitor),
            NodeKind::List(_) => Err(self
                .type_error(&visitor)
                .help(format!(
                    "write it in parentheses: `{name}(a, b)` or `(a, b)`"
                ))
                .at(self.span())),
            _ => {
                let this = self.plain();
                Err(this.type_error(&visitor).at(this.span()))
            }
        }
    }

    fn deserialize_map<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let this = self.plain();
        match &this.node.kind {
            NodeKind::Map(entries) => visitor
                .visit_map(Entries {
                    de: this,
                    entries,
                    next: 0,
                })
                .map_err(|e| e.at(this.span())),
            NodeKind::Struct { fields, name } if expects_struct(&visitor) => {
                // A struct with `#[serde(flatten)]` fields reads as a map.
                this.visit_fields(fields, visitor, name.as_ref().map(|n| n.name.as_str()))
            }
            NodeKind::Unit if expects_struct(&visitor) => this.visit_fields(&[], visitor, None),
            _ => Err(this.type_error(&visitor).at(this.span())),
        }
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value> {
        if name == spanned::NAME && fields == spanned::FIELDS {
            return self.spanned(visitor);
        }
        let node = self.node;
        match &node.kind {
            NodeKind::Struct {
                fields: given,
                name: node_name,
            } => {
                match (node_name, self.anon) {
                    (Some(found), false) if found.name != name => {
                        return Err(self.wrong_name(name, found));
                    }
                    (None, false) if self.exts.explicit_struct_names => {
                        return Err(self.missing_name(name));
                    }
                    _ => {}
                }
                // Through a newtype variant the user wrote the variant's name, not the
                // inner type's: messages say `in `Straight``, not `in `StraightStep``.
                let shown = match (node_name, self.anon) {
                    (Some(variant), true) => variant.name.as_str(),
                    _ => name,
                };
                self.visit_fields(given, visitor, Some(shown))
            }
            NodeKind::Tuple {
                name: node_name,
                items,
            } if items.is_empty() => {
                if let (Some(found), false) = (node_name, self.anon)
                    && found.name != name
                {
                    return Err(self.wrong_name(name, found));
                }
                self.visit_fields(&[], visitor, Some(name))
            }
            NodeKind::Tuple { items, .. } if self.anon && items.len() == 1 => self
                .child(&items[0])
                .deserialize_struct(name, fields, visitor),
            // A bare newtype variant (`Stop`) holding a struct: no fields given.
            NodeKind::Ident(variant) if self.anon => {
                self.visit_fields(&[], visitor, Some(variant.name.as_str()))
            }
            NodeKind::Unit if !self.anon => {
                if self.exts.explicit_struct_names {
                    return Err(self.missing_name(name));
                }
                self.visit_fields(&[], visitor, Some(name))
            }
            _ => {
                let this = self.plain();
                let mut e = this.type_error(&visitor);
                if !fields.is_empty() {
                    e = e.help(format!(
                        "a `{name}` is written `{name}({}: ...)`; its fields: {}",
                        fields[0],
                        one_of(fields)
                    ));
                }
                Err(e.at(this.span()))
            }
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value> {
        let this = self.plain();
        let node = this.node;
        let (variant, variant_span, payload) = match &node.kind {
            NodeKind::Ident(ident) => (ident.name.as_str(), ident.span.clone(), Payload::Unit),
            NodeKind::None => ("None", node.span.clone(), Payload::Unit),
            NodeKind::Some(inner) => ("Some", node.head_span(), Payload::Single(inner)),
            NodeKind::Tuple {
                name: Some(n),
                items,
            } => (n.name.as_str(), n.span.clone(), Payload::Items(items)),
            NodeKind::Struct {
                name: Some(n),
                fields,
            } => (n.name.as_str(), n.span.clone(), Payload::Fields(fields)),
            _ => {
                let mut help = format!("expected one of: {}", one_of(variants));
                if let NodeKind::Str(s) = &node.kind
                    && variants.contains(&s.as_str())
                {
                    help = format!("write the variant without quotes: `{s}`");
                }
                return Err(Error::new(
                    DiagnosticKind::Type,
                    format!("expected a variant of `{name}`, found {}", node.describe()),
                )
                .label(format!("expected a `{name}` variant"))
                .help(help)
                .at(this.span()));
            }
        };
        visitor
            .visit_enum(Enum {
                de: this,
                variant,
                variant_span,
                payload,
            })
            .map_err(|e| {
                e.in_context(&[DiagnosticKind::UnknownVariant], || {
                    format!(" of `{name}`")
                })
                .at(this.span())
            })
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        let this = self.plain();
        match &this.node.kind {
            NodeKind::Ident(ident) => visitor
                .visit_borrowed_str(&ident.name)
                .map_err(|e: Error| e.at(ident.span.clone())),
            _ => this.scalar(visitor),
        }
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        visitor.visit_unit()
    }
}

impl NodeDeserializer<'_> {
    fn missing_name(&self, name: &str) -> Error {
        Error::new(
            DiagnosticKind::WrongName,
            format!("expected the struct name `{name}`"),
        )
        .help(format!(
            "`#![enable(explicit_struct_names)]` requires names: `{name}(...)`"
        ))
        .at(self.node.head_span())
    }
}

/// Whether a map visitor is really a struct's (one with `#[serde(flatten)]` fields);
/// serde's derive says "struct Name" in `expecting`, which `ron` checks too.
fn expects_struct(visitor: &dyn Expected) -> bool {
    struct Prefix {
        buf: [u8; 7],
        len: usize,
    }
    impl fmt::Write for Prefix {
        fn write_str(&mut self, s: &str) -> fmt::Result {
            for &b in s.as_bytes() {
                if self.len == self.buf.len() {
                    return Err(fmt::Error);
                }
                self.buf[self.len] = b;
                self.len += 1;
            }
            Ok(())
        }
    }
    let mut prefix = Prefix {
        buf: [0; 7],
        len: 0,
    };
    let _ = fmt::write(&mut prefix, format_args!("{visitor}"));
    &prefix.buf[..prefix.len] == b"struct "
}

/// Items of a list or tuple.
struct Items<'de> {
    de: NodeDeserializer<'de>,
    items: &'de [Node],
    next: usize,
}

impl<'de> SeqAccess<'de> for &mut Items<'de> {
    type Error = Error;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>> {
        let Some(item) = self.items.get(self.next) else {
            return Ok(None);
        };
        self.next += 1;
        let de = self.de.child(item);
        seed.deserialize(de).map(Some).map_err(|e| e.at(de.span()))
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.items.len() - self.next)
    }
}

/// Entries of a map `{k: v}`.
struct Entries<'de> {
    de: NodeDeserializer<'de>,
    entries: &'de [(Node, Node)],
    next: usize,
}

impl<'de> MapAccess<'de> for Entries<'de> {
    type Error = Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>> {
        let Some((key, _)) = self.entries.get(self.next) else {
            return Ok(None);
        };
        let de = self.de.child(key);
        let result = seed.deserialize(de).map(Some).map_err(|e| e.at(de.span()));
        if let Err(e) = &result
            && e.0.kind == DiagnosticKind::Type
            && matches!(key.kind, NodeKind::Ident(_))
        {
            let name = key.name().map_or("", |i| i.name.as_str());
            return result
                .map_err(|e| e.help(format!("map keys are values; quote a text key: \"{name}\"")));
        }
        result
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value> {
        let Some((_, value)) = self.entries.get(self.next) else {
            return Err(de::Error::custom("map value asked for before its key"));
        };
        self.next += 1;
        let de = self.de.child(value);
        seed.deserialize(de).map_err(|e| e.at(de.span()))
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.entries.len() - self.next)
    }
}

/// Fields of a struct `(name: v, ...)`, keys given as identifiers.
struct Fields<'de, 'c> {
    de: NodeDeserializer<'de>,
    fields: &'de [Field],
    next: usize,
    context: Option<&'c str>,
}

impl<'de> MapAccess<'de> for Fields<'de, '_> {
    type Error = Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>> {
        let Some(field) = self.fields.get(self.next) else {
            return Ok(None);
        };
        if let Some(first) = self.fields[..self.next]
            .iter()
            .find(|f| f.name.name == field.name.name)
        {
            let mut e = Error::new(
                DiagnosticKind::DuplicateField,
                format!("duplicate field `{}`", field.name.name),
            )
            .label("given again here")
            .help("give each field once")
            .at(field.name.span.clone());
            e.0.note = Some((first.name.span.clone(), "first given here".to_string()));
            return Err(self.with_context(e));
        }
        seed.deserialize(IdentDe {
            name: &field.name.name,
        })
        .map(Some)
        .map_err(|e| self.with_context(e.at(field.name.span.clone())))
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value> {
        let Some(field) = self.fields.get(self.next) else {
            return Err(de::Error::custom("struct value asked for before its field"));
        };
        self.next += 1;
        let de = self.de.child(&field.value);
        seed.deserialize(de).map_err(|e| e.at(de.span()))
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.fields.len() - self.next)
    }
}

impl Fields<'_, '_> {
    fn with_context(&self, e: Error) -> Error {
        e.in_context(
            &[DiagnosticKind::UnknownField, DiagnosticKind::DuplicateField],
            || match self.context {
                Some(name) => format!(" in `{name}`"),
                None => String::new(),
            },
        )
    }
}

/// A single `name: value` entry: how a named struct or tuple looks to serde's content
/// buffer (an externally tagged enum).
struct SingleEntry<'de> {
    key: Option<&'de super::node::Ident>,
    value: NodeDeserializer<'de>,
}

impl<'de> MapAccess<'de> for SingleEntry<'de> {
    type Error = Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>> {
        match self.key.take() {
            Some(key) => seed
                .deserialize(IdentDe { name: &key.name })
                .map(Some)
                .map_err(|e| e.at(key.span.clone())),
            None => Ok(None),
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value> {
        seed.deserialize(self.value)
    }
}

/// The three fields of a [`Spanned`](super::Spanned): start, end, value.
struct SpannedAccess<'de> {
    de: NodeDeserializer<'de>,
    span: Range<usize>,
    state: u8,
}

impl<'de> MapAccess<'de> for SpannedAccess<'de> {
    type Error = Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>> {
        let key = match self.state {
            0 => spanned::START,
            1 => spanned::END,
            2 => spanned::VALUE,
            _ => return Ok(None),
        };
        seed.deserialize(de::value::BorrowedStrDeserializer::new(key))
            .map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value> {
        self.state += 1;
        match self.state {
            1 => seed.deserialize(de::value::UsizeDeserializer::new(self.span.start)),
            2 => seed.deserialize(de::value::UsizeDeserializer::new(self.span.end)),
            _ => seed.deserialize(self.de),
        }
    }
}

/// A field or variant name.
struct IdentDe<'de> {
    name: &'de str,
}

impl<'de> de::Deserializer<'de> for IdentDe<'de> {
    type Error = Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value> {
        visitor.visit_borrowed_str(self.name)
    }

    forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

/// What follows a variant's name.
#[derive(Clone, Copy)]
enum Payload<'de> {
    /// Nothing: `Variant`.
    Unit,
    /// `Some(x)`.
    Single(&'de Node),
    /// `Variant(a, b)`.
    Items(&'de [Node]),
    /// `Variant(x: a)`.
    Fields(&'de [Field]),
}

struct Enum<'de> {
    de: NodeDeserializer<'de>,
    variant: &'de str,
    variant_span: Range<usize>,
    payload: Payload<'de>,
}

impl<'de> EnumAccess<'de> for Enum<'de> {
    type Error = Error;
    type Variant = Self;

    fn variant_seed<V: DeserializeSeed<'de>>(self, seed: V) -> Result<(V::Value, Self)> {
        let value = seed
            .deserialize(IdentDe { name: self.variant })
            .map_err(|e| e.at(self.variant_span.clone()))?;
        Ok((value, self))
    }
}

impl Enum<'_> {
    fn shape_error(&self, message: String, help: String) -> Error {
        Error::new(DiagnosticKind::Type, message)
            .help(help)
            .at(self.de.span())
    }
}

impl<'de> VariantAccess<'de> for Enum<'de> {
    type Error = Error;

    fn unit_variant(self) -> Result<()> {
        match self.payload {
            Payload::Unit => Ok(()),
            _ => Err(self.shape_error(
                format!("variant `{}` takes no value", self.variant),
                format!("write it alone: `{}`", self.variant),
            )),
        }
    }

    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value> {
        let v = self.variant;
        match self.payload {
            Payload::Single(inner) => seed.deserialize(self.de.child(inner)),
            Payload::Items([inner]) if !self.de.exts.unwrap_variant_newtypes => {
                seed.deserialize(self.de.child(inner))
            }
            Payload::Items(_) | Payload::Fields(_) if self.de.exts.unwrap_variant_newtypes => seed
                .deserialize(NodeDeserializer {
                    anon: true,
                    ..self.de
                }),
            // `Stop` for `Stop()`: a bare variant holding a struct whose fields all have
            // defaults (ron itself asks for the parentheses).
            Payload::Unit if self.de.exts.unwrap_variant_newtypes => seed
                .deserialize(NodeDeserializer {
                    anon: true,
                    ..self.de
                })
                .map_err(|e| {
                    if e.0.kind == DiagnosticKind::MissingField {
                        e
                    } else {
                        self.shape_error(
                            format!("variant `{v}` needs a value"),
                            format!("write `{v}(value)`"),
                        )
                    }
                }),
            Payload::Unit => Err(self.shape_error(
                format!("variant `{v}` needs a value"),
                format!("write `{v}(value)`"),
            )),
            _ => Err(self.shape_error(
                format!("variant `{v}` holds exactly one value"),
                format!(
                    "write `{v}(value)`; a struct inside is written `{v}((field: ...))` \
                     unless `#![enable(unwrap_variant_newtypes)]` is on"
                ),
            )),
        }
        .map_err(|e| e.at(self.de.span()))
    }

    fn tuple_variant<V: Visitor<'de>>(self, _len: usize, visitor: V) -> Result<V::Value> {
        let v = self.variant;
        match self.payload {
            Payload::Items(items) => self.de.visit_items(items, visitor),
            Payload::Single(inner) => self.de.visit_items(std::slice::from_ref(inner), visitor),
            Payload::Unit => Err(self.shape_error(
                format!("variant `{v}` needs values"),
                format!("write `{v}(a, b, ...)`"),
            )),
            Payload::Fields(_) => Err(self.shape_error(
                format!("variant `{v}` takes values in order, not named fields"),
                format!("write `{v}(a, b, ...)`"),
            )),
        }
    }

    fn struct_variant<V: Visitor<'de>>(
        self,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value> {
        let v = self.variant;
        match self.payload {
            Payload::Fields(given) => self.de.visit_fields(given, visitor, Some(v)),
            Payload::Items([]) => self.de.visit_fields(&[], visitor, Some(v)),
            _ => Err(self.shape_error(
                format!("variant `{v}` has named fields"),
                format!(
                    "write `{v}(field: value, ...)`; its fields: {}",
                    one_of(fields)
                ),
            )),
        }
    }
}
