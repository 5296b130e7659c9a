//! Experiments: benchmarks of the model, sweeps and reports.

pub mod axis_series;
pub mod figures;
pub mod log_bench;
pub mod model_bench;
pub mod report;
pub mod scene;
pub mod servo_bench;
pub mod svg;
pub mod sweep;
pub mod track_csv;
pub mod vision_bench;
