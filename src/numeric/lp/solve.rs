//! The interior-point iteration itself: Newton steps from the start until
//! the certified gap closes, the iterations run out or the steps stall.

use super::newton::{newton_step, Linearisation, Steps};
use super::{purify, Best, Design, IpmSolution, Iterate, Problem, MAX_ITER};

/// Solves the LP of the module documentation for `design` (`Z`), target `y`
/// and level `tau`; `offset` is a constant part of the objective that the
/// relative gap leaves out.
///
/// Primal: `max y'a` s.t. `Z'a = (1 - tau) Z'1`, `a + s = 1`, `a, s >= 0`.
/// Its dual: `beta` free and `z, w >= 0` with `Z beta + w - z = y`, so
/// `w - z` is the residual. Complementarity `a z = s w = mu` is driven to
/// zero by Mehrotra predictor–corrector steps with Gondzio centrality
/// correctors. Every iterate is certified: the pinball loss of `beta` bounds
/// the optimum from above, and `y'a - (1 - tau) 1'y` of a feasible `a` from
/// below. After the iterations a vertex through `r` observations is tried
/// ("purification") and kept if it is no worse.
pub fn frisch_newton(design: &Design, y: &[f64], tau: f64, offset: f64) -> IpmSolution {
    let (n, r) = (design.nrows(), design.ncols());
    let lp = Problem::new(design, y, tau, offset);
    let mut pt = Iterate::start(&lp);
    let mut lin = Linearisation::new(n, r);
    let mut steps = Steps::new(n, r);
    let mut best = Best {
        beta: pt.beta.clone(),
        upper: f64::INFINITY,
        lower: f64::NEG_INFINITY,
        a: Vec::new(),
    };
    let mut iterations = 0;
    let mut stalls = 0;
    loop {
        best.record(&lp, &pt, &mut lin.rp);
        if best.closed(&lp) || iterations >= MAX_ITER || stalls >= 3 {
            break;
        }
        iterations += 1;
        let eta = best.step_fraction(offset);
        let Some((ap, ad)) = newton_step(&lp, &pt, &mut lin, &mut steps, eta) else {
            break;
        };
        if ap < 1e-12 && ad < 1e-12 {
            stalls += 1;
        }
        pt.advance(&steps.dir, ap, ad);
    }
    purify(&lp, pt, best, iterations)
}
