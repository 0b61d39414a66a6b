//! Tests of the RON parser, the located deserializer, `Spanned`, and diagnostics.
//!
//! Expected lines and columns are counted by hand from the test documents (1-based,
//! column in characters); each assertion says which token it points at.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::*;

fn file(text: &str) -> SourceFile {
    SourceFile::new("test.ron", text)
}

fn parse_ok(text: &str) -> Node {
    match parse(&file(text)) {
        Ok(node) => node,
        Err(e) => panic!("parse failed: {e}"),
    }
}

fn parse_err(text: &str) -> Diagnostic {
    match parse(&file(text)) {
        Ok(node) => panic!("expected a syntax error, parsed {node:?}"),
        Err(e) => e,
    }
}

fn de_err<T: serde::de::DeserializeOwned + std::fmt::Debug>(text: &str) -> Diagnostic {
    match from_str::<T>("test.ron", text) {
        Ok(v) => panic!("expected an error, read {v:?}"),
        Err(e) => e,
    }
}

/// Property-test cases: `default`, or `PROPTEST_CASES` from the environment for a
/// longer hunt (`PROPTEST_CASES=200000 cargo test -p draisine-engine --lib source`).
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The source text a span covers.
fn text_of(text: &str, span: std::ops::Range<usize>) -> &str {
    &text[span]
}

// ---------------------------------------------------------------- syntax constructs

#[test]
fn comments_line_and_nested_block() {
    let text = "// leading\n/* outer /* inner */ still comment */ [1, /* mid */ 2] // end";
    let node = parse_ok(text);
    let NodeKind::List(items) = &node.kind else {
        panic!("not a list: {node:?}")
    };
    assert_eq!(items.len(), 2);
    assert_eq!(text_of(text, node.span.clone()), "[1, /* mid */ 2]");
}

#[test]
fn unterminated_nested_block_comment_is_located_at_its_start() {
    // `/* a /* b */` closes only the inner comment: the outer one starts at 2:1.
    let e = parse_err("1\n/* a /* b */");
    assert_eq!(e.line_col(), Some((2, 1)));
    assert!(e.to_string().contains("unterminated block comment"), "{e}");
}

#[test]
fn named_and_unnamed_structs_keep_field_spans() {
    let text = "Robot(mass: 12.5, wheel: (radius: 0.1))";
    let node = parse_ok(text);
    let NodeKind::Struct { name, fields } = &node.kind else {
        panic!("{node:?}")
    };
    assert_eq!(name.as_ref().map(|n| n.name.as_str()), Some("Robot"));
    assert_eq!(text_of(text, fields[0].name.span.clone()), "mass");
    assert_eq!(text_of(text, fields[0].value.span.clone()), "12.5");
    assert_eq!(text_of(text, fields[1].value.span.clone()), "(radius: 0.1)");
    let NodeKind::Struct { name: inner, .. } = &fields[1].value.kind else {
        panic!()
    };
    assert!(inner.is_none());
}

