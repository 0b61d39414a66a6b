//! Guard expressions: `"abs(roll) > 8 deg for 50 ms"`, `"distance > 12 m"`,
//! `"segment_done"`, `"time_in_mode > 3 s and abs(path_error) < 0.2 m"`.
//!
//! ```text
//! guard      := expr [ "for" quantity ]          dwell: the expression must hold that long
//! expr       := and { "or" and }
//! and        := not { "and" not }
//! not        := "not" not | compare
//! compare    := sum [ ("<" | "<=" | ">" | ">=" | "==" | "!=") sum ]
//! sum        := product { ("+" | "-") product }
//! product    := unary { ("*" | "/") unary }
//! unary      := "-" unary | atom
//! atom       := number [unit] | signal | "abs" "(" expr ")" | "(" expr ")" | "true" | "false"
//! ```
//! Every number carries its unit and is converted to SI when parsed; the type checker
//! insists that both sides of a comparison (and of `+`/`-`) have the same dimension and
//! that `and`/`or`/`not` combine conditions. A bare `0` matches any dimension.
//!
//! A checked guard compiles to a flat postfix program ([`CompiledGuard`]) that is
//! evaluated on a fixed-size stack: no allocation when it runs.
//!
//! [`Guard::can_hold`] decides, conservatively, whether a guard can ever hold given the
//! signals' physical ranges (`abs(roll) < 0 deg`, `speed > 2 m/s and speed < 1 m/s`).

use super::signals::{Signal, SignalKind, SignalValues};
use super::units::{self, Dim};

/// A byte range inside the guard's text.
pub type Span = std::ops::Range<usize>;

/// Why a guard's text was rejected. `span` is a byte range into the text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct GuardError {
    /// What was wrong and what was expected.
    pub message: String,
    /// Where, in bytes from the start of the guard text.
    pub span: Span,
}

fn err<T>(message: impl Into<String>, span: Span) -> Result<T, GuardError> {
    Err(GuardError {
        message: message.into(),
        span,
    })
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num { si: f64, dim: Dim, text: String },
    Ident(String),
    LParen,
    RParen,
    Op(&'static str),
    End,
}

fn lex(text: &str) -> Result<Vec<(Tok, Span)>, GuardError> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let rest = &text[i..];
        let Some(c) = rest.chars().next() else { break };
        if c.is_whitespace() {
            i += c.len_utf8();
            continue;
        }
        let n = units::number_len(rest);
        if n > 0 {
            let value: f64 = rest[..n].parse().map_err(|_| GuardError {
                message: format!("`{}` is not a number", &rest[..n]),
                span: i..i + n,
            })?;
            let mut j = i + n;
            let ws = text[j..].len() - text[j..].trim_start().len();
            let (mut si, mut dim) = (value, Dim::NONE);
            let after = &text[j + ws..];
            if let Some((u, len)) = units::match_unit(after) {
                si = value * u.scale;
                dim = u.dim;
                j += ws + len;
            } else {
                let word: String = after
                    .chars()
                    .take_while(|c| c.is_alphabetic() || *c == '_' || *c == '/' || *c == '^')
                    .collect();
                if !word.is_empty() && !matches!(word.as_str(), "and" | "or" | "not" | "for") {
                    let start = j + ws;
                    return err(
                        format!(
                            "unknown unit `{word}` after {}; expected one of: {}",
                            &rest[..n],
                            units::UNITS
                                .iter()
                                .map(|u| u.name)
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                        start..start + word.len(),
                    );
                }
            }
            out.push((
                Tok::Num {
                    si,
                    dim,
                    text: text[i..j].to_string(),
                },
                i..j,
            ));
            i = j;
            continue;
        }
        if c.is_alphabetic() || c == '_' {
            let len: usize = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .map(char::len_utf8)
                .sum();
            out.push((Tok::Ident(rest[..len].to_string()), i..i + len));
            i += len;
            continue;
        }
        let two = ["<=", ">=", "==", "!=", "&&", "||"];
        if let Some(op) = two.iter().find(|o| rest.starts_with(**o)) {
            let op: &'static str = match *op {
                "&&" => "and",
                "||" => "or",
                o => o,
            };
            out.push((Tok::Op(op), i..i + 2));
            i += 2;
            continue;
        }
        let tok = match c {
            '(' => Tok::LParen,
            ')' => Tok::RParen,
            '<' => Tok::Op("<"),
            '>' => Tok::Op(">"),
            '+' => Tok::Op("+"),
            '-' => Tok::Op("-"),
            '*' => Tok::Op("*"),
            '/' => Tok::Op("/"),
            '!' => Tok::Op("not"),
            '=' => return err("`=` is not a comparison; write `==`", i..i + 1),
            _ => return err(format!("unexpected character `{c}`"), i..i + c.len_utf8()),
        };
        out.push((tok, i..i + c.len_utf8()));
        i += c.len_utf8();
    }
    out.push((Tok::End, text.len()..text.len()));
    Ok(out)
}

/// Comparison operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cmp {
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `==`
    Eq,
    /// `!=`
    Ne,
}

impl Cmp {
    fn negate(self) -> Cmp {
        match self {
            Cmp::Lt => Cmp::Ge,
            Cmp::Le => Cmp::Gt,
            Cmp::Gt => Cmp::Le,
            Cmp::Ge => Cmp::Lt,
            Cmp::Eq => Cmp::Ne,
            Cmp::Ne => Cmp::Eq,
        }
    }
    fn flip(self) -> Cmp {
        match self {
            Cmp::Lt => Cmp::Gt,
            Cmp::Le => Cmp::Ge,
            Cmp::Gt => Cmp::Lt,
            Cmp::Ge => Cmp::Le,
            c => c,
        }
    }
    fn symbol(self) -> &'static str {
        match self {
            Cmp::Lt => "<",
            Cmp::Le => "<=",
            Cmp::Gt => ">",
            Cmp::Ge => ">=",
            Cmp::Eq => "==",
            Cmp::Ne => "!=",
        }
    }
}

