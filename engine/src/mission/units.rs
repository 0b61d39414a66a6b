//! Physical units of the mission language: dimensions, the unit table, and quantities.
//!
//! A mission writes every physical number with its unit (`"1.2 m/s"`, `"8 deg"`,
//! `"50 ms"`); the loader converts it to SI at once, so the engine only ever sees SI
//! values (rad, m, s, ...). Degrees exist only in the text a person writes.

use std::fmt;

/// A physical dimension as exponents of (length, time, angle, mass).
///
/// Angles are kept as their own dimension (although SI calls the radian dimensionless)
/// so that `roll > 8 m` is rejected rather than silently compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Dim(pub [i8; 4]);

impl Dim {
    /// A pure number.
    pub const NONE: Dim = Dim([0, 0, 0, 0]);
    /// Length, m.
    pub const LENGTH: Dim = Dim([1, 0, 0, 0]);
    /// Time, s.
    pub const TIME: Dim = Dim([0, 1, 0, 0]);
    /// Angle, rad.
    pub const ANGLE: Dim = Dim([0, 0, 1, 0]);
    /// Mass, kg.
    pub const MASS: Dim = Dim([0, 0, 0, 1]);
    /// Speed, m/s.
    pub const SPEED: Dim = Dim([1, -1, 0, 0]);
    /// Acceleration, m/s².
    pub const ACCEL: Dim = Dim([1, -2, 0, 0]);
    /// Angular rate, rad/s.
    pub const ANGULAR_RATE: Dim = Dim([0, -1, 1, 0]);
    /// Curvature, 1/m.
    pub const CURVATURE: Dim = Dim([-1, 0, 0, 0]);
    /// Curvature rate, 1/(m·s).
    pub const CURVATURE_RATE: Dim = Dim([-1, -1, 0, 0]);
    /// Force, N = kg·m/s².
    pub const FORCE: Dim = Dim([1, -2, 0, 1]);
    /// Torque, N·m.
    pub const TORQUE: Dim = Dim([2, -2, 0, 1]);
    /// Impulse, N·s.
    pub const IMPULSE: Dim = Dim([1, -1, 0, 1]);

    /// The dimension of a product.
    pub fn times(self, other: Dim) -> Dim {
        let mut d = self.0;
        for (a, b) in d.iter_mut().zip(other.0) {
            *a = a.saturating_add(b);
        }
        Dim(d)
    }

    /// The dimension of a quotient.
    pub fn per(self, other: Dim) -> Dim {
        let mut d = self.0;
        for (a, b) in d.iter_mut().zip(other.0) {
            *a = a.saturating_sub(b);
        }
        Dim(d)
    }

    /// The SI unit of this dimension, as a person would write it (`m/s`, `rad`, `N·m`).
    pub fn si_unit(self) -> String {
        for (d, name) in NAMED_DIMS {
            if *d == self {
                return (*name).to_string();
            }
        }
        let names = ["m", "s", "rad", "kg"];
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (e, n) in self.0.iter().zip(names) {
            match e.cmp(&0) {
                std::cmp::Ordering::Greater if *e == 1 => num.push(n.to_string()),
                std::cmp::Ordering::Greater => num.push(format!("{n}^{e}")),
                std::cmp::Ordering::Less if *e == -1 => den.push(n.to_string()),
                std::cmp::Ordering::Less => den.push(format!("{n}^{}", -e)),
                _ => {}
            }
        }
        let num = if num.is_empty() {
            "1".to_string()
        } else {
            num.join("·")
        };
        if den.is_empty() {
            num
        } else {
            format!("{num}/{}", den.join("·"))
        }
    }
}