#[test]
fn tuples_lists_maps_and_unit() {
    let node = parse_ok(r#"((1, "a"), [], {"k": (), 2: [3,],}, ())"#);
    let NodeKind::Tuple { name: None, items } = &node.kind else {
        panic!("{node:?}")
    };
    assert_eq!(items.len(), 4);
    assert!(matches!(&items[0].kind, NodeKind::Tuple { items, .. } if items.len() == 2));
    assert!(matches!(&items[1].kind, NodeKind::List(v) if v.is_empty()));
    assert!(matches!(&items[2].kind, NodeKind::Map(e) if e.len() == 2));
    assert_eq!(items[3].kind, NodeKind::Unit);
}

#[test]
fn enum_variants_unit_tuple_struct_and_options() {
    let node = parse_ok("[Idle, Shift(0.1, -2), Balance(gain: 3), Some(1), None, Name()]");
    let NodeKind::List(items) = &node.kind else {
        panic!()
    };
    assert!(matches!(&items[0].kind, NodeKind::Ident(i) if i.name == "Idle"));
    assert!(
        matches!(&items[1].kind, NodeKind::Tuple { name: Some(n), items } if n.name == "Shift" && items.len() == 2)
    );
    assert!(
        matches!(&items[2].kind, NodeKind::Struct { name: Some(n), .. } if n.name == "Balance")
    );
    assert!(matches!(&items[3].kind, NodeKind::Some(inner) if inner.kind == NodeKind::Int(1)));
    assert_eq!(items[4].kind, NodeKind::None);
    assert!(matches!(&items[5].kind, NodeKind::Tuple { items, .. } if items.is_empty()));
}

#[test]
fn strings_escapes_and_raw_strings() {
    let node = parse_ok(
        r###"["a\"b\\c\n\t\0", "\u{3b1}\x41", r"raw \n", r#"has "quotes""#, r##"a "# b"##, "multi
line", "\xce\xb1"]"###,
    );
    let NodeKind::List(items) = &node.kind else {
        panic!()
    };
    let strings: Vec<&str> = items
        .iter()
        .map(|n| match &n.kind {
            NodeKind::Str(s) => s.as_str(),
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(
        strings,
        [
            "a\"b\\c\n\t\0",
            "αA",
            r"raw \n",
            r#"has "quotes""#,
            r##"a "# b"##,
            "multi\nline",
            "α"
        ]
    );
}

#[test]
fn chars_and_bytes() {
    let node = parse_ok(r#"['a', '\n', '\'', '\u{1F6B2}', b'A', b"a\x00", br"x"]"#);
    let NodeKind::List(items) = &node.kind else {
        panic!()
    };
    assert_eq!(items[0].kind, NodeKind::Char('a'));
    assert_eq!(items[1].kind, NodeKind::Char('\n'));
    assert_eq!(items[2].kind, NodeKind::Char('\''));
    assert_eq!(items[3].kind, NodeKind::Char('🚲'));
    assert_eq!(items[4].kind, NodeKind::Int(65));
    assert_eq!(items[5].kind, NodeKind::Bytes(vec![b'a', 0]));
    assert_eq!(items[6].kind, NodeKind::Bytes(vec![b'x']));
}

#[test]
fn integers_in_every_base() {
    let node = parse_ok(
        "[42, -7, +3, 0x1F, 0b1010, 0o17, 1_000_000, 255u8, -128i8, 18446744073709551615]",
    );
    let NodeKind::List(items) = &node.kind else {
        panic!()
    };
    let values: Vec<i128> = items
        .iter()
        .map(|n| match n.kind {
            NodeKind::Int(i) => i,
            ref other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(
        values,
        [
            42,
            -7,
            3,
            31,
            10,
            15,
            1_000_000,
            255,
            -128,
            i128::from(u64::MAX)
        ]
    );
}

#[test]
fn floats_with_exponents_signs_and_specials() {
    let node = parse_ok("[1.5, -0.25, 2e3, 1.5E-3, +4.0, .5, 1., inf, -inf, NaN, 1_000.5, 1.5f32]");
    let NodeKind::List(items) = &node.kind else {
        panic!()
    };
    let values: Vec<f64> = items
        .iter()
        .map(|n| match n.kind {
            NodeKind::Float(x) => x,
            ref other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(values[..7], [1.5, -0.25, 2000.0, 0.0015, 4.0, 0.5, 1.0]);
    assert_eq!(values[7], f64::INFINITY);
    assert_eq!(values[8], f64::NEG_INFINITY);
    assert!(values[9].is_nan());
    assert_eq!(values[10], 1000.5);
    assert_eq!(values[11], 1.5);
}

#[test]
fn booleans_and_trailing_commas() {
    let node = parse_ok("(a: true, b: [false,], c: {1: 2,}, d: (1, 2,),)");
    let NodeKind::Struct { fields, .. } = &node.kind else {
        panic!()
    };
    assert_eq!(fields.len(), 4);
    assert_eq!(fields[0].value.kind, NodeKind::Bool(true));
}

#[test]
fn extension_lines_are_read() {
    let doc = parse_document(&file(
        "#![enable(implicit_some)]\n#![enable(unwrap_newtypes, unwrap_variant_newtypes,)]\n(a: 1)",
    ))
    .unwrap();
    assert!(doc.extensions.implicit_some);
    assert!(doc.extensions.unwrap_newtypes);
    assert!(doc.extensions.unwrap_variant_newtypes);
    assert!(!doc.extensions.explicit_struct_names);
}

#[test]
fn unknown_extension_is_located_with_suggestion() {
    // `implicit_sum` starts at column 11 of line 1.
    let e = parse_err("#![enable(implicit_sum)]\n()");
    assert_eq!(e.line_col(), Some((1, 11)));
    assert!(e.message().contains("unknown extension `implicit_sum`"));
    assert!(
        e.help_text()
            .unwrap()
            .contains("did you mean `implicit_some`")
    );
}

#[test]
fn corner_cases_found_by_comparing_with_ron() {
    // `'''` is the character `'` to ron (found by `accepts_what_ron_accepts`).
    assert_eq!(parse_ok("'''").kind, NodeKind::Char('\''));
    // Identifiers are XID, as in ron: `¼` is numeric but not XID_Continue.
    assert!(parse(&file("(ab¼: 1)")).is_err());
    assert!(matches!(
        parse_ok("(größe: 1)").kind,
        NodeKind::Struct { .. }
    ));
    // Raw identifiers may hold `.`, `+` and `-`.
    let node = parse_ok("(r#a.b-c: 1)");
    assert_eq!(
        node.field("a.b-c").map(|f| f.value.kind.clone()),
        Some(NodeKind::Int(1))
    );
}

// ---------------------------------------------------------------- syntax errors

#[test]
fn missing_comma_is_located_at_the_next_token() {
    // Line 3 is `  wheel: 0.1,`; `wheel` begins at column 3.
    let text = "Robot(\n  mass: 12.5\n  wheel: 0.1,\n)";
    let e = parse_err(text);
    assert_eq!(e.kind(), DiagnosticKind::Syntax);
    assert_eq!(e.line_col(), Some((3, 3)));
    assert_eq!(
        e.to_string(),
        "test.ron:3:3: expected `,` or `)`, found `wheel`"
    );
}

#[test]
fn unclosed_list_reports_end_of_file_and_the_opening() {
    let e = parse_err("[1, 2");
    // The end of file is column 6 of line 1.
    assert_eq!(e.line_col(), Some((1, 6)));
    assert!(e.message().contains("found end of file"));
    assert!(e.help_text().unwrap().contains("line 1, column 1"));
}

#[test]
fn unterminated_string_points_at_its_quote() {
    let e = parse_err("(name: \"Keo)");
    assert_eq!(e.line_col(), Some((1, 8)));
    assert!(e.message().contains("unterminated string"));
}

#[test]
fn trailing_characters_are_an_error() {
    let e = parse_err("(a: 1) (b: 2)");
    assert_eq!(e.line_col(), Some((1, 8)));
}

#[test]
fn columns_count_characters_not_bytes() {
    // `α` and `β` are two bytes each. `("αβ": @)` is a tuple whose `:` (character 6,
    // byte 7) is unexpected.
    let e = parse_err("(\"αβ\": @)");
    assert_eq!(e.line_col(), Some((1, 6)));
    assert_eq!(e.span(), Some(7..8));
    let e = parse_err("[\"αβ\", @]");
    assert_eq!(e.line_col(), Some((1, 8)));
}

#[test]
fn invalid_numbers_and_escapes() {
    assert_eq!(parse_err("0b102").line_col(), Some((1, 5)));
    assert!(parse_err("300u8").message().contains("out of range"));
    assert!(parse_err("1.2.3").message().contains("invalid number"));
    assert!(parse_err(r#""\q""#).message().contains("unknown escape"));
    assert!(parse_err("12abc").message().contains("invalid suffix"));
}

#[test]
fn nesting_is_limited_instead_of_overflowing_the_stack() {
    let deep = "[".repeat(100_000);
    let e = parse_err(&deep);
    assert!(e.message().contains("nesting deeper"), "{e}");
    // MAX_DEPTH levels are fine, and deserializing them does not exhaust the stack
    // either, through a recursive type or through serde's buffering of untagged enums.
    let ok = format!("{}1{}", "[".repeat(MAX_DEPTH), "]".repeat(MAX_DEPTH));
    parse_ok(&ok);
    #[derive(Debug, Deserialize)]
    #[serde(untagged)]
    #[allow(dead_code)]
    enum Tree {
        Leaf(u8),
        Branch(Vec<Tree>),
    }
    assert!(from_str::<Tree>("t", ok.clone()).is_ok());
    // `(Some((Some(... (None) ...))))`: two levels per link, 127 in all.
    let links = (MAX_DEPTH - 1) / 2;
    let chain = format!("{}(None){}", "(Some(".repeat(links), "))".repeat(links));
    #[derive(Debug, Deserialize)]
    struct Chain(Option<Box<Chain>>);
    let mut chain: Chain = from_str("t", chain).unwrap();
    let mut length = 0;
    while let Some(next) = chain.0 {
        chain = *next;
        length += 1;
    }
    assert_eq!(length, links);
}

// ---------------------------------------------------------------- deserializer

#[derive(Debug, Deserialize, Serialize, PartialEq, Clone)]
#[serde(deny_unknown_fields)]
struct Wheel {
    radius: f64,
    #[serde(default)]
    spokes: u8,
}

#[derive(Debug, Deserialize, Serialize, PartialEq, Clone)]
enum Mode {
    Idle,
    Shift(f64, f64),
    Balance { gain: f64 },
    Hold(f64),
}

#[derive(Debug, Deserialize, Serialize, PartialEq, Clone)]
#[serde(deny_unknown_fields)]
struct Robot {
    name: String,
    mass: f64,
    wheel: Wheel,
    mode: Mode,
    #[serde(default)]
    tags: Vec<String>,
    limit: Option<f64>,
}

const ROBOT: &str = "Robot(
    name: \"Keo\",
    mass: 12,
    wheel: (radius: 0.1),
    mode: Balance(gain: 3.5),
    limit: Some(0.3),
)";

#[test]
fn reads_a_struct_with_integer_into_float_and_defaults() {
    let robot: Robot = from_str("test.ron", ROBOT).unwrap();
    assert_eq!(
        robot,
        Robot {
            name: "Keo".into(),
            mass: 12.0,
            wheel: Wheel {
                radius: 0.1,
                spokes: 0
            },
            mode: Mode::Balance { gain: 3.5 },
            tags: vec![],
            limit: Some(0.3),
        }
    );
}

#[test]
fn unknown_field_at_the_name_with_expected_fields() {
    // `radus` is on line 4 at column 13.
    let text = ROBOT.replace("(radius: 0.1)", "(radus: 0.1)");
    let e = de_err::<Robot>(&text);
    assert_eq!(e.kind(), DiagnosticKind::UnknownField);
    assert_eq!(
        e.to_string(),
        "test.ron:4:13: unknown field `radus` in `Wheel`"
    );
    let help = e.help_text().unwrap();
    assert!(help.contains("did you mean `radius`?"), "{help}");
    assert!(help.contains("`radius`, `spokes`"), "{help}");
}

#[test]
fn wrong_type_at_the_value() {
    // `"heavy"` is on line 3 at column 11.
    let text = ROBOT.replace("mass: 12", "mass: \"heavy\"");
    let e = de_err::<Robot>(&text);
    assert_eq!(e.kind(), DiagnosticKind::Type);
    assert_eq!(
        e.to_string(),
        "test.ron:3:11: expected a number, found a string \"heavy\""
    );
    assert_eq!(e.span().map(|s| text_of(&text, s)), Some("\"heavy\""));
}

#[test]
fn missing_field_at_the_struct() {
    // The inner struct `(spokes: 3)` opens at line 4, column 12.
    let text = ROBOT.replace("(radius: 0.1)", "(spokes: 3)");
    let e = de_err::<Robot>(&text);
    assert_eq!(e.kind(), DiagnosticKind::MissingField);
    assert_eq!(
        e.to_string(),
        "test.ron:4:12: missing field `radius` in `Wheel`"
    );
    // A struct on one line is underlined whole; one over several lines by its name.
    let e = de_err::<Robot>("Robot(name: \"a\")");
    assert_eq!(e.line_col(), Some((1, 1)));
    assert_eq!(e.span(), Some(0..16));
    let e = de_err::<Robot>("Robot(\n  name: \"a\",\n)");
    assert_eq!(e.span(), Some(0..5));
}

#[test]
fn unknown_variant_at_the_variant_listing_valid_ones() {
    // `Balanse` is on line 5 at column 11.
    let text = ROBOT.replace("Balance(gain", "Balanse(gain");
    let e = de_err::<Robot>(&text);
    assert_eq!(e.kind(), DiagnosticKind::UnknownVariant);
    assert_eq!(
        e.to_string(),
        "test.ron:5:11: unknown variant `Balanse` of `Mode`"
    );
    let help = e.help_text().unwrap();
    assert!(help.contains("did you mean `Balance`?"));
    assert!(
        help.contains("`Idle`, `Shift`, `Balance`, `Hold`"),
        "{help}"
    );
}

#[test]
fn wrong_struct_name_is_reported_at_the_name() {
    let e = de_err::<Robot>(&ROBOT.replace("Robot(", "Robt("));
    assert_eq!(e.kind(), DiagnosticKind::WrongName);
    assert_eq!(
        e.to_string(),
        "test.ron:1:1: expected `Robot`, found `Robt`"
    );
}

#[test]
fn integer_out_of_range_is_a_value_error_at_the_value() {
    let e = de_err::<Wheel>("(radius: 1, spokes: 300)");
    assert_eq!(e.kind(), DiagnosticKind::Value);
    assert_eq!(e.line_col(), Some((1, 21)));
    assert!(e.help_text().unwrap().contains("0 to 255"));
}

#[test]
fn duplicate_field_points_at_the_second() {
    let e = de_err::<Wheel>("(radius: 1, radius: 2)");
    assert_eq!(e.kind(), DiagnosticKind::DuplicateField);
    assert_eq!(e.line_col(), Some((1, 13)));
}

#[test]
fn option_needs_some_unless_implicit_some() {
    let e = de_err::<Robot>(&ROBOT.replace("Some(0.3)", "0.3"));
    assert_eq!(e.line_col(), Some((6, 12)));
    assert!(e.help_text().unwrap().contains("implicit_some"));
    let text = format!(
        "#![enable(implicit_some)]\n{}",
        ROBOT.replace("Some(0.3)", "0.3")
    );
    let robot: Robot = from_str("test.ron", text).unwrap();
    assert_eq!(robot.limit, Some(0.3));
    let text = ROBOT.replace("Some(0.3)", "None");
    assert_eq!(from_str::<Robot>("t", text).unwrap().limit, None);
}

#[test]
fn enum_shapes() {
    let modes: Vec<Mode> =
        from_str("t", "[Idle, Shift(1, 2.5), Balance(gain: 2), Hold(0.5)]").unwrap();
    assert_eq!(
        modes,
        [
            Mode::Idle,
            Mode::Shift(1.0, 2.5),
            Mode::Balance { gain: 2.0 },
            Mode::Hold(0.5)
        ]
    );
    let e = de_err::<Mode>("Idle(1)");
    assert!(e.message().contains("takes no value"), "{e}");
    let e = de_err::<Mode>("\"Idle\"");
    assert!(e.help_text().unwrap().contains("without quotes"));
}

#[test]
fn newtypes_tuples_maps_chars_unit() {
    #[derive(Debug, Deserialize, PartialEq)]
    struct Meters(f64);
    #[derive(Debug, Deserialize, PartialEq)]
    struct Pair(i32, String);
    #[derive(Debug, Deserialize, PartialEq)]
    struct Marker;
    #[derive(Debug, Deserialize, PartialEq)]
    struct All {
        m: Meters,
        p: Pair,
        t: (u8, char, bool),
        map: BTreeMap<String, i64>,
        u: (),
        marker: Marker,
    }
    let all: All = from_str(
        "t",
        "(m: Meters(2), p: (3, \"x\"), t: (1, 'c', true), map: {\"a\": -1, \"b\": 2}, u: (), marker: Marker)",
    )
    .unwrap();
    assert_eq!(all.m, Meters(2.0));
    assert_eq!(all.p, Pair(3, "x".into()));
    assert_eq!(all.t, (1, 'c', true));
    assert_eq!(all.map.get("b"), Some(&2));

    let m: Meters = from_str("t", "#![enable(unwrap_newtypes)]\n2.5").unwrap();
    assert_eq!(m, Meters(2.5));

    // Too many tuple elements: the extra one is at column 8.
    let e = de_err::<(u8, u8)>("(1, 2, 3)");
    assert_eq!(e.kind(), DiagnosticKind::Length);
    assert_eq!(e.line_col(), Some((1, 8)));
    // Too few.
    let e = de_err::<(u8, u8, u8)>("(1, 2)");
    assert_eq!(e.kind(), DiagnosticKind::Length);
}

#[test]
fn flatten_and_untagged() {
    #[derive(Debug, Deserialize, PartialEq)]
    struct Inner {
        a: f64,
        mode: Mode,
    }
    #[derive(Debug, Deserialize, PartialEq)]
    struct Outer {
        name: String,
        #[serde(flatten)]
        inner: Inner,
    }
    let o: Outer = from_str("t", "Outer(name: \"x\", a: 1, mode: Shift(1, 2))").unwrap();
    assert_eq!(o.inner.a, 1.0);
    assert_eq!(o.inner.mode, Mode::Shift(1.0, 2.0));

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(untagged)]
    enum Either {
        Num(f64),
        Text(String),
    }
    let v: Vec<Either> = from_str("t", "[1.5, \"x\"]").unwrap();
    assert_eq!(v, [Either::Num(1.5), Either::Text("x".into())]);
}

#[test]
fn unwrap_variant_newtypes() {
    #[derive(Debug, Deserialize, PartialEq)]
    enum Shape {
        Disc(Wheel),
    }
    let s: Shape = from_str(
        "t",
        "#![enable(unwrap_variant_newtypes)]\nDisc(radius: 0.2, spokes: 3)",
    )
    .unwrap();
    assert_eq!(
        s,
        Shape::Disc(Wheel {
            radius: 0.2,
            spokes: 3
        })
    );
    let s: Shape = from_str("t", "Disc((radius: 0.2))").unwrap();
    assert_eq!(
        s,
        Shape::Disc(Wheel {
            radius: 0.2,
            spokes: 0
        })
    );
}

#[test]
fn a_bare_variant_holding_a_struct_of_defaults_reads_as_empty_parentheses() {
    #[derive(Debug, Default, Deserialize, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Opts {
        speed: f64,
    }
    #[derive(Debug, Deserialize, PartialEq)]
    enum Step {
        Stop(Opts),
        Disc(Wheel),
        Speed(f64),
    }
    let ext = "#![enable(unwrap_variant_newtypes)]\n";
    let s: Vec<Step> = from_str("t", format!("{ext}[Stop, Stop(), Stop(speed: 2)]")).unwrap();
    assert_eq!(
        s,
        [
            Step::Stop(Opts::default()),
            Step::Stop(Opts::default()),
            Step::Stop(Opts { speed: 2.0 })
        ]
    );
    // A required field is still required, and named in the variant's terms.
    let e = de_err::<Step>(&format!("{ext}Disc"));
    assert_eq!(
        e.to_string(),
        "test.ron:2:1: missing field `radius` in `Disc`"
    );
    // A bare variant holding a plain value still needs it.
    let e = de_err::<Step>(&format!("{ext}Speed"));
    assert_eq!(e.to_string(), "test.ron:2:1: variant `Speed` needs a value");
    // Unknown fields are reported in the variant the user wrote, not the inner type.
    let e = de_err::<Step>(&format!("{ext}Disc(radus: 0.2)"));
    assert_eq!(
        e.to_string(),
        "test.ron:2:6: unknown field `radus` in `Disc`"
    );
}

// ---------------------------------------------------------------- Spanned, find

#[test]
fn spanned_captures_the_value_span() {
    #[derive(Debug, Deserialize)]
    struct Params {
        m: Spanned<f64>,
        name: Spanned<String>,
        wheel: Spanned<Wheel>,
        limit: Option<Spanned<f64>>,
    }
    let text = "(\n  m: -3.5,\n  name: \"keo\",\n  wheel: (radius: 1),\n  limit: Some(2),\n)";
    let p: Params = from_str("t", text).unwrap();
    assert_eq!(*p.m, -3.5);
    assert_eq!(text_of(text, p.m.span()), "-3.5");
    assert_eq!(text_of(text, p.name.span()), "\"keo\"");
    assert_eq!(text_of(text, p.wheel.span()), "(radius: 1)");
    assert_eq!(p.wheel.get().radius, 1.0);
    let limit = p.limit.unwrap();
    assert_eq!(text_of(text, limit.span()), "2");

    // A semantic error at the span names line 2, column 6.
    let f = file(text);
    let d = Diagnostic::at(&f, p.m.span(), "mass must be positive")
        .with_help("the thesis' Keo weighs 12.5 kg");
    assert_eq!(d.to_string(), "test.ron:2:6: mass must be positive");
    assert_eq!(d.kind(), DiagnosticKind::Semantic);
}

#[test]
fn spanned_fails_cleanly_with_another_deserializer() {
    let r: Result<Spanned<f64>, _> = ron::from_str("1.0");
    assert!(r.is_err());
}

#[test]
fn find_by_dotted_path() {
    let text =
        "(params: (m: Some(Mass(value: 3.0))), steps: [Go(1), Stop], table: {\"k\": 5, 7: 8})";
    let node = parse_ok(text);
    assert_eq!(
        node.find("params.m.value").map(|s| text_of(text, s)),
        Some("3.0")
    );
    assert_eq!(node.find("steps.1").map(|s| text_of(text, s)), Some("Stop"));
    assert_eq!(node.find("steps.0.0").map(|s| text_of(text, s)), Some("1"));
    assert_eq!(node.find("table.k").map(|s| text_of(text, s)), Some("5"));
    assert_eq!(node.find("table.7").map(|s| text_of(text, s)), Some("8"));
    assert_eq!(node.find("params.x"), None);
    assert_eq!(node.find("steps.9"), None);
    assert_eq!(
        node.find_field_name("params.m").map(|s| text_of(text, s)),
        Some("m")
    );
    assert_eq!(node.find(""), Some(node.span.clone()));
}

// ---------------------------------------------------------------- diagnostics

#[test]
fn crlf_line_endings() {
    // Windows line endings: `\r` is whitespace, and not part of the reported line.
    let text = "(\r\n  a: 1,\r\n  b: x\r\n)";
    let e = de_err::<BTreeMap<String, u8>>(text);
    assert!(e.message().contains("map"), "{e}");
    let e = parse_err("(\r\n  a: 1\r\n  b: 2)");
    assert_eq!(e.line_col(), Some((3, 3)));
    assert_eq!(file(text).line_text(2), Some("  a: 1,"));
}

#[test]
fn spans_inside_characters_are_widened() {
    let f = file("αβ");
    // Byte 1 is inside `α`: the span covers the whole character.
    let d = Diagnostic::at(&f, 1..1, "x").with_note(3..3, "y");
    assert_eq!(d.span(), Some(0..2));
    let d = Diagnostic::at(&f, 1..3, "x");
    assert_eq!(d.span(), Some(0..4));
    let d = Diagnostic::at(&f, 10..20, "x");
    assert_eq!(d.span(), Some(4..4));
}

#[test]
fn line_col_is_one_based_and_counts_characters() {
    let f = file("ab\nαβγ\n\nx");
    assert_eq!(f.line_col(0), (1, 1));
    assert_eq!(f.line_col(2), (1, 3)); // the line break itself
    assert_eq!(f.line_col(3), (2, 1));
    assert_eq!(f.line_col(5), (2, 2)); // `β` starts at byte 5
    assert_eq!(f.line_col(6), (2, 2)); // inside `β`: that character
    assert_eq!(f.line_col(10), (3, 1));
    assert_eq!(f.line_col(11), (4, 1));
    assert_eq!(f.line_col(1000), (4, 2)); // past the end: the end
    assert_eq!(f.line_text(2), Some("αβγ"));
    assert_eq!(f.line_text(5), None);
}

#[test]
fn miette_renders_the_source_line_and_help() {
    let e = de_err::<Robot>(&ROBOT.replace("mass: 12", "mass: \"heavy\""));
    let mut out = String::new();
    miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor())
        .render_report(&mut out, &e)
        .unwrap();
    assert!(out.contains("test.ron:3:11"), "{out}");
    assert!(out.contains("mass: \"heavy\","), "{out}");
    assert!(out.contains("ron::type"), "{out}");
}

#[test]
fn diagnostics_are_sorted_by_position_and_related() {
    let f = file("(a: 1,\n b: 2,\n c: 3)");
    let mut all = Diagnostics::new();
    // Byte 15 is `c` on line 3 (line 3 starts at byte 14).
    all.push(Diagnostic::at(&f, 15..16, "third"));
    all.push(Diagnostic::at(&f, 1..2, "first"));
    all.push(Diagnostic::at(&f, 8..9, "second"));
    assert_eq!(
        all.to_lines(),
        "test.ron:1:2: first\ntest.ron:2:2: second\ntest.ron:3:2: third"
    );
    assert_eq!(all.to_string(), all.to_lines());
    assert!(all.has_errors());
    let warning = Diagnostic::at(&f, 1..2, "unused").with_severity(miette::Severity::Warning);
    assert!(!Diagnostics::from(warning.clone()).has_errors());
    assert_eq!(
        miette::Diagnostic::severity(&warning),
        Some(miette::Severity::Warning)
    );
    let related = miette::Diagnostic::related(&all).map(|r| r.count());
    assert_eq!(related, Some(3));
    assert!(Diagnostics::new().into_result().is_ok());
}

#[test]
fn unreadable_file_is_a_diagnostic() {
    let e = load_file::<Robot>("/nonexistent/keo.ron").unwrap_err();
    assert_eq!(e.kind(), DiagnosticKind::Io);
    assert!(
        e.to_string()
            .starts_with("/nonexistent/keo.ron: cannot read the file")
    );
}

#[test]
fn load_file_reads_from_disk() {
    let dir = std::env::temp_dir().join(format!("draisine-source-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("robot.ron");
    std::fs::write(&path, ROBOT).unwrap();
    let (robot, f) = load_file::<Robot>(&path).unwrap();
    assert_eq!(robot.mass, 12.0);
    assert_eq!(f.name(), path.display().to_string());
    std::fs::write(&path, b"(name: \"\xff\")").unwrap();
    let e = load_file::<Robot>(&path).unwrap_err();
    assert_eq!(e.line_col(), Some((1, 9)));
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------- round trip with ron

fn round_trip<T>(value: &T)
where
    T: Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let compact = ron::to_string(value).unwrap();
    let back: T = from_str("compact", compact.clone()).unwrap_or_else(|e| panic!("{e}\n{compact}"));
    assert_eq!(&back, value, "{compact}");
    let pretty_config = ron::ser::PrettyConfig::new()
        .struct_names(true)
        .extensions(ron::extensions::Extensions::IMPLICIT_SOME);
    let pretty = ron::ser::to_string_pretty(value, pretty_config).unwrap();
    let back: T = from_str("pretty", pretty.clone()).unwrap_or_else(|e| panic!("{e}\n{pretty}"));
    assert_eq!(&back, value, "{pretty}");
}

#[test]
fn round_trips_ron_writer_output() {
    round_trip(&Robot {
        name: "Keo \"the bike\"\n\tα\u{7f}".into(),
        mass: 12.5,
        wheel: Wheel {
            radius: 0.1,
            spokes: 36,
        },
        mode: Mode::Shift(-1e-9, 1e300),
        tags: vec!["a".into(), String::new()],
        limit: None,
    });
    round_trip(&vec![
        Mode::Idle,
        Mode::Hold(f64::INFINITY),
        Mode::Balance { gain: -0.0 },
    ]);
    let mut map = BTreeMap::new();
    map.insert("x".to_string(), (1u64, Some('q'), i64::MIN));
    map.insert("y".to_string(), (u64::MAX, None, 0));
    round_trip(&map);
    round_trip(&(Some(Some(3u8)), (), vec![vec![1.5f32]], 'x', true));
}

// ---------------------------------------------------------------- never panic

mod never_panic {
    use proptest::prelude::*;

    use super::*;

    /// Renders through miette, which slices the source at our spans: a bad span would
    /// panic there.
    fn render(result: Result<impl Sized, Diagnostic>) {
        if let Err(d) = result {
            let mut out = String::new();
            let handler = miette::GraphicalReportHandler::new_themed(
                miette::GraphicalTheme::unicode_nocolor(),
            );
            handler
                .render_report(&mut out, &d)
                .expect("rendering to a String cannot fail");
            // (The text is wrapped to the terminal width, so only its presence is checked.)
            assert!(!out.is_empty());
        }
    }

    fn check(text: &str) {
        let f = SourceFile::new("fuzz.ron", text);
        match parse(&f) {
            Ok(node) => {
                render(from_node::<Robot>(&node, &f));
                render(from_node::<Vec<Mode>>(&node, &f));
                render(from_node::<BTreeMap<String, f64>>(&node, &f));
                let _ = node.find("wheel.radius");
            }
            Err(d) => render(Err::<(), _>(d)),
        }
        let _ = Extensions::of(&f);
    }

    /// Pieces of RON, so that random sequences reach deep into the parser.
    const TOKENS: &[&str] = &[
        "(",
        ")",
        "[",
        "]",
        "{",
        "}",
        ",",
        ":",
        " ",
        "\n",
        "Some",
        "None",
        "Robot",
        "Wheel",
        "radius",
        "mass",
        "name",
        "mode",
        "Balance",
        "Shift",
        "Idle",
        "gain",
        "1",
        "-2.5",
        "0x1F",
        "1e3",
        "inf",
        "NaN",
        "\"s\"",
        "r#\"raw\"#",
        "'c'",
        "b\"b\"",
        "true",
        "//c\n",
        "/*",
        "*/",
        "#![enable(implicit_some)]",
        "#![enable(unwrap_variant_newtypes)]",
        "#![enable(unwrap_newtypes)]",
        "()",
        "\"",
        "'",
        "r#",
        "\\",
        "_",
        "+",
        "-",
        ".",
        "e",
        "u8",
        "f32",
        "\u{3b1}",
        "α",
        "tags",
        "limit",
        "spokes",
        "wheel",
    ];

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct Wide {
        #[serde(default)]
        mass: Option<Spanned<f64>>,
        #[serde(default)]
        name: Option<String>,
        #[serde(flatten)]
        rest: BTreeMap<String, Loose>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(untagged)]
    #[allow(dead_code)]
    enum Loose {
        Mode(Mode),
        Num(f64),
        Text(String),
        List(Vec<Loose>),
        Wheel(Wheel),
    }

    fn check_more(text: &str) {
        check(text);
        let f = SourceFile::new("fuzz.ron", text);
        if let Ok(node) = parse(&f) {
            render(from_node::<Wide>(&node, &f));
            render(from_node::<Vec<Loose>>(&node, &f));
            render(from_node::<Option<(Spanned<Mode>, Option<char>, Vec<u8>)>>(
                &node, &f,
            ));
            render(Err::<(), _>(
                Diagnostic::at_path(&f, &node, "a.0.b", "probe").with_note(1..2, "note"),
            ));
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(cases(512)))]

        #[test]
        fn random_token_sequences(picks in proptest::collection::vec(0usize..TOKENS.len(), 0..60)) {
            let text: String = picks.into_iter().map(|i| TOKENS[i]).collect();
            check_more(&text);
        }

        #[test]
        fn random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            check(&String::from_utf8_lossy(&bytes));
        }

        #[test]
        fn mutations_of_a_valid_document(
            edits in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..4, any::<char>()), 1..6)
        ) {
            let mut text: Vec<char> = format!("#![enable(implicit_some)]\n{ROBOT}").chars().collect();
            for (at, op, c) in edits {
                let i = at.index(text.len() + 1);
                match op {
                    0 => text.insert(i, c),
                    1 if i < text.len() => { text.remove(i); }
                    2 if i < text.len() => text[i] = c,
                    // Insert a structural character, the most likely to upset a parser.
                    _ => text.insert(i, ['(', ')', '[', ']', '{', '}', ',', ':', '"', '\'', '/', '*', '#', 'r'][usize::from(c as u8) % 14]),
                }
            }
            let text: String = text.into_iter().collect();
            check(&text);
        }
    }
}

// ---------------------------------------------------------------- agreement with ron

mod agree_with_ron {
    use proptest::prelude::*;

    use super::*;

    #[derive(Debug, Deserialize, Serialize, PartialEq, Clone)]
    struct Meters(f64);

    #[derive(Debug, Deserialize, Serialize, PartialEq, Clone)]
    struct Doc {
        robot: Robot,
        pairs: Vec<(i32, char)>,
        table: BTreeMap<String, Option<Meters>>,
        unit: (),
        flags: Vec<bool>,
        bytes: Vec<u8>,
        nested: Option<Option<u16>>,
        modes: Vec<Mode>,
    }

    fn sample() -> Doc {
        let mut table = BTreeMap::new();
        table.insert("a b".to_string(), Some(Meters(-1.5e-3)));
        table.insert("ü".to_string(), None);
        Doc {
            robot: Robot {
                name: "Keo \"2010\"\n".into(),
                mass: 12.5,
                wheel: Wheel {
                    radius: 0.25,
                    spokes: 32,
                },
                mode: Mode::Balance { gain: 3.0 },
                tags: vec!["x".into()],
                limit: Some(0.5),
            },
            pairs: vec![(-1, 'α'), (7, '\'')],
            table,
            unit: (),
            flags: vec![true, false],
            bytes: vec![0, 255],
            nested: Some(None),
            modes: vec![Mode::Idle, Mode::Shift(1.0, -2.0), Mode::Hold(0.0)],
        }
    }

    /// Written by `ron`, in compact and pretty form.
    fn documents() -> Vec<String> {
        let doc = sample();
        vec![
            ron::to_string(&doc).unwrap(),
            ron::ser::to_string_pretty(&doc, ron::ser::PrettyConfig::new().struct_names(true))
                .unwrap(),
        ]
    }

    fn mutate(text: &str, edits: &[(prop::sample::Index, u8, char)]) -> String {
        let mut chars: Vec<char> = text.chars().collect();
        for (at, op, c) in edits {
            let i = at.index(chars.len() + 1);
            match op {
                0 => chars.insert(i, *c),
                1 if i < chars.len() => {
                    chars.remove(i);
                }
                2 if i < chars.len() => chars[i] = *c,
                _ => {
                    let pick = ['(', ')', ',', ' ', '1', '-', '.', 'e', '"', 'S', '/', '_'];
                    chars.insert(i, pick[usize::from(*c as u8) % pick.len()]);
                }
            }
        }
        chars.into_iter().collect()
    }

    /// A mission-like document: newtype variants around structs and optional fields,
    /// written with the extensions the mission loader enables.
    #[derive(Debug, Deserialize, Serialize, PartialEq, Clone)]
    enum Step {
        Straight(Straight),
        Turn(Turn),
        Wait(f64),
        Stop,
    }

    #[derive(Debug, Deserialize, Serialize, PartialEq, Clone)]
    struct Straight {
        length: f64,
        speed: Option<f64>,
        name: Option<String>,
    }

    #[derive(Debug, Deserialize, Serialize, PartialEq, Clone)]
    struct Turn {
        radius: f64,
        angle_deg: f64,
        mode: Option<Mode>,
    }

    #[derive(Debug, Deserialize, Serialize, PartialEq, Clone)]
    struct Plan {
        name: Option<String>,
        steps: Vec<Step>,
        limit: Option<Option<u8>>,
        wheel: Option<Wheel>,
    }

    fn plan() -> Plan {
        Plan {
            name: Some("tour".into()),
            steps: vec![
                Step::Straight(Straight {
                    length: 5.0,
                    speed: Some(1.5),
                    name: None,
                }),
                Step::Turn(Turn {
                    radius: 2.0,
                    angle_deg: -90.0,
                    mode: Some(Mode::Shift(0.1, 0.2)),
                }),
                Step::Wait(0.5),
                Step::Stop,
            ],
            limit: Some(Some(3)),
            wheel: Some(Wheel {
                radius: 0.3,
                spokes: 1,
            }),
        }
    }

    fn plan_document() -> String {
        let exts = ron::extensions::Extensions::IMPLICIT_SOME
            | ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES;
        ron::ser::to_string_pretty(&plan(), ron::ser::PrettyConfig::new().extensions(exts)).unwrap()
    }

    #[test]
    fn ron_written_documents_with_extensions_read_back() {
        let text = plan_document();
        assert!(text.contains("Straight(\n"), "{text}");
        let ours: Plan = from_str("t", text.clone()).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(ours, plan());
    }

    #[test]
    fn ron_written_documents_read_back() {
        for text in documents() {
            let ours: Doc = from_str("t", text.clone()).unwrap_or_else(|e| panic!("{e}\n{text}"));
            assert_eq!(ours, sample());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(cases(1000)))]

        /// Whatever `ron` reads from a mutated document, we read the same value from.
        #[test]
        fn accepts_what_ron_accepts(
            pretty in any::<bool>(),
            edits in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..4, any::<char>()), 1..4)
        ) {
            let docs = documents();
            let text = mutate(&docs[usize::from(pretty)], &edits);
            if let Ok(theirs) = ron::from_str::<Doc>(&text) {
                let ours = from_str::<Doc>("t", text.clone());
                prop_assert!(ours.is_ok(), "ron reads it, we do not: {}\n{text}", ours.unwrap_err());
                // Compare as written by ron, so that NaN equals NaN.
                let ours = ron::to_string(&ours.unwrap()).unwrap();
                prop_assert_eq!(ours, ron::to_string(&theirs).unwrap(), "{}", text);
            }
        }

        /// The same with `implicit_some` and `unwrap_variant_newtypes`.
        #[test]
        fn accepts_what_ron_accepts_with_extensions(
            edits in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..4, any::<char>()), 1..4)
        ) {
            let text = mutate(&plan_document(), &edits);
            if let Ok(theirs) = ron::from_str::<Plan>(&text) {
                let ours = from_str::<Plan>("t", text.clone());
                prop_assert!(ours.is_ok(), "ron reads it, we do not: {}\n{text}", ours.unwrap_err());
                let ours = ron::to_string(&ours.unwrap()).unwrap();
                prop_assert_eq!(ours, ron::to_string(&theirs).unwrap(), "{}", text);
            }
        }

        /// Strings, chars and floats of any kind survive ron's writer and our reader.
        #[test]
        fn round_trips_any_scalar(s in any::<String>(), c in any::<char>(), x in any::<f64>(), i in any::<i64>(), u in any::<u64>()) {
            let value = (s, c, x, i, u);
            let text = ron::to_string(&value).unwrap();
            let back: (String, char, f64, i64, u64) = from_str("t", text.clone())
                .map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
            prop_assert_eq!(&back.0, &value.0);
            prop_assert_eq!(back.1, value.1);
            prop_assert_eq!(back.2.to_bits(), value.2.to_bits(), "{}", text);
            prop_assert_eq!(back.3, value.3);
            prop_assert_eq!(back.4, value.4);
        }
    }
}

