//! No input can make a tick run forever (issue 10, red-team case 4: χ = ±1e200 hung the first
//! tick). The configuration refuses such parameters; behind it, the model itself has a hard
//! iteration budget per step, and the sim backend turns an exhausted budget into a fault.
//! Each case here must finish every tick quickly, with a result or an error, never a hang.

use std::time::{Duration, Instant};

use precess::backend::sim::{SimBackend, SimFidelity};
use precess::backend::{DacBackend, ErrorKind};
use precess::model::piezo::cardioid_volts;
use precess::model::{ActuatorParams, ShellParams};

fn drive(chi: (f64, f64), fidelity: SimFidelity, ticks: u64) -> (Duration, Option<ErrorKind>) {
    let act = ActuatorParams {
        chi1_per_v_m: chi.0,
        chi2_per_v_m: chi.1,
        ..ActuatorParams::paper()
    };
    let mut sim = SimBackend::new(ShellParams::paper(), &act, fidelity, 1000.0, 0.0);
    let mut worst = Duration::ZERO;
    for tick in 1..=ticks {
        let phase = tick as f64 * std::f64::consts::PI / 30.0 / 1000.0 * 200.0;
        let v = cardioid_volts(1500.0, phase);
        let t0 = Instant::now();
        let r = sim.write_volts(tick, v);
        worst = worst.max(t0.elapsed());
        if let Err(e) = r {
            return (worst, Some(e.kind));
        }
    }
    (worst, None)
}

#[test]
fn absurd_couplings_never_hang_a_tick() {
    for chi in [
        (1e200, -1e200),
        (-1e200, 1e200),
        (1e10, 1e9),
        (-2.46e-4 * 1e6, 1.07e-4),
    ] {
        for fidelity in [
            SimFidelity::QuasiStatic,
            SimFidelity::Dynamic {
                damping_ratio: 0.05,
            },
        ] {
            let (worst, outcome) = drive(chi, fidelity, 300);
            assert!(
                worst < Duration::from_secs(5),
                "χ = {chi:?}, {fidelity:?}: one tick took {worst:?}"
            );
            if let Some(kind) = outcome {
                assert_eq!(kind, ErrorKind::Other, "χ = {chi:?}");
            }
        }
    }
}

#[test]
fn the_paper_shell_stays_within_budget() {
    let (worst, outcome) = drive((-2.46e-4, 1.07e-4), SimFidelity::QuasiStatic, 2000);
    assert_eq!(outcome, None);
    assert!(worst < Duration::from_millis(500), "{worst:?}");
}
