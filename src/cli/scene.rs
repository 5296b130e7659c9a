//! `precess scene NAME CONFIG --out DIR`: one lab scene of the model (SVG, CSV, JSON).

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use precess::config::Config;
use precess::experiment::scene::{
    self, BendingTestOptions, BranchesOptions, PrecessionOptions, SceneError, SceneOutput,
    SceneSetup, SnapThroughOptions,
};

use super::{CliError, CliResult};

/// Which scene.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum SceneName {
    /// Fig. 7c: V1 = 0, V2 = V3 = V̄ ∈ [0, 1500] V from configuration (a); w at point A
    /// (the peripheral point on the x₁ axis) against V̄.
    BendingTest,
    /// Fig. 9b: θ and φ over one cycle at [waveform] amplitude_v; travel of w at point A.
    Precession,
    /// The first snap-through at V̄ = (V̄* + V̄**)/2 with the dynamic fidelity, resolved in time.
    SnapThrough,
    /// Fig. 6: every equilibrium branch, stable and unstable, in the (t, θ) plane over one
    /// cycle at three amplitudes (one per regime), with the quasi-static path.
    Branches,
}

/// Arguments of `scene`.
#[derive(Args, Debug)]
pub struct SceneArgs {
    /// The scene.
    name: SceneName,
    /// TOML config holding [shell] and [actuators] ([waveform], [loop], [model] optional).
    config: PathBuf,
    /// Output directory (created): NAME.svg, NAME.csv, NAME.json.
    #[arg(long)]
    out: PathBuf,
}

fn map_err(e: SceneError) -> CliError {
    match e {
        SceneError::Io { .. } | SceneError::Plot(_) => CliError::failure(e.to_string()),
        SceneError::NoThreshold(_) | SceneError::NoFold { .. } => CliError::failure(e.to_string()),
        _ => CliError::bad_input(e.to_string()),
    }
}

/// Runs `scene`.
pub fn run(a: SceneArgs) -> CliResult {
    let cfg = Config::load_for_model(&a.config).map_err(|e| CliError::bad_input(e.to_string()))?;
    let setup = SceneSetup::from_config(&cfg)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", a.config.display())))?;
    if let Some(w) = setup.shell.validity_warning() {
        eprintln!("warning: {w}");
    }
    let out: Box<dyn SceneOutput> = match a.name {
        SceneName::BendingTest => {
            Box::new(scene::bending_test(&setup, &BendingTestOptions::default()).map_err(map_err)?)
        }
        SceneName::Precession => {
            Box::new(scene::precession(&setup, &PrecessionOptions::default()).map_err(map_err)?)
        }
        SceneName::SnapThrough => {
            Box::new(scene::snap_through(&setup, &SnapThroughOptions::default()).map_err(map_err)?)
        }
        SceneName::Branches => {
            Box::new(scene::branches(&setup, &BranchesOptions::default()).map_err(map_err)?)
        }
    };
    let paths = scene::write_scene(&a.out, out.as_ref()).map_err(map_err)?;
    println!(
        "{}",
        serde_json::to_string(&out.summary()).expect("serialisable")
    );
    eprintln!(
        "wrote {}, {}, {}",
        paths.svg.display(),
        paths.csv.display(),
        paths.json.display()
    );
    Ok(())
}
