//! The whole sweep: plan, skip what is finished, the points (in parallel, or one at a time
//! on the real clock), the dynamic extras, the thresholds.

use std::fs;
use std::time::Instant;

use rayon::prelude::*;

use crate::backend::BackendKind;
use crate::backend::factory::HardwareOptions;
use crate::config::{Config, Fidelity};
use crate::runtime::RealtimeOptions;
use crate::runtime::control_loop::StopSignal;

use super::point::run_point;
use super::probe::{ClockKind, build_backend};
use super::store::{cached_thresholds, finished_result, thresholds_path, write_json_atomic};
use super::thresholds::{SimThresholds, probe_config};
use super::{
    RunResult, SweepError, SweepOptions, SweepOutcome, SweepPoint, SweepProgress, SweepTimes,
    io_err, plan, point_config, thresholds_by_simulation,
};

fn pool(jobs: usize) -> Result<rayon::ThreadPool, SweepError> {
    let n = if jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        jobs
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("sweep-{i}"))
        .build()
        .map_err(|e| SweepError::BadOption(format!("--jobs {n}: {e}")))
}

/// `run` for the run `i`, unless a signal came: then it is `Interrupted` without starting.
fn unless_stopped(
    stop: &StopSignal,
    i: usize,
    run: impl FnOnce() -> Result<RunResult, SweepError>,
) -> (usize, Result<RunResult, SweepError>) {
    if stop.count() > 0 {
        return (i, Err(SweepError::Interrupted { done: 0, total: 0 }));
    }
    (i, run())
}

/// The runs of a sweep, in order: the points of `[sweep]`, then their dynamic companions
/// (`--dynamic`); `configs[i]` is the config of run `i`.
struct RunPlan {
    points: Vec<SweepPoint>,
    dyn_points: Vec<SweepPoint>,
    configs: Vec<Config>,
}

impl RunPlan {
    /// The points of `cfg`, their dynamic companions with `--dynamic`, and each run's
    /// config (the sim backend in virtual time).
    fn new(cfg: &Config, opts: &SweepOptions) -> Result<Self, SweepError> {
        let points = plan(cfg);
        let mut dyn_points = Vec::new();
        if opts.dynamic {
            for p in points
                .iter()
                .filter(|p| p.fidelity == Fidelity::QuasiStatic)
            {
                dyn_points.push(SweepPoint::new(
                    p.rate_rad_per_s,
                    p.amplitude_v,
                    Fidelity::Dynamic,
                ));
            }
        }
        let configs: Vec<Config> = points
            .iter()
            .chain(&dyn_points)
            .map(|p| {
                let mut c = point_config(cfg, p)?;
                if !opts.realtime {
                    // Virtual time is a simulation: the sim backend, whatever the config drives
                    // on the real clock.
                    c.backend.kind = BackendKind::Sim;
                }
                Ok::<_, SweepError>(c)
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            points,
            dyn_points,
            configs,
        })
    }

    /// The name of run `i`.
    fn name(&self, i: usize) -> &str {
        if i < self.points.len() {
            &self.points[i].name
        } else {
            &self.dyn_points[i - self.points.len()].name
        }
    }
}

/// What is left of a sweep: the runs still to do and the results of those already finished.
struct Pending {
    /// The runs to do, by index in the plan.
    todo: Vec<usize>,
    /// Per run of the plan, its result: finished before, or once done now.
    done: Vec<Option<RunResult>>,
    /// Ticks of the runs to do.
    total_ticks: u64,
}

impl Pending {
    /// The runs of `plan` without a finished result for the same config in `dir`.
    fn of(plan: &RunPlan, dir: &std::path::Path) -> Result<Self, SweepError> {
        let mut todo = Vec::new();
        let mut done: Vec<Option<RunResult>> = Vec::new();
        let mut total_ticks = 0;
        for (i, c) in plan.configs.iter().enumerate() {
            let prev = finished_result(dir, plan.name(i), &c.to_json()?);
            if prev.is_none() {
                todo.push(i);
                total_ticks += c.actuator()?.envelope.end_tick() + 1;
            }
            done.push(prev);
        }
        Ok(Self {
            todo,
            done,
            total_ticks,
        })
    }

