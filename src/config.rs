//! Configuration: see SPEC §8.
