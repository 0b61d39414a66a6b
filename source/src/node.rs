//! The RON syntax tree with byte spans, and lookup of a value by dotted path.

use std::ops::Range;

/// A name written in the source (a struct, variant or field name) and where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    /// The name, without any `r#` prefix.
    pub name: String,
    /// Byte span of the name in the file (including an `r#` prefix).
    pub span: Range<usize>,
}

/// A struct field `name: value`.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// The field name and its span.
    pub name: Ident,
    /// The value.
    pub value: Node,
}

/// One RON value and the byte span it covers in its file.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// What the value is.
    pub kind: NodeKind,
    /// Byte span of the whole value, from its first to one past its last character.
    pub span: Range<usize>,
}

/// The kinds of RON value.
#[derive(Clone, Debug, PartialEq)]
pub enum NodeKind {
    /// `()`.
    Unit,
    /// `true` or `false`.
    Bool(bool),
    /// An integer literal (any base, sign applied, suffix checked and dropped); also a
    /// byte literal `b'a'`.
    Int(i128),
    /// A float literal, `inf` or `NaN` (an `f32` suffix rounds it to `f32` first).
    Float(f64),
    /// A character literal `'a'`.
    Char(char),
    /// A string literal, escapes resolved (`"..."`, `r"..."`, `r#"..."#`).
    Str(String),
    /// A byte string literal (`b"..."`, `br"..."`).
    Bytes(Vec<u8>),
    /// A bare identifier: a unit variant or a unit struct, e.g. `Balance`.
    Ident(Ident),
    /// `None`.
    None,
    /// `Some(value)`.
    Some(Box<Node>),
    /// `[a, b, ...]`.
    List(Vec<Node>),
    /// `{key: value, ...}`.
    Map(Vec<(Node, Node)>),
    /// `(a, b)` or `Name(a, b)`: a tuple, tuple struct, newtype or tuple variant. `Name()`
    /// is a tuple with no items.
    Tuple {
        /// The name before the parenthesis, if any.
        name: Option<Ident>,
        /// The items.
        items: Vec<Node>,
    },
    /// `(field: v, ...)` or `Name(field: v, ...)`: a struct or struct variant.
    Struct {
        /// The name before the parenthesis, if any.
        name: Option<Ident>,
        /// The fields in source order.
        fields: Vec<Field>,
    },
}

impl Node {
    /// A short span that points at the value without covering all of it: the name of a
    /// named struct or tuple, the opening bracket of an unnamed one or of a list or map,
    /// and the whole value otherwise. Used for "missing field" and similar errors,
    /// which concern the whole value but should not underline many lines.
    pub fn head_span(&self) -> Range<usize> {
        let opening = self.span.start..(self.span.start + 1).min(self.span.end);
        match &self.kind {
            NodeKind::Tuple { name: Some(n), .. } | NodeKind::Struct { name: Some(n), .. } => {
                n.span.clone()
            }
            NodeKind::Tuple { name: None, .. }
            | NodeKind::Struct { name: None, .. }
            | NodeKind::List(_)
            | NodeKind::Map(_) => opening,
            NodeKind::Some(_) => self.span.start..(self.span.start + 4).min(self.span.end),
            _ => self.span.clone(),
        }
    }

    /// The span to underline for a message about this node: all of it when it fits on
    /// one line of `text` (the file's text), else its [`head_span`](Self::head_span).
    pub fn short_span(&self, text: &str) -> Range<usize> {
        match text.get(self.span.clone()) {
            Some(covered) if !covered.contains('\n') => self.span.clone(),
            _ => self.head_span(),
        }
    }

    /// The node at the longest prefix of the dotted `path` that exists below this one,
    /// and the number of segments matched: `(node, n)` with `n` equal to the number of
    /// segments when the whole path exists. For locating an error about a value that
    /// the file leaves to its default: the nearest written parent is pointed at.
    pub fn find_nearest(&self, path: &str) -> (&Node, usize) {
        let mut node = self;
        let mut matched = 0;
        if path.is_empty() {
            return (node, 0);
        }
        for segment in path.split('.') {
            match node.child(segment) {
                Some(child) => {
                    node = child;
                    matched += 1;
                }
                None => break,
            }
        }
        (node, matched)
    }

    /// The name written before the parenthesis (`Name(...)`) or the identifier itself.
    pub fn name(&self) -> Option<&Ident> {
        match &self.kind {
            NodeKind::Tuple { name, .. } | NodeKind::Struct { name, .. } => name.as_ref(),
            NodeKind::Ident(ident) => Some(ident),
            _ => None,
        }
    }

