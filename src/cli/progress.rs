//! Progress on the terminal, for `precess run` and `precess sweep`: bars when stderr is a
//! terminal, plain lines otherwise (CI, a pipe).

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use precess::experiment::sweep::{RunProgress, SweepProgress};
use precess::runtime::control_loop::Progress;

/// Whether stderr is a terminal (bars) or not (lines).
pub fn stderr_is_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// A bar style from an indicatif template (the default bar if the template is refused).
fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar())
}

/// `precess run`: a bar of the run's ticks fed from `progress` by a thread (or, without a
/// terminal, a line every 10 s). The thread ends when the bar is finished.
pub fn run_bar(progress: Progress, total_ticks: u64, rate_hz: f64) -> ProgressBar {
    let bar = ProgressBar::new(total_ticks);
    if !stderr_is_terminal() {
        // No terminal (CI, a pipe): a plain line every 10 s instead of a bar.
        let b = bar.clone();
        std::thread::Builder::new()
            .name("progress".into())
            .spawn(move || {
                let mut last = Instant::now();
                while !b.is_finished() {
                    std::thread::sleep(Duration::from_millis(200));
                    if last.elapsed() >= Duration::from_secs(10) {
                        last = Instant::now();
                        let tick = progress.tick();
                        eprintln!(
                            "precess: t = {:.1} s of {:.1} s, θ = {:+.3} rad",
                            tick as f64 / rate_hz,
                            total_ticks as f64 / rate_hz,
                            progress.theta()
                        );
                    }
                }
            })
            .ok();
        return bar;
    }
    bar.set_style(style("{elapsed_precise} [{bar:30}] {percent:>3}% t={msg}"));
    let b = bar.clone();
    std::thread::Builder::new()
        .name("progress".into())
        .spawn(move || {
            while !b.is_finished() {
                let tick = progress.tick();
                b.set_position(tick);
                b.set_message(format!(
                    "{:.1} s  θ={:+.3} rad",
                    tick as f64 / rate_hz,
                    progress.theta()
                ));
                std::thread::sleep(Duration::from_millis(200));
            }
        })
        .ok();
    bar
}

/// `precess sweep`: a sweep bar and one bar per running run (drawn only on a terminal;
/// otherwise one line per finished run on stderr).
pub struct SweepBars {
    multi: Option<MultiProgress>,
    overall: ProgressBar,
}

impl SweepBars {
    /// Bars if `bars` (stderr is a terminal), lines otherwise.
    pub fn new(bars: bool) -> Self {
        let multi = bars.then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr()));
        let overall = match &multi {
            Some(_) => {
                let b = ProgressBar::new(0);
                b.set_style(
                    style(
                        "sweep {elapsed_precise} [{bar:30}] {percent:>3}% {pos}/{len} ticks ({per_sec}) eta {eta}",
                    )
                    .progress_chars("=> "),
                );
                b
            }
            None => ProgressBar::hidden(),
        };
        Self { multi, overall }
    }
}

/// One run's bar; cleared when the run is over.
struct RunBar {
    bar: ProgressBar,
    overall: ProgressBar,
}

impl RunProgress for RunBar {
    fn advance(&self, tick: u64, ticks: u64) {
        self.bar.set_position(tick);
        self.overall.inc(ticks);
    }
}

impl Drop for RunBar {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

impl SweepProgress for SweepBars {
    fn begin(&self, total_ticks: u64) {
        self.overall.set_length(total_ticks);
        if let Some(m) = &self.multi {
            m.add(self.overall.clone());
        }
    }

    fn line(&self, text: &str) {
        match &self.multi {
            Some(m) => {
                let _ = m.println(text);
            }
            None => eprintln!("{text}"),
        }
    }

    fn run(&self, name: &str, ticks: u64) -> Box<dyn RunProgress + '_> {
        let bar = match &self.multi {
            Some(m) => {
                let b = m.add(ProgressBar::new(ticks));
                b.set_style(style("  {prefix:24} [{bar:30}] {percent:>3}%").progress_chars("=> "));
                b.set_prefix(name.to_owned());
                b
            }
            None => ProgressBar::hidden(),
        };
        Box::new(RunBar {
            bar,
            overall: self.overall.clone(),
        })
    }

    fn finish(&self) {
        self.overall.finish_and_clear();
        if let Some(m) = &self.multi {
            let _ = m.clear();
        }
    }
}
