//! The small arithmetic language in which tile families describe their geometry.
//!
//! A family's height rule is a string such as `base + riser * floor(u * treads)`. This module
//! parses such strings once into a tree whose variables are resolved to slots, then evaluates it
//! many times (once per raster cell) without allocating. Everything is `f64`: there is no integer
//! division trap (`1/2` is `0.5`), comparisons give `1` or `0` and treat values within 1e-9 as
//! equal (so `0.6 + 0.6 <= 1.2` holds), and `&&`, `||`, `!` treat any non-zero value as true.
//!
//! Grammar, loosest binding first: `a || b`, `a && b`, comparisons (`< <= > >= == !=`),
//! `+ -`, `* / %`, unary `- !`, `a ^ b` (right-associative), then numbers, variables,
//! parentheses and function calls. Functions: `floor ceil round abs sqrt sin cos tan`
//! (one argument), `min max` (two or more), `clamp(x, lo, hi)`, `if(c, a, b)`,
//! `smoothstep(e0, e1, x)`, `noise(u, v, frequency)` (value noise in [-1, 1], seeded per tile)
//! and `border(u, v)` (distance from (u, v) to the nearest tile edge, in tile units).
//!
//! Evaluation is deterministic across platforms: trigonometry and non-integer powers use the
//! pure-Rust `libm`, and everything else is IEEE arithmetic.
//!
//! This is hand-written rather than taken from a general expression crate because tile
//! definitions need exactly these semantics (all-float arithmetic, per-tile seeded noise,
//! errors that point at a column) and are evaluated on hot paths during library expansion.

use std::fmt;

/// Error found while parsing an expression: what was wrong and at which character column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExprError {
    /// 1-based column in the expression text.
    pub column: usize,
    /// What was found and what would have been accepted.
    pub message: String,
}

impl fmt::Display for ExprError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "column {}: {}", self.column, self.message)
    }
}

impl std::error::Error for ExprError {}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Func {
    Floor,
    Ceil,
    Round,
    Abs,
    Sqrt,
    Sin,
    Cos,
    Tan,
    Min,
    Max,
    Clamp,
    If,
    Smoothstep,
    Noise,
    Border,
}

impl Func {
    fn lookup(name: &str) -> Option<(Func, usize, bool)> {
        // (function, argument count, variadic: count is a minimum)
        Some(match name {
            "floor" => (Func::Floor, 1, false),
            "ceil" => (Func::Ceil, 1, false),
            "round" => (Func::Round, 1, false),
            "abs" => (Func::Abs, 1, false),
            "sqrt" => (Func::Sqrt, 1, false),
            "sin" => (Func::Sin, 1, false),
            "cos" => (Func::Cos, 1, false),
            "tan" => (Func::Tan, 1, false),
            "min" => (Func::Min, 2, true),
            "max" => (Func::Max, 2, true),
            "clamp" => (Func::Clamp, 3, false),
            "if" => (Func::If, 3, false),
            "smoothstep" => (Func::Smoothstep, 3, false),
            "noise" => (Func::Noise, 3, false),
            "border" => (Func::Border, 2, false),
            _ => return None,
        })
    }
}

const FUNCTION_NAMES: &str =
    "floor, ceil, round, abs, sqrt, sin, cos, tan, min, max, clamp, if, smoothstep, noise, border";

#[derive(Debug, Clone, Copy, PartialEq)]
enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Rem,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

#[derive(Debug, Clone, PartialEq)]
enum Node {
    Num(f64),
    Var(usize),
    Neg(Box<Node>),
    Not(Box<Node>),
    Bin(BinOp, Box<Node>, Box<Node>),
    Call(Func, Vec<Node>),
}

/// A parsed expression whose variables are bound to positions in a slice of values.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    root: Node,
    source: String,
}

