//! Unit tests: parsing, binding, type checking and evaluation.

use std::f64::consts::PI;

use super::compiled::{NumOp, Root};
use super::*;
use crate::geom::Interval;

/// x, y, z, v_r → slots 0..4, other.x → 4, c → 2.0.
fn resolver(v: &VarRef) -> Option<Binding> {
    match (v.scope.as_deref(), v.name.as_str()) {
        (None, "x") => Some(Binding::Slot(0)),
        (None, "y") => Some(Binding::Slot(1)),
        (None, "z") => Some(Binding::Slot(2)),
        (None, "v_r") => Some(Binding::Slot(3)),
        (Some("other"), "x") => Some(Binding::Slot(4)),
        (None, "c") => Some(Binding::Const(2.0)),
        _ => None,
    }
}

fn bound(src: &str) -> Bound {
    Expr::parse(src)
        .and_then(|e| e.bind(&resolver))
        .unwrap_or_else(|e| panic!("{src}: {e}"))
}

fn num(src: &str, slots: &[f64]) -> f64 {
    bound(src).expect_num().unwrap().eval_f64(slots)
}

fn holds(src: &str, slots: &[f64]) -> bool {
    bound(src).expect_bool().unwrap().holds(slots)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

/// The error from parsing and binding `src`.
fn error(src: &str) -> ExprError {
    match Expr::parse(src).and_then(|e| e.bind(&resolver)) {
        Ok(_) => panic!("`{src}` should not bind"),
        Err(e) => e,
    }
}

fn parse_col(src: &str) -> usize {
    match error(src) {
        ExprError::Parse { col, .. } => col,
        other => panic!("`{src}`: expected a parse error, got {other:?}"),
    }
}

fn type_col(src: &str) -> usize {
    match error(src) {
        ExprError::Type { col, .. } => col,
        other => panic!("`{src}`: expected a type error, got {other:?}"),
    }
}

const P: [f64; 5] = [3.0, -2.0, 0.5, 1.5, 10.0];

#[test]
fn precedence_and_associativity() {
    assert_eq!(num("1+2*3^2", &[]), 19.0);
    assert_eq!(num("-2^2", &[]), -4.0);
    assert_eq!(num("(-2)^2", &[]), 4.0);
    assert_eq!(num("2^3^2", &[]), 512.0);
    assert_eq!(num("10-4-3", &[]), 3.0);
    assert_eq!(num("8/4/2", &[]), 1.0);
    assert_eq!(num("2*-3", &[]), -6.0);
    assert_eq!(num("2^-1", &[]), 0.5);
    assert_eq!(num("-x^2", &P), -9.0);
    assert_eq!(num("--x", &P), 3.0);
    assert_eq!(num("-x*y", &P), 6.0);
    assert_eq!(num("x - -y", &P), 1.0);
    assert_eq!(num("1e-3 * 1000 + .5", &[]), 1.5);
}

#[test]
fn functions() {
    assert!(close(num("sin(pi/2)", &[]), 1.0));
    assert!(close(num("cos(0)", &[]), 1.0));
    assert!(close(num("tan(pi/4)", &[]), 1.0));
    assert!(close(num("atan(1)", &[]), PI / 4.0));
    assert!(close(num("atan2(1, -1)", &[]), 3.0 * PI / 4.0));
    assert!(close(num("exp(ln(5))", &[]), 5.0));
    assert_eq!(num("sqrt(16)", &[]), 4.0);
    assert_eq!(num("abs(y)", &P), 2.0);
    assert_eq!(num("min(x, y)", &P), -2.0);
    assert_eq!(num("max(x, y) + c", &P), 5.0);
    assert_eq!(num("sqrt(x^2 + 4^2)", &[3.0]), 5.0);
    assert_eq!(num("2^0.5", &[]), 2f64.sqrt());
}

#[test]
fn comparisons_and_logic() {
    assert!(holds("x > y", &P));
    assert!(holds("x >= 3 && x <= 3", &P));
    assert!(holds("x == 3", &P));
    assert!(!holds("x != 3", &P));
    assert!(holds("y < 0 || x < 0", &P));
    assert!(!holds("y < 0 && x < 0", &P));
    assert!(holds("!(x < 0)", &P));
    // `!` binds looser than comparisons, tighter than `&&`.
    assert!(holds("!x < 0", &P));
    assert!(!holds("!x > 0 && x > 0", &P));
    // `&&` binds tighter than `||`.
    assert!(holds("x > 0 || x < 0 && y > 0", &P));
    assert!(!holds("(x > 0 || x < 0) && y > 0", &P));
}

#[test]
fn dotted_variables_and_slots() {
    let e = Expr::parse("other.x - x + x * v_r").unwrap();
    assert_eq!(
        e.variables(),
        vec![
            VarRef::scoped("other", "x"),
            VarRef::local("x"),
            VarRef::local("v_r")
        ]
    );
    assert_eq!(e.variables()[0].to_string(), "other.x");
    let b = e.bind(&resolver).unwrap();
    assert_eq!(b.slots_needed(), 5);
    assert_eq!(b.eval_f64(&P), 10.0 - 3.0 + 3.0 * 1.5);
    assert_eq!(bound("1 + c").slots_needed(), 0);
    assert_eq!(bound("y").slots_needed(), 2);
    assert_eq!(b.ty(), ExprType::Num);
    assert_eq!(b.source(), "other.x - x + x * v_r");
}

#[test]
fn pi_is_builtin_unless_bound() {
    assert_eq!(num("pi", &[]), PI);
    assert_eq!(
        Expr::parse("2*pi").unwrap().variables(),
        vec![VarRef::local("pi")]
    );
    let e = Expr::parse("pi + 1").unwrap();
    let b = e
        .bind(&|v| (v.name == "pi").then_some(Binding::Slot(0)))
        .unwrap();
    assert_eq!(b.eval_f64(&[10.0]), 11.0);
    // The enclosure of π contains the real π, which lies above the f64 PI.
    let iv = bound("pi").eval_interval(&[]);
    assert!(iv.lo <= PI && iv.hi > PI);
    assert!(matches!(
        error("other.pi"),
        ExprError::UnknownVariable { .. }
    ));
}

#[test]
fn constants_are_folded() {
    let b = bound("2*3 + x");
    match &b.root {
        Root::Num(NumOp::Add(a, _)) => assert!(matches!(**a, NumOp::Const(v, _) if v == 6.0)),
        other => panic!("not folded: {other:?}"),
    }
    assert!(matches!(
        bound("sin(pi/2) * c").root,
        Root::Num(NumOp::Const(..))
    ));
    assert!(matches!(bound("x^2").root, Root::Num(NumOp::PowI(_, 2))));
    assert!(matches!(bound("x^-2").root, Root::Num(NumOp::PowI(_, -2))));
    assert!(matches!(bound("x^2.5").root, Root::Num(NumOp::Pow(..))));
    // A folded constant keeps a sound enclosure, not just the rounded point.
    let iv = bound("0.1 * 3").eval_interval(&[]);
    assert!(iv.lo < iv.hi && iv.contains(0.1 * 3.0));
}

#[test]
fn parse_error_columns() {
    assert_eq!(parse_col("x + * 2"), 5);
    assert_eq!(parse_col("sin(x"), 6);
    assert_eq!(parse_col("foo(x)"), 1);
    assert_eq!(parse_col("a < b < c"), 7);
    assert_eq!(parse_col("x == y != z"), 8);
    assert_eq!(parse_col("x y"), 3);
    assert_eq!(parse_col(""), 1);
    assert_eq!(parse_col("   "), 1);
    assert_eq!(parse_col("x +"), 4);
    assert_eq!(parse_col("(x + 1"), 7);
    assert_eq!(parse_col("x + 1)"), 6);
    assert_eq!(parse_col("2 * sin(x, y)"), 5);
    assert_eq!(parse_col("min(x)"), 1);
    assert_eq!(parse_col("max()"), 1);
    assert_eq!(parse_col("min(x y)"), 7);
    assert_eq!(parse_col("x.5"), 2);
    assert_eq!(parse_col("a.b.c"), 4);
    assert_eq!(parse_col("x = 1"), 3);
    let e = error("foo(x)");
    assert!(e.to_string().contains("unknown function 'foo'"), "{e}");
    assert!(e.to_string().contains("column 1 in `foo(x)`"), "{e}");
    assert!(error("sin(x, y)")
        .to_string()
        .contains("takes 1 argument, got 2"));
}

#[test]
fn deep_nesting_is_an_error_not_a_crash() {
    let deep = format!("{}x{}", "(".repeat(5000), ")".repeat(5000));
    assert!(matches!(error(&deep), ExprError::Parse { .. }));
    let negs = format!("{}x", "-".repeat(5000));
    assert!(matches!(error(&negs), ExprError::Parse { .. }));
    let long = vec!["x"; 5000].join("+");
    assert!(matches!(error(&long), ExprError::Parse { .. }));
    // Moderately sized expressions are fine.
    let ok = vec!["x"; 300].join("+");
    assert_eq!(num(&ok, &P), 900.0);
}

#[test]
fn unknown_variables() {
    match error("x + foo * q") {
        ExprError::UnknownVariable { name, col, src } => {
            assert_eq!(
                (name.as_str(), col, src.as_str()),
                ("foo", 5, "x + foo * q")
            );
        }
        other => panic!("{other:?}"),
    }
    match error("x < 1 && other.q > 2") {
        ExprError::UnknownVariable { name, col, .. } => {
            assert_eq!((name.as_str(), col), ("other.q", 10))
        }
        other => panic!("{other:?}"),
    }
    // An unknown variable is reported before type errors.
    assert!(matches!(
        error("(x && y) + w"),
        ExprError::UnknownVariable { col: 12, .. }
    ));
    let msg = error("zz").to_string();
    assert_eq!(msg, "unknown variable 'zz' at column 1 in `zz`");
}

#[test]
fn type_errors() {
    assert_eq!(type_col("x && 3"), 1);
    assert_eq!(type_col("x < 1 && 3"), 10);
    assert_eq!(type_col("!x"), 2);
    assert_eq!(type_col("x + (y < z)"), 6);
    assert_eq!(type_col("sin(x < 1)"), 5);
    assert_eq!(type_col("(x < 1) < 2"), 2);
    assert_eq!(type_col("-(x < 1)"), 3);
    assert_eq!(type_col("x < 1 || y"), 10);
    assert!(error("y>1 && 3")
        .to_string()
        .starts_with("type error at column 8 in `y>1 && 3`"));
    let b = bound("x + 1");
    assert!(matches!(
        b.clone().expect_bool(),
        Err(ExprError::Type { col: 1, .. })
    ));
    assert!(b.expect_num().is_ok());
    let b = bound("x < 1");
    assert_eq!(b.ty(), ExprType::Bool);
    assert!(matches!(
        b.clone().expect_num(),
        Err(ExprError::Type { col: 1, .. })
    ));
    assert!(b.expect_bool().is_ok());
}

#[test]
fn ieee_edge_cases_do_not_panic() {
    assert_eq!(num("1/x", &[0.0]), f64::INFINITY);
    assert!(num("x/x", &[0.0]).is_nan());
    assert!(num("ln(x)", &[-1.0]).is_nan());
    assert!(num("min(x, 1)", &[f64::NAN]).is_nan());
    assert!(num("x^0.5", &[f64::NAN]).is_nan());
    assert_eq!(num("x^0", &[f64::NAN]), 1.0);
    assert!(!holds("x < 1", &[f64::NAN]));
    assert!(holds("x != 1", &[f64::NAN]));
    let b = bound("1/x");
    assert_eq!(b.eval_interval(&[Interval::point(0.0)]), Interval::ENTIRE);
    assert!(b.eval_interval(&[Interval::NAN]).is_nan());
    let iv = bound("exp(ln(x))").eval_interval(&[Interval::raw(-1.0, 0.0)]);
    assert!(iv.contains(0.0));
    // Extended-real semantics: x/0 is ±inf, which later operations may tame.
    let iv = bound("atan(1/x)").eval_interval(&[Interval::point(0.0)]);
    assert!(iv.contains(PI / 2.0), "{iv}");
    assert_eq!(num("atan(1/x)", &[0.0]), PI / 2.0);
    let iv = bound("atan(x + 1/0)").eval_interval(&[Interval::raw(-1.0, 1.0)]);
    assert!(iv.contains(PI / 2.0), "{iv}");
    // Large integer powers are widened for the error of repeated squaring.
    let iv = bound("x^40").eval_interval(&[Interval::point(1.1)]);
    assert!(
        iv.contains(1.1f64.powf(40.0)) && iv.contains(1.1f64.powi(40)),
        "{iv}"
    );
    let iv = bound("x^y").eval_interval(&[Interval::raw(-2.0, -1.0), Interval::raw(1.5, 2.5)]);
    assert!(iv.contains(4.0) && iv.contains(1.0), "{iv}");
}

#[test]
fn interval_evaluation_and_truth() {
    let b = bound("x^2 - 2*x");
    let iv = b.eval_interval(&[Interval::raw(-1.0, 2.0)]);
    assert!(iv.lo <= -2.0 && iv.hi >= 4.0, "{iv}");
    let t = bound("x < 3");
    assert_eq!(t.truth(&[Interval::raw(0.0, 1.0)]), Truth::True);
    assert_eq!(t.truth(&[Interval::raw(2.0, 4.0)]), Truth::Unknown);
    assert_eq!(t.truth(&[Interval::raw(3.0, 4.0)]), Truth::False);
    assert_eq!(t.truth(&[Interval::NAN]), Truth::Unknown);
    let e = bound("x == 1");
    assert_eq!(e.truth(&[Interval::point(1.0)]), Truth::True);
    assert_eq!(e.truth(&[Interval::raw(0.5, 1.5)]), Truth::Unknown);
    assert_eq!(e.truth(&[Interval::raw(2.0, 3.0)]), Truth::False);
    let n = bound("!(x == 1) && y > 0");
    assert_eq!(
        n.truth(&[Interval::raw(2.0, 3.0), Interval::raw(1.0, 2.0)]),
        Truth::True
    );
    assert_eq!(
        n.truth(&[Interval::raw(2.0, 3.0), Interval::raw(-1.0, 2.0)]),
        Truth::Unknown
    );
    assert_eq!(
        n.truth(&[Interval::raw(0.0, 3.0), Interval::raw(-2.0, -1.0)]),
        Truth::False
    );
    assert!(bound("x >= 0 || y > 5").holds(&[0.0, 0.0]));
}

#[test]
fn truth_logic() {
    use Truth::*;
    assert_eq!(True.and(Unknown), Unknown);
    assert_eq!(False.and(Unknown), False);
    assert_eq!(True.or(Unknown), True);
    assert_eq!(False.or(Unknown), Unknown);
    assert_eq!(Unknown.not(), Unknown);
    assert_eq!(!True, False);
    assert_eq!(Truth::from(true), True);
    assert!(True.is_true() && False.is_false() && Unknown.is_unknown() && !Unknown.is_true());
    assert_eq!(serde_json::to_string(&Unknown).unwrap(), "\"unknown\"");
    assert_eq!(serde_json::from_str::<Truth>("\"false\"").unwrap(), False);
}

#[test]
fn robustness_values() {
    assert_eq!(bound("x < 5").robustness(&P), 2.0);
    assert_eq!(bound("x >= 5").robustness(&P), -2.0);
    assert_eq!(bound("x >= 1 && x <= 4").robustness(&P), 1.0);
    assert_eq!(bound("x < 0 || y < 0").robustness(&P), 2.0);
    assert_eq!(bound("!(x < 5)").robustness(&P), -2.0);
    assert_eq!(bound("x == 1").robustness(&P), -2.0);
    assert_eq!(bound("x != 1").robustness(&P), 2.0);
    assert_eq!(bound("x < 1").robustness(&[f64::NAN]), f64::NEG_INFINITY);
    assert_eq!(bound("x != 1").robustness(&[f64::NAN]), f64::INFINITY);
}

#[test]
fn display_fromstr_and_serde() {
    let e: Expr = " x^2 + other.x ".parse().unwrap();
    assert_eq!(e.to_string(), " x^2 + other.x ");
    assert_eq!(e.source(), " x^2 + other.x ");
    assert_eq!(e, Expr::parse(" x^2 + other.x ").unwrap());
    assert_ne!(e, Expr::parse("x^2 + other.x").unwrap());
    let json = serde_json::to_string(&e).unwrap();
    assert_eq!(json, "\" x^2 + other.x \"");
    let back: Expr = serde_json::from_str(&json).unwrap();
    assert_eq!(back, e);
    let bad = serde_json::from_str::<Expr>("\"x + * 2\"").unwrap_err();
    assert!(bad.to_string().contains("at column 5"), "{bad}");
}

#[test]
fn bound_is_thread_safe() {
    fn check<T: Send + Sync + Clone + std::fmt::Debug>() {}
    check::<Bound>();
    check::<Expr>();
}
