//! A reader for the thesis's brace-delimited lists (App. D.2): `{1, 2.5, -3e-4}`, nested
//! `{{..}, {..}}`, one top-level list per record (usually per line). Hand-written because the
//! format is this small; every error names the file, the line and what was expected.
//! Nesting deeper than [`MAX_BRACE_DEPTH`] is refused before the reader recurses into it, so
//! `{{{{…` cannot overflow the stack.

use std::path::{Path, PathBuf};

use crate::limits::MAX_BRACE_DEPTH;
use crate::Error;

/// A parsed value with the 1-based line it starts on.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Node {
    /// A finite number.
    Num(f64, usize),
    /// A brace list.
    List(Vec<Node>, usize),
}

impl Node {
    pub(crate) fn line(&self) -> usize {
        match self {
            Node::Num(_, l) | Node::List(_, l) => *l,
        }
    }
}

/// Parse context: the file name for errors.
pub(crate) struct Ctx<'a> {
    pub(crate) path: &'a Path,
}

impl Ctx<'_> {
    pub(crate) fn err(
        &self,
        line: usize,
        expected: impl Into<String>,
        found: impl Into<String>,
    ) -> Error {
        Error::Parse {
            path: PathBuf::from(self.path),
            line,
            expected: expected.into(),
            found: found.into(),
        }
    }

    /// A list of exactly `n` numbers.
    pub(crate) fn numbers(
        &self,
        node: &Node,
        n: Option<usize>,
        what: &str,
    ) -> Result<Vec<f64>, Error> {
        let Node::List(items, line) = node else {
            return Err(self.err(
                node.line(),
                format!("{what} as a brace list"),
                "a bare number",
            ));
        };
        if let Some(n) = n {
            if items.len() != n {
                return Err(self.err(
                    *line,
                    format!("{what} with {n} numbers"),
                    format!("{} entries", items.len()),
                ));
            }
        }
        items
            .iter()
            .map(|i| match i {
                Node::Num(x, _) => Ok(*x),
                Node::List(_, l) => {
                    Err(self.err(*l, format!("a number in {what}"), "a nested list"))
                }
            })
            .collect()
    }

    /// A list of exactly `n` sub-lists.
    pub(crate) fn lists<'n>(
        &self,
        node: &'n Node,
        n: usize,
        what: &str,
    ) -> Result<&'n [Node], Error> {
        match node {
            Node::List(items, line) => {
                if items.len() != n {
                    return Err(self.err(
                        *line,
                        format!("{what} with {n} brace lists"),
                        format!("{} entries", items.len()),
                    ));
                }
                Ok(items)
            }
            Node::Num(_, l) => Err(self.err(*l, what.to_string(), "a bare number")),
        }
    }
}