impl Expr {
    /// Parses `text`, resolving each variable name to its index in `variables`.
    ///
    /// ```
    /// use terraingen::expr::Expr;
    /// let e = Expr::parse("base + riser * floor(u * treads)", &["u", "base", "riser", "treads"]).unwrap();
    /// assert_eq!(e.eval(&[0.6, 0.5, 0.1, 3.0], 0), 0.6);
    /// ```
    pub fn parse(text: &str, variables: &[&str]) -> Result<Expr, ExprError> {
        let text_len = text.chars().count();
        if text_len > MAX_LEN {
            return Err(ExprError {
                column: MAX_LEN + 1,
                message: format!(
                    "the expression is {text_len} characters long; at most {MAX_LEN} are accepted"
                ),
            });
        }
        let tokens = lex(text)?;
        let mut parser = Parser {
            tokens,
            pos: 0,
            variables,
            text_len,
            depth: 0,
        };
        let root = parser.expr()?;
        if let Some(tok) = parser.tokens.get(parser.pos) {
            return Err(ExprError {
                column: tok.column,
                message: format!(
                    "unexpected {} after a complete expression (expected an operator or the end)",
                    tok.kind
                ),
            });
        }
        Ok(Expr {
            root,
            source: text.to_string(),
        })
    }

    /// The text this expression was parsed from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Evaluates with `values[i]` bound to the i-th variable given to [`Expr::parse`].
    /// `noise_seed` seeds the `noise` function (a tile passes a hash of its name).
    pub fn eval(&self, values: &[f64], noise_seed: u64) -> f64 {
        eval(&self.root, values, noise_seed)
    }
}

/// Comparisons treat values closer than this as equal, so `0.6 + 0.6 <= 1.2` holds.
const CMP_EPS: f64 = 1e-9;

fn truth(x: f64) -> bool {
    x != 0.0 && !x.is_nan()
}

fn bool_f(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

fn eval(node: &Node, vals: &[f64], seed: u64) -> f64 {
    match node {
        Node::Num(x) => *x,
        Node::Var(i) => vals[*i],
        Node::Neg(a) => -eval(a, vals, seed),
        Node::Not(a) => bool_f(!truth(eval(a, vals, seed))),
        Node::Bin(op, a, b) => {
            let x = eval(a, vals, seed);
            match op {
                BinOp::And => return bool_f(truth(x) && truth(eval(b, vals, seed))),
                BinOp::Or => return bool_f(truth(x) || truth(eval(b, vals, seed))),
                _ => {}
            }
            let y = eval(b, vals, seed);
            match op {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Rem => x.rem_euclid(y),
                BinOp::Pow => pow(x, y),
                BinOp::Lt => bool_f(x < y - CMP_EPS),
                BinOp::Le => bool_f(x <= y + CMP_EPS),
                BinOp::Gt => bool_f(x > y + CMP_EPS),
                BinOp::Ge => bool_f(x >= y - CMP_EPS),
                BinOp::Eq => bool_f((x - y).abs() <= CMP_EPS),
                BinOp::Ne => bool_f((x - y).abs() > CMP_EPS),
                BinOp::And | BinOp::Or => unreachable!("handled above"),
            }
        }
        Node::Call(f, args) => {
            let a = |i: usize| eval(&args[i], vals, seed);
            match f {
                Func::Floor => a(0).floor(),
                Func::Ceil => a(0).ceil(),
                Func::Round => a(0).round(),
                Func::Abs => a(0).abs(),
                Func::Sqrt => a(0).sqrt(),
                Func::Sin => libm::sin(a(0)),
                Func::Cos => libm::cos(a(0)),
                Func::Tan => libm::tan(a(0)),
                Func::Min => args
                    .iter()
                    .map(|n| eval(n, vals, seed))
                    .fold(f64::INFINITY, f64::min),
                Func::Max => args
                    .iter()
                    .map(|n| eval(n, vals, seed))
                    .fold(f64::NEG_INFINITY, f64::max),
                Func::Clamp => a(0).max(a(1)).min(a(2)),
                Func::If => {
                    if truth(a(0)) {
                        a(1)
                    } else {
                        a(2)
                    }
                }
                Func::Smoothstep => {
                    let (e0, e1, x) = (a(0), a(1), a(2));
                    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
                    t * t * (3.0 - 2.0 * t)
                }
                Func::Noise => value_noise(a(0) * a(2), a(1) * a(2), seed),
                Func::Border => {
                    let (u, v) = (a(0), a(1));
                    u.min(1.0 - u).min(v).min(1.0 - v)
                }
            }
        }
    }
}

/// `x ^ y`: small integer exponents by repeated multiplication, others through `libm`, so the
/// result is the same on every platform (the platform's `powf` may differ in the last bit).
fn pow(x: f64, y: f64) -> f64 {
    if y.fract() == 0.0 && y.abs() <= 64.0 {
        let mut r = 1.0;
        for _ in 0..y.abs() as u32 {
            r *= x;
        }
        if y < 0.0 {
            1.0 / r
        } else {
            r
        }
    } else {
        libm::pow(x, y)
    }
}

/// Smooth value noise in [-1, 1] on the integer lattice, deterministic in `seed`.
fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let corner = |i: f64, j: f64| {
        let h = crate::rng::derive(seed, &[i as i64 as u64, j as i64 as u64]);
        (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let a = corner(x0, y0) + (corner(x0 + 1.0, y0) - corner(x0, y0)) * sx;
    let b = corner(x0, y0 + 1.0) + (corner(x0 + 1.0, y0 + 1.0) - corner(x0, y0 + 1.0)) * sx;
    a + (b - a) * sy
}

#[derive(Debug, Clone, PartialEq)]
enum TokKind {
    Num(f64),
    Ident(String),
    Op(&'static str),
    LParen,
    RParen,
    Comma,
}

impl fmt::Display for TokKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TokKind::Num(x) => write!(f, "number {x}"),
            TokKind::Ident(s) => write!(f, "name `{s}`"),
            TokKind::Op(s) => write!(f, "`{s}`"),
            TokKind::LParen => write!(f, "`(`"),
            TokKind::RParen => write!(f, "`)`"),
            TokKind::Comma => write!(f, "`,`"),
        }
    }
}