const NAMED_DIMS: &[(Dim, &str)] = &[
    (Dim::NONE, "(no unit)"),
    (Dim::LENGTH, "m"),
    (Dim::TIME, "s"),
    (Dim::ANGLE, "rad"),
    (Dim::MASS, "kg"),
    (Dim::SPEED, "m/s"),
    (Dim::ACCEL, "m/s^2"),
    (Dim::ANGULAR_RATE, "rad/s"),
    (Dim::CURVATURE, "1/m"),
    (Dim::CURVATURE_RATE, "1/(m·s)"),
    (Dim::FORCE, "N"),
    (Dim::TORQUE, "N·m"),
    (Dim::IMPULSE, "N·s"),
];

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = NAMED_DIMS
            .iter()
            .find(|(d, _)| d == self)
            .map(|(d, _)| match *d {
                Dim::NONE => "a pure number",
                Dim::LENGTH => "a length",
                Dim::TIME => "a duration",
                Dim::ANGLE => "an angle",
                Dim::MASS => "a mass",
                Dim::SPEED => "a speed",
                Dim::ACCEL => "an acceleration",
                Dim::ANGULAR_RATE => "an angular rate",
                Dim::CURVATURE => "a curvature",
                Dim::CURVATURE_RATE => "a curvature rate",
                Dim::FORCE => "a force",
                Dim::IMPULSE => "an impulse",
                _ => "a torque",
            });
        match name {
            Some(n) => write!(f, "{n} ({})", self.si_unit()),
            None => write!(f, "a quantity in {}", self.si_unit()),
        }
    }
}

/// One spelling of a unit: its text, its dimension and its factor to SI.
#[derive(Debug, Clone, Copy)]
pub struct Unit {
    /// How it is written.
    pub name: &'static str,
    /// What it measures.
    pub dim: Dim,
    /// Multiply a value in this unit by `scale` to get SI.
    pub scale: f64,
}

/// Every unit the language knows. Longer spellings come first so that the lexer can take
/// the longest match (`m/s^2` before `m/s` before `m`).
pub const UNITS: &[Unit] = &[
    Unit {
        name: "m/s^2",
        dim: Dim::ACCEL,
        scale: 1.0,
    },
    Unit {
        name: "m/s²",
        dim: Dim::ACCEL,
        scale: 1.0,
    },
    Unit {
        name: "m/s",
        dim: Dim::SPEED,
        scale: 1.0,
    },
    Unit {
        name: "km/h",
        dim: Dim::SPEED,
        scale: 1.0 / 3.6,
    },
    Unit {
        name: "rad/s",
        dim: Dim::ANGULAR_RATE,
        scale: 1.0,
    },
    Unit {
        name: "deg/s",
        dim: Dim::ANGULAR_RATE,
        scale: std::f64::consts::PI / 180.0,
    },
    Unit {
        name: "rpm",
        dim: Dim::ANGULAR_RATE,
        scale: std::f64::consts::PI / 30.0,
    },
    Unit {
        name: "1/m",
        dim: Dim::CURVATURE,
        scale: 1.0,
    },
    Unit {
        name: "N·m",
        dim: Dim::TORQUE,
        scale: 1.0,
    },
    Unit {
        name: "N*m",
        dim: Dim::TORQUE,
        scale: 1.0,
    },
    Unit {
        name: "Nm",
        dim: Dim::TORQUE,
        scale: 1.0,
    },
    Unit {
        name: "N·s",
        dim: Dim::IMPULSE,
        scale: 1.0,
    },
    Unit {
        name: "N*s",
        dim: Dim::IMPULSE,
        scale: 1.0,
    },
    Unit {
        name: "Ns",
        dim: Dim::IMPULSE,
        scale: 1.0,
    },
    Unit {
        name: "N",
        dim: Dim::FORCE,
        scale: 1.0,
    },
    Unit {
        name: "kg",
        dim: Dim::MASS,
        scale: 1.0,
    },
    Unit {
        name: "km",
        dim: Dim::LENGTH,
        scale: 1000.0,
    },
    Unit {
        name: "cm",
        dim: Dim::LENGTH,
        scale: 0.01,
    },
    Unit {
        name: "mm",
        dim: Dim::LENGTH,
        scale: 0.001,
    },
    Unit {
        name: "m",
        dim: Dim::LENGTH,
        scale: 1.0,
    },
    Unit {
        name: "ms",
        dim: Dim::TIME,
        scale: 0.001,
    },
    Unit {
        name: "min",
        dim: Dim::TIME,
        scale: 60.0,
    },
    Unit {
        name: "s",
        dim: Dim::TIME,
        scale: 1.0,
    },
    Unit {
        name: "deg",
        dim: Dim::ANGLE,
        scale: std::f64::consts::PI / 180.0,
    },
    Unit {
        name: "°",
        dim: Dim::ANGLE,
        scale: std::f64::consts::PI / 180.0,
    },
    Unit {
        name: "rad",
        dim: Dim::ANGLE,
        scale: 1.0,
    },
];

