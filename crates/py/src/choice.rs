//! String-valued keyword arguments (`jacobian="fd"`, `variant="de"`, …): one table per Rust
//! enum gives both directions of the mapping and the error message, so a name is written
//! once.

use crate::error::{Error, Result};

/// The Python names of the values of `T`, for the keyword argument `arg`.
pub struct Choices<T: 'static> {
    /// Name of the keyword argument, for error messages.
    pub arg: &'static str,
    /// Each Python name with its value; the first name of a value is the one reported.
    pub table: &'static [(&'static str, T)],
}

impl<T: Copy + PartialEq> Choices<T> {
    /// The value named `s`, or an error listing the accepted names:
    /// `jacobian: expected "analytic" or "fd", got "exact"`.
    pub fn parse(&self, s: &str) -> Result<T> {
        if let Some((_, v)) = self.table.iter().find(|(n, _)| *n == s) {
            return Ok(*v);
        }
        let names: Vec<String> = self.table.iter().map(|(n, _)| format!("{n:?}")).collect();
        let listed = match names.split_last() {
            Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
            _ => names.join(""),
        };
        Err(Error::value(format!(
            "{}: expected {listed}, got {s:?}",
            self.arg
        )))
    }

    /// The Python name of `v` (every value of `T` is in the table; `"?"` would mean a table
    /// out of date with its enum, which the tests of each table rule out).
    pub fn name(&self, v: T) -> &'static str {
        self.table
            .iter()
            .find(|(_, x)| *x == v)
            .map_or("?", |(n, _)| n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy, PartialEq, Debug)]
    enum Abc {
        A,
        B,
        C,
    }

    const ABC: Choices<Abc> = Choices {
        arg: "abc",
        table: &[("a", Abc::A), ("b", Abc::B), ("c", Abc::C)],
    };

    #[test]
    fn both_directions_and_the_message() {
        assert_eq!(ABC.parse("b").ok(), Some(Abc::B));
        assert_eq!(ABC.name(Abc::C), "c");
        match ABC.parse("d") {
            Err(Error::Value(m)) => assert_eq!(m, r#"abc: expected "a", "b" or "c", got "d""#),
            other => panic!("{other:?}"),
        }
        let two = Choices {
            arg: "x",
            table: &[("p", 1), ("q", 2)],
        };
        match two.parse("r") {
            Err(Error::Value(m)) => assert_eq!(m, r#"x: expected "p" or "q", got "r""#),
            other => panic!("{other:?}"),
        }
    }
}