/// Arithmetic operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arith {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
}

/// A parsed guard expression (numbers already in SI).
#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    /// A number in SI with its dimension.
    Num(f64, Dim),
    /// A signal.
    Signal(Signal),
    /// `true` or `false`.
    Bool(bool),
    /// `abs(e)`.
    Abs(Box<Expr>),
    /// `-e`.
    Neg(Box<Expr>),
    /// `a op b`.
    Arith(Arith, Box<Expr>, Box<Expr>),
    /// `a cmp b`.
    Compare(Cmp, Box<Expr>, Box<Expr>),
    /// `not e`.
    Not(Box<Expr>),
    /// `a and b`.
    And(Box<Expr>, Box<Expr>),
    /// `a or b`.
    Or(Box<Expr>, Box<Expr>),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Ty {
    Bool,
    Num(Dim, bool),
}

/// How deep a guard may nest parentheses, `abs(...)`, `not` and unary `-`: the
/// evaluation stack's depth ([`STACK`]), which a deeper guard could not be compiled for
/// anyway. The parser recurses once per level, so without a bound 5,000 `(` overflowed
/// the thread's stack.
pub const MAX_NESTING: usize = STACK;

/// How many tokens a guard may have: a chain of `and`/`or`/`+` builds a tree as deep as
/// it is long, which every later pass walks recursively. A condition a person writes has
/// a few tens.
pub const MAX_TOKENS: usize = 1024;

struct Parser<'a> {
    toks: Vec<(Tok, Span)>,
    pos: usize,
    text: &'a str,
    /// Levels of nesting entered ([`MAX_NESTING`]).
    depth: usize,
}

