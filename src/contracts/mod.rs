//! Perception contracts (the paper's Section 4.1): observers ĥ(x, e) under an
//! environment set, data sets of ⟨x, e, ŷ⟩ samples, and LearnContract —
//! a regression centre M_c and a quantile-regression radius M_r, calibrated so
//! that the joint empirical conformance reaches pr + ε (Proposition 2).
//!
//! A learned [`Contract`] becomes a set-valued sensor
//! ([`ContractSensor`]) for the reach engine.

mod basis;
mod contract;
mod dataset;
mod environment;
mod grid;
mod learn;
mod map;
mod observer;
mod observer_sensor;
pub mod regress;
mod sensor;
mod synthetic;

pub use basis::{Basis, Model};
pub use contract::{Conformance, Contract, DimContract};
pub use dataset::{sample, sample_with, Dataset, Distribution, SampleOptions};
pub use environment::Environment;
pub use grid::{Cell, EnvGrid};
pub use learn::{
    confidence_percent, hoeffding_epsilon, hoeffding_samples, learn, LearnOptions, ModelSpec,
    MAX_SAMPLES, SELF,
};
pub use map::ErrorMap;
pub use observer::{Observer, ObserverRun};
pub use observer_sensor::ObserverSensor;
pub use sensor::ContractSensor;
pub use synthetic::Synthetic;

use thiserror::Error;

/// Errors from learning, loading or checking a contract.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ContractError {
    /// A setting or input is invalid; `field` names it.
    #[error("{field}: {message}")]
    Invalid {
        /// The offending field (scenario path style).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A regression failed.
    #[error("fitting the {what} of '{var}': {source}")]
    Fit {
        /// `centre` or `radius`.
        what: &'static str,
        /// The observed variable.
        var: String,
        /// The solver's error.
        source: regress::RegressError,
    },
    /// Reading or writing a file.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The observer failed.
    #[error("observer: {0}")]
    Observer(#[from] crate::sensors::SensorError),
}

/// An I/O error about `path`.
pub(crate) fn io(path: &std::path::Path, e: impl std::fmt::Display) -> ContractError {
    ContractError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

impl From<crate::setting::SettingError> for ContractError {
    fn from(e: crate::setting::SettingError) -> ContractError {
        ContractError::Invalid {
            field: e.field,
            message: e.message,
        }
    }
}

impl ContractError {
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> ContractError {
        ContractError::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }
}
