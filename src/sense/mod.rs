//! The rig's sensors: what the controller can measure of the shell. Depends on
//! [`crate::model`] only (no I/O, no clock reads).
//!
//! - [`sample`]: one measured state ([`MeasuredSample`]), what every sensor delivers;
//! - [`sim`]: the simulated sensor of the sim backend and `hil-sim` (`[sensor]`: sampling,
//!   latency, noise, quantisation).

pub mod sample;
pub mod sim;

pub use sample::MeasuredSample;
pub use sim::{NoiseSource, SensorSpec, SimSensor};