/// The unit spelled exactly `name`.
pub fn unit(name: &str) -> Option<&'static Unit> {
    UNITS.iter().find(|u| u.name == name)
}

/// The spellings of the units of one dimension, for "expected ..." messages.
pub fn spellings(dim: Dim) -> String {
    let names: Vec<&str> = UNITS
        .iter()
        .filter(|u| u.dim == dim)
        .map(|u| u.name)
        .collect();
    if names.is_empty() {
        "no unit".to_string()
    } else {
        names.join(", ")
    }
}

/// A value in SI units with its dimension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    /// The value in SI units.
    pub si: f64,
    /// Its dimension.
    pub dim: Dim,
}

/// Why a quantity's text could not be read. Offsets are byte offsets into the text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QuantityError {
    /// No number where one was expected.
    #[error("expected a number with a unit, such as `1.5 m/s` or `90 deg`")]
    NotANumber,
    /// The unit is not one the language knows.
    #[error("unknown unit `{unit}`; known units are: {known}")]
    UnknownUnit {
        /// What was written.
        unit: String,
        /// The known spellings.
        known: String,
        /// Byte offset of the unit in the text.
        at: usize,
    },
    /// The number has no unit but the context needs one.
    #[error("`{text}` has no unit; expected {expected}, e.g. `{text} {example}`")]
    MissingUnit {
        /// The number as written.
        text: String,
        /// The dimension expected.
        expected: Dim,
        /// An example unit.
        example: &'static str,
    },
    /// The unit measures something else.
    #[error("`{text}` is {found}, but {expected} is expected here (units: {units})")]
    WrongDimension {
        /// The text.
        text: String,
        /// What it measures.
        found: Dim,
        /// What was expected.
        expected: Dim,
        /// Spellings of the expected dimension.
        units: String,
    },
    /// The number is not finite.
    #[error("`{text}` is not a finite number")]
    NotFinite {
        /// The text.
        text: String,
    },
}

/// Length of the number at the start of `s` (digits, a decimal point, an exponent), or 0.
pub fn number_len(s: &str) -> usize {
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        i += 1;
    }
    if i < b.len() && b[i] == b'.' {
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
    }
    if i == 0 || (i == 1 && b[0] == b'.') {
        return 0;
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
            j += 1;
        }
        let start = j;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        if j > start {
            i = j;
        }
    }
    i
}

fn is_ident_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The longest unit spelled at the start of `s` that is not followed by a letter, digit
/// or `_` (so `min` is not read as `m` followed by `in`). Returns the unit and its length.
pub fn match_unit(s: &str) -> Option<(&'static Unit, usize)> {
    UNITS
        .iter()
        .filter(|u| {
            s.starts_with(u.name) && !s[u.name.len()..].chars().next().is_some_and(is_ident_char)
        })
        .max_by_key(|u| u.name.len())
        .map(|u| (u, u.name.len()))
}

