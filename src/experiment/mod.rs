//! Experiments: benchmarks of the model, sweeps and reports.

pub mod model_bench;
