//! The compiled form of an expression: variables bound to slots, operators
//! resolved, constants folded. [`Bound`] is what evaluation and contraction read.

use crate::geom::Interval;

use super::ExprError;

/// What a variable resolves to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Binding {
    /// Index into the slice of values passed at evaluation time.
    Slot(usize),
    /// A fixed value.
    Const(f64),
}

/// The type of an expression.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ExprType {
    /// A real number.
    Num,
    /// A truth value (a comparison or a combination of comparisons).
    Bool,
}

/// One-argument functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fn1 {
    Sin,
    Cos,
    Tan,
    Atan,
    Exp,
    Ln,
    Sqrt,
    Abs,
}

/// Two-argument functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fn2 {
    Atan2,
    Min,
    Max,
}

/// Comparison operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum CmpOp {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

/// A compiled numeric subexpression.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum NumOp {
    /// A folded constant: its `f64` value and a sound enclosure of it.
    Const(f64, Interval),
    Slot(usize),
    Neg(Box<NumOp>),
    Add(Box<NumOp>, Box<NumOp>),
    Sub(Box<NumOp>, Box<NumOp>),
    Mul(Box<NumOp>, Box<NumOp>),
    Div(Box<NumOp>, Box<NumOp>),
    Pow(Box<NumOp>, Box<NumOp>),
    /// Power with an integer literal exponent.
    PowI(Box<NumOp>, i32),
    F1(Fn1, Box<NumOp>),
    F2(Fn2, Box<NumOp>, Box<NumOp>),
}

/// A compiled boolean subexpression.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum BoolOp {
    Cmp(CmpOp, NumOp, NumOp),
    And(Box<BoolOp>, Box<BoolOp>),
    Or(Box<BoolOp>, Box<BoolOp>),
    Not(Box<BoolOp>),
}

/// The root of a compiled expression.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Root {
    Num(NumOp),
    Bool(BoolOp),
}

/// A bound, type-checked and compiled expression, ready to evaluate.
#[derive(Clone, Debug, PartialEq)]
pub struct Bound {
    pub(super) src: String,
    pub(crate) root: Root,
    pub(super) slots: usize,
}

impl Bound {
    /// The expression's type.
    pub fn ty(&self) -> ExprType {
        match self.root {
            Root::Num(_) => ExprType::Num,
            Root::Bool(_) => ExprType::Bool,
        }
    }

    /// The source text of the expression.
    pub fn source(&self) -> &str {
        &self.src
    }

    /// Highest slot index used + 1 (0 if none), so callers can check slice lengths.
    pub fn slots_needed(&self) -> usize {
        self.slots
    }

    /// Check that the expression is numeric (a type error at column 1 otherwise).
    pub fn expect_num(self) -> Result<Bound, ExprError> {
        match self.root {
            Root::Num(_) => Ok(self),
            Root::Bool(_) => Err(ExprError::ty(
                &self.src,
                1,
                "expected a numeric expression, found a boolean one",
            )),
        }
    }

    /// Check that the expression is boolean (a type error at column 1 otherwise).
    pub fn expect_bool(self) -> Result<Bound, ExprError> {
        match self.root {
            Root::Bool(_) => Ok(self),
            Root::Num(_) => Err(ExprError::ty(
                &self.src,
                1,
                "expected a boolean expression (a comparison), found a numeric one",
            )),
        }
    }
}
