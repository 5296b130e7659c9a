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
use super::thresholds::probe_config;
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
    if opts.realtime {
        // Build the backend once up front so a missing one is reported before anything runs.
        drop(build_backend(&configs[0], &opts.hardware)?);
    }
    let mut todo = Vec::new();
    let mut done: Vec<Option<RunResult>> = Vec::new();
    let mut total_ticks = 0;
    for (i, c) in configs.iter().enumerate() {
        let name = if i < points.len() {
            &points[i].name
        } else {
            &dyn_points[i - points.len()].name
        };
        let prev = finished_result(dir, name, &c.to_json()?);
        if prev.is_none() {
            todo.push(i);
            total_ticks += c.actuator()?.envelope.end_tick() + 1;
        }
        done.push(prev);
    }
    let skipped = configs.len() - todo.len();
    progress.begin(total_ticks);
    if skipped > 0 {
        progress.line(&format!(
            "resuming: {skipped} of {} runs already finished in {}",
            configs.len(),
            dir.display()
        ));
    }
    let mut times = SweepTimes::default();
    let n_points = points.len();
    let first_error = |results: Vec<(usize, Result<RunResult, SweepError>)>,
                       done: &mut Vec<Option<RunResult>>|
     -> Option<SweepError> {
        let mut err = None;
        for (i, r) in results {
            match r {
                Ok(r) => done[i] = Some(r),
                Err(e) => {
                    if err.is_none() || matches!(err, Some(SweepError::Interrupted { .. })) {
                        err = Some(e);
                    }
                }
            }
        }
        err
    };

    // 1. The sweep points (through the config's backend; real clock with --realtime).
    let started = Instant::now();
    let clock = if opts.realtime {
        ClockKind::Real
    } else {
        ClockKind::Virtual
    };
    let todo_points: Vec<usize> = todo.iter().copied().filter(|&i| i < n_points).collect();
    let rt_guard = opts
        .realtime
        .then(|| crate::runtime::apply(&RealtimeOptions::best_effort()));
    let results: Vec<(usize, Result<RunResult, SweepError>)> = pool.install(|| {
        todo_points
            .par_iter()
            .map(|&i| {
                unless_stopped(stop, i, || {
                    run_point(
                        dir,
                        &configs[i],
                        &points[i],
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
    times.runs_ticks = todo_points
        .iter()
        .filter_map(|&i| results.iter().find(|(j, _)| *j == i))
        .filter_map(|(_, r)| r.as_ref().ok().map(|r| r.ticks))
        .sum();
    times.runs_s = started.elapsed().as_secs_f64();
    let mut error = first_error(results, &mut done);

    // 2. The dynamic extras (virtual time, sim), each compared with its quasi-static run.
    let started = Instant::now();
    if error.is_none() {
        let todo_dyn: Vec<usize> = todo.iter().copied().filter(|&i| i >= n_points).collect();
        let snapshot = done.clone();
        let results: Vec<(usize, Result<RunResult, SweepError>)> = pool.install(|| {
            todo_dyn
                .par_iter()
                .map(|&i| {
                    unless_stopped(stop, i, || {
                        let qs = snapshot[i - n_points].as_ref();
                        let mut c = configs[i].clone();
                        c.backend.kind = BackendKind::Sim;
                        run_point(
                            dir,
                            &c,
                            &dyn_points[i - n_points],
                            ClockKind::Virtual,
                            stop,
                            progress,
                            qs.filter(|r| !r.realtime),
                            &HardwareOptions::default(),
                        )
                    })
                })
                .collect()
        });
        error = first_error(results, &mut done);
    }
    times.dynamic_s = started.elapsed().as_secs_f64();

    // 3. Thresholds by simulation (cached in DIR/thresholds.json).
    let started = Instant::now();
    let mut thresholds = None;
    if error.is_none() && sw.thresholds && stop.count() == 0 {
        let (_, probe_cfg) = probe_config(cfg)?;
        let cached = cached_thresholds(dir, &probe_cfg.to_json()?, opts.threshold_tolerance_v);
        let t = match cached {
            Some(t) => t,
            None => {
                progress.line("locating V̄* and V̄** by simulation (bisection on the amplitude)...");
                match pool
                    .install(|| thresholds_by_simulation(cfg, opts.threshold_tolerance_v, stop))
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
                        t
                    }
                    Err(e) => {
                        progress.finish();
                        return Err(e);
                    }
                }
            }
        };
        thresholds = Some(t);
    }
    times.thresholds_s = started.elapsed().as_secs_f64();
    progress.finish();
    if error.is_none() && stop.count() > 0 {
        error = Some(SweepError::Interrupted { done: 0, total: 0 });
    }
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
        ran: todo.len(),
        skipped,
        times,
    })
}
