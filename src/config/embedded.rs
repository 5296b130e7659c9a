//! The configurations compiled into the binary, so that `precess` runs without any file.

/// `config/sim.toml`: the simulated run of the default job (includes `paper.toml`).
pub const SIM_TOML: &str = include_str!("../../config/sim.toml");
/// `config/paper.toml`: the paper's prototype shell and actuators.
pub const PAPER_TOML: &str = include_str!("../../config/paper.toml");

/// Prefix of the names of embedded files in messages (`<embedded>/sim.toml`).
pub const PREFIX: &str = "<embedded>/";

/// The embedded file called `file_name` (`sim.toml`, `paper.toml`).
pub fn get(file_name: &str) -> Option<&'static str> {
    match file_name {
        "sim.toml" => Some(SIM_TOML),
        "paper.toml" => Some(PAPER_TOML),
        _ => None,
    }
}
