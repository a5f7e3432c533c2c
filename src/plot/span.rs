//! Value ranges and rectangles in data coordinates.

/// A closed range of values (empty when `lo > hi`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Span {
    pub(crate) lo: f64,
    pub(crate) hi: f64,
}

impl Span {
    pub(crate) const EMPTY: Span = Span {
        lo: f64::INFINITY,
        hi: f64::NEG_INFINITY,
    };

    /// Include a finite value (others are ignored).
    pub(crate) fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.lo.partial_cmp(&self.hi).is_none_or(|o| o.is_gt())
    }

    pub(crate) fn width(&self) -> f64 {
        self.hi - self.lo
    }
}

/// An axis-aligned rectangle `x[0]..x[1]` × `y[0]..y[1]` (edges may be infinite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Rect {
    pub(crate) x: [f64; 2],
    pub(crate) y: [f64; 2],
}

impl Rect {
    pub(crate) fn is_finite(&self) -> bool {
        self.x.iter().chain(&self.y).all(|v| v.is_finite())
    }

    pub(crate) fn hull(&self, o: &Rect) -> Rect {
        Rect {
            x: [self.x[0].min(o.x[0]), self.x[1].max(o.x[1])],
            y: [self.y[0].min(o.y[0]), self.y[1].max(o.y[1])],
        }
    }

    /// The part inside `xr` × `yr`, if any.
    pub(crate) fn clip(&self, xr: Span, yr: Span) -> Option<Rect> {
        let r = Rect {
            x: [self.x[0].max(xr.lo), self.x[1].min(xr.hi)],
            y: [self.y[0].max(yr.lo), self.y[1].min(yr.hi)],
        };
        (r.x[0] <= r.x[1] && r.y[0] <= r.y[1]).then_some(r)
    }
}

/// `s` widened by 5 % on each side (a point gets a width of its own).
pub(crate) fn pad(s: Span) -> Span {
    let w = s.width();
    let p = if w > 1e-12 * s.lo.abs().max(s.hi.abs()).max(1e-300) {
        0.05 * w
    } else {
        (0.05 * s.lo.abs()).max(0.5)
    };
    Span {
        lo: s.lo - p,
        hi: s.hi + p,
    }
}
