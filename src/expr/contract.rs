//! Constraint contraction (HC4-revise): narrow a box to a smaller box that
//! still holds every point of the original box satisfying a boolean
//! expression.
//!
//! One forward evaluation per node gives its enclosure; the backward pass
//! intersects it with what the parent allows and projects the result onto
//! the operands (`a + b ∈ t` gives `a ∈ t − b`, and so on). Operations
//! without a cheap sound inverse (the elementary functions, powers) only
//! check feasibility and pass nothing down, so contraction is never wrong,
//! only sometimes weaker than it could be. All arithmetic is outward-rounded.

use crate::geom::Interval;

use super::compiled::{BoolOp, Bound, CmpOp, NumOp, Root};
use super::eval::eval_num;
use super::scalar::Scalar;

/// Whether `t` is a usable (non-NaN) interval.
fn ok(t: Interval) -> bool {
    !t.is_nan()
}

/// Narrow `s` so that `op` evaluates inside `target`; `false` if no point can.
fn revise(op: &NumOp, target: Interval, s: &mut [Interval]) -> bool {
    let v: Interval = eval_num(op, s);
    if !ok(v) {
        // Undefined somewhere on the box: nothing sound to conclude.
        return true;
    }
    let Some(t) = v.intersect(&target) else {
        return false;
    };
    match op {
        NumOp::Const(..) => true,
        NumOp::Slot(i) => match s[*i].intersect(&t) {
            Some(n) => {
                s[*i] = n;
                true
            }
            None => false,
        },
        NumOp::Neg(a) => revise(a, t.neg(), s),
        NumOp::Add(a, b) => {
            let vb: Interval = eval_num(b, s);
            if !revise(a, t.sub(vb), s) {
                return false;
            }
            let va: Interval = eval_num(a, s);
            revise(b, t.sub(va), s)
        }
        NumOp::Sub(a, b) => {
            let vb: Interval = eval_num(b, s);
            if !revise(a, t.add(vb), s) {
                return false;
            }
            let va: Interval = eval_num(a, s);
            revise(b, va.sub(t), s)
        }
        NumOp::Mul(a, b) => {
            let vb: Interval = eval_num(b, s);
            if !vb.contains(0.0) && !revise(a, t.div(vb), s) {
                return false;
            }
            let va: Interval = eval_num(a, s);
            if !va.contains(0.0) {
                return revise(b, t.div(va), s);
            }
            true
        }
        NumOp::Div(a, b) => {
            // a / b ∈ t with b ∌ 0 implies a ∈ t·b, and b ∈ a / t when t ∌ 0.
            let vb: Interval = eval_num(b, s);
            if vb.contains(0.0) {
                return true;
            }
            if !revise(a, t.mul(vb), s) {
                return false;
            }
            let va: Interval = eval_num(a, s);
            if !t.contains(0.0) {
                return revise(b, va.div(t), s);
            }
            true
        }
        NumOp::Pow(..) | NumOp::PowI(..) | NumOp::F1(..) | NumOp::F2(..) => true,
    }
}

/// Narrow `s` so that only points where `op` may hold remain; `false` if none can.
fn revise_bool(op: &BoolOp, s: &mut [Interval]) -> bool {
    match op {
        BoolOp::Cmp(c, a, b) => {
            let (va, vb): (Interval, Interval) = (eval_num(a, s), eval_num(b, s));
            if !ok(va) || !ok(vb) {
                return true;
            }
            let inf = f64::INFINITY;
            match c {
                // Strict and non-strict comparisons share the closed relaxation.
                CmpOp::Lt | CmpOp::Le => {
                    revise(a, Interval::raw(-inf, vb.hi), s) && {
                        let va: Interval = eval_num(a, s);
                        revise(b, Interval::raw(va.lo, inf), s)
                    }
                }
                CmpOp::Gt | CmpOp::Ge => {
                    revise(a, Interval::raw(vb.lo, inf), s) && {
                        let va: Interval = eval_num(a, s);
                        revise(b, Interval::raw(-inf, va.hi), s)
                    }
                }
                CmpOp::Eq => {
                    revise(a, vb, s) && {
                        let va: Interval = eval_num(a, s);
                        revise(b, va, s)
                    }
                }
                CmpOp::Ne => true,
            }
        }
        BoolOp::And(a, b) => revise_bool(a, s) && revise_bool(b, s),
        BoolOp::Or(a, b) => {
            let mut left = s.to_vec();
            let mut right = s.to_vec();
            match (revise_bool(a, &mut left), revise_bool(b, &mut right)) {
                (false, false) => false,
                (true, false) => {
                    s.copy_from_slice(&left);
                    true
                }
                (false, true) => {
                    s.copy_from_slice(&right);
                    true
                }
                (true, true) => {
                    for (x, (l, r)) in s.iter_mut().zip(left.iter().zip(&right)) {
                        *x = l.hull(r);
                    }
                    true
                }
            }
        }
        // A negation has no cheap sound projection; keep the box.
        BoolOp::Not(_) => true,
    }
}

impl Bound {
    /// Narrow the box `slots` to a box holding every one of its points where
    /// this boolean expression holds (HC4-revise, one pass). Returns `false`
    /// when no point of the box can satisfy it; `slots` is then unspecified.
    ///
    /// ```
    /// use versa::expr::{Binding, Expr};
    /// use versa::geom::Interval;
    ///
    /// let g = Expr::parse("x + y >= 3").unwrap()
    ///     .bind(&|v| Some(Binding::Slot(if v.name == "x" { 0 } else { 1 })))
    ///     .unwrap();
    /// let mut b = [Interval::raw(0.0, 2.0), Interval::raw(0.0, 2.0)];
    /// assert!(g.contract(&mut b));
    /// assert!(b[0].lo > 0.99 && b[1].lo > 0.99); // x, y >= 1 (outward-rounded)
    /// ```
    pub fn contract(&self, slots: &mut [Interval]) -> bool {
        match &self.root {
            Root::Bool(b) => revise_bool(b, slots),
            Root::Num(n) => {
                // A numeric expression reads as `expr != 0`: nothing to narrow.
                let v: Interval = eval_num(n, slots);
                !(v.lo == 0.0 && v.hi == 0.0)
            }
        }
    }
}
