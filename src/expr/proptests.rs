//! Property tests: random expression trees are printed, parsed and bound,
//! then checked against a direct reference evaluation (parsing is right),
//! interval enclosure of the point value (interval arithmetic is sound),
//! consistency of `Truth` with the point verdict, and the sign of robustness.

use proptest::prelude::*;

use super::{Binding, Bound, Expr, VarRef};
use crate::geom::Interval;

const VARS: [&str; 4] = ["x0", "x1", "v_r", "o.y"];
const F1: [&str; 8] = ["sin", "cos", "tan", "atan", "exp", "ln", "sqrt", "abs"];
const F2: [&str; 3] = ["atan2", "min", "max"];
const BIN: [&str; 5] = ["+", "-", "*", "/", "^"];
const CMP: [&str; 6] = ["<", "<=", ">", ">=", "==", "!="];

/// A generated numeric expression.
#[derive(Clone, Debug)]
enum G {
    Lit(f64),
    Var(usize),
    Neg(Box<G>),
    Bin(usize, Box<G>, Box<G>),
    F1(usize, Box<G>),
    F2(usize, Box<G>, Box<G>),
}

/// A generated boolean expression.
#[derive(Clone, Debug)]
enum B {
    Cmp(usize, G, G),
    And(Box<B>, Box<B>),
    Or(Box<B>, Box<B>),
    Not(Box<B>),
}

fn print(g: &G) -> String {
    match g {
        G::Lit(v) if *v < 0.0 || (*v == 0.0 && v.is_sign_negative()) => format!("({v})"),
        G::Lit(v) => format!("{v}"),
        G::Var(i) => VARS[*i].to_string(),
        G::Neg(a) => format!("(-{})", print(a)),
        G::Bin(o, a, b) => format!("({} {} {})", print(a), BIN[*o], print(b)),
        G::F1(f, a) => format!("{}({})", F1[*f], print(a)),
        G::F2(f, a, b) => format!("{}({}, {})", F2[*f], print(a), print(b)),
    }
}

fn print_bool(b: &B) -> String {
    match b {
        B::Cmp(c, x, y) => format!("{} {} {}", print(x), CMP[*c], print(y)),
        B::And(x, y) => format!("({} && {})", print_bool(x), print_bool(y)),
        B::Or(x, y) => format!("({} || {})", print_bool(x), print_bool(y)),
        B::Not(x) => format!("!({})", print_bool(x)),
    }
}

fn nan_min(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.min(b)
    }
}

fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The integer exponent, if `g` parses to an integer literal or a negated
/// one (a negative `Lit` prints as `(-v)`, a negated literal).
fn int_lit(g: &G) -> Option<i32> {
    let v = match g {
        G::Lit(v) => *v,
        G::Neg(a) => match **a {
            G::Lit(v) if v.is_sign_positive() => -v,
            _ => return None,
        },
        _ => return None,
    };
    (v.fract() == 0.0 && v.abs() <= i32::MAX as f64).then_some(v as i32)
}

/// Reference point evaluation, written independently of the evaluator.
fn reference(g: &G, x: &[f64]) -> f64 {
    match g {
        G::Lit(v) => *v,
        G::Var(i) => x[*i],
        G::Neg(a) => -reference(a, x),
        G::Bin(o, a, b) => {
            let p = reference(a, x);
            if *o == 4 {
                if let Some(n) = int_lit(b) {
                    return p.powi(n);
                }
            }
            let q = reference(b, x);
            match o {
                0 => p + q,
                1 => p - q,
                2 => p * q,
                3 => p / q,
                _ if p.is_nan() || q.is_nan() => f64::NAN,
                _ => p.powf(q),
            }
        }
        G::F1(f, a) => {
            let p = reference(a, x);
            [
                p.sin(),
                p.cos(),
                p.tan(),
                p.atan(),
                p.exp(),
                p.ln(),
                p.sqrt(),
                p.abs(),
            ][*f]
        }
        G::F2(f, a, b) => {
            let (p, q) = (reference(a, x), reference(b, x));
            [p.atan2(q), nan_min(p, q), nan_max(p, q)][*f]
        }
    }
}

/// Reference verdict, and whether every comparison operand was non-NaN.
fn reference_bool(b: &B, x: &[f64]) -> (bool, bool) {
    match b {
        B::Cmp(c, p, q) => {
            let (p, q) = (reference(p, x), reference(q, x));
            let v = [p < q, p <= q, p > q, p >= q, p == q, p != q][*c];
            (v, !p.is_nan() && !q.is_nan())
        }
        B::And(l, r) => {
            let ((a, oa), (b, ob)) = (reference_bool(l, x), reference_bool(r, x));
            (a && b, oa && ob)
        }
        B::Or(l, r) => {
            let ((a, oa), (b, ob)) = (reference_bool(l, x), reference_bool(r, x));
            (a || b, oa && ob)
        }
        B::Not(a) => {
            let (v, ok) = reference_bool(a, x);
            (!v, ok)
        }
    }
}

fn literal() -> impl Strategy<Value = f64> {
    prop_oneof![
        (-3i32..=4).prop_map(f64::from),
        Just(0.5),
        Just(-0.0),
        Just(1e-3),
        -10.0..10.0f64,
    ]
}

