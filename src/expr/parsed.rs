//! The parsed, unbound expression: its source text and its syntax tree.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::ast::{Node, VarRef};
use super::{parser, ExprError};

/// A parsed but unbound expression: the source text and its syntax tree.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    src: String,
    root: Node,
}

impl Expr {
    /// Parse an expression; errors carry the 1-based column of the problem.
    pub fn parse(src: &str) -> Result<Expr, ExprError> {
        let root = parser::parse(src)?;
        Ok(Expr {
            src: src.to_string(),
            root,
        })
    }

    /// The source text the expression was parsed from.
    pub fn source(&self) -> &str {
        &self.src
    }

    /// The distinct variables referenced, in order of first appearance
    /// (including `pi`, which the resolver may leave to the built-in).
    pub fn variables(&self) -> Vec<VarRef> {
        let mut out: Vec<VarRef> = Vec::new();
        self.root.for_each_var(&mut |v, _| {
            if !out.contains(v) {
                out.push(v.clone());
            }
        });
        out
    }

    pub(crate) fn root(&self) -> &Node {
        &self.root
    }
}

impl FromStr for Expr {
    type Err = ExprError;
    fn from_str(s: &str) -> Result<Expr, ExprError> {
        Expr::parse(s)
    }
}

impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.src)
    }
}

impl Serialize for Expr {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.src)
    }
}

impl<'de> Deserialize<'de> for Expr {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Expr, D::Error> {
        let s = String::deserialize(d)?;
        Expr::parse(&s).map_err(serde::de::Error::custom)
    }
}
