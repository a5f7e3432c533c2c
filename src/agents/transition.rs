//! Mode transitions: a guard and a reset, both expressions.

use crate::expr::Expr;

use super::AgentError;

/// A discrete transition `from → to`, taken as soon as `guard` holds
/// (urgent semantics; the first enabled transition in list order wins in a
/// simulation, while the reach analysis follows every enabled one).
///
/// In the guard and reset expressions a bare name is one of the agent's own
/// states (or `t`, the time); `other.name` reads another agent's state.
/// Resets are evaluated on the state before the jump; unlisted states keep
/// their values.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    /// Source mode index.
    pub from: usize,
    /// Target mode index.
    pub to: usize,
    /// The guard (a Bool expression).
    pub guard: Expr,
    /// `(state index, new value)` pairs.
    pub reset: Vec<(usize, Expr)>,
    /// Named constants the guard and resets may use (bare names; a state of
    /// the same name would be an error at definition).
    pub params: Vec<(String, f64)>,
    /// What every state satisfies at the step the transition fires, beyond
    /// the guard, provided the guard was false one step before (e.g. "at
    /// most one step of flight past the gate's plane" for a guard "past the
    /// plane"): a strengthening under urgent semantics that the reach tree
    /// uses to narrow the set that jumps, on nodes whose first box is
    /// entirely outside the guard. It may read `dt`, the analysis step.
    /// `None`: the guard alone.
    pub entry: Option<Expr>,
}

impl Transition {
    /// Build a transition from mode and state names and expression sources,
    /// checking that every name exists.
    pub fn parse(
        modes: &[String],
        states: &[String],
        from: &str,
        to: &str,
        guard: &str,
        reset: &[(&str, &str)],
    ) -> Result<Transition, AgentError> {
        let mode = |m: &str| {
            modes
                .iter()
                .position(|x| x == m)
                .ok_or_else(|| AgentError::UnknownMode {
                    mode: m.to_string(),
                    known: modes.to_vec(),
                })
        };
        let from_i = mode(from)?;
        let to_i = mode(to)?;
        let ctx = |what: &str| format!("transition {from} -> {to}: {what}");
        let guard = Expr::parse(guard).map_err(|source| AgentError::Expr {
            context: ctx("guard"),
            source,
        })?;
        let mut resets = Vec::with_capacity(reset.len());
        for (name, src) in reset {
            let i =
                states
                    .iter()
                    .position(|s| s == name)
                    .ok_or_else(|| AgentError::UnknownState {
                        name: name.to_string(),
                        known: states.to_vec(),
                    })?;
            let e = Expr::parse(src).map_err(|source| AgentError::Expr {
                context: ctx(&format!("reset of {name}")),
                source,
            })?;
            resets.push((i, e));
        }
        Ok(Transition {
            from: from_i,
            to: to_i,
            guard,
            reset: resets,
            params: Vec::new(),
            entry: None,
        })
    }
}

impl Transition {
    /// The same transition with an entry condition (see [`Transition::entry`]).
    pub fn with_entry(mut self, entry: &str) -> Result<Transition, AgentError> {
        let e = Expr::parse(entry).map_err(|source| AgentError::Expr {
            context: "transition entry".into(),
            source,
        })?;
        self.entry = Some(e);
        Ok(self)
    }
}
