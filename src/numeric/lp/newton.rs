//! One Newton step of the Frisch–Newton method: the scaled normal equations
//! `(Z' D Z) db = …`, Mehrotra's predictor and corrector, Gondzio's
//! centrality correctors and the step lengths to the boundary.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use super::{Iterate, Problem};
use crate::numeric::cholesky::robust_cholesky;

/// Maximum number of Gondzio centrality correctors per iteration.
const MAX_CORRECTORS: usize = 1;

/// A Newton direction.
pub(super) struct Direction {
    /// Change of `beta` (length r).
    pub(super) db: Vec<f64>,
    /// `Z db`.
    pub(super) t: Vec<f64>,
    /// Change of `a` (and minus the change of `s`).
    pub(super) da: Vec<f64>,
    /// Change of `z`.
    pub(super) dz: Vec<f64>,
    /// Change of `w`.
    pub(super) dw: Vec<f64>,
}

impl Direction {
    /// The zero direction for `n` rows and `r` columns.
    fn new(n: usize, r: usize) -> Self {
        Direction {
            db: vec![0.0; r],
            t: vec![0.0; n],
            da: vec![0.0; n],
            dz: vec![0.0; n],
            dw: vec![0.0; n],
        }
    }

    /// `self += other`, componentwise.
    fn add(&mut self, other: &Direction) {
        fn acc(x: &mut [f64], y: &[f64]) {
            x.iter_mut().zip(y).for_each(|(a, b)| *a += b);
        }
        acc(&mut self.db, &other.db);
        acc(&mut self.t, &other.t);
        acc(&mut self.da, &other.da);
        acc(&mut self.dz, &other.dz);
        acc(&mut self.dw, &other.dw);
    }
}

/// Longest primal step keeping `a + alpha da > 0` and `s - alpha da > 0`,
/// where `da = da1 (+ da2)`.
fn primal_step(a: &[f64], s: &[f64], da1: &[f64], da2: Option<&[f64]>) -> f64 {
    let mut alpha = f64::INFINITY;
    for i in 0..a.len() {
        let d = da1[i] + da2.map_or(0.0, |v| v[i]);
        if d < 0.0 {
            alpha = alpha.min(-a[i] / d);
        } else if d > 0.0 {
            alpha = alpha.min(s[i] / d);
        }
    }
    alpha
}

/// Longest dual step keeping `z + alpha dz > 0` and `w + alpha dw > 0`,
/// where `(dz, dw) = (dz1, dw1) (+ extra)`.
fn dual_step(
    z: &[f64],
    w: &[f64],
    dz1: &[f64],
    dw1: &[f64],
    extra: Option<(&[f64], &[f64])>,
) -> f64 {
    let mut alpha = f64::INFINITY;
    for i in 0..z.len() {
        let (ez, ew) = extra.map_or((0.0, 0.0), |(ez, ew)| (ez[i], ew[i]));
        let dz = dz1[i] + ez;
        let dw = dw1[i] + ew;
        if dz < 0.0 {
            alpha = alpha.min(-z[i] / dz);
        }
        if dw < 0.0 {
            alpha = alpha.min(-w[i] / dw);
        }
    }
    alpha
}

/// The linearisation at an iterate: scalings, residuals and the normal matrix.
pub(super) struct Linearisation {
    /// Primal feasibility residual `(1 - tau) Z'1 - Z'a` (filled by the caller).
    pub(super) rp: Vec<f64>,
    /// `1 / a`.
    ia: Vec<f64>,
    /// `1 / s`.
    is: Vec<f64>,
    /// `D = 1 / (z/a + w/s)`.
    d: Vec<f64>,
    /// The dual residual `y - Z beta - w + z`.
    rd: Vec<f64>,
    /// Scratch `n × r` for the weighted Gram matrix.
    wbuf: DMatrix<f64>,
    /// `Z' D Z`.
    gram: DMatrix<f64>,
}

impl Linearisation {
    /// Buffers for `n` rows and `r` columns.
    pub(super) fn new(n: usize, r: usize) -> Self {
        Linearisation {
            rp: vec![0.0; r],
            ia: vec![0.0; n],
            is: vec![0.0; n],
            d: vec![0.0; n],
            rd: vec![0.0; n],
            wbuf: DMatrix::zeros(n, r),
            gram: DMatrix::zeros(r, r),
        }
    }