#[derive(Debug, Clone)]
struct Token {
    kind: TokKind,
    column: usize,
}

fn lex(text: &str) -> Result<Vec<Token>, ExprError> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    const OPS: [&str; 17] = [
        "<=", ">=", "==", "!=", "&&", "||", "+", "-", "*", "/", "%", "^", "<", ">", "!", "(", ")",
    ];
    while i < chars.len() {
        let c = chars[i];
        let column = i + 1;
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || c == '.' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let save = i;
                i += 1;
                if i < chars.len() && (chars[i] == '+' || chars[i] == '-') {
                    i += 1;
                }
                if i < chars.len() && chars[i].is_ascii_digit() {
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                } else {
                    i = save;
                }
            }
            let s: String = chars[start..i].iter().collect();
            let x = s.parse::<f64>().map_err(|_| ExprError {
                column,
                message: format!("`{s}` is not a number"),
            })?;
            out.push(Token {
                kind: TokKind::Num(x),
                column,
            });
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push(Token {
                kind: TokKind::Ident(chars[start..i].iter().collect()),
                column,
            });
        } else if c == ',' {
            out.push(Token {
                kind: TokKind::Comma,
                column,
            });
            i += 1;
        } else {
            let rest: String = chars[i..chars.len().min(i + 2)].iter().collect();
            let op = OPS
                .iter()
                .find(|op| rest.starts_with(*op))
                .ok_or(ExprError {
                    column,
                    message: format!(
                        "unexpected character `{c}` (expected a number, a name, an operator \
                     + - * / % ^ < <= > >= == != && || ! or parentheses)"
                    ),
                })?;
            i += op.len();
            let kind = match *op {
                "(" => TokKind::LParen,
                ")" => TokKind::RParen,
                o => TokKind::Op(o),
            };
            out.push(Token { kind, column });
        }
    }
    Ok(out)
}

/// Longest accepted expression, in characters (keeps evaluation recursion shallow).
const MAX_LEN: usize = 4000;
/// Deepest accepted nesting of parentheses, calls and unary operators.
const MAX_DEPTH: usize = 100;

struct Parser<'a> {
    tokens: Vec<Token>,
    pos: usize,
    variables: &'a [&'a str],
    text_len: usize,
    depth: usize,
}

