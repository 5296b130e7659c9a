//! `precess`: real-time actuation controller for a piezo-actuated neutrally-stable shell.
//!
//! See `README.md` for usage and `shared/SPEC.md` for the specification.
#![warn(missing_docs)]

pub mod actuation;
pub mod backend;
pub mod config;
pub mod control;
pub mod experiment;
pub mod log;
pub mod model;
pub mod runtime;
pub mod sense;
pub mod wire;