fn num_tree() -> impl Strategy<Value = G> {
    let leaf = prop_oneof![literal().prop_map(G::Lit), (0..VARS.len()).prop_map(G::Var)];
    leaf.prop_recursive(5, 32, 2, |inner| {
        prop_oneof![
            inner.clone().prop_map(|a| G::Neg(Box::new(a))),
            (0..BIN.len(), inner.clone(), inner.clone()).prop_map(|(o, a, b)| G::Bin(
                o,
                Box::new(a),
                Box::new(b)
            )),
            (0..F1.len(), inner.clone()).prop_map(|(f, a)| G::F1(f, Box::new(a))),
            (0..F2.len(), inner.clone(), inner).prop_map(|(f, a, b)| G::F2(
                f,
                Box::new(a),
                Box::new(b)
            )),
        ]
    })
}

fn bool_tree() -> impl Strategy<Value = B> {
    let cmp = (0..CMP.len(), num_tree(), num_tree()).prop_map(|(c, a, b)| B::Cmp(c, a, b));
    cmp.prop_recursive(3, 8, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| B::And(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| B::Or(Box::new(a), Box::new(b))),
            inner.prop_map(|a| B::Not(Box::new(a))),
        ]
    })
}

/// A point and a box around it, per variable; some boxes are degenerate.
fn point_and_box() -> impl Strategy<Value = (Vec<f64>, Vec<Interval>)> {
    let one = (
        prop_oneof![-10.0..10.0f64, Just(0.0), Just(1.0), Just(-1.0)],
        prop_oneof![Just(0.0), 0.0..1.0f64],
        prop_oneof![Just(0.0), 0.0..1.0f64],
    );
    proptest::collection::vec(one, VARS.len()).prop_map(|v| {
        let pts: Vec<f64> = v.iter().map(|p| p.0).collect();
        let boxes = v
            .iter()
            .map(|&(x, a, b)| Interval::raw(x - a, x + b))
            .collect();
        (pts, boxes)
    })
}

fn resolve(v: &VarRef) -> Option<Binding> {
    VARS.iter()
        .position(|n| *n == v.to_string())
        .map(Binding::Slot)
}

fn compile(src: &str) -> Bound {
    let e = Expr::parse(src).unwrap_or_else(|e| panic!("{e}"));
    e.bind(&resolve).unwrap_or_else(|e| panic!("{e}"))
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(800))]

    #[test]
    fn numeric_enclosure(g in num_tree(), (x, xs) in point_and_box()) {
        let src = print(&g);
        let b = compile(&src);
        prop_assert!(b.slots_needed() <= VARS.len());
        let p = b.eval_f64(&x);
        let r = reference(&g, &x);
        prop_assert!(same(p, r), "{src}: parsed {p} vs reference {r}");
        let iv = b.eval_interval(&xs);
        if !p.is_nan() {
            prop_assert!(iv.contains(p), "{src}: {iv} misses {p} at {x:?} in {xs:?}");
        }
    }

    #[test]
    fn truth_never_contradicts_the_point(t in bool_tree(), (x, xs) in point_and_box()) {
        let src = print_bool(&t);
        let b = compile(&src).expect_bool().unwrap();
        let h = b.holds(&x);
        let (r, defined) = reference_bool(&t, &x);
        prop_assert_eq!(h, r, "{}", src);
        if defined {
            let tr = b.truth(&xs);
            if tr.is_true() {
                prop_assert!(h, "{src}: True but fails at {x:?}");
            }
            if tr.is_false() {
                prop_assert!(!h, "{src}: False but holds at {x:?}");
            }
        }
    }

    #[test]
    fn contraction_keeps_every_satisfying_point(t in bool_tree(), (x, xs) in point_and_box()) {
        let src = print_bool(&t);
        let b = compile(&src).expect_bool().unwrap();
        let (h, defined) = reference_bool(&t, &x);
        if h && defined {
            let mut c = xs.clone();
            prop_assert!(b.contract(&mut c), "{src}: emptied a box holding {x:?}");
            for (v, iv) in x.iter().zip(&c) {
                prop_assert!(iv.contains(*v), "{src}: {iv} lost {v} (box {xs:?} -> {c:?})");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn degenerate_boxes_contain_the_point(g in num_tree(), (x, _) in point_and_box()) {
        let b = compile(&print(&g));
        let p = b.eval_f64(&x);
        let pts: Vec<Interval> = x.iter().map(|&v| Interval::point(v)).collect();
        let iv = b.eval_interval(&pts);
        if !p.is_nan() {
            prop_assert!(iv.contains(p), "{}: {} misses {}", print(&g), iv, p);
        }
    }

    #[test]
    fn robustness_sign_agrees_with_holds(t in bool_tree(), (x, _) in point_and_box()) {
        let b = compile(&print_bool(&t));
        let rob = b.robustness(&x);
        let h = b.holds(&x);
        if rob > 0.0 {
            prop_assert!(h, "{}: robustness {} but fails", print_bool(&t), rob);
        }
        if rob < 0.0 {
            prop_assert!(!h, "{}: robustness {} but holds", print_bool(&t), rob);
        }
    }
}
