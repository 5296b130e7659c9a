//! Experiments: benchmarks of the model, sweeps and reports.

pub mod model_bench;
pub mod scene;
pub mod svg;
