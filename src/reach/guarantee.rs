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
        /// Uniformly random samples among them (the PAC-style argument rests on these).
        random_samples: usize,
        /// The ε the random sample count was derived from, if any.
        #[serde(skip_serializing_if = "Option::is_none")]
        epsilon: Option<f64>,
        /// The δ the random sample count was derived from, if any.
        #[serde(skip_serializing_if = "Option::is_none")]
        delta: Option<f64>,
        /// Number of tubes computed.
        tubes: usize,
        /// The statement, in words.
        statement: String,
    },
    /// Nothing is guaranteed.
    None {
        /// Why.
        reason: String,
    },
}