/// Read a whole quantity such as `"1.5 m/s"`, `"-90 deg"` or `"3"` (a pure number).
pub fn parse_quantity(text: &str) -> Result<Quantity, QuantityError> {
    let t = text.trim();
    let lead = text.len() - text.trim_start().len();
    let (sign, rest, off) = match t.strip_prefix('-') {
        Some(r) => (
            -1.0,
            r.trim_start(),
            lead + 1 + (r.len() - r.trim_start().len()),
        ),
        None => (1.0, t, lead),
    };
    let n = number_len(rest);
    if n == 0 {
        return Err(QuantityError::NotANumber);
    }
    let value: f64 = rest[..n].parse().map_err(|_| QuantityError::NotANumber)?;
    let after = &rest[n..];
    let unit_text = after.trim();
    let unit_off = off + n + (after.len() - after.trim_start().len());
    let (scale, dim) = if unit_text.is_empty() {
        (1.0, Dim::NONE)
    } else {
        match unit(unit_text) {
            Some(u) => (u.scale, u.dim),
            None => {
                return Err(QuantityError::UnknownUnit {
                    unit: unit_text.to_string(),
                    known: UNITS.iter().map(|u| u.name).collect::<Vec<_>>().join(", "),
                    at: unit_off,
                });
            }
        }
    };
    let si = sign * value * scale;
    if !si.is_finite() {
        return Err(QuantityError::NotFinite {
            text: t.to_string(),
        });
    }
    Ok(Quantity { si, dim })
}

/// An example spelling for a dimension, for messages.
pub fn example_unit(dim: Dim) -> &'static str {
    UNITS
        .iter()
        .rev()
        .find(|u| u.dim == dim)
        .map(|u| u.name)
        .unwrap_or("")
}

/// Read a quantity and insist on its dimension. A bare `0` is accepted for any dimension.
pub fn parse_dim(text: &str, expected: Dim) -> Result<f64, QuantityError> {
    let q = parse_quantity(text)?;
    if q.dim == expected || (q.dim == Dim::NONE && q.si == 0.0) {
        return Ok(q.si);
    }
    if q.dim == Dim::NONE {
        return Err(QuantityError::MissingUnit {
            text: text.trim().to_string(),
            expected,
            example: example_unit(expected),
        });
    }
    Err(QuantityError::WrongDimension {
        text: text.trim().to_string(),
        found: q.dim,
        expected,
        units: spellings(expected),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_quantities_in_si() {
        // 90 deg = π/2 rad; 50 ms = 0.05 s; 3.6 km/h = 1 m/s (definitions of the units).
        assert!(
            (parse_dim("90 deg", Dim::ANGLE).unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-15
        );
        assert!((parse_dim("50 ms", Dim::TIME).unwrap() - 0.05).abs() < 1e-15);
        assert!((parse_dim("3.6 km/h", Dim::SPEED).unwrap() - 1.0).abs() < 1e-15);
        assert_eq!(parse_dim("-2 m", Dim::LENGTH).unwrap(), -2.0);
        assert_eq!(parse_dim("0.5 m/s^2", Dim::ACCEL).unwrap(), 0.5);
        assert_eq!(parse_dim("0", Dim::SPEED).unwrap(), 0.0);
        assert_eq!(parse_dim("2 min", Dim::TIME).unwrap(), 120.0);
    }

    #[test]
    fn rejects_bad_units() {
        assert!(matches!(
            parse_dim("3 furlong", Dim::LENGTH),
            Err(QuantityError::UnknownUnit { .. })
        ));
        assert!(matches!(
            parse_dim("3", Dim::LENGTH),
            Err(QuantityError::MissingUnit { .. })
        ));
        assert!(matches!(
            parse_dim("3 s", Dim::LENGTH),
            Err(QuantityError::WrongDimension { .. })
        ));
        assert_eq!(parse_dim("m", Dim::LENGTH), Err(QuantityError::NotANumber));
    }

    #[test]
    fn longest_unit_wins() {
        assert_eq!(match_unit("m/s^2 x").unwrap().0.name, "m/s^2");
        assert_eq!(match_unit("ms for").unwrap().0.name, "ms");
        assert_eq!(match_unit("min").unwrap().0.name, "min");
        assert!(match_unit("mass").is_none());
        assert_eq!(Dim::SPEED.times(Dim::TIME), Dim::LENGTH);
        assert_eq!(Dim::SPEED.si_unit(), "m/s");
    }
}