impl Parser<'_> {
    /// Enter one level of nesting at `span` (refused past [`MAX_NESTING`]); the caller
    /// leaves it with `self.depth -= 1`.
    fn enter(&mut self, span: Span) -> Result<(), GuardError> {
        if self.depth >= MAX_NESTING {
            return err(
                format!(
                    "the guard nests deeper than {MAX_NESTING} levels here (parentheses, \
                     `abs`, `not` and `-` inside one another)"
                ),
                span,
            );
        }
        self.depth += 1;
        Ok(())
    }
    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }
    fn span(&self) -> Span {
        self.toks[self.pos].1.clone()
    }
    fn bump(&mut self) -> (Tok, Span) {
        let t = self.toks[self.pos].clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }
    fn is_word(&self, w: &str) -> bool {
        matches!(self.peek(), Tok::Ident(s) if s == w)
            || matches!(self.peek(), Tok::Op(o) if *o == w)
    }
    fn describe(&self) -> String {
        match self.peek() {
            Tok::End => "the end of the guard".to_string(),
            _ => format!("`{}`", &self.text[self.span()]),
        }
    }

    fn expr(&mut self) -> Result<(Expr, Ty, Span), GuardError> {
        let mut l = self.and()?;
        while self.is_word("or") {
            self.bump();
            let r = self.and()?;
            l = self.logic(l, r, true)?;
        }
        Ok(l)
    }
    fn and(&mut self) -> Result<(Expr, Ty, Span), GuardError> {
        let mut l = self.not()?;
        while self.is_word("and") {
            self.bump();
            let r = self.not()?;
            l = self.logic(l, r, false)?;
        }
        Ok(l)
    }
    fn logic(
        &self,
        l: (Expr, Ty, Span),
        r: (Expr, Ty, Span),
        or: bool,
    ) -> Result<(Expr, Ty, Span), GuardError> {
        let word = if or { "or" } else { "and" };
        for side in [&l, &r] {
            if side.1 != Ty::Bool {
                return err(
                    format!(
                        "`{}` is a number, but `{word}` combines conditions (write a comparison such as `{} > ...`)",
                        &self.text[side.2.clone()],
                        &self.text[side.2.clone()]
                    ),
                    side.2.clone(),
                );
            }
        }
        let span = l.2.start..r.2.end;
        let e = if or {
            Expr::Or(Box::new(l.0), Box::new(r.0))
        } else {
            Expr::And(Box::new(l.0), Box::new(r.0))
        };
        Ok((e, Ty::Bool, span))
    }
    fn not(&mut self) -> Result<(Expr, Ty, Span), GuardError> {
        if self.is_word("not") {
            let (_, at) = self.bump();
            let start = at.start;
            self.enter(at)?;
            let (e, ty, s) = self.not()?;
            self.depth -= 1;
            if ty != Ty::Bool {
                return err(
                    format!(
                        "`not` needs a condition, but `{}` is a number",
                        &self.text[s.clone()]
                    ),
                    s,
                );
            }
            return Ok((Expr::Not(Box::new(e)), Ty::Bool, start..s.end));
        }
        self.compare()
    }
    fn compare(&mut self) -> Result<(Expr, Ty, Span), GuardError> {
        let l = self.sum()?;
        let cmp = match self.peek() {
            Tok::Op("<") => Cmp::Lt,
            Tok::Op("<=") => Cmp::Le,
            Tok::Op(">") => Cmp::Gt,
            Tok::Op(">=") => Cmp::Ge,
            Tok::Op("==") => Cmp::Eq,
            Tok::Op("!=") => Cmp::Ne,
            _ => return Ok(l),
        };
        let op_span = self.bump().1;
        let r = self.sum()?;
        let (ld, lz) = self.number(&l, cmp.symbol())?;
        let (rd, rz) = self.number(&r, cmp.symbol())?;
        if ld != rd && !(lz || rz) {
            return err(
                format!(
                    "cannot compare `{}` ({ld}) with `{}` ({rd}); write both sides in the same kind of unit",
                    &self.text[l.2.clone()],
                    &self.text[r.2.clone()]
                ),
                if r.1 == Ty::Num(rd, rz) && matches!(r.0, Expr::Num(..)) {
                    r.2.clone()
                } else {
                    op_span
                },
            );
        }
        let span = l.2.start..r.2.end;
        Ok((
            Expr::Compare(cmp, Box::new(l.0), Box::new(r.0)),
            Ty::Bool,
            span,
        ))
    }
    fn number(&self, side: &(Expr, Ty, Span), op: &str) -> Result<(Dim, bool), GuardError> {
        match side.1 {
            Ty::Num(d, z) => Ok((d, z)),
            Ty::Bool => err(
                format!(
                    "`{}` is a condition, not a number; `{op}` compares numbers",
                    &self.text[side.2.clone()]
                ),
                side.2.clone(),
            ),
        }
    }
    fn sum(&mut self) -> Result<(Expr, Ty, Span), GuardError> {
        let mut l = self.product()?;
        loop {
            let op = match self.peek() {
                Tok::Op("+") => Arith::Add,
                Tok::Op("-") => Arith::Sub,
                _ => return Ok(l),
            };
            let sym = if op == Arith::Add { "+" } else { "-" };
            self.bump();
            let r = self.product()?;
            let (ld, lz) = self.number(&l, sym)?;
            let (rd, rz) = self.number(&r, sym)?;
            if ld != rd && !(lz || rz) {
                return err(
                    format!(
                        "cannot {} {ld} and {rd}",
                        if op == Arith::Add { "add" } else { "subtract" }
                    ),
                    l.2.start..r.2.end,
                );
            }
            let d = if lz { rd } else { ld };
            let span = l.2.start..r.2.end;
            l = (
                Expr::Arith(op, Box::new(l.0), Box::new(r.0)),
                Ty::Num(d, lz && rz),
                span,
            );
        }
    }
    fn product(&mut self) -> Result<(Expr, Ty, Span), GuardError> {
        let mut l = self.unary()?;
        loop {
            let op = match self.peek() {
                Tok::Op("*") => Arith::Mul,
                Tok::Op("/") => Arith::Div,
                _ => return Ok(l),
            };
            let sym = if op == Arith::Mul { "*" } else { "/" };
            self.bump();
            let r = self.unary()?;
            let (ld, _) = self.number(&l, sym)?;
            let (rd, _) = self.number(&r, sym)?;
            let d = if op == Arith::Mul {
                ld.times(rd)
            } else {
                ld.per(rd)
            };
            let span = l.2.start..r.2.end;
            l = (
                Expr::Arith(op, Box::new(l.0), Box::new(r.0)),
                Ty::Num(d, false),
                span,
            );
        }
    }
    fn unary(&mut self) -> Result<(Expr, Ty, Span), GuardError> {
        if matches!(self.peek(), Tok::Op("-")) {
            let (_, at) = self.bump();
            let start = at.start;
            self.enter(at)?;
            let (e, ty, s) = self.unary()?;
            self.depth -= 1;
            let (d, z) = self.number(&(e.clone(), ty, s.clone()), "-")?;
            let e = match e {
                Expr::Num(v, d) => Expr::Num(-v, d),
                e => Expr::Neg(Box::new(e)),
            };
            return Ok((e, Ty::Num(d, z), start..s.end));
        }
        self.atom()
    }
    fn atom(&mut self) -> Result<(Expr, Ty, Span), GuardError> {
        let (tok, span) = self.bump();
        match tok {
            Tok::Num { si, dim, .. } => {
                let zero = dim == Dim::NONE && si == 0.0;
                Ok((Expr::Num(si, dim), Ty::Num(dim, zero), span))
            }
            Tok::LParen => {
                self.enter(span.clone())?;
                let (e, ty, _) = self.expr()?;
                self.depth -= 1;
                self.close(span.start)?;
                let end = self.toks[self.pos - 1].1.end;
                Ok((e, ty, span.start..end))
            }
            Tok::Ident(name) => match name.as_str() {
                "true" => Ok((Expr::Bool(true), Ty::Bool, span)),
                "false" => Ok((Expr::Bool(false), Ty::Bool, span)),
                "abs" => {
                    if !matches!(self.peek(), Tok::LParen) {
                        return err(
                            format!("expected `(` after `abs`, found {}", self.describe()),
                            self.span(),
                        );
                    }
                    let (_, at) = self.bump();
                    let open = at.start;
                    self.enter(at)?;
                    let inner = self.expr()?;
                    self.depth -= 1;
                    let (d, z) = self.number(&inner, "abs")?;
                    self.close(open)?;
                    let end = self.toks[self.pos - 1].1.end;
                    Ok((Expr::Abs(Box::new(inner.0)), Ty::Num(d, z), span.start..end))
                }
                "and" | "or" | "not" | "for" => err(
                    format!("expected a signal, a number or `(`, found `{name}`"),
                    span,
                ),
                _ => match Signal::from_name(&name) {
                    Some(s) => {
                        let ty = match s.kind() {
                            SignalKind::Number(d) => Ty::Num(d, false),
                            SignalKind::Flag | SignalKind::Event => Ty::Bool,
                        };
                        if matches!(self.peek(), Tok::LParen) {
                            return err(
                                format!(
                                    "`{name}` is a signal, not a function (the only function is `abs`)"
                                ),
                                span,
                            );
                        }
                        Ok((Expr::Signal(s), ty, span))
                    }
                    None => {
                        let hint = closest_signal(&name)
                            .map(|s| format!(" (did you mean `{s}`?)"))
                            .unwrap_or_default();
                        err(
                            format!(
                                "unknown signal `{name}`{hint}; known signals are: {}",
                                super::signals::all_names()
                            ),
                            span,
                        )
                    }
                },
            },
            Tok::End => err(
                "expected a signal, a number or `(`, found the end of the guard",
                span,
            ),
            _ => err(
                format!(
                    "expected a signal, a number or `(`, found `{}`",
                    &self.text[span.clone()]
                ),
                span,
            ),
        }
    }
    fn close(&mut self, open: usize) -> Result<(), GuardError> {
        if matches!(self.peek(), Tok::RParen) {
            self.bump();
            Ok(())
        } else {
            err(
                format!(
                    "expected `)` to close the `(` at offset {open}, found {}",
                    self.describe()
                ),
                self.span(),
            )
        }
    }
}

