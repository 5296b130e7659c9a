//! What a sensor delivers to the controller: one measured state of the shell.

/// Feedback measured on the far side of a hardware link (`hil-sim`, a camera rig), as a
/// backend hands it to the loop: the data of `/shell/measured` (`crate::log::ShellMeasured`) without its time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeasuredSample {
    /// θ, rad.
    pub theta_rad: f64,
    /// φ, rad.
    pub phi_rad: f64,
    /// w at point A, m.
    pub w_a_m: f64,
}