// ---------------------------------------------------------------- later additions

#[test]
fn at_path_points_at_the_value_or_its_nearest_written_parent() {
    let text = "(\n  params: (m: (value: -1.0)),\n)";
    let f = file(text);
    let root = parse(&f).unwrap();
    // `-1.0` is at line 2, column 23.
    let d = Diagnostic::at_path(&f, &root, "params.m.value", "mass must be positive");
    assert_eq!(d.to_string(), "test.ron:2:23: mass must be positive");
    assert_eq!(d.label(), None);
    // `range` is not written: the struct `(value: -1.0)` holding it (column 15) is.
    let d = Diagnostic::at_path(&f, &root, "params.m.range", "range too wide");
    assert_eq!(d.line_col(), Some((2, 15)));
    assert_eq!(
        d.label(),
        Some("`range` is not written here (default used)")
    );
    let (node, matched) = root.find_nearest("params.x.y");
    assert_eq!(
        (text_of(text, node.span.clone()), matched),
        ("(m: (value: -1.0))", 1)
    );
}

#[test]
fn internally_tagged_and_adjacently_tagged_enums() {
    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(tag = "kind")]
    enum Step {
        Go { speed: f64 },
        Stop,
    }
    let steps: Vec<Step> = from_str("t", "[(kind: \"Go\", speed: 2), (kind: \"Stop\")]").unwrap();
    assert_eq!(steps, [Step::Go { speed: 2.0 }, Step::Stop]);

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(tag = "t", content = "c")]
    enum Adj {
        A(u8),
    }
    // As in ron, an adjacent tag is written as a bare variant name, not a string.
    let a: Adj = from_str("t", "(t: A, c: 3)").unwrap();
    assert_eq!(a, Adj::A(3));
    assert_eq!(ron::from_str::<Adj>("(t: A, c: 3)").ok(), Some(Adj::A(3)));
    assert!(ron::from_str::<Adj>("(t: \"A\", c: 3)").is_err());
    let e = de_err::<Adj>("(t: \"A\", c: 3)");
    assert_eq!(e.help_text(), Some("write the variant without quotes: `A`"));
}

