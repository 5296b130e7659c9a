//! Criterion benches of the model: all equilibria of one k̄ and one tracker step.
//! The work–precision table (speed against error for every method and tolerance) is
//! `precess bench model`; these give criterion's statistics for the production paths.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use precess::model::threshold::CardioidActuation;
use precess::model::tracker::QuasiStaticTracker;
use precess::model::{ActuatorParams, Potential, ShellParams, equilibria_of};

fn benches(c: &mut Criterion) {
    let act = CardioidActuation::new(&ShellParams::paper(), &ActuatorParams::paper());
    let pots: Vec<Potential> = (0..256)
        .map(|i| act.potential(1500.0 * (i % 16) as f64 / 15.0, 0.0245 * i as f64))
        .collect();
    c.bench_function("equilibria (paper shell, cardioid k̄)", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % pots.len();
            black_box(equilibria_of(&act.cone, black_box(&pots[i])))
        })
    });
    let rate = std::f64::consts::PI / 30.0;
    let kbars: Vec<[f64; 3]> = (0..=60_000)
        .map(|i| act.kbar(1500.0, rate * i as f64 / 1000.0))
        .collect();
    c.bench_function("tracker step (1 kHz, pi/30, 1500 V)", |b| {
        let mut tr = QuasiStaticTracker::at_global_minimum(act.cone, kbars[0]);
        let mut i = 0;
        b.iter(|| {
            i += 1;
            if i == kbars.len() {
                i = 1;
                tr = QuasiStaticTracker::at_global_minimum(act.cone, kbars[0]);
            }
            black_box(tr.step(black_box(kbars[i])))
        })
    });
}

criterion_group!(model, benches);
criterion_main!(model);
