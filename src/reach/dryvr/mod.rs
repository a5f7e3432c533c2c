//! DryVR-style discrepancy: bloat a centre simulation by sensitivities
//! estimated from sample simulations.
//!
//! For each dimension `j` and grid time `t_k` the bloat `df_j(t_k)` is the
//! larger of two estimates:
//!
//! * the DryVR pairwise estimate: over every pair of sampled traces,
//!   `|x_a,j(t_k) − x_b,j(t_k)| / ‖(x_a(0) − x_b(0)) ⊘ ρ‖_∞` (ρ the initial
//!   radii, zeros replaced by 1), which is `r_j · s_j(t_k)` in Verse's terms;
//! * (with axis samples) the sensitivity-matrix estimate
//!   `Σ_i |x_j(t_k; c + r_i e_i) − x_j(t_k; c − r_i e_i)| / 2`, which is exact
//!   for linear flows and captures the corner-to-corner growth that random
//!   pairs miss.
//!
//! `Pointwise` uses `df` as it is (Verse's `PW`); `PiecewiseExp` replaces
//! `ln(df_j/ρ_j)` by its upper convex hull over time (Verse's `GLOBAL`), which
//! bounds every sampled sensitivity by a piecewise exponential. At `t_0` the
//! bloat is the initial radius exactly. A zero-width dimension is bloated in
//! absolute units, so other dimensions' effect on it is kept. Box `k` is the
//! hull of `c ± df` at both ends of `[t_k, t_{k+1}]` and of every sampled
//! trace at both ends, so every training trace lies in the tube by construction.

mod bloat;
mod options;
mod pairing;
mod plan;

pub use bloat::{bloat, bloat_designed, bloat_from, boxes, end_box};
pub(crate) use bloat::{finish_bloat, hull_boxes, hull_end, raw_bloat, trace_hulls, TraceHulls};
pub use options::{Bloat, DryvrOptions, MAX_RANDOM_SAMPLES};
pub(crate) use pairing::Pairing;
pub use pairing::ALL_PAIRS_LIMIT;
pub use plan::{sample_plan, Designed, SamplePlan};
