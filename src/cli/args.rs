//! Flag values that are lists.

use anyhow::{Context, Result};

/// Parse `a,b,c` into numbers.
pub(super) fn numbers(s: &str, what: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .with_context(|| format!("--{what}: `{v}` is not a number"))
        })
        .collect()
}
