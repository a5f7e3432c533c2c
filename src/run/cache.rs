//! DaRePC's data cache: the samples over E0 drawn once and reused while
//! the scenario's sampling-relevant parts, the executable, the count and
//! the seed stay the same.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::contracts::{ContractError, Dataset};
use crate::report::fnv1a_hex;

/// What the cached samples were drawn with; they are reused only when all match.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct CacheKey {
    /// Hash of the scenario without the sections that do not change the samples.
    pub scenario_hash: String,
    /// Hash of the running executable: the observer (and its embedded networks) is part of it.
    pub binary_hash: String,
    /// Samples drawn.
    pub samples: usize,
    /// The seed they were drawn from.
    pub seed: u64,
}

/// The samples in `dir` if its key matches `key`.
pub(super) fn read(dir: &Path, key: &CacheKey) -> Option<Dataset> {
    let stored = std::fs::read_to_string(dir.join("data.json")).ok()?;
    let stored: CacheKey = serde_json::from_str(&stored).ok()?;
    (stored == *key)
        .then(|| Dataset::read_csv(&dir.join("data.csv")).ok())
        .flatten()
}

/// Store `data` in `dir` under `key`.
pub(super) fn write(dir: &Path, key: &CacheKey, data: &Dataset) -> Result<(), ContractError> {
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    data.write_csv(&dir.join("data.csv"))?;
    let meta = dir.join("data.json");
    let text = serde_json::to_string_pretty(key).expect("a cache key serialises") + "\n";
    std::fs::write(&meta, text).map_err(|e| io(&meta, e))
}

fn io(path: &Path, e: std::io::Error) -> ContractError {
    ContractError::invalid("cache", format!("cannot write {}: {e}", path.display()))
}

/// FNV-1a of the running executable (empty when it cannot be read): a
/// rebuilt `versa` may observe differently, so it does not reuse samples.
pub(super) fn binary_hash() -> String {
    std::env::current_exe()
        .and_then(std::fs::read)
        .map(|b| fnv1a_hex(&b))
        .unwrap_or_default()
}

/// The hash of the scenario text without the sections sampling does not read
/// (`description`, `requirement`, `verify`, `simulate`, `falsify`, `plot`, `darepc`,
/// and the contract's fitting settings; the sample count is part of the key),
/// so that changing the analysis settings keeps the cached samples.
pub(super) fn sampling_hash(text: &[u8]) -> String {
    match serde_json::from_slice::<serde_json::Value>(text) {
        Ok(serde_json::Value::Object(mut m)) => {
            for k in [
                "description",
                "requirement",
                "verify",
                "simulate",
                "falsify",
                "plot",
                "darepc",
            ] {
                m.remove(k);
            }
            if let Some(serde_json::Value::Object(c)) = m.get_mut("contract") {
                for k in ["pr", "epsilon", "delta", "centre", "radius", "validation"] {
                    c.remove(k);
                }
            }
            fnv1a_hex(serde_json::Value::Object(m).to_string().as_bytes())
        }
        _ => fnv1a_hex(text),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analysis_settings_keep_the_sampling_hash() {
        let a =
            br#"{"name": "s", "verify": {"samples": 3}, "contract": {"pr": 0.9, "samples": 10}}"#;
        let b =
            br#"{"name": "s", "verify": {"samples": 9}, "contract": {"pr": 0.5, "samples": 10}}"#;
        let c =
            br#"{"name": "s", "verify": {"samples": 9}, "contract": {"pr": 0.5, "samples": 11}}"#;
        assert_eq!(sampling_hash(a), sampling_hash(b));
        assert_ne!(sampling_hash(b), sampling_hash(c));
    }
}