    /// Fills the scalings and `Z' D Z` at `pt`; returns the complementarity gap `a'z + s'w`.
    fn update(&mut self, lp: &Problem, pt: &Iterate) -> f64 {
        let (a, s, z, w) = (&pt.a, &pt.s, &pt.z, &pt.w);
        let mut gap = 0.0;
        for i in 0..a.len() {
            self.ia[i] = 1.0 / a[i];
            self.is[i] = 1.0 / s[i];
            self.d[i] = 1.0 / (z[i] * self.ia[i] + w[i] * self.is[i]);
            self.rd[i] = lp.y[i] - pt.fit[i] - w[i] + z[i];
            gap += a[i] * z[i] + s[i] * w[i];
        }
        lp.design
            .weighted_gram(&self.d, &mut self.wbuf, &mut self.gram);
        gap
    }
}

/// The right-hand sides and directions of the steps, allocated once per solve.
pub(super) struct Steps {
    /// Complementarity right-hand side of the `a z` products.
    rxz: Vec<f64>,
    /// Complementarity right-hand side of the `s w` products.
    rsw: Vec<f64>,
    /// Scratch of the reduced solve (length n).
    g: Vec<f64>,
    /// Scratch of the reduced solve (length r).
    rhs: Vec<f64>,
    /// The affine-scaling (predictor) direction.
    aff: Direction,
    /// The direction of the step (predictor–corrector plus correctors).
    pub(super) dir: Direction,
    /// A centrality corrector.
    corr: Direction,
}

impl Steps {
    /// Buffers for `n` rows and `r` columns.
    pub(super) fn new(n: usize, r: usize) -> Self {
        Steps {
            rxz: vec![0.0; n],
            rsw: vec![0.0; n],
            g: vec![0.0; n],
            rhs: vec![0.0; r],
            aff: Direction::new(n, r),
            dir: Direction::new(n, r),
            corr: Direction::new(n, r),
        }
    }
}

/// The reduced Newton system at an iterate, factored.
struct System<'a> {
    lp: &'a Problem<'a>,
    pt: &'a Iterate,
    lin: &'a Linearisation,
    chol: Cholesky<f64, Dyn>,
}