impl Parser<'_> {
    fn peek_op(&self) -> Option<&'static str> {
        match self.tokens.get(self.pos) {
            Some(Token {
                kind: TokKind::Op(o),
                ..
            }) => Some(o),
            _ => None,
        }
    }

    fn err_here(&self, expected: &str) -> ExprError {
        match self.tokens.get(self.pos) {
            Some(t) => ExprError {
                column: t.column,
                message: format!("found {}, expected {expected}", t.kind),
            },
            None => ExprError {
                column: self.text_len + 1,
                message: format!("the expression ends too early, expected {expected}"),
            },
        }
    }

    fn binary(
        &mut self,
        ops: &[(&str, BinOp)],
        next: fn(&mut Self) -> Result<Node, ExprError>,
    ) -> Result<Node, ExprError> {
        let mut lhs = next(self)?;
        while let Some(o) = self.peek_op() {
            let Some((_, op)) = ops.iter().find(|(s, _)| *s == o) else {
                break;
            };
            self.pos += 1;
            let rhs = next(self)?;
            lhs = Node::Bin(*op, Box::new(lhs), Box::new(rhs));
        }
        Ok(lhs)
    }

    fn expr(&mut self) -> Result<Node, ExprError> {
        self.binary(&[("||", BinOp::Or)], Self::and)
    }
    fn and(&mut self) -> Result<Node, ExprError> {
        self.binary(&[("&&", BinOp::And)], Self::cmp)
    }
    fn cmp(&mut self) -> Result<Node, ExprError> {
        self.binary(
            &[
                ("<", BinOp::Lt),
                ("<=", BinOp::Le),
                (">", BinOp::Gt),
                (">=", BinOp::Ge),
                ("==", BinOp::Eq),
                ("!=", BinOp::Ne),
            ],
            Self::sum,
        )
    }
    fn sum(&mut self) -> Result<Node, ExprError> {
        self.binary(&[("+", BinOp::Add), ("-", BinOp::Sub)], Self::product)
    }
    fn product(&mut self) -> Result<Node, ExprError> {
        self.binary(
            &[("*", BinOp::Mul), ("/", BinOp::Div), ("%", BinOp::Rem)],
            Self::unary,
        )
    }
    fn unary(&mut self) -> Result<Node, ExprError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            let column = self
                .tokens
                .get(self.pos)
                .map_or(self.text_len + 1, |t| t.column);
            return Err(ExprError {
                column,
                message: format!("nested more than {MAX_DEPTH} levels deep"),
            });
        }
        let result = self.unary_inner();
        self.depth -= 1;
        result
    }

    fn unary_inner(&mut self) -> Result<Node, ExprError> {
        match self.peek_op() {
            Some("-") => {
                self.pos += 1;
                Ok(Node::Neg(Box::new(self.unary()?)))
            }
            Some("!") => {
                self.pos += 1;
                Ok(Node::Not(Box::new(self.unary()?)))
            }
            _ => self.power(),
        }
    }
    fn power(&mut self) -> Result<Node, ExprError> {
        let base = self.atom()?;
        if self.peek_op() == Some("^") {
            self.pos += 1;
            let exp = self.unary()?;
            return Ok(Node::Bin(BinOp::Pow, Box::new(base), Box::new(exp)));
        }
        Ok(base)
    }
    fn atom(&mut self) -> Result<Node, ExprError> {
        let Some(tok) = self.tokens.get(self.pos).cloned() else {
            return Err(self.err_here("a number, a name or `(`"));
        };
        self.pos += 1;
        match tok.kind {
            TokKind::Num(x) => Ok(Node::Num(x)),
            TokKind::LParen => {
                let inner = self.expr()?;
                self.expect_rparen()?;
                Ok(inner)
            }
            TokKind::Ident(name) => {
                if matches!(
                    self.tokens.get(self.pos),
                    Some(Token {
                        kind: TokKind::LParen,
                        ..
                    })
                ) {
                    self.pos += 1;
                    let (func, arity, variadic) = Func::lookup(&name).ok_or(ExprError {
                        column: tok.column,
                        message: format!("unknown function `{name}` (known: {FUNCTION_NAMES})"),
                    })?;
                    let mut args = vec![self.expr()?];
                    while matches!(
                        self.tokens.get(self.pos),
                        Some(Token {
                            kind: TokKind::Comma,
                            ..
                        })
                    ) {
                        self.pos += 1;
                        args.push(self.expr()?);
                    }
                    self.expect_rparen()?;
                    if args.len() < arity || (!variadic && args.len() != arity) {
                        return Err(ExprError {
                            column: tok.column,
                            message: format!(
                                "`{name}` takes {}{arity} argument(s), got {}",
                                if variadic { "at least " } else { "" },
                                args.len()
                            ),
                        });
                    }
                    Ok(Node::Call(func, args))
                } else if let Some(i) = self.variables.iter().position(|v| *v == name) {
                    Ok(Node::Var(i))
                } else if name == "pi" {
                    Ok(Node::Num(std::f64::consts::PI))
                } else {
                    Err(ExprError {
                        column: tok.column,
                        message: format!(
                            "unknown variable `{name}` (known: {}, pi)",
                            self.variables.join(", ")
                        ),
                    })
                }
            }
            other => {
                self.pos -= 1;
                Err(ExprError {
                    column: tok.column,
                    message: format!("found {other}, expected a number, a name or `(`"),
                })
            }
        }
    }
    fn expect_rparen(&mut self) -> Result<(), ExprError> {
        match self.tokens.get(self.pos) {
            Some(Token {
                kind: TokKind::RParen,
                ..
            }) => {
                self.pos += 1;
                Ok(())
            }
            _ => Err(self.err_here("`)`")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(s: &str, vars: &[&str], vals: &[f64]) -> f64 {
        Expr::parse(s, vars).unwrap().eval(vals, 7)
    }

    #[test]
    fn precedence_and_float_semantics() {
        assert_eq!(ev("1 + 2 * 3", &[], &[]), 7.0);
        assert_eq!(ev("1/2", &[], &[]), 0.5);
        assert_eq!(ev("2 ^ 3 ^ 2", &[], &[]), 512.0);
        assert_eq!(ev("-2 ^ 2", &[], &[]), -4.0);
        assert_eq!(ev("(1 < 2) + (2 <= 1)", &[], &[]), 1.0);
        assert_eq!(ev("1 && 0 || 1", &[], &[]), 1.0);
        assert_eq!(ev("min(3, 1, 2) + max(1, 5)", &[], &[]), 6.0);
        assert_eq!(ev("if(x > 1, 10, 20)", &["x"], &[2.0]), 10.0);
        assert_eq!(ev("floor(u * 3)", &["u"], &[0.7]), 2.0);
        assert_eq!(ev("border(0.1, 0.5)", &[], &[]), 0.1);
        assert_eq!(ev("7 % 3", &[], &[]), 1.0);
        assert_eq!(ev("0.6 + 0.6 <= 1.2", &[], &[]), 1.0);
        assert_eq!(ev("0.6 + 0.6 < 1.2", &[], &[]), 0.0);
        assert_eq!(ev("1.5e1", &[], &[]), 15.0);
    }

    #[test]
    fn noise_is_bounded_and_seeded() {
        let e = Expr::parse("noise(u, v, 4)", &["u", "v"]).unwrap();
        let mut differs = false;
        for i in 0..50 {
            let (u, v) = (i as f64 / 50.0, (i * 7 % 50) as f64 / 50.0);
            let a = e.eval(&[u, v], 1);
            assert!((-1.0..=1.0).contains(&a));
            assert_eq!(a, e.eval(&[u, v], 1));
            differs |= a != e.eval(&[u, v], 2);
        }
        assert!(differs);
    }

    #[test]
    fn errors_point_at_the_column() {
        let e = Expr::parse("base + tread", &["base"]).unwrap_err();
        assert_eq!(e.column, 8);
        assert!(e.message.contains("unknown variable `tread`"), "{e}");
        let e = Expr::parse("floor(u", &["u"]).unwrap_err();
        assert!(e.message.contains("expected `)`"), "{e}");
        let e = Expr::parse("1 +", &[]).unwrap_err();
        assert_eq!(e.column, 4);
        let e = Expr::parse("frob(1)", &[]).unwrap_err();
        assert!(e.message.contains("unknown function"), "{e}");
        let e = Expr::parse("min(1)", &[]).unwrap_err();
        assert!(e.message.contains("at least 2"), "{e}");
        let e = Expr::parse("1 $ 2", &[]).unwrap_err();
        assert_eq!(e.column, 3);
        let e = Expr::parse("1 2", &[]).unwrap_err();
        assert!(e.message.contains("after a complete expression"), "{e}");
        let deep = format!("{}1{}", "(".repeat(500), ")".repeat(500));
        let e = Expr::parse(&deep, &[]).unwrap_err();
        assert!(e.message.contains("nested more than"), "{e}");
        let long = "1+".repeat(3000) + "1";
        assert!(Expr::parse(&long, &[])
            .unwrap_err()
            .message
            .contains("at most 4000"));
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_text_never_panics(text in "[-+*/%^()<>=!&|,. a-z0-9]{0,60}") {
            if let Ok(e) = Expr::parse(&text, &["u", "v"]) {
                let _ = e.eval(&[0.3, 0.7], 1);
            }
        }
    }
}