fn closest_signal(name: &str) -> Option<&'static str> {
    fn dist(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut prev: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut cur = vec![i + 1];
            for (j, cb) in b.iter().enumerate() {
                let v = (prev[j] + usize::from(ca != *cb))
                    .min(prev[j + 1] + 1)
                    .min(cur[j] + 1);
                cur.push(v);
            }
            prev = cur;
        }
        prev[b.len()]
    }
    Signal::ALL
        .iter()
        .map(|s| (dist(name, s.name()), s.name()))
        .filter(|(d, _)| *d <= 2)
        .min()
        .map(|(_, n)| n)
}

/// A parsed and type-checked guard with its dwell time.
#[derive(Debug, Clone, PartialEq)]
pub struct Guard {
    /// The text as written.
    pub text: String,
    /// The condition.
    pub expr: Expr,
    /// How long the condition must hold before the guard fires, s (0: at once).
    pub dwell_s: f64,
}

impl Guard {
    /// Parse and type-check a guard.
    pub fn parse(text: &str) -> Result<Guard, GuardError> {
        let toks = lex(text)?;
        // The last token is the end.
        if let Some((_, at)) = toks.get(MAX_TOKENS) {
            return err(
                format!("the guard is longer than {MAX_TOKENS} words, numbers and symbols"),
                at.clone(),
            );
        }
        let mut p = Parser {
            toks,
            pos: 0,
            text,
            depth: 0,
        };
        if matches!(p.peek(), Tok::End) {
            return err(
                "empty guard; expected a condition such as `distance > 12 m` or `segment_done`",
                0..text.len(),
            );
        }
        let (expr, ty, span) = p.expr()?;
        if let Ty::Num(d, _) = ty {
            return err(
                format!(
                    "`{}` is {d}, not a condition; compare it, e.g. `{} > ...`",
                    &text[span.clone()],
                    &text[span.clone()]
                ),
                span,
            );
        }
        let mut dwell_s = 0.0;
        if p.is_word("for") {
            p.bump();
            let (tok, s) = p.bump();
            match tok {
                Tok::Num { si, dim, text: t } => {
                    if dim != Dim::TIME {
                        return err(
                            format!(
                                "the dwell after `for` must be a duration such as `50 ms`, found `{t}`"
                            ),
                            s,
                        );
                    }
                    if si < 0.0 {
                        return err("the dwell must not be negative", s);
                    }
                    dwell_s = si;
                }
                _ => {
                    return err(
                        format!(
                            "expected a duration after `for`, such as `50 ms`, found `{}`",
                            &text[s.clone()]
                        ),
                        s,
                    );
                }
            }
        }
        if !matches!(p.peek(), Tok::End) {
            return err(
                format!(
                    "expected `and`, `or`, `for` or the end of the guard, found {}",
                    p.describe()
                ),
                p.span(),
            );
        }
        Ok(Guard {
            text: text.to_string(),
            expr,
            dwell_s,
        })
    }

    /// The signals the guard reads.
    pub fn signals(&self) -> Vec<Signal> {
        fn walk(e: &Expr, out: &mut Vec<Signal>) {
            match e {
                Expr::Signal(s) => {
                    if !out.contains(s) {
                        out.push(*s)
                    }
                }
                Expr::Num(..) | Expr::Bool(_) => {}
                Expr::Abs(a) | Expr::Neg(a) | Expr::Not(a) => walk(a, out),
                Expr::Arith(_, a, b)
                | Expr::Compare(_, a, b)
                | Expr::And(a, b)
                | Expr::Or(a, b) => {
                    walk(a, out);
                    walk(b, out)
                }
            }
        }
        let mut out = Vec::new();
        walk(&self.expr, &mut out);
        out
    }

    /// Compile to the flat form the runtime evaluates.
    pub fn compile(&self) -> Result<CompiledGuard, GuardError> {
        let mut ops = Vec::new();
        let depth = emit(&self.expr, &mut ops);
        if depth > STACK {
            return err(
                format!("guard is nested too deeply ({depth} levels; at most {STACK})"),
                0..self.text.len(),
            );
        }
        Ok(CompiledGuard {
            ops,
            dwell_s: self.dwell_s,
        })
    }

