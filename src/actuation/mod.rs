//! `actuation`: see SPEC.
