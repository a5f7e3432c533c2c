//! Why an analysis gave no report.

use crate::analysis::darepc::DarepcError;
use crate::contracts::ContractError;
use crate::reach::ReachError;

/// Why an analysis could not run to a report.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The reach engine (or settings it checks).
    #[error(transparent)]
    Reach(#[from] ReachError),
    /// DaRePC's settings, data or learning.
    #[error(transparent)]
    Darepc(#[from] DarepcError),
}

impl From<ContractError> for RunError {
    fn from(e: ContractError) -> RunError {
        RunError::Darepc(e.into())
    }
}
