//! The rig's sensors: what measures the shell's state on a real bench.
//!
//! - [`camera`]: the top-view camera — the axis φ and the curvature k from one grey frame
//!   (a pure estimator), a renderer of the camera scene (SPEC §12) for tests and `hil-sim`,
//!   and the YUV4MPEG2 video reader and writer.
//!
//! This module depends on [`crate::model`] only.

pub mod camera;
