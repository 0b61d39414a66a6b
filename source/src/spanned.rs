//! `Spanned<T>`: a deserialized value together with the byte span it came from.

use std::fmt;
use std::marker::PhantomData;
use std::ops::{Deref, DerefMut, Range};

use serde::de::{self, Deserialize, Deserializer, MapAccess, Visitor};
use serde::{Serialize, Serializer};

/// The struct name by which [`Spanned`] asks this module's deserializer for a span.
pub(crate) const NAME: &str = "$__draisine_source_Spanned";
/// Field carrying the start offset.
pub(crate) const START: &str = "$__draisine_source_Spanned_start";
/// Field carrying the end offset.
pub(crate) const END: &str = "$__draisine_source_Spanned_end";
/// Field carrying the value.
pub(crate) const VALUE: &str = "$__draisine_source_Spanned_value";
/// The fields, in the order the deserializer yields them.
pub(crate) const FIELDS: &[&str] = &[START, END, VALUE];

/// A value and the byte span of its source text, for checks after loading that must
/// point at it: `Diagnostic::at(&file, mass.span(), "mass must be positive")`.
///
/// Only this module's deserializer ([`from_node`](super::from_node) and friends) knows
/// spans; deserializing a `Spanned<T>` with another deserializer (e.g. `ron::from_str`),
/// or inside a `#[serde(flatten)]` or `#[serde(untagged)]` type (which serde buffers),
/// fails with an error saying so. Serializing writes the bare value. Equality, ordering and hashing look at the
/// value only, so two equal values from different places compare equal.
#[derive(Clone, Default)]
pub struct Spanned<T> {
    span: Range<usize>,
    value: T,
}

impl<T> Spanned<T> {
    /// A value with a given span (for values made in code, use an empty span `0..0`).
    pub fn new(span: Range<usize>, value: T) -> Self {
        Spanned { span, value }
    }

    /// The byte span of the value in its file.
    pub fn span(&self) -> Range<usize> {
        self.span.clone()
    }

    /// The value.
    pub fn get(&self) -> &T {
        &self.value
    }

    /// The value, mutably.
    pub fn get_mut(&mut self) -> &mut T {
        &mut self.value
    }

    /// The value, dropping the span.
    pub fn into_inner(self) -> T {
        self.value
    }
}

impl<T> Deref for Spanned<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.value
    }
}

impl<T> DerefMut for Spanned<T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.value
    }
}

impl<T: fmt::Debug> fmt::Debug for Spanned<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?} @ {:?}", self.value, self.span)
    }
}

impl<T: fmt::Display> fmt::Display for Spanned<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.value.fmt(f)
    }
}

impl<T: PartialEq> PartialEq for Spanned<T> {
    fn eq(&self, other: &Self) -> bool {
        self.value == other.value
    }
}

impl<T: Eq> Eq for Spanned<T> {}

impl<T: PartialOrd> PartialOrd for Spanned<T> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        self.value.partial_cmp(&other.value)
    }
}

impl<T: Ord> Ord for Spanned<T> {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.value.cmp(&other.value)
    }
}

impl<T: std::hash::Hash> std::hash::Hash for Spanned<T> {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.value.hash(state);
    }
}

impl<T: Serialize> Serialize for Spanned<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.value.serialize(serializer)
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Spanned<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct SpannedVisitor<T>(PhantomData<T>);

        impl<'de, T: Deserialize<'de>> Visitor<'de> for SpannedVisitor<T> {
            type Value = Spanned<T>;

            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a value read by draisine_source (Spanned needs its deserializer)")
            }

            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Spanned<T>, A::Error> {
                let unsupported = || {
                    de::Error::custom(
                        "Spanned<T> needs draisine_source's deserializer, and cannot be \
                         used inside #[serde(flatten)] or #[serde(untagged)] types",
                    )
                };
                if map.next_key::<String>()?.as_deref() != Some(START) {
                    return Err(unsupported());
                }
                let start: usize = map.next_value()?;
                if map.next_key::<String>()?.as_deref() != Some(END) {
                    return Err(unsupported());
                }
                let end: usize = map.next_value()?;
                if map.next_key::<String>()?.as_deref() != Some(VALUE) {
                    return Err(unsupported());
                }
                let value: T = map.next_value()?;
                Ok(Spanned {
                    span: start..end,
                    value,
                })
            }
        }

        deserializer.deserialize_struct(NAME, FIELDS, SpannedVisitor(PhantomData))
    }
}