    /// Whether the guard can ever hold, given the physical ranges of the signals
    /// ([`Signal::range`]) and any extra bounds (e.g. the robot's speed limit).
    /// Conservative: `false` means it provably never holds.
    pub fn can_hold(&self, bounds: &dyn Fn(Signal) -> (f64, f64)) -> bool {
        let nnf = to_nnf(&self.expr, false);
        let mut clauses = Vec::new();
        if !dnf(&nnf, &mut clauses) {
            return true; // too many clauses to analyse: assume it can hold
        }
        clauses.iter().any(|c| clause_satisfiable(c, bounds))
    }
}

/// Largest evaluation stack a guard may need.
pub const STACK: usize = 32;

/// One instruction of a compiled guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Op {
    /// Push a constant.
    Const(f64),
    /// Push a signal's value.
    Load(u8),
    /// Replace the top by its absolute value.
    Abs,
    /// Negate the top.
    Neg,
    /// Arithmetic on the top two.
    Arith(Arith),
    /// Compare the top two (1.0 or 0.0).
    Compare(Cmp),
    /// Logical not of the top.
    Not,
    /// Logical and of the top two.
    And,
    /// Logical or of the top two.
    Or,
}

fn emit(e: &Expr, ops: &mut Vec<Op>) -> usize {
    match e {
        Expr::Num(v, _) => {
            ops.push(Op::Const(*v));
            1
        }
        Expr::Bool(b) => {
            ops.push(Op::Const(if *b { 1.0 } else { 0.0 }));
            1
        }
        Expr::Signal(s) => {
            ops.push(Op::Load(*s as u8));
            1
        }
        Expr::Abs(a) => {
            let d = emit(a, ops);
            ops.push(Op::Abs);
            d
        }
        Expr::Neg(a) => {
            let d = emit(a, ops);
            ops.push(Op::Neg);
            d
        }
        Expr::Not(a) => {
            let d = emit(a, ops);
            ops.push(Op::Not);
            d
        }
        Expr::Arith(op, a, b) => bin(a, b, Op::Arith(*op), ops),
        Expr::Compare(op, a, b) => bin(a, b, Op::Compare(*op), ops),
        Expr::And(a, b) => bin(a, b, Op::And, ops),
        Expr::Or(a, b) => bin(a, b, Op::Or, ops),
    }
}

fn bin(a: &Expr, b: &Expr, op: Op, ops: &mut Vec<Op>) -> usize {
    let da = emit(a, ops);
    let db = emit(b, ops);
    ops.push(op);
    da.max(db + 1)
}

/// A guard in flat postfix form, evaluated without allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct CompiledGuard {
    /// The program.
    pub ops: Vec<Op>,
    /// Dwell time, s.
    pub dwell_s: f64,
}

impl CompiledGuard {
    /// Whether the condition holds for these signal values (dwell not included).
    pub fn holds(&self, v: &SignalValues) -> bool {
        let mut stack = [0.0f64; STACK];
        let mut sp = 0usize;
        for op in &self.ops {
            match *op {
                Op::Const(c) => {
                    stack[sp] = c;
                    sp += 1;
                }
                Op::Load(i) => {
                    stack[sp] = v.0[i as usize];
                    sp += 1;
                }
                Op::Abs => stack[sp - 1] = stack[sp - 1].abs(),
                Op::Neg => stack[sp - 1] = -stack[sp - 1],
                Op::Not => stack[sp - 1] = b(stack[sp - 1] == 0.0),
                op => {
                    let (x, y) = (stack[sp - 2], stack[sp - 1]);
                    sp -= 1;
                    stack[sp - 1] = match op {
                        Op::Arith(Arith::Add) => x + y,
                        Op::Arith(Arith::Sub) => x - y,
                        Op::Arith(Arith::Mul) => x * y,
                        Op::Arith(Arith::Div) => x / y,
                        Op::Compare(c) => b(match c {
                            Cmp::Lt => x < y,
                            Cmp::Le => x <= y,
                            Cmp::Gt => x > y,
                            Cmp::Ge => x >= y,
                            Cmp::Eq => x == y,
                            Cmp::Ne => x != y,
                        }),
                        Op::And => b(x != 0.0 && y != 0.0),
                        _ => b(x != 0.0 || y != 0.0),
                    };
                }
            }
        }
        sp == 1 && stack[0] != 0.0
    }
}

fn b(v: bool) -> f64 {
    if v { 1.0 } else { 0.0 }
}

// ---- satisfiability ------------------------------------------------------------------

fn to_nnf(e: &Expr, neg: bool) -> Expr {
    match e {
        Expr::Not(a) => to_nnf(a, !neg),
        Expr::And(a, c) if !neg => {
            Expr::And(Box::new(to_nnf(a, false)), Box::new(to_nnf(c, false)))
        }
        Expr::And(a, c) => Expr::Or(Box::new(to_nnf(a, true)), Box::new(to_nnf(c, true))),
        Expr::Or(a, c) if !neg => Expr::Or(Box::new(to_nnf(a, false)), Box::new(to_nnf(c, false))),
        Expr::Or(a, c) => Expr::And(Box::new(to_nnf(a, true)), Box::new(to_nnf(c, true))),
        Expr::Compare(c, a, d) if neg => Expr::Compare(c.negate(), a.clone(), d.clone()),
        Expr::Bool(v) => Expr::Bool(*v != neg),
        Expr::Signal(s) => Expr::Compare(
            Cmp::Eq,
            Box::new(Expr::Signal(*s)),
            Box::new(Expr::Num(if neg { 0.0 } else { 1.0 }, Dim::NONE)),
        ),
        e => e.clone(),
    }
}

