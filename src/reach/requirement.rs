//! Requirements: invariants, unsafe sets and time-indexed boxes, checked on
//! points (simulations) and on boxes (tubes, three-valued).

use serde::{Deserialize, Serialize};

use crate::expr::{Binding, Bound, Expr, ExprError, Truth, VarRef};
use crate::geom::{Interval, Pipe};

/// One requirement item. Variables are `agent.state` (or a bare state name
/// when exactly one agent has it) and `t`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum RequirementItem {
    /// The expression holds at every time.
    Always(Expr),
    /// The expression never holds.
    Unsafe(Expr),
    /// During each piece's time interval the state lies in its box.
    Boxes(Vec<TimedBox>),
    /// Three position variables stay in a pipe and out of its obstacles.
    Pipe(Pipe),
}

/// A box the state must stay in during a time interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedBox {
    /// `[t0, t1]`.
    pub t: [f64; 2],
    /// `(variable, [lo, hi])` pairs.
    #[serde(rename = "box")]
    pub bounds: Vec<(String, [f64; 2])>,
}

/// A conjunction of requirement items (empty: always satisfied).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Requirement {
    /// The items, all of which must hold.
    pub items: Vec<RequirementItem>,
}

#[derive(Clone, Debug)]
enum BoundItem {
    Always(Bound),
    Unsafe(Bound),
    Boxes(Vec<(Interval, Vec<(usize, Interval)>)>),
    Pipe([usize; 3], Pipe),
}

/// A requirement bound to a joint state layout (slot 0 is `t`).
#[derive(Clone, Debug, Default)]
pub struct BoundRequirement {
    items: Vec<BoundItem>,
}

/// Why a requirement could not be bound.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum RequirementError {
    /// An expression failed to bind.
    #[error("requirement[{index}]: {source}")]
    Expr {
        /// Item index.
        index: usize,
        /// The error.
        source: ExprError,
    },
    /// A box piece is malformed.
    #[error("requirement[{index}].boxes[{piece}]: {message}")]
    Box {
        /// Item index.
        index: usize,
        /// Piece index.
        piece: usize,
        /// What is wrong.
        message: String,
    },
}

impl Requirement {
    /// `src` holds at every instant (`{"always": src}`), e.g. `"car.x < 30"`.
    pub fn always(src: &str) -> Result<Requirement, ExprError> {
        Ok(Requirement {
            items: vec![RequirementItem::Always(Expr::parse(src)?)],
        })
    }

    /// `src` holds at no instant (`{"unsafe": src}`).
    pub fn never(src: &str) -> Result<Requirement, ExprError> {
        Ok(Requirement {
            items: vec![RequirementItem::Unsafe(Expr::parse(src)?)],
        })
    }

    /// This requirement and `other`: every item of both.
    pub fn and(mut self, other: Requirement) -> Requirement {
        self.items.extend(other.items);
        self
    }

    /// True when there is nothing to check.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// True when no item depends on the time: no timed boxes, no `t` in an expression.
    pub fn is_time_invariant(&self) -> bool {
        self.items.iter().all(|i| match i {
            RequirementItem::Always(e) | RequirementItem::Unsafe(e) => {
                !crate::expr::mentions_time(e)
            }
            RequirementItem::Boxes(_) => false,
            RequirementItem::Pipe(_) => true,
        })
    }

    /// Bind every item with `resolve` (which maps `t` to slot 0).
    pub fn bind(
        &self,
        resolve: &dyn Fn(&VarRef) -> Option<Binding>,
    ) -> Result<BoundRequirement, RequirementError> {
        let mut items = Vec::new();
        for (index, item) in self.items.iter().enumerate() {
            let err = |source| RequirementError::Expr { index, source };
            items.push(match item {
                RequirementItem::Always(e) => {
                    BoundItem::Always(e.bind(resolve).and_then(Bound::expect_bool).map_err(err)?)
                }
                RequirementItem::Unsafe(e) => {
                    BoundItem::Unsafe(e.bind(resolve).and_then(Bound::expect_bool).map_err(err)?)
                }
                RequirementItem::Boxes(pieces) => {
                    let mut out = Vec::new();
                    for (piece, p) in pieces.iter().enumerate() {
                        let bad = |message: String| RequirementError::Box {
                            index,
                            piece,
                            message,
                        };
                        let t =
                            Interval::new(p.t[0], p.t[1]).map_err(|e| bad(format!("t: {e}")))?;
                        let mut dims = Vec::new();
                        for (name, [lo, hi]) in &p.bounds {
                            let iv = Interval::new(*lo, *hi)
                                .map_err(|e| bad(format!("box.{name}: {e}")))?;
                            let var = parse_var(name)
                                .ok_or_else(|| bad(format!("'{name}' is not a variable name")))?;
                            match resolve(&var) {
                                Some(Binding::Slot(s)) if s > 0 => dims.push((s, iv)),
                                _ => return Err(bad(format!("box.{name}: unknown variable"))),
                            }
                        }
                        out.push((t, dims));
                    }
                    BoundItem::Boxes(out)
                }
                RequirementItem::Pipe(pipe) => {
                    let bad = |message: String| RequirementError::Box {
                        index,
                        piece: 0,
                        message,
                    };
                    pipe.validate().map_err(|e| bad(format!("pipe.{e}")))?;
                    let mut slots = [0; 3];
                    for (k, name) in pipe.vars.iter().enumerate() {
                        let var = parse_var(name).ok_or_else(|| {
                            bad(format!("pipe.vars[{k}]: '{name}' is not a variable name"))
                        })?;
                        match resolve(&var) {
                            Some(Binding::Slot(s)) if s > 0 => slots[k] = s,
                            _ => {
                                return Err(bad(format!(
                                    "pipe.vars[{k}]: unknown variable '{name}'"
                                )))
                            }
                        }
                    }
                    BoundItem::Pipe(slots, pipe.clone())
                }
            });
        }
        Ok(BoundRequirement { items })
    }
}

