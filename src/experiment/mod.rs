//! `experiment`: see SPEC.