const MAX_CLAUSES: usize = 64;

/// Disjunctive normal form; false when it would be too large.
fn dnf(e: &Expr, out: &mut Vec<Vec<Expr>>) -> bool {
    match e {
        Expr::Or(a, c) => dnf(a, out) && dnf(c, out) && out.len() <= MAX_CLAUSES,
        Expr::And(a, c) => {
            let (mut l, mut r) = (Vec::new(), Vec::new());
            if !dnf(a, &mut l) || !dnf(c, &mut r) || l.len() * r.len() > MAX_CLAUSES {
                return false;
            }
            for x in &l {
                for y in &r {
                    let mut v = x.clone();
                    v.extend(y.iter().cloned());
                    out.push(v);
                }
            }
            out.len() <= MAX_CLAUSES
        }
        atom => {
            out.push(vec![atom.clone()]);
            true
        }
    }
}

/// An interval with open or closed ends.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Iv {
    lo: f64,
    lo_open: bool,
    hi: f64,
    hi_open: bool,
}

impl Iv {
    fn closed(lo: f64, hi: f64) -> Iv {
        Iv {
            lo,
            lo_open: false,
            hi,
            hi_open: false,
        }
    }
    fn empty(&self) -> bool {
        self.lo > self.hi || (self.lo == self.hi && (self.lo_open || self.hi_open))
    }
    fn meet_lo(&mut self, v: f64, open: bool) {
        if v > self.lo || (v == self.lo && open) {
            self.lo = v;
            self.lo_open = open;
        }
    }
    fn meet_hi(&mut self, v: f64, open: bool) {
        if v < self.hi || (v == self.hi && open) {
            self.hi = v;
            self.hi_open = open;
        }
    }
    fn constrain(&mut self, c: Cmp, v: f64) -> bool {
        match c {
            Cmp::Lt => self.meet_hi(v, true),
            Cmp::Le => self.meet_hi(v, false),
            Cmp::Gt => self.meet_lo(v, true),
            Cmp::Ge => self.meet_lo(v, false),
            Cmp::Eq => {
                self.meet_lo(v, false);
                self.meet_hi(v, false)
            }
            Cmp::Ne => return false,
        }
        true
    }
    fn abs(&self) -> Iv {
        if self.lo >= 0.0 {
            *self
        } else if self.hi <= 0.0 {
            Iv {
                lo: -self.hi,
                lo_open: self.hi_open,
                hi: -self.lo,
                hi_open: self.lo_open,
            }
        } else {
            let hi = (-self.lo).max(self.hi);
            Iv::closed(0.0, hi)
        }
    }
}

/// The value range of an arithmetic expression (closed ends; conservative).
fn range_of(e: &Expr, env: &dyn Fn(Signal, bool) -> Iv) -> Iv {
    match e {
        Expr::Num(v, _) => Iv::closed(*v, *v),
        Expr::Signal(s) => env(*s, false),
        Expr::Abs(a) => match a.as_ref() {
            Expr::Signal(s) => env(*s, true),
            a => range_of(a, env).abs(),
        },
        Expr::Neg(a) => {
            let r = range_of(a, env);
            Iv::closed(-r.hi, -r.lo)
        }
        Expr::Arith(op, a, c) => {
            let (x, y) = (range_of(a, env), range_of(c, env));
            let r = match op {
                Arith::Add => Iv::closed(x.lo + y.lo, x.hi + y.hi),
                Arith::Sub => Iv::closed(x.lo - y.hi, x.hi - y.lo),
                Arith::Mul => {
                    let p = [x.lo * y.lo, x.lo * y.hi, x.hi * y.lo, x.hi * y.hi];
                    Iv::closed(
                        p.iter().copied().fold(f64::INFINITY, f64::min),
                        p.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    )
                }
                Arith::Div => {
                    if y.lo <= 0.0 && y.hi >= 0.0 {
                        Iv::closed(f64::NEG_INFINITY, f64::INFINITY)
                    } else {
                        let p = [x.lo / y.lo, x.lo / y.hi, x.hi / y.lo, x.hi / y.hi];
                        Iv::closed(
                            p.iter().copied().fold(f64::INFINITY, f64::min),
                            p.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                        )
                    }
                }
            };
            if r.lo.is_nan() || r.hi.is_nan() {
                Iv::closed(f64::NEG_INFINITY, f64::INFINITY)
            } else {
                r
            }
        }
        _ => Iv::closed(f64::NEG_INFINITY, f64::INFINITY),
    }
}

