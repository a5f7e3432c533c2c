//! What a result guarantees.

use serde::{Deserialize, Serialize};

/// The strength of a verdict: proved soundly, established with a stated
/// statistical confidence, or nothing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Guarantee {
    /// Holds without sampling assumptions (e.g. a concrete counterexample).
    Sound {
        /// What it rests on.
        basis: String,
    },
    /// Rests on sampled simulations.
    Probabilistic {
        /// The method (e.g. `dryvr`).
        method: String,
        /// Simulations per tube (the smallest, when tubes differ).
        samples: usize,
        /// Uniformly random samples among them.
        random_samples: usize,
        /// The bound on the probability the statement is about (e.g. that a
        /// fresh random run leaves the tubes), if any.
        #[serde(skip_serializing_if = "Option::is_none")]
        epsilon: Option<f64>,
        /// One minus the confidence of that bound, if any.
        #[serde(skip_serializing_if = "Option::is_none")]
        delta: Option<f64>,
        /// Number of tubes computed.
        tubes: usize,
        /// Fresh runs (not used to build anything) the bound rests on; 0 when none.
        #[serde(default)]
        fresh_runs: usize,
        /// The distribution those runs were drawn from, in words.
        #[serde(default, skip_serializing_if = "String::is_empty")]
        distribution: String,
        /// The statement, in words.
        statement: String,
    },
    /// Nothing is guaranteed.
    None {
        /// Why.
        reason: String,
    },
}

impl std::fmt::Display for Guarantee {
    /// The guarantee in one line, as `versa` prints it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = match self {
            Guarantee::Sound { basis } => format!("sound: {basis}"),
            Guarantee::Probabilistic {
                method,
                samples,
                random_samples,
                epsilon,
                delta,
                tubes,
                fresh_runs,
                ..
            } => {
                let mut s = if *tubes > 0 && *fresh_runs == 0 {
                    format!("probabilistic ({method}), no bound on its error: rests on {tubes} tubes of >= {samples} simulations each ({random_samples} random)")
                } else if *tubes > 0 {
                    format!("probabilistic ({method}): >= {samples} simulations per tube ({random_samples} random), {tubes} tubes")
                } else {
                    format!("probabilistic ({method}): {samples} simulations")
                };
                if let (Some(e), Some(d)) = (epsilon, delta) {
                    if *tubes > 0 && *fresh_runs > 0 {
                        s.push_str(&format!(
                            "; {fresh_runs} fresh runs all inside the tubes: P(a random run leaves them) <= {e} at confidence {} %",
                            100.0 * (1.0 - d)
                        ));
                    } else {
                        s.push_str(&format!(", epsilon {e:.4}, delta {d}"));
                    }
                }
                s
            }
            Guarantee::None { reason } => format!("none: {reason}"),
        };
        f.write_str(&s)
    }
}
