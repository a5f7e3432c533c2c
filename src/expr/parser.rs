//! Pratt parser: tokens to a syntax tree.
//!
//! Binding powers (left, right), lowest first: `||` (1, 2), `&&` (3, 4),
//! prefix `!` (operand at 5), comparisons (7, 8, non-associative), `+ -`
//! (9, 10), `* /` (11, 12), prefix `-` (operand at 13), `^` (16, 15: right
//! associative and tighter than unary minus).

use super::ast::{BinOp, Func, Node, NodeKind, VarRef};
use super::lexer::{lex, Tok, Token};
use super::ExprError;

/// Deepest syntax tree accepted (keeps the recursive passes off the stack limit).
const MAX_DEPTH: usize = 512;

const NOT_BP: u8 = 5;
const NEG_BP: u8 = 13;

/// Parse a whole expression.
pub(crate) fn parse(src: &str) -> Result<Node, ExprError> {
    let toks = lex(src)?;
    if toks.len() == 1 {
        return Err(ExprError::parse(src, 1, "empty expression"));
    }
    let mut p = Parser {
        src,
        toks,
        pos: 0,
        nesting: 0,
    };
    let root = p.expr(0)?;
    let t = p.peek();
    if t.tok != Tok::Eof {
        return Err(ExprError::parse(
            src,
            t.col,
            format!("unexpected {} after expression", t.tok.describe()),
        ));
    }
    Ok(root)
}

struct Parser<'a> {
    src: &'a str,
    toks: Vec<Token>,
    pos: usize,
    /// Current recursion depth of `expr`.
    nesting: usize,
}

fn infix(tok: &Tok) -> Option<(BinOp, u8, u8)> {
    Some(match tok {
        Tok::OrOr => (BinOp::Or, 1, 2),
        Tok::AndAnd => (BinOp::And, 3, 4),
        Tok::Lt => (BinOp::Lt, 7, 8),
        Tok::Le => (BinOp::Le, 7, 8),
        Tok::Gt => (BinOp::Gt, 7, 8),
        Tok::Ge => (BinOp::Ge, 7, 8),
        Tok::EqEq => (BinOp::Eq, 7, 8),
        Tok::Ne => (BinOp::Ne, 7, 8),
        Tok::Plus => (BinOp::Add, 9, 10),
        Tok::Minus => (BinOp::Sub, 9, 10),
        Tok::Star => (BinOp::Mul, 11, 12),
        Tok::Slash => (BinOp::Div, 11, 12),
        Tok::Caret => (BinOp::Pow, 16, 15),
        _ => return None,
    })
}

impl Parser<'_> {
    fn peek(&self) -> &Token {
        &self.toks[self.pos]
    }

    fn next(&mut self) -> Token {
        let t = self.toks[self.pos].clone();
        if t.tok != Tok::Eof {
            self.pos += 1;
        }
        t
    }

    fn err<T>(&self, col: usize, msg: impl Into<String>) -> Result<T, ExprError> {
        Err(ExprError::parse(self.src, col, msg))
    }

    fn node(&self, col: usize, kind: NodeKind) -> Result<Node, ExprError> {
        let depth = 1 + match &kind {
            NodeKind::Num(_) | NodeKind::Var(_) => 0,
            NodeKind::Neg(a) | NodeKind::Not(a) => a.depth,
            NodeKind::Binary { lhs, rhs, .. } => lhs.depth.max(rhs.depth),
            NodeKind::Call(_, args) => args.iter().map(|a| a.depth).max().unwrap_or(0),
        };
        if depth > MAX_DEPTH {
            return self.err(col, "expression is nested too deeply");
        }
        Ok(Node { col, depth, kind })
    }

    /// Parse an expression whose infix operators all bind at least `min_bp`.
    fn expr(&mut self, min_bp: u8) -> Result<Node, ExprError> {
        if self.nesting >= MAX_DEPTH {
            return self.err(self.peek().col, "expression is nested too deeply");
        }
        self.nesting += 1;
        let r = self.expr_inner(min_bp);
        self.nesting -= 1;
        r
    }

    fn expr_inner(&mut self, min_bp: u8) -> Result<Node, ExprError> {
        let mut lhs = self.prefix()?;
        while let Some((op, lbp, rbp)) = infix(&self.peek().tok) {
            if lbp < min_bp {
                break;
            }
            let op_col = self.next().col;
            let rhs = self.expr(rbp)?;
            let col = lhs.col;
            let kind = NodeKind::Binary {
                op,
                op_col,
                lhs: Box::new(lhs),
                rhs: Box::new(rhs),
            };
            lhs = self.node(col, kind)?;
            if op.is_comparison() {
                let t = self.peek();
                if matches!(infix(&t.tok), Some((o, ..)) if o.is_comparison()) {
                    return self.err(
                        t.col,
                        "comparisons cannot be chained (use `&&` to combine them)",
                    );
                }
            }
        }
        Ok(lhs)
    }

    /// Parse an operand: literal, variable, call, parenthesised expression
    /// or prefix operator application.
    fn prefix(&mut self) -> Result<Node, ExprError> {
        let t = self.next();
        let col = t.col;
        match t.tok {
            Tok::Num(v) => self.node(col, NodeKind::Num(v)),
            Tok::Scoped(scope, name) => self.node(col, NodeKind::Var(VarRef::scoped(scope, name))),
            Tok::Ident(name) => {
                if self.peek().tok == Tok::LParen {
                    self.call(&name, col)
                } else {
                    self.node(col, NodeKind::Var(VarRef::local(name)))
                }
            }
            Tok::LParen => {
                let inner = self.expr(0)?;
                let close = self.next();
                if close.tok != Tok::RParen {
                    return self.err(
                        close.col,
                        format!("expected `)`, found {}", close.tok.describe()),
                    );
                }
                Ok(inner)
            }
            Tok::Minus => {
                let a = self.expr(NEG_BP)?;
                self.node(col, NodeKind::Neg(Box::new(a)))
            }
            Tok::Bang => {
                let a = self.expr(NOT_BP)?;
                self.node(col, NodeKind::Not(Box::new(a)))
            }
            other => self.err(
                col,
                format!("expected an expression, found {}", other.describe()),
            ),
        }
    }

    /// Parse `name(args...)`; the current token is the `(`.
    fn call(&mut self, name: &str, col: usize) -> Result<Node, ExprError> {
        let Some(func) = Func::by_name(name) else {
            return self.err(col, format!("unknown function '{name}'"));
        };
        self.next(); // `(`
        let mut args = Vec::new();
        if self.peek().tok == Tok::RParen {
            self.next();
        } else {
            loop {
                args.push(self.expr(0)?);
                let t = self.next();
                match t.tok {
                    Tok::Comma => continue,
                    Tok::RParen => break,
                    other => {
                        return self.err(
                            t.col,
                            format!("expected `,` or `)`, found {}", other.describe()),
                        )
                    }
                }
            }
        }
        if args.len() != func.arity() {
            let n = func.arity();
            let s = if n == 1 { "" } else { "s" };
            return self.err(
                col,
                format!(
                    "function '{name}' takes {n} argument{s}, got {}",
                    args.len()
                ),
            );
        }
        self.node(col, NodeKind::Call(func, args))
    }
}
