//! What a sensor delivers to the controller: one measured state of the shell.

/// The fields of a [`MeasuredSample`], which `/shell/measured` logs after its time, in the
/// log's order and with the docs its schema carries: the one definition of both (see
/// [`crate::fields`]).
#[macro_export]
#[doc(hidden)]
macro_rules! measured_sample_fields {
    ($then:ident, { $($before:tt)* }, { $($after:tt)* }) => {
        $then! { $($before)* {
            /// Measured θ, radians.
            pub theta_rad: f64,
            /// Measured axis φ, radians.
            pub phi_rad: f64,
            /// Measured displacement of point A, metres.
            pub w_a_m: f64,
        } $($after)* }
    };
}

use crate::fields_struct;

measured_sample_fields!(
    fields_struct,
    {
        /// Feedback measured on the far side of a hardware link (`hil-sim`, a camera rig), as a
        /// backend hands it to the loop: the data of `/shell/measured`
        /// (`crate::log::ShellMeasured`) without its time.
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct MeasuredSample {}
    },
    { {} }
);