#[test]
fn errors_are_send_sync_and_std_errors() {
    fn assert_traits<T: Send + Sync + std::error::Error + miette::Diagnostic + 'static>() {}
    assert_traits::<Diagnostic>();
    assert_traits::<Diagnostics>();
}

#[test]
fn type_errors_say_what_was_found_with_help() {
    // An unquoted word where text is expected (column 8).
    let e = de_err::<Robot>(&ROBOT.replace("\"Keo\"", "Keo"));
    assert_eq!(
        e.to_string(),
        "test.ron:2:11: expected a string in double quotes, found the identifier `Keo`"
    );
    assert!(e.help_text().unwrap().contains("quote it"));
    // A list where a struct is expected.
    let e = de_err::<Wheel>("[0.1]");
    assert!(
        e.message()
            .starts_with("expected struct `Wheel`, found a list"),
        "{e}"
    );
    assert!(e.help_text().unwrap().contains("Wheel(radius: ...)"));
    // A float where an integer is expected.
    let e = de_err::<Wheel>("(radius: 1, spokes: 2.5)");
    assert_eq!(e.message(), "expected an integer, found the number 2.5");
    // A tuple where a list is expected.
    let e = de_err::<Vec<u8>>("(1, 2)");
    assert!(e.help_text().unwrap().contains("square brackets"));
}

