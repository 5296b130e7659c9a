//! `log`: see SPEC.
