//! `runtime`: see SPEC.