#[test]
fn seeds_and_the_public_deserializer() {
    use serde::de::DeserializeSeed;

    /// A seed that reads a list of names and checks each against a registry, as the
    /// mission compiler does with behaviour names.
    struct Known<'r>(&'r [&'r str]);
    impl<'de> DeserializeSeed<'de> for Known<'_> {
        type Value = Vec<Spanned<String>>;
        fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
            let names = Vec::<Spanned<String>>::deserialize(d)?;
            match names.iter().find(|n| !self.0.contains(&n.as_str())) {
                Some(unknown) => Err(serde::de::Error::custom(format!(
                    "no behaviour `{}`",
                    **unknown
                ))),
                None => Ok(names),
            }
        }
    }
    let text = "[\"balance\", \"track\"]";
    let f = file(text);
    let node = parse(&f).unwrap();
    let names = seed_from_node(Known(&["balance", "track"]), &node, &f).unwrap();
    assert_eq!(text_of(text, names[1].span()), "\"track\"");
    // The seed's own error has no position: it is placed at the node it started from.
    let e = seed_from_node(Known(&["balance"]), &node, &f).unwrap_err();
    assert_eq!(e.to_string(), "test.ron:1:1: no behaviour `track`");

    let de = NodeDeserializer::new(&node, &f, Extensions::default());
    let e = Wheel::deserialize(de)
        .unwrap_err()
        .into_diagnostic(&f, &node);
    assert_eq!(e.kind(), DiagnosticKind::Type);
}
