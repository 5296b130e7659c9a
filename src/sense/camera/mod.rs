//! The top-view camera (SPEC §12 "Camera scene", "Video"): the shell's axis φ and curvature
//! k from grey frames.
//!
//! - [`geometry`]: the camera and the bent disk as the estimator models them;
//! - [`frame`]: a borrowed grey (luma) frame;
//! - [`estimate`]: the estimator (frame → φ mod π, k, quality) and the unwrapper of a stream;
//! - [`render`]: a renderer of the scene (ray-cast, shaded, degraded), independent of the
//!   estimator, for tests, `precess bench vision` and `hil-sim`;
//! - [`video`]: YUV4MPEG2 reading (luma plane) and writing, over any `Read` / `Write`.
//!
//! The estimator and the renderer are pure: no I/O, no clock. The estimator's internals
//! (`binning`, `rim`, `symmetry`, `shading`) are private to it.

mod binning;
pub mod estimate;
pub mod frame;
pub mod geometry;
pub mod render;
mod rim;
mod shading;
mod symmetry;
pub mod video;

pub use estimate::{
    AxisUnwrapper, Estimate, Estimator, EstimatorError, EstimatorSettings, Unreadable,
};
pub use frame::{FrameError, GreyFrame};
pub use geometry::{CameraGeometry, GeometryError, Side};
