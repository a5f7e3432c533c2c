//! Versa: simulation-based reachability for hybrid, vision-in-the-loop
//! control systems.
//!
//! The engine computes DryVR-style reach tubes of closed-loop, multi-agent
//! hybrid systems (agents plug in as [`agents::Agent`], sensors as
//! [`sensors::Sensor`]), follows mode transitions through a reach tree, checks
//! requirements with interval arithmetic, and refines the initial set on
//! unknown verdicts. Every result states its [`reach::Guarantee`].
#![warn(missing_docs)]

pub mod agents;
pub mod analysis;
#[cfg(feature = "cli")]
pub mod cli;
pub mod contracts;
pub mod expr;
pub mod geom;
pub mod hybrid;
pub(crate) mod numeric;
pub mod perception;
pub mod plot;
pub mod prelude;
pub mod reach;
pub mod report;
pub mod run;
pub mod scenario;
pub mod sensors;
pub mod setting;
mod text;

/// The README's examples, run as doctests so they never rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