    /// Files the results into `done`; returns the first error, an interruption only if
    /// nothing else failed.
    fn file(&mut self, results: Vec<(usize, Result<RunResult, SweepError>)>) -> Option<SweepError> {
        let mut err = None;
        for (i, r) in results {
            match r {
                Ok(r) => self.done[i] = Some(r),
                Err(e) => {
                    if err.is_none() || matches!(err, Some(SweepError::Interrupted { .. })) {
                        err = Some(e);
                    }
                }
            }
        }
        err
    }
}

/// Runs (or resumes) the sweep of `cfg` into `opts.out_dir`, telling `progress` how it goes.
pub fn run_sweep(
    cfg: &Config,
    opts: &SweepOptions,
    stop: &StopSignal,
    progress: &dyn SweepProgress,
) -> Result<SweepOutcome, SweepError> {
    let Some(sw) = &cfg.sweep else {
        return Err(SweepError::NoSweep {
            file: cfg.provenance.root().to_owned(),
        });
    };
    if !(opts.threshold_tolerance_v.is_finite() && opts.threshold_tolerance_v > 0.0) {
        return Err(SweepError::BadOption(format!(
            "--threshold-tolerance-v {}: must be a finite number of volts > 0",
            opts.threshold_tolerance_v
        )));
    }
    let dir = &opts.out_dir;
    fs::create_dir_all(dir.join("runs")).map_err(io_err(dir))?;
    let pool = pool(if opts.realtime { 1 } else { opts.jobs })?;

    // Which runs are still to do.
    let run_plan = RunPlan::new(cfg, opts)?;
    if opts.realtime {
        // Build the backend once up front so a missing one is reported before anything runs.
        drop(build_backend(&run_plan.configs[0], &opts.hardware)?);
    }
    let mut pending = Pending::of(&run_plan, dir)?;
    let skipped = run_plan.configs.len() - pending.todo.len();
    progress.begin(pending.total_ticks);
    if skipped > 0 {
        progress.line(&format!(
            "resuming: {skipped} of {} runs already finished in {}",
            run_plan.configs.len(),
            dir.display()
        ));
    }
    let mut times = SweepTimes::default();
    let n_points = run_plan.points.len();
    let sweep = Sweep {
        plan: &run_plan,
        opts,
        stop,
        progress,
        pool: &pool,
    };

    // 1. The sweep points (through the config's backend; real clock with --realtime).
    let started = Instant::now();
    let todo_points: Vec<usize> = pending
        .todo
        .iter()
        .copied()
        .filter(|&i| i < n_points)
        .collect();
    let results = sweep.points(&todo_points);
    times.runs_ticks = todo_points
        .iter()
        .filter_map(|&i| results.iter().find(|(j, _)| *j == i))
        .filter_map(|(_, r)| r.as_ref().ok().map(|r| r.ticks))
        .sum();
    times.runs_s = started.elapsed().as_secs_f64();
    let mut error = pending.file(results);

    // 2. The dynamic extras (virtual time, sim), each compared with its quasi-static run.
    let started = Instant::now();
    if error.is_none() {
        let todo_dyn: Vec<usize> = pending
            .todo
            .iter()
            .copied()
            .filter(|&i| i >= n_points)
            .collect();
        let results = sweep.dynamic_extras(&todo_dyn, &pending.done);
        error = pending.file(results);
    }
    times.dynamic_s = started.elapsed().as_secs_f64();

    // 3. Thresholds by simulation (cached in DIR/thresholds.json).
    let started = Instant::now();
    let mut thresholds = None;
    if error.is_none() && sw.thresholds && stop.count() == 0 {
        thresholds = Some(sweep.thresholds(cfg)?);
    }
    times.thresholds_s = started.elapsed().as_secs_f64();
    progress.finish();
    if error.is_none() && stop.count() > 0 {
        error = Some(SweepError::Interrupted { done: 0, total: 0 });
    }
    let done = pending.done;
    if let Some(e) = error {
        return Err(match e {
            SweepError::Interrupted { .. } => SweepError::Interrupted {
                done: done.iter().filter(|d| d.is_some()).count(),
                total: done.len(),
            },
            e => e,
        });
    }
    let mut all: Vec<RunResult> = done.into_iter().flatten().collect();
    let dynamic = all.split_off(n_points.min(all.len()));
    Ok(SweepOutcome {
        runs: all,
        dynamic,
        thresholds,
        ran: pending.todo.len(),
        skipped,
        times,
    })
}

