//! The rig's sensors: what the controller can measure of the shell. Depends on
//! [`crate::model`] only; no clock reads, and no I/O but through the `Read` / `Write` a
//! caller hands to [`camera::video`].
//!
//! - [`sample`]: one measured state ([`MeasuredSample`]), what every sensor delivers;
//! - [`sim`]: the simulated sensor of the sim backend and `hil-sim` (`[sensor]`: sampling,
//!   latency, noise, quantisation);
//! - [`camera`]: the top-view camera — the axis φ and the curvature k from one grey frame (a
//!   pure estimator), a renderer of the camera scene (SPEC §12) for tests and `hil-sim`, and
//!   the YUV4MPEG2 reader and writer (over any `Read` / `Write`).

pub mod camera;
pub mod sample;
pub mod sim;

pub use sample::MeasuredSample;
pub use sim::{NoiseSource, SensorSpec, SimSensor};