/// Parses every top-level record of `text`. Top-level records may be separated by
/// whitespace or commas.
pub(crate) fn parse_records(path: &Path, text: &str) -> Result<Vec<Node>, Error> {
    let ctx = Ctx { path };
    let mut p = Parser {
        s: text.as_bytes(),
        i: 0,
        line: 1,
        ctx: &ctx,
    };
    let mut out = Vec::new();
    loop {
        p.skip_ws_and(b',');
        match p.peek() {
            None => break,
            Some(b'{') => out.push(p.list(1)?),
            Some(c) => {
                return Err(ctx.err(
                    p.line,
                    "`{` (start of a record)",
                    format!("`{}`", c as char),
                ))
            }
        }
    }
    Ok(out)
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
    line: usize,
    ctx: &'a Ctx<'a>,
}

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    /// The line of the last non-blank character: where a truncated file ends.
    fn eof_line(&self) -> usize {
        let end = self
            .s
            .iter()
            .rposition(|c| !c.is_ascii_whitespace())
            .unwrap_or(0);
        1 + self.s[..end].iter().filter(|&&c| c == b'\n').count()
    }

    fn skip_ws_and(&mut self, extra: u8) {
        while let Some(c) = self.peek() {
            if c == b'\n' {
                self.line += 1;
            } else if !(c.is_ascii_whitespace() || c == extra) {
                break;
            }
            self.i += 1;
        }
    }

    fn skip_ws(&mut self) {
        self.skip_ws_and(b' ');
    }

    /// A brace list at nesting level `depth` (1 for a record); its `{` is next.
    fn list(&mut self, depth: usize) -> Result<Node, Error> {
        let start = self.line;
        self.i += 1; // `{`
        let mut items = Vec::new();
        self.skip_ws();
        if self.peek() == Some(b'}') {
            self.i += 1;
            return Ok(Node::List(items, start));
        }
        loop {
            self.skip_ws();
            match self.peek() {
                Some(b'{') if depth >= MAX_BRACE_DEPTH => {
                    return Err(Error::Limit {
                        context: format!("{}:{}", self.ctx.path.display(), self.line),
                        what: "the nesting depth of brace lists".into(),
                        value: format!("more than {MAX_BRACE_DEPTH}"),
                        limit: format!("{MAX_BRACE_DEPTH} levels (the format needs 3)"),
                    })
                }
                Some(b'{') => items.push(self.list(depth + 1)?),
                Some(_) => items.push(self.number()?),
                None => {
                    return Err(self.ctx.err(
                        self.eof_line(),
                        format!("a value or `}}` closing the list opened on line {start}"),
                        "end of file (truncated?)",
                    ))
                }
            }
            self.skip_ws();
            match self.peek() {
                Some(b',') => self.i += 1,
                Some(b'}') => {
                    self.i += 1;
                    return Ok(Node::List(items, start));
                }
                Some(c) => {
                    return Err(self
                        .ctx
                        .err(self.line, "`,` or `}`", format!("`{}`", c as char)))
                }
                None => {
                    return Err(self.ctx.err(
                        self.eof_line(),
                        format!("`,` or `}}` closing the list opened on line {start}"),
                        "end of file (truncated?)",
                    ))
                }
            }
        }
    }

    fn number(&mut self) -> Result<Node, Error> {
        let line = self.line;
        let st = self.i;
        while let Some(c) = self.peek() {
            if c == b',' || c == b'}' || c == b'{' || c.is_ascii_whitespace() {
                break;
            }
            self.i += 1;
        }
        let tok = String::from_utf8_lossy(&self.s[st..self.i]).into_owned();
        // Mathematica writes exponents as `1.5*^-7`.
        let t = tok.replace("*^", "e");
        match t.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Node::Num(x, line)),
            Ok(_) => Err(self.ctx.err(line, "a finite number", format!("`{tok}`"))),
            Err(_) => Err(self.ctx.err(line, "a number", format!("`{tok}`"))),
        }
    }
}

pub(crate) use crate::numfmt::fmt_num;

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Result<Vec<Node>, Error> {
        parse_records(Path::new("t.txt"), s)
    }

    #[test]
    fn nested_and_numbers() {
        let r = p("{1, -2.5e-3, 3*^2}\n{{1,2},{3}}\n").expect("parses");
        assert_eq!(r.len(), 2);
        assert_eq!(
            r[0],
            Node::List(
                vec![
                    Node::Num(1.0, 1),
                    Node::Num(-2.5e-3, 1),
                    Node::Num(300.0, 1)
                ],
                1
            )
        );
        assert_eq!(r[1].line(), 2);
    }

    #[test]
    fn errors_name_line_and_expectation() {
        let e = p("{1, 2}\n{3, 4\n").expect_err("truncated").to_string();
        assert!(e.contains("t.txt:2") && e.contains("end of file"), "{e}");
        let e = p("{1, nan}").expect_err("nan").to_string();
        assert!(e.contains("finite number") && e.contains("t.txt:1"), "{e}");
        let e = p("{1, x}").expect_err("junk").to_string();
        assert!(e.contains("expected a number, found `x`"), "{e}");
        let e = p("1, 2").expect_err("no braces").to_string();
        assert!(e.contains("start of a record"), "{e}");
    }

    #[test]
    fn deep_nesting_is_refused_not_a_stack_overflow() {
        // The reproduction: 20,000 opening braces (an abort before the limit).
        let e = p(&"{".repeat(20_000)).expect_err("deep").to_string();
        assert!(
            e.contains("t.txt:1") && e.contains("nesting depth") && e.contains("16 levels"),
            "{e}"
        );
        // And on a later line, closed properly: still refused, at its line.
        let deep = format!("{{1}}\n{}{}", "{".repeat(40), "}".repeat(40));
        let e = p(&deep).expect_err("deep").to_string();
        assert!(e.contains("t.txt:2") && e.contains("over the limit"), "{e}");
        // Exactly at the limit is fine.
        let ok = format!(
            "{}1{}",
            "{".repeat(MAX_BRACE_DEPTH),
            "}".repeat(MAX_BRACE_DEPTH)
        );
        assert_eq!(p(&ok).expect("at the limit").len(), 1);
    }

    #[test]
    fn numbers_round_trip_through_text() {
        for x in [
            0.0,
            1.0,
            -71.0,
            1e-20,
            0.1 + 0.2,
            123456.789,
            -3.5e17,
            f64::MIN_POSITIVE,
        ] {
            assert_eq!(fmt_num(x).parse::<f64>().expect("parses"), x);
        }
    }
}
