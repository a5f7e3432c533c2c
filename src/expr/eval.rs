//! Evaluation of bound expressions: one generic walker over [`Scalar`]s,
//! instantiated for `f64` (points) and [`Interval`] (sound enclosures),
//! with the three-valued [`Truth`] of interval comparisons.

use crate::geom::{Interval, Truth};

use super::compiled::{BoolOp, Bound, CmpOp, Fn1, Fn2, NumOp, Root};
use super::scalar::Scalar;

/// Evaluate a numeric subtree.
pub(crate) fn eval_num<T: Scalar>(op: &NumOp, s: &[T]) -> T {
    match op {
        NumOp::Const(v, iv) => T::folded(*v, *iv),
        NumOp::Slot(i) => s[*i],
        NumOp::Neg(a) => eval_num(a, s).neg(),
        NumOp::Add(a, b) => eval_num(a, s).add(eval_num(b, s)),
        NumOp::Sub(a, b) => eval_num(a, s).sub(eval_num(b, s)),
        NumOp::Mul(a, b) => eval_num(a, s).mul(eval_num(b, s)),
        NumOp::Div(a, b) => eval_num(a, s).div(eval_num(b, s)),
        NumOp::Pow(a, b) => eval_num(a, s).pow(eval_num(b, s)),
        NumOp::PowI(a, n) => eval_num(a, s).powi(*n),
        NumOp::F1(f, a) => {
            let x = eval_num(a, s);
            match f {
                Fn1::Sin => x.sin(),
                Fn1::Cos => x.cos(),
                Fn1::Tan => x.tan(),
                Fn1::Atan => x.atan(),
                Fn1::Exp => x.exp(),
                Fn1::Ln => x.ln(),
                Fn1::Sqrt => x.sqrt(),
                Fn1::Abs => x.abs(),
            }
        }
        NumOp::F2(f, a, b) => {
            let (x, y) = (eval_num(a, s), eval_num(b, s));
            match f {
                Fn2::Atan2 => x.atan2(y),
                Fn2::Min => x.min(y),
                Fn2::Max => x.max(y),
            }
        }
    }
}

fn compare<T: Scalar>(c: CmpOp, x: T, y: T) -> T::Bool {
    match c {
        CmpOp::Lt => x.lt(y),
        CmpOp::Le => x.le(y),
        CmpOp::Gt => x.gt(y),
        CmpOp::Ge => x.ge(y),
        CmpOp::Eq => x.eq(y),
        CmpOp::Ne => x.ne(y),
    }
}

/// Evaluate a boolean subtree.
fn eval_truth<T: Scalar>(op: &BoolOp, s: &[T]) -> T::Bool {
    match op {
        BoolOp::Cmp(c, a, b) => compare(*c, eval_num(a, s), eval_num(b, s)),
        BoolOp::And(a, b) => T::and(eval_truth(a, s), eval_truth(b, s)),
        BoolOp::Or(a, b) => T::or(eval_truth(a, s), eval_truth(b, s)),
        BoolOp::Not(a) => T::not(eval_truth(a, s)),
    }
}

/// Robustness of a boolean subtree at a point.
fn robust(op: &BoolOp, s: &[f64]) -> f64 {
    match op {
        BoolOp::Cmp(c, a, b) => {
            let (x, y) = (eval_num(a, s), eval_num(b, s));
            let r = match c {
                CmpOp::Lt | CmpOp::Le => y - x,
                CmpOp::Gt | CmpOp::Ge => x - y,
                CmpOp::Eq => -(x - y).abs(),
                CmpOp::Ne => (x - y).abs(),
            };
            if !r.is_nan() {
                r
            } else if compare(*c, x, y) {
                // NaN or inf - inf: fall back to the sign of the verdict.
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            }
        }
        BoolOp::And(a, b) => robust(a, s).min(robust(b, s)),
        BoolOp::Or(a, b) => robust(a, s).max(robust(b, s)),
        BoolOp::Not(a) => -robust(a, s),
    }
}

impl Bound {
    /// Evaluate a numeric expression (a boolean one gives NaN; debug builds assert).
    pub fn eval<T: Scalar>(&self, slots: &[T]) -> T {
        debug_assert!(
            matches!(self.root, Root::Num(_)),
            "eval of a boolean expression"
        );
        match &self.root {
            Root::Num(n) => eval_num(n, slots),
            Root::Bool(_) => T::constant(f64::NAN),
        }
    }

    /// Evaluate a boolean expression (a numeric one is read as `expr != 0`; debug builds assert).
    pub fn eval_bool<T: Scalar>(&self, slots: &[T]) -> T::Bool {
        debug_assert!(
            matches!(self.root, Root::Bool(_)),
            "eval_bool of a numeric expression"
        );
        match &self.root {
            Root::Bool(b) => eval_truth(b, slots),
            Root::Num(n) => eval_num(n, slots).ne(T::constant(0.0)),
        }
    }

    /// Evaluate a numeric expression at a point.
    pub fn eval_f64(&self, slots: &[f64]) -> f64 {
        self.eval(slots)
    }

    /// A sound enclosure of a numeric expression over a box.
    pub fn eval_interval(&self, slots: &[Interval]) -> Interval {
        self.eval(slots)
    }

    /// Whether a boolean expression holds at a point.
    pub fn holds(&self, slots: &[f64]) -> bool {
        self.eval_bool(slots)
    }

    /// Whether a boolean expression holds everywhere, nowhere, or neither, on a box.
    pub fn truth(&self, slots: &[Interval]) -> Truth {
        self.eval_bool(slots)
    }

    /// Robustness (signed distance to violation) of a Bool expression at a point: `a < b`, `a <= b` → b − a; `a > b`, `a >= b` → a − b; `a == b` → −|a−b|; `a != b` → |a−b|; `&&` → min; `||` → max; `!` → negation. Positive means satisfied with margin.
    ///
    /// A comparison whose difference is NaN (a NaN operand, or `inf - inf`)
    /// scores `+inf` if it holds and `-inf` if not, so the sign always agrees
    /// with [`Bound::holds`]. A numeric expression returns its value.
    pub fn robustness(&self, slots: &[f64]) -> f64 {
        debug_assert!(
            matches!(self.root, Root::Bool(_)),
            "robustness of a numeric expression"
        );
        match &self.root {
            Root::Bool(b) => robust(b, slots),
            Root::Num(n) => eval_num(n, slots),
        }
    }
}
