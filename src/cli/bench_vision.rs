//! `precess bench vision [--json] [--out DIR] [--frames N]`: the camera estimator's accuracy
//! against its speed on rendered frames (`precess::experiment::vision_bench`), as a table,
//! JSON, and with --out an SVG figure and the JSON in DIR.

use std::path::PathBuf;

use clap::Args;
use precess::experiment::vision_bench::{figure, run_bench, standard_cases, standard_settings};

use super::{CliError, CliResult};

/// Arguments of `bench vision`.
#[derive(Args, Debug)]
pub struct BenchVisionArgs {
    /// Frames per case (a half-turn of φ).
    #[arg(long, default_value_t = 18, value_parser = clap::value_parser!(u64).range(2..=720))]
    pub frames: u64,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write DIR/vision.svg (accuracy against speed) and DIR/vision.json.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Runs `bench vision`.
pub fn run(a: BenchVisionArgs) -> CliResult {
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::bad_input(format!("--out {}: {e}", dir.display())))?;
    }
    let frames = a.frames as usize;
    if !a.json {
        eprintln!(
            "rendering {} cases × {frames} frames, then {} estimator settings ...",
            standard_cases(frames).len(),
            standard_settings().len()
        );
    }
    let bench =
        run_bench(&standard_cases(frames), &standard_settings()).map_err(CliError::failure)?;
    let json = serde_json::to_string_pretty(&bench).expect("serialisable");
    if let Some(dir) = &a.out {
        let svg = figure(&bench).map_err(|e| CliError::failure(format!("figure: {e}")))?;
        for (name, text) in [("vision.svg", svg.as_str()), ("vision.json", json.as_str())] {
            let p = dir.join(name);
            std::fs::write(&p, text)
                .map_err(|e| CliError::failure(format!("{}: {e}", p.display())))?;
        }
    }
    if a.json {
        println!("{json}");
        return Ok(());
    }
    println!(
        "{:<22} {:>10} {:>10} {:>9} {:>8} {:>7} {:>9}",
        "setting", "rms worst°", "rms all°", "max°", "k max%", "unread", "ms/frame"
    );
    for r in &bench.settings {
        println!(
            "{:<22} {:>10.4} {:>10.4} {:>9.4} {:>8.2} {:>7} {:>9.3}{}",
            r.name,
            r.phi_rms_worst_deg,
            r.phi_rms_all_deg,
            r.phi_max_deg,
            100.0 * r.k_max_rel,
            r.unreadable,
            r.ms_per_frame,
            if r.default { "  (default)" } else { "" }
        );
    }
    println!();
    println!(
        "{:<32} {:>7} {:>9} {:>8} {:>7} {:>9}",
        "case (default setting)", "rms°", "max°", "k max%", "unread", "ms/frame"
    );
    for c in &bench.cases {
        println!(
            "{:<32} {:>7.4} {:>9.4} {:>8.2} {:>7} {:>9.3}",
            c.case,
            c.phi_rms_deg,
            c.phi_max_deg,
            100.0 * c.k_max_rel,
            c.unreadable,
            c.ms_per_frame
        );
    }
    println!();
    println!(
        "{:<24} {:>10} {:>9} {:>8} {:>7}",
        "light (default setting)", "rms worst°", "max°", "k max%", "unread"
    );
    for l in &bench.lighting {
        println!(
            "{:<24} {:>10.4} {:>9.4} {:>8.2} {:>7}",
            l.light,
            l.phi_rms_worst_deg,
            l.phi_max_deg,
            100.0 * l.k_max_rel,
            l.unreadable
        );
    }
    eprintln!("rendering took {:.1} s", bench.render_s);
    Ok(())
}