/// A sweep under way: its plan and options, the stop signal, the progress and the pool the
/// runs share.
struct Sweep<'a> {
    plan: &'a RunPlan,
    opts: &'a SweepOptions,
    stop: &'a StopSignal,
    progress: &'a dyn SweepProgress,
    pool: &'a rayon::ThreadPool,
}

impl Sweep<'_> {
    /// The sweep points `todo` (through the config's backend; the real clock, with the
    /// real-time set-up, with `--realtime`).
    fn points(&self, todo: &[usize]) -> Vec<(usize, Result<RunResult, SweepError>)> {
        let (plan, opts, stop, progress) = (self.plan, self.opts, self.stop, self.progress);
        let dir = &opts.out_dir;
        let clock = if opts.realtime {
            ClockKind::Real
        } else {
            ClockKind::Virtual
        };
        let rt_guard = opts
            .realtime
            .then(|| crate::runtime::apply(&RealtimeOptions::best_effort()));
        let results: Vec<(usize, Result<RunResult, SweepError>)> = self.pool.install(|| {
            todo.par_iter()
                .map(|&i| {
                    unless_stopped(stop, i, || {
                        run_point(
                            dir,
                            &plan.configs[i],
                            &plan.points[i],
                            clock,
                            stop,
                            progress,
                            None,
                            &opts.hardware,
                        )
                    })
                })
                .collect()
        });
        if rt_guard.is_some() {
            crate::runtime::release_cpu_dma_latency();
        }
        results
    }

    /// The dynamic extras `todo` (virtual time, sim), each compared with its quasi-static
    /// run in `snapshot` (the results so far).
    fn dynamic_extras(
        &self,
        todo: &[usize],
        snapshot: &[Option<RunResult>],
    ) -> Vec<(usize, Result<RunResult, SweepError>)> {
        let (plan, stop, progress) = (self.plan, self.stop, self.progress);
        let n_points = plan.points.len();
        let dir = &self.opts.out_dir;
        self.pool.install(|| {
            todo.par_iter()
                .map(|&i| {
                    unless_stopped(stop, i, || {
                        let qs = snapshot[i - n_points].as_ref();
                        let mut c = plan.configs[i].clone();
                        c.backend.kind = BackendKind::Sim;
                        run_point(
                            dir,
                            &c,
                            &plan.dyn_points[i - n_points],
                            ClockKind::Virtual,
                            stop,
                            progress,
                            qs.filter(|r| !r.realtime),
                            &HardwareOptions::default(),
                        )
                    })
                })
                .collect()
        })
    }

    /// The thresholds by simulation of `cfg`: cached in `DIR/thresholds.json`, else located
    /// now and cached. A failure ends the progress display.
    fn thresholds(&self, cfg: &Config) -> Result<SimThresholds, SweepError> {
        let (opts, progress) = (self.opts, self.progress);
        let dir = &opts.out_dir;
        let (_, probe_cfg) = probe_config(cfg)?;
        if let Some(t) = cached_thresholds(dir, &probe_cfg.to_json()?, opts.threshold_tolerance_v) {
            return Ok(t);
        }
        progress.line("locating V̄* and V̄** by simulation (bisection on the amplitude)...");
        match self
            .pool
            .install(|| thresholds_by_simulation(cfg, opts.threshold_tolerance_v, self.stop))
        {
            Ok(t) => {
                write_json_atomic(&thresholds_path(dir), &t)?;
                progress.line(&format!(
                    "thresholds by simulation: V̄* = {} V, V̄** = {} V (±{} V; {} probes, {} ticks in {:.2} s)",
                    t.v_star.map_or("n/a".into(), |v| format!("{v:.2}")),
                    t.v_double_star.map_or("n/a".into(), |v| format!("{v:.2}")),
                    t.tolerance_v,
                    t.probes.len(),
                    t.probe_ticks,
                    t.wall_s
                ));
                Ok(t)
            }
            Err(e) => {
                progress.finish();
                Err(e)
            }
        }
    }
}
