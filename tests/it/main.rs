//! The integration tests of `precess` and `hil-sim`: one test binary (every file of
//! `tests/it/` is a module), so the crate is linked once and [`common`] is compiled once.
//!
//! Run one file's tests with a filter on its module path, e.g.
//! `cargo test --test it hil_pty::` or `cargo test --test it model_paper::alpha`.
//! The process has one global allocator ([`common::alloc`]: counts allocations per thread
//! for the allocation tests) and one lock for the tests that need the machine to
//! themselves ([`common::exclusive`]).

mod common;

mod actuation_props;
mod calibration_props;
mod canopen_peer;
mod cli_identify;
mod cli_identify_precession;
mod cli_model;
mod cli_vision;
mod code_shape;
mod codec_roundtrip;
mod config_errors;
mod foxglove_conventions;
mod hardening;
mod hil_faults;
mod hil_pty;
mod hil_servo;
mod hil_soak;
mod hil_vcan;
mod identify;
mod identify_precession;
mod layers;
mod live_view;
mod log_format;
mod log_roundtrip;
mod log_servo;
mod model_budget;
mod model_dynamic;
mod model_general_d;
mod model_paper;
mod model_props;
mod model_tracker;
mod run_alloc;
mod run_cli;
mod run_loop;
mod runtime_clock;
mod scene;
mod servo_props;
mod servo_run;
mod supervision_props;
mod sweep;
mod vision;
