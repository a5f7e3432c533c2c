//! A setting out of its range, named by its key: what the analyses' and
//! the engine's `validate` methods return.

/// A setting that is invalid: its key (relative to the settings checked,
/// e.g. `factor`; [`SettingError::under`] adds the section) and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct SettingError {
    /// The key, e.g. `dryvr.factor`.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl SettingError {
    /// The error `message` about the key `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> SettingError {
        SettingError {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The same error with its key under `section` (`factor` under
    /// `verify` reads `verify.factor`).
    ///
    /// ```
    /// use versa::setting::SettingError;
    ///
    /// let e = SettingError::new("factor", "must be >= 1, got 0.5").under("verify");
    /// assert_eq!(e.to_string(), "verify.factor: must be >= 1, got 0.5");
    /// ```
    pub fn under(mut self, section: &str) -> SettingError {
        if !section.is_empty() {
            self.field = format!("{section}.{}", self.field);
        }
        self
    }
}
