//! Criterion benches of the model: all equilibria of one k̄ and one tracker step.
//! The work–precision table (speed against error for every method and tolerance) is
//! `precess bench model`; these give criterion's statistics for the production paths.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use precess::model::threshold::CardioidActuation;
use precess::model::tracker::QuasiStaticTracker;
use precess::model::{ActuatorParams, Material, Potential, ShellParams, equilibria_of};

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
    // The non-orthotropic stiffness of `precess bench model`'s general-D rows.
    let mut shell = ShellParams::paper();
    shell.material = Material::with_coupling(0.329, 1.0, 1.08, 0.02, -0.01).unwrap();
    let general = CardioidActuation::new(&shell, &ActuatorParams::paper());
    let gpots: Vec<Potential> = (0..256)
        .map(|i| general.potential(1500.0 * (i % 16) as f64 / 15.0, 0.0245 * i as f64))
        .collect();
    c.bench_function("equilibria, general D (d13 = 0.02, d23 = -0.01)", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % gpots.len();
            black_box(equilibria_of(&general.cone, black_box(&gpots[i])))
        })
    });
    let gkbars: Vec<[f64; 3]> = (0..=60_000)
        .map(|i| general.kbar(1500.0, rate * i as f64 / 1000.0))
        .collect();
    c.bench_function("tracker step, general D (1 kHz, pi/30, 1500 V)", |b| {
        let mut tr = QuasiStaticTracker::at_global_minimum(general.cone, gkbars[0]);
        let mut i = 0;
        b.iter(|| {
            i += 1;
            if i == gkbars.len() {
                i = 1;
                tr = QuasiStaticTracker::at_global_minimum(general.cone, gkbars[0]);
            }
            black_box(tr.step(black_box(gkbars[i])))
        })
    });
}

criterion_group!(model, benches);
criterion_main!(model);