impl System<'_> {
    /// Newton direction for complementarity residuals (rxz, rsw); the
    /// feasibility residuals rd, rp are included when `with_res`.
    /// Eliminating dz, dw: (z/a + w/s) da = g - Z db, Z'da = rp, so
    /// (Z' D Z) db = Z' D g - rp with D = diag(1 / (z/a + w/s)).
    fn solve(
        &self,
        (rxz, rsw): (&[f64], &[f64]),
        with_res: bool,
        (g, rhs): (&mut [f64], &mut [f64]),
        out: &mut Direction,
    ) {
        let Linearisation { ia, is, d, rd, .. } = self.lin;
        let (z, w) = (&self.pt.z, &self.pt.w);
        let design = self.lp.design;
        for i in 0..g.len() {
            let base = if with_res { rd[i] } else { 0.0 };
            g[i] = d[i] * (base - rsw[i] * is[i] + rxz[i] * ia[i]);
        }
        design.tr_mul(g, rhs);
        if with_res {
            for (h, p) in rhs.iter_mut().zip(&self.lin.rp) {
                *h -= p;
            }
        }
        let db = self.chol.solve(&DVector::from_column_slice(rhs));
        out.db.copy_from_slice(db.as_slice());
        design.mul(&out.db, &mut out.t);
        for i in 0..g.len() {
            let da = g[i] - d[i] * out.t[i];
            out.da[i] = da;
            out.dz[i] = (rxz[i] - z[i] * da) * ia[i];
            out.dw[i] = (rsw[i] + w[i] * da) * is[i];
        }
    }

    /// The affine-scaling direction into `st.aff`; returns the centring target `sigma mu`.
    fn predictor(&self, st: &mut Steps, gap: f64) -> f64 {
        let Iterate { a, s, z, w, .. } = self.pt;
        let n = a.len();
        for i in 0..n {
            st.rxz[i] = -a[i] * z[i];
            st.rsw[i] = -s[i] * w[i];
        }
        self.solve(
            (&st.rxz, &st.rsw),
            true,
            (&mut st.g, &mut st.rhs),
            &mut st.aff,
        );
        let aff = &st.aff;
        let ap = primal_step(a, s, &aff.da, None).min(1.0);
        let ad = dual_step(z, w, &aff.dz, &aff.dw, None).min(1.0);
        let mut gap_aff = 0.0;
        for i in 0..n {
            gap_aff += (a[i] + ap * aff.da[i]) * (z[i] + ad * aff.dz[i])
                + (s[i] - ap * aff.da[i]) * (w[i] + ad * aff.dw[i]);
        }
        let mu = gap / (2.0 * n as f64);
        let sigma = (gap_aff / gap).clamp(0.0, 1.0).powi(3);
        sigma * mu
    }

    /// The corrector (centring + second-order term) into `st.dir`; returns
    /// its primal and dual step lengths at fraction `eta` of the boundary.
    fn corrector(&self, st: &mut Steps, target: f64, eta: f64) -> (f64, f64) {
        let Iterate { a, s, z, w, .. } = self.pt;
        let aff = &st.aff;
        for i in 0..a.len() {
            st.rxz[i] = target - a[i] * z[i] - aff.da[i] * aff.dz[i];
            st.rsw[i] = target - s[i] * w[i] + aff.da[i] * aff.dw[i];
        }
        self.solve(
            (&st.rxz, &st.rsw),
            true,
            (&mut st.g, &mut st.rhs),
            &mut st.dir,
        );
        let dir = &st.dir;
        let ap = (eta * primal_step(a, s, &dir.da, None)).min(1.0);
        let ad = (eta * dual_step(z, w, &dir.dz, &dir.dw, None)).min(1.0);
        (ap, ad)
    }

    /// Gondzio centrality correctors: aim at a longer step and push the
    /// complementarity products of that trial point into
    /// [0.1, 10] * target; each accepted one is added to `st.dir`.
    fn centrality_correctors(
        &self,
        st: &mut Steps,
        (target, eta): (f64, f64),
        (mut ap, mut ad): (f64, f64),
    ) -> (f64, f64) {
        let Iterate { a, s, z, w, .. } = self.pt;
        for _ in 0..MAX_CORRECTORS {
            if ap >= 1.0 && ad >= 1.0 {
                break;
            }
            let tp = (1.5 * ap + 0.1).min(1.0);
            let td = (1.5 * ad + 0.1).min(1.0);
            let (lo, hi) = (0.1 * target, 10.0 * target);
            let fix = |v: f64| {
                if v < lo {
                    lo - v
                } else if v > hi {
                    (hi - v).max(-hi)
                } else {
                    0.0
                }
            };
            let dir = &st.dir;
            for i in 0..a.len() {
                let an = a[i] + tp * dir.da[i];
                let sn = s[i] - tp * dir.da[i];
                let zn = z[i] + td * dir.dz[i];
                let wn = w[i] + td * dir.dw[i];
                st.rxz[i] = fix(an * zn);
                st.rsw[i] = fix(sn * wn);
            }
            self.solve(
                (&st.rxz, &st.rsw),
                false,
                (&mut st.g, &mut st.rhs),
                &mut st.corr,
            );
            let (dir, corr) = (&st.dir, &st.corr);
            let ap2 = (eta * primal_step(a, s, &dir.da, Some(&corr.da))).min(1.0);
            let ad2 =
                (eta * dual_step(z, w, &dir.dz, &dir.dw, Some((&corr.dz, &corr.dw)))).min(1.0);
            if ap2 + ad2 >= ap + ad + 0.05 * ((tp - ap) + (td - ad)) {
                st.dir.add(&st.corr);
                ap = ap2;
                ad = ad2;
            } else {
                break;
            }
        }
        (ap, ad)
    }
}

/// One Mehrotra predictor–corrector step (with Gondzio correctors) from `pt`
/// at step fraction `eta`: the primal and dual step lengths along `st.dir`,
/// or `None` if the system cannot be factored or the step is not finite.
/// `lin.rp` must hold the primal residual at `pt`.
pub(super) fn newton_step(
    lp: &Problem,
    pt: &Iterate,
    lin: &mut Linearisation,
    st: &mut Steps,
    eta: f64,
) -> Option<(f64, f64)> {
    let gap = lin.update(lp, pt);
    let sys = System {
        lp,
        pt,
        chol: robust_cholesky(&lin.gram)?,
        lin,
    };
    let target = sys.predictor(st, gap);
    let steps = sys.corrector(st, target, eta);
    let (ap, ad) = sys.centrality_correctors(st, (target, eta), steps);
    if !(ap.is_finite() && ad.is_finite()) || st.dir.db.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some((ap, ad))
}

impl Iterate {
    /// Moves by `ap` along the primal and `ad` along the dual part of `dir`.
    pub(super) fn advance(&mut self, dir: &Direction, ap: f64, ad: f64) {
        for i in 0..self.a.len() {
            self.a[i] += ap * dir.da[i];
            self.s[i] -= ap * dir.da[i];
            self.z[i] += ad * dir.dz[i];
            self.w[i] += ad * dir.dw[i];
            self.fit[i] += ad * dir.t[i];
        }
        for (b, v) in self.beta.iter_mut().zip(&dir.db) {
            *b += ad * v;
        }
    }
}
