//! Binding: resolving variables to slots, type-checking and compiling an
//! [`Expr`] into its evaluable [`Bound`] form.

use std::f64::consts::PI;

use crate::geom::Interval;

use super::ast::{BinOp, Func, Node, NodeKind, VarRef};
use super::compiled::{Binding, BoolOp, Bound, CmpOp, Fn1, Fn2, NumOp, Root};
use super::eval::eval_num;
use super::parsed::Expr;
use super::ExprError;

impl Expr {
    /// Resolve every variable with `resolve`; `None` means unknown → ExprError::UnknownVariable (first unknown, with its column).
    ///
    /// An unscoped `pi` the resolver leaves unknown is the constant π. The
    /// tree is then type-checked and constant subtrees are folded.
    pub fn bind(&self, resolve: &dyn Fn(&VarRef) -> Option<Binding>) -> Result<Bound, ExprError> {
        let src = self.source();
        let mut leaves = Vec::new();
        let mut unknown = None;
        self.root().for_each_var(&mut |v, col| {
            if unknown.is_some() {
                return;
            }
            match resolve(v) {
                Some(Binding::Slot(i)) => leaves.push(NumOp::Slot(i)),
                Some(Binding::Const(c)) => leaves.push(NumOp::Const(c, Interval::point(c))),
                None if v.scope.is_none() && v.name == "pi" => {
                    // The f64 PI is just below the real π.
                    leaves.push(NumOp::Const(PI, Interval::raw(PI, PI.next_up())));
                }
                None => unknown = Some((v.to_string(), col)),
            }
        });
        if let Some((name, col)) = unknown {
            return Err(ExprError::UnknownVariable {
                src: src.to_string(),
                col,
                name,
            });
        }
        let mut b = Binder {
            src,
            leaves: leaves.into_iter(),
            slots: 0,
        };
        let root = match b.node(self.root())? {
            Typed::Num(n) => Root::Num(n),
            Typed::Bool(t) => Root::Bool(t),
        };
        Ok(Bound {
            src: src.to_string(),
            root,
            slots: b.slots,
        })
    }
}

enum Typed {
    Num(NumOp),
    Bool(BoolOp),
}

struct Binder<'a> {
    src: &'a str,
    /// Resolved variables, in the same left-to-right order as the tree walk.
    leaves: std::vec::IntoIter<NumOp>,
    slots: usize,
}

impl NumOp {
    fn is_const(&self) -> bool {
        matches!(self, NumOp::Const(..))
    }

    /// Whether every direct operand is a constant (so the node can be folded).
    fn operands_const(&self) -> bool {
        match self {
            NumOp::Const(..) | NumOp::Slot(_) => false,
            NumOp::Neg(a) | NumOp::PowI(a, _) | NumOp::F1(_, a) => a.is_const(),
            NumOp::Add(a, b)
            | NumOp::Sub(a, b)
            | NumOp::Mul(a, b)
            | NumOp::Div(a, b)
            | NumOp::Pow(a, b)
            | NumOp::F2(_, a, b) => a.is_const() && b.is_const(),
        }
    }
}

/// Replace a node with constant operands by its value, computed both as an
/// `f64` and as an interval enclosure.
fn fold(op: NumOp) -> NumOp {
    if !op.operands_const() {
        return op;
    }
    let v = eval_num::<f64>(&op, &[]);
    let iv = eval_num::<Interval>(&op, &[]);
    NumOp::Const(v, iv)
}

/// The exponent of `x^n` when `n` is an integer-valued number literal,
/// possibly negated (`x^2`, `x^-1`, `x^(-3)`).
fn int_exponent(e: &Node) -> Option<i32> {
    let v = match &e.kind {
        NodeKind::Num(v) => *v,
        NodeKind::Neg(a) => match a.kind {
            NodeKind::Num(v) => -v,
            _ => return None,
        },
        _ => return None,
    };
    (v.fract() == 0.0 && v.abs() <= i32::MAX as f64).then_some(v as i32)
}

