//! How a sweep reports progress: a small trait the caller implements (the CLI draws progress
//! bars on a terminal and plain lines elsewhere); [`NoProgress`] ignores it all.

/// What a sweep tells about its progress. Called from the sweep's worker threads.
pub trait SweepProgress: Sync {
    /// The runs to do now total `total_ticks` ticks (called once, before the first run).
    fn begin(&self, total_ticks: u64);
    /// A line for the user: resuming, a finished run, the thresholds.
    fn line(&self, text: &str);
    /// Run `name` of `ticks` ticks starts; the handle follows it until it is dropped (when
    /// the run is over).
    fn run(&self, name: &str, ticks: u64) -> Box<dyn RunProgress + '_>;
    /// The sweep is over (also after an error).
    fn finish(&self);
}

/// The progress of one run. Called on the run's tick thread every few thousand ticks:
/// an implementation must be cheap and must not block.
pub trait RunProgress {
    /// The run is at tick `tick`; `ticks` more ticks ran since the last call.
    fn advance(&self, tick: u64, ticks: u64);
}

/// Progress that goes nowhere (library use, tests).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl SweepProgress for NoProgress {
    fn begin(&self, _total_ticks: u64) {}
    fn line(&self, _text: &str) {}
    fn run(&self, _name: &str, _ticks: u64) -> Box<dyn RunProgress + '_> {
        Box::new(NoProgress)
    }
    fn finish(&self) {}
}

impl RunProgress for NoProgress {
    fn advance(&self, _tick: u64, _ticks: u64) {}
}
