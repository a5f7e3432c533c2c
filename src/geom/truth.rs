//! The three-valued (Kleene) truth of a statement about a set: true for
//! every point, for none, or unknown.

use std::ops::Not;

use serde::{Deserialize, Serialize};

/// A three-valued (Kleene) truth value: the result of a comparison on intervals.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Truth {
    /// Holds for every point.
    True,
    /// Holds for no point.
    False,
    /// May or may not hold.
    Unknown,
}

impl Truth {
    /// Kleene conjunction.
    pub fn and(self, o: Truth) -> Truth {
        match (self, o) {
            (Truth::False, _) | (_, Truth::False) => Truth::False,
            (Truth::True, Truth::True) => Truth::True,
            _ => Truth::Unknown,
        }
    }

    /// Kleene disjunction.
    pub fn or(self, o: Truth) -> Truth {
        match (self, o) {
            (Truth::True, _) | (_, Truth::True) => Truth::True,
            (Truth::False, Truth::False) => Truth::False,
            _ => Truth::Unknown,
        }
    }

    /// Kleene negation (`Unknown` stays `Unknown`).
    #[allow(clippy::should_implement_trait)]
    pub fn not(self) -> Truth {
        match self {
            Truth::True => Truth::False,
            Truth::False => Truth::True,
            Truth::Unknown => Truth::Unknown,
        }
    }

    /// Whether this is `True`.
    pub fn is_true(self) -> bool {
        self == Truth::True
    }

    /// Whether this is `False`.
    pub fn is_false(self) -> bool {
        self == Truth::False
    }

    /// Whether this is `Unknown`.
    pub fn is_unknown(self) -> bool {
        self == Truth::Unknown
    }
}

impl From<bool> for Truth {
    fn from(b: bool) -> Truth {
        if b {
            Truth::True
        } else {
            Truth::False
        }
    }
}

impl Not for Truth {
    type Output = Truth;
    fn not(self) -> Truth {
        Truth::not(self)
    }
}