impl Binder<'_> {
    fn num(&mut self, n: &Node, what: &str) -> Result<NumOp, ExprError> {
        match self.node(n)? {
            Typed::Num(x) => Ok(x),
            Typed::Bool(_) => Err(ExprError::ty(
                self.src,
                n.col,
                format!("{what} must be a number, found a boolean"),
            )),
        }
    }

    fn boolean(&mut self, n: &Node, what: &str) -> Result<BoolOp, ExprError> {
        match self.node(n)? {
            Typed::Bool(x) => Ok(x),
            Typed::Num(_) => Err(ExprError::ty(
                self.src,
                n.col,
                format!("{what} must be a boolean (a comparison), found a number"),
            )),
        }
    }

    fn node(&mut self, n: &Node) -> Result<Typed, ExprError> {
        let num = match &n.kind {
            NodeKind::Num(v) => NumOp::Const(*v, Interval::point(*v)),
            NodeKind::Var(_) => {
                // The pre-pass resolved every variable, in this walk's order.
                let leaf = self
                    .leaves
                    .next()
                    .unwrap_or(NumOp::Const(f64::NAN, Interval::NAN));
                if let NumOp::Slot(i) = leaf {
                    self.slots = self.slots.max(i + 1);
                }
                leaf
            }
            NodeKind::Neg(a) => fold(NumOp::Neg(Box::new(self.num(a, "operand of `-`")?))),
            NodeKind::Not(a) => {
                let a = self.boolean(a, "operand of `!`")?;
                return Ok(Typed::Bool(BoolOp::Not(Box::new(a))));
            }
            NodeKind::Binary { op, lhs, rhs, .. } => return self.binary(*op, lhs, rhs),
            NodeKind::Call(f, args) => self.call(*f, args)?,
        };
        Ok(Typed::Num(num))
    }

    fn binary(&mut self, op: BinOp, lhs: &Node, rhs: &Node) -> Result<Typed, ExprError> {
        let what = format!("operand of `{}`", op.symbol());
        if matches!(op, BinOp::And | BinOp::Or) {
            let a = Box::new(self.boolean(lhs, &what)?);
            let b = Box::new(self.boolean(rhs, &what)?);
            return Ok(Typed::Bool(if op == BinOp::And {
                BoolOp::And(a, b)
            } else {
                BoolOp::Or(a, b)
            }));
        }
        let a = self.num(lhs, &what)?;
        let b = self.num(rhs, &what)?;
        let cmp = match op {
            BinOp::Lt => Some(CmpOp::Lt),
            BinOp::Le => Some(CmpOp::Le),
            BinOp::Gt => Some(CmpOp::Gt),
            BinOp::Ge => Some(CmpOp::Ge),
            BinOp::Eq => Some(CmpOp::Eq),
            BinOp::Ne => Some(CmpOp::Ne),
            _ => None,
        };
        if let Some(c) = cmp {
            return Ok(Typed::Bool(BoolOp::Cmp(c, a, b)));
        }
        let out = match op {
            BinOp::Add => NumOp::Add(Box::new(a), Box::new(b)),
            BinOp::Sub => NumOp::Sub(Box::new(a), Box::new(b)),
            BinOp::Mul => NumOp::Mul(Box::new(a), Box::new(b)),
            BinOp::Div => NumOp::Div(Box::new(a), Box::new(b)),
            _ => match int_exponent(rhs) {
                Some(k) => NumOp::PowI(Box::new(a), k),
                None => NumOp::Pow(Box::new(a), Box::new(b)),
            },
        };
        Ok(Typed::Num(fold(out)))
    }

    fn call(&mut self, f: Func, args: &[Node]) -> Result<NumOp, ExprError> {
        let mut ops = Vec::with_capacity(2);
        for n in args {
            ops.push(Box::new(self.num(n, "function argument")?));
        }
        // The parser checked the arity; pad defensively rather than panic.
        ops.resize_with(2, || Box::new(NumOp::Const(f64::NAN, Interval::NAN)));
        let b = ops.pop().expect("two operands");
        let a = ops.pop().expect("two operands");
        let one = match f {
            Func::Sin => Fn1::Sin,
            Func::Cos => Fn1::Cos,
            Func::Tan => Fn1::Tan,
            Func::Atan => Fn1::Atan,
            Func::Exp => Fn1::Exp,
            Func::Ln => Fn1::Ln,
            Func::Sqrt => Fn1::Sqrt,
            Func::Abs => Fn1::Abs,
            Func::Atan2 => return Ok(fold(NumOp::F2(Fn2::Atan2, a, b))),
            Func::Min => return Ok(fold(NumOp::F2(Fn2::Min, a, b))),
            Func::Max => return Ok(fold(NumOp::F2(Fn2::Max, a, b))),
        };
        Ok(fold(NumOp::F1(one, a)))
    }
}