fn clause_satisfiable(atoms: &[Expr], bounds: &dyn Fn(Signal) -> (f64, f64)) -> bool {
    // Narrow each signal (and each |signal|) by the atoms of the form `term cmp number`.
    let mut plain = [None::<Iv>; Signal::COUNT];
    let mut absolute = [None::<Iv>; Signal::COUNT];
    let base = |s: Signal| {
        let (lo, hi) = bounds(s);
        Iv::closed(lo, hi)
    };
    for a in atoms {
        match a {
            Expr::Bool(false) => return false,
            Expr::Compare(c, l, r) => {
                let (term, cmp, v) = match (l.as_ref(), r.as_ref()) {
                    (t, Expr::Num(v, _)) => (t, *c, *v),
                    (Expr::Num(v, _), t) => (t, c.flip(), *v),
                    _ => continue,
                };
                let (s, is_abs) = match term {
                    Expr::Signal(s) => (*s, false),
                    Expr::Abs(inner) => match inner.as_ref() {
                        Expr::Signal(s) => (*s, true),
                        _ => continue,
                    },
                    _ => continue,
                };
                let slot = if is_abs {
                    &mut absolute[s.index()]
                } else {
                    &mut plain[s.index()]
                };
                let iv = slot.get_or_insert_with(|| if is_abs { base(s).abs() } else { base(s) });
                iv.constrain(cmp, v);
            }
            _ => {}
        }
    }
    // Propagate between a signal and its absolute value, twice.
    for _ in 0..2 {
        for s in Signal::ALL {
            let i = s.index();
            let p = plain[i].unwrap_or_else(|| base(*s));
            let mut a = absolute[i].unwrap_or_else(|| p.abs());
            let pa = p.abs();
            a.meet_lo(pa.lo, pa.lo_open);
            a.meet_hi(pa.hi, pa.hi_open);
            let mut p2 = p;
            p2.meet_lo(-a.hi, a.hi_open);
            p2.meet_hi(a.hi, a.hi_open);
            if absolute[i].is_some() || plain[i].is_some() {
                absolute[i] = Some(a);
                plain[i] = Some(p2);
            }
        }
    }
    if plain.iter().chain(absolute.iter()).flatten().any(Iv::empty) {
        return false;
    }
    let env = |s: Signal, is_abs: bool| {
        if is_abs {
            absolute[s.index()].unwrap_or_else(|| base(s).abs())
        } else {
            plain[s.index()].unwrap_or_else(|| base(s))
        }
    };
    // Any remaining comparison that is false over the whole narrowed ranges kills the clause.
    for a in atoms {
        if let Expr::Compare(c, l, r) = a {
            let (x, y) = (range_of(l, &env), range_of(r, &env));
            let never = match c {
                Cmp::Lt => x.lo >= y.hi,
                Cmp::Le => x.lo > y.hi,
                Cmp::Gt => x.hi <= y.lo,
                Cmp::Ge => x.hi < y.lo,
                Cmp::Eq => x.lo > y.hi || x.hi < y.lo,
                Cmp::Ne => x.lo == x.hi && y.lo == y.hi && x.lo == y.lo,
            };
            if never {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(pairs: &[(Signal, f64)]) -> SignalValues {
        let mut v = SignalValues::default();
        for (s, x) in pairs {
            v.set(*s, *x);
        }
        v
    }

    fn ranges(s: Signal) -> (f64, f64) {
        s.range()
    }

    /// 5,000 `(` overflowed the stack; nesting past [`MAX_NESTING`] is an error at the
    /// `(` (or `not`, `-`, `abs`) that goes one level too deep, and so is a guard longer
    /// than [`MAX_TOKENS`].
    #[test]
    fn deep_or_long_guards_are_located_errors() {
        for n in [5000, 100_000] {
            let deep = format!("{}roll > 1 deg{}", "(".repeat(n), ")".repeat(n));
            assert!(Guard::parse(&deep).is_err());
        }
        let deep = format!("{}roll > 1 deg{}", "(".repeat(100), ")".repeat(100));
        let e = Guard::parse(&deep).expect_err("too deep");
        assert_eq!(e.span, MAX_NESTING..MAX_NESTING + 1, "{e}");
        assert!(e.message.contains("nests deeper"), "{e}");
        let ok = format!(
            "{}roll > 1 deg{}",
            "(".repeat(MAX_NESTING),
            ")".repeat(MAX_NESTING)
        );
        Guard::parse(&ok).expect("at the limit");
        for (prefix, width) in [("not ", 3), ("-", 1)] {
            let deep = format!("{}roll > 1 deg", prefix.repeat(100));
            let deep = if prefix == "-" {
                format!("abs({}roll) > 1 deg", prefix.repeat(100))
            } else {
                deep
            };
            let e = Guard::parse(&deep).expect_err("too deep");
            assert!(e.message.contains("nests deeper"), "{prefix}: {e}");
            assert_eq!(e.span.len(), width, "{prefix}: {e}");
        }
        let deep = format!("{}roll{} > 1 deg", "abs(".repeat(100), ")".repeat(100));
        let e = Guard::parse(&deep).expect_err("too deep");
        assert_eq!(e.span, 4 * MAX_NESTING + 3..4 * MAX_NESTING + 4, "{e}");
        let long = vec!["roll > 1 deg"; 2000].join(" and ");
        let e = Guard::parse(&long).expect_err("too long");
        assert!(e.message.contains("longer than"), "{e}");
        assert!(e.span.start > 0 && e.span.end <= long.len());
    }

    #[test]
    fn parses_the_issue_examples() {
        let g = Guard::parse("abs(roll) > 8 deg for 50 ms").unwrap();
        assert!((g.dwell_s - 0.05).abs() < 1e-15);
        let c = g.compile().unwrap();
        // 8 deg = 0.1396 rad: 0.15 rad is beyond, 0.13 is not.
        assert!(c.holds(&values(&[(Signal::Roll, -0.15)])));
        assert!(!c.holds(&values(&[(Signal::Roll, 0.13)])));
        let g = Guard::parse("distance > 12 m").unwrap().compile().unwrap();
        assert!(g.holds(&values(&[(Signal::Distance, 12.5)])));
        let g = Guard::parse("time_in_mode > 3 s")
            .unwrap()
            .compile()
            .unwrap();
        assert!(!g.holds(&values(&[(Signal::TimeInMode, 3.0)])));
        let g = Guard::parse("segment_done").unwrap().compile().unwrap();
        assert!(g.holds(&values(&[(Signal::SegmentDone, 1.0)])));
        assert!(!g.holds(&values(&[])));
    }

    #[test]
    fn precedence_and_logic() {
        let g = Guard::parse("not front_contact and speed < 0.5 m/s or abort")
            .unwrap()
            .compile()
            .unwrap();
        assert!(g.holds(&values(&[(Signal::Speed, 0.1)])));
        assert!(!g.holds(&values(&[
            (Signal::Speed, 0.1),
            (Signal::FrontContact, 1.0)
        ])));
        assert!(g.holds(&values(&[
            (Signal::FrontContact, 1.0),
            (Signal::Abort, 1.0)
        ])));
        // Arithmetic binds tighter than comparison: speed * time_in_mode is a length.
        let g = Guard::parse("speed * time_in_mode + 1 m >= 3 m")
            .unwrap()
            .compile()
            .unwrap();
        assert!(g.holds(&values(&[(Signal::Speed, 1.0), (Signal::TimeInMode, 2.0)])));
        assert!(!g.holds(&values(&[(Signal::Speed, 1.0), (Signal::TimeInMode, 1.5)])));
        let g = Guard::parse("-roll > 2 deg").unwrap().compile().unwrap();
        assert!(g.holds(&values(&[(Signal::Roll, -0.1)])));
    }

    #[test]
    fn errors_point_at_the_culprit() {
        let e = Guard::parse("abs(rol) > 8 deg").unwrap_err();
        assert_eq!(e.span, 4..7);
        assert!(e.message.contains("did you mean `roll`"), "{}", e.message);
        let e = Guard::parse("roll > 8 degs").unwrap_err();
        assert_eq!(e.span, 9..13);
        assert!(e.message.contains("unknown unit `degs`"));
        let e = Guard::parse("roll > 8 m").unwrap_err();
        assert!(e.message.contains("cannot compare"), "{}", e.message);
        let e = Guard::parse("roll > 8 deg for 3 m").unwrap_err();
        assert_eq!(e.span, 17..20);
        let e = Guard::parse("abs(roll > 8 deg").unwrap_err();
        assert!(
            e.message.contains("condition, not a number") || e.message.contains("expected `)`"),
            "{}",
            e.message
        );
        let e = Guard::parse("roll").unwrap_err();
        assert!(e.message.contains("not a condition"));
        let e = Guard::parse("distance > 12 m extra").unwrap_err();
        assert_eq!(e.span, 16..21);
        assert!(Guard::parse("").is_err());
        assert!(Guard::parse("speed = 1 m/s").is_err());
        assert!(Guard::parse("roll > 8").is_err());
    }

    #[test]
    fn never_holding_guards_are_found() {
        for text in [
            "abs(roll) < 0 deg",
            "speed > 2 m/s and speed < 1 m/s",
            "time_in_mode < 0 s",
            "distance < -1 m",
            "abs(roll) > 200 deg",
            "false",
            "roll > 5 deg and abs(roll) < 3 deg",
            "segment_done and not segment_done",
            "path_error < 0 m",
        ] {
            assert!(!Guard::parse(text).unwrap().can_hold(&ranges), "{text}");
        }
        for text in [
            "abs(roll) > 8 deg for 50 ms",
            "abs(roll) <= 0 deg",
            "speed > 2 m/s or speed < 1 m/s",
            "roll > 5 deg and abs(roll) < 6 deg",
            "segment_done",
            "not front_contact",
            "speed * time_in_mode > 3 m",
        ] {
            assert!(Guard::parse(text).unwrap().can_hold(&ranges), "{text}");
        }
    }

    #[test]
    fn compiled_form_matches_the_tree() {
        // Compare the flat evaluator with a direct tree walk on a grid of values.
        fn eval(e: &Expr, v: &SignalValues) -> f64 {
            match e {
                Expr::Num(x, _) => *x,
                Expr::Bool(x) => b(*x),
                Expr::Signal(s) => v.get(*s),
                Expr::Abs(a) => eval(a, v).abs(),
                Expr::Neg(a) => -eval(a, v),
                Expr::Not(a) => b(eval(a, v) == 0.0),
                Expr::And(a, c) => b(eval(a, v) != 0.0 && eval(c, v) != 0.0),
                Expr::Or(a, c) => b(eval(a, v) != 0.0 || eval(c, v) != 0.0),
                Expr::Arith(op, a, c) => {
                    let (x, y) = (eval(a, v), eval(c, v));
                    match op {
                        Arith::Add => x + y,
                        Arith::Sub => x - y,
                        Arith::Mul => x * y,
                        Arith::Div => x / y,
                    }
                }
                Expr::Compare(cmp, a, c) => {
                    let (x, y) = (eval(a, v), eval(c, v));
                    b(match cmp {
                        Cmp::Lt => x < y,
                        Cmp::Le => x <= y,
                        Cmp::Gt => x > y,
                        Cmp::Ge => x >= y,
                        Cmp::Eq => x == y,
                        Cmp::Ne => x != y,
                    })
                }
            }
        }
        let g = Guard::parse(
            "(abs(roll) > 2 deg or speed >= 1 m/s) and not (time_in_mode - 1 s < 0.5 s)",
        )
        .unwrap();
        let c = g.compile().unwrap();
        for r in [-0.1, -0.01, 0.0, 0.02, 0.05] {
            for s in [0.0, 0.9, 1.0, 2.0] {
                for t in [0.0, 1.4, 1.6, 3.0] {
                    let v = values(&[
                        (Signal::Roll, r),
                        (Signal::Speed, s),
                        (Signal::TimeInMode, t),
                    ]);
                    assert_eq!(c.holds(&v), eval(&g.expr, &v) != 0.0);
                }
            }
        }
    }
}