    /// The field named `name` of a struct node.
    pub fn field(&self, name: &str) -> Option<&Field> {
        match &self.kind {
            NodeKind::Struct { fields, .. } => fields.iter().find(|f| f.name.name == name),
            _ => None,
        }
    }

    /// A short description of the value for messages: "a string", "a list", ...
    pub fn describe(&self) -> String {
        match &self.kind {
            NodeKind::Unit => "`()`".to_string(),
            NodeKind::Bool(b) => format!("the boolean `{b}`"),
            NodeKind::Int(i) => format!("the integer {i}"),
            NodeKind::Float(x) => format!("the number {x}"),
            NodeKind::Char(c) => format!("the character {c:?}"),
            NodeKind::Str(s) => format!("a string {}", shorten(&format!("{s:?}"))),
            NodeKind::Bytes(_) => "a byte string".to_string(),
            NodeKind::Ident(i) => format!("the identifier `{}`", i.name),
            NodeKind::None => "`None`".to_string(),
            NodeKind::Some(_) => "`Some(...)`".to_string(),
            NodeKind::List(_) => "a list `[...]`".to_string(),
            NodeKind::Map(_) => "a map `{...}`".to_string(),
            NodeKind::Tuple { name: Some(n), .. } => format!("`{}(...)`", n.name),
            NodeKind::Tuple { name: None, .. } => "a tuple `(...)`".to_string(),
            NodeKind::Struct { name: Some(n), .. } => format!("`{}(...)`", n.name),
            NodeKind::Struct { name: None, .. } => "a struct `(...)`".to_string(),
        }
    }

    /// The node at a dotted `path` below this one, e.g. `"params.m.value"` or
    /// `"steps.2.guard"`. A segment names a struct field, a map key (a string, an
    /// identifier, or an integer written in decimal) or, as a number, a list or tuple
    /// item. `Some(x)`, newtypes and newtype variants `Name(x)` are looked through when
    /// the segment does not fit them. The empty path is this node.
    pub fn find_node(&self, path: &str) -> Option<&Node> {
        let mut node = self;
        if path.is_empty() {
            return Some(node);
        }
        for segment in path.split('.') {
            node = node.child(segment)?;
        }
        Some(node)
    }

    /// The span of the node at a dotted `path` (see [`find_node`](Self::find_node)).
    pub fn find(&self, path: &str) -> Option<Range<usize>> {
        self.find_node(path).map(|n| n.span.clone())
    }

    /// The span of the *name* of the field at a dotted `path` whose last segment is a
    /// struct field (`"params.m"` gives the span of `m`), for "this field ..." errors.
    pub fn find_field_name(&self, path: &str) -> Option<Range<usize>> {
        let (parent, last) = match path.rsplit_once('.') {
            Some((parent, last)) => (self.find_node(parent)?, last),
            None => (self, path),
        };
        let mut node = parent;
        loop {
            if let Some(f) = node.field(last) {
                return Some(f.name.span.clone());
            }
            node = node.wrapped()?;
        }
    }

    fn child(&self, segment: &str) -> Option<&Node> {
        let mut node = self;
        loop {
            if let Some(found) = node.direct_child(segment) {
                return Some(found);
            }
            node = node.wrapped()?;
        }
    }

    /// The single value inside `Some(x)` or `Name(x)`.
    fn wrapped(&self) -> Option<&Node> {
        match &self.kind {
            NodeKind::Some(inner) => Some(inner),
            NodeKind::Tuple { items, .. } if items.len() == 1 => items.first(),
            _ => None,
        }
    }

    fn direct_child(&self, segment: &str) -> Option<&Node> {
        match &self.kind {
            NodeKind::Struct { fields, .. } => fields
                .iter()
                .find(|f| f.name.name == segment)
                .map(|f| &f.value),
            NodeKind::List(items) | NodeKind::Tuple { items, .. } => {
                items.get(segment.parse::<usize>().ok()?)
            }
            NodeKind::Map(entries) => entries
                .iter()
                .find(|(k, _)| match &k.kind {
                    NodeKind::Str(s) => s == segment,
                    NodeKind::Ident(i) => i.name == segment,
                    NodeKind::Int(i) => segment.parse::<i128>().ok() == Some(*i),
                    NodeKind::Char(c) => segment.chars().eq(std::iter::once(*c)),
                    NodeKind::Bool(b) => segment.parse::<bool>().ok() == Some(*b),
                    _ => false,
                })
                .map(|(_, v)| v),
            _ => None,
        }
    }
}

/// `s` cut to at most 40 characters with an ellipsis.
pub(crate) fn shorten(s: &str) -> String {
    const MAX: usize = 40;
    if s.chars().count() <= MAX {
        s.to_string()
    } else {
        let mut out: String = s.chars().take(MAX - 1).collect();
        out.push('…');
        out
    }
}