fn parse_var(name: &str) -> Option<VarRef> {
    let ok = |s: &str| {
        let mut c = s.chars();
        matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
            && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
    };
    match name.split_once('.') {
        Some((a, b)) if ok(a) && ok(b) => Some(VarRef {
            scope: Some(a.to_string()),
            name: b.to_string(),
        }),
        None if ok(name) => Some(VarRef {
            scope: None,
            name: name.to_string(),
        }),
        _ => None,
    }
}

impl BoundRequirement {
    /// True when there is nothing to check.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Does the requirement hold at a point (`slots[0]` is the time)?
    pub fn holds(&self, slots: &[f64]) -> bool {
        self.items.iter().all(|it| match it {
            BoundItem::Always(b) => b.holds(slots),
            BoundItem::Unsafe(b) => !b.holds(slots),
            BoundItem::Boxes(p) => p.iter().all(|(t, dims)| {
                !t.contains(slots[0]) || dims.iter().all(|(s, iv)| iv.contains(slots[*s]))
            }),
            BoundItem::Pipe(s, pipe) => pipe.holds([slots[s[0]], slots[s[1]], slots[s[2]]]),
        })
    }

    /// Signed distance to violation at a point (positive: satisfied with margin).
    pub fn robustness(&self, slots: &[f64]) -> f64 {
        let mut r = f64::INFINITY;
        for it in &self.items {
            let v = match it {
                BoundItem::Always(b) => b.robustness(slots),
                BoundItem::Unsafe(b) => -b.robustness(slots),
                BoundItem::Boxes(p) => p
                    .iter()
                    .filter(|(t, _)| t.contains(slots[0]))
                    .flat_map(|(_, dims)| {
                        dims.iter()
                            .map(|(s, iv)| (slots[*s] - iv.lo).min(iv.hi - slots[*s]))
                    })
                    .fold(f64::INFINITY, f64::min),
                BoundItem::Pipe(s, pipe) => {
                    pipe.robustness([slots[s[0]], slots[s[1]], slots[s[2]]])
                }
            };
            r = r.min(v);
        }
        r
    }

    /// Check a box (`slots[0]` is the time interval): `True` when every point
    /// satisfies the requirement, `False` when every point violates it.
    pub fn check_box(&self, slots: &[Interval]) -> Truth {
        let mut all = Truth::True;
        for it in &self.items {
            let v = match it {
                BoundItem::Always(b) => b.truth(slots),
                BoundItem::Unsafe(b) => b.truth(slots).not(),
                BoundItem::Boxes(p) => {
                    let mut acc = Truth::True;
                    for (t, dims) in p {
                        if !t.overlaps(&slots[0]) {
                            continue;
                        }
                        let mut inside = Truth::True;
                        for (s, iv) in dims {
                            let x = slots[*s];
                            inside = inside.and(if iv.contains_interval(&x) {
                                Truth::True
                            } else if !iv.overlaps(&x) {
                                Truth::False
                            } else {
                                Truth::Unknown
                            });
                        }
                        acc = acc.and(inside);
                    }
                    acc
                }
                BoundItem::Pipe(s, pipe) => {
                    let (a, b, c) = (slots[s[0]], slots[s[1]], slots[s[2]]);
                    pipe.box_truth([a.lo, b.lo, c.lo], [a.hi, b.hi, c.hi])
                }
            };
            all = all.and(v);
        }
        all
    }
}
