//! The servo's parts as properties, each against an independent computation: the inverse
//! table (checked with the model's own equilibrium solver at the table's phase), unwrapping,
//! the anti-windup bound, and the refusal of references inside unreachable bands (checked
//! by a dense scan of every equilibrium at every phase).

use std::f64::consts::{PI, TAU};

use precess::actuation::Shape;
use precess::config::{Config, EmbeddedResolver};
use precess::control::feedback::{Observer, ObserverSettings, unwrap_near};
use precess::control::{InverseTable, Law, Servo, ServoError};
use precess::model::{ActuatorParams, ShellParams, equilibria_of};
use proptest::prelude::*;

fn law(shape: Shape, v: f64) -> Law {
    Law::new(&ShellParams::paper(), &ActuatorParams::paper(), shape, v)
}

/// The axis of the stable equilibrium of `law` at phase `t` nearest `near` (mod π), by the
/// model's own solver (quartic + Newton), not by the servo's closed form.
fn stable_axis_near(law: &Law, t: f64, near: f64) -> Option<f64> {
    let eq = equilibria_of(law.cone(), &law.potential(t));
    eq.as_slice()
        .iter()
        .filter(|e| e.stable)
        .map(|e| unwrap_near(e.phi, near))
        .min_by(|a, b| (a - near).abs().total_cmp(&(b - near).abs()))
}

fn tables() -> &'static [(Law, InverseTable); 3] {
    use std::sync::OnceLock;
    static T: OnceLock<[(Law, InverseTable); 3]> = OnceLock::new();
    T.get_or_init(|| {
        [
            (Shape::Cardioid, 1500.0),
            (Shape::window(-500.0, 1500.0), 2000.0),
            (Shape::Cardioid, 1300.0),
        ]
        .map(|(s, v)| {
            let l = law(s, v);
            let t = InverseTable::build(&l, 0.0, 0.0);
            (l, t)
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// At the phase the table gives for φ, the model's shell (its own solver) has a stable
    /// equilibrium with axis φ — on every turn, for both shapes, close to V̄** too.
    #[test]
    fn the_table_inverts_the_models_branch(which in 0usize..3, phi in -10.0f64..10.0) {
        let (law, table) = &tables()[which];
        let (t, dphi_dt) = table.phase_of(phi).unwrap();
        let axis = stable_axis_near(law, t, phi).unwrap();
        prop_assert!((axis - phi).abs() < 1e-7, "φ {} → t {} → axis {}", phi, t, axis);
        prop_assert!(dphi_dt > 0.0);
    }

    /// Monotone: a larger axis needs a larger phase; a half-turn of the axis is a full
    /// cycle of the phase.
    #[test]
    fn the_table_is_monotone(which in 0usize..3, a in -10.0f64..10.0, d in 1e-6f64..3.0) {
        let (_, table) = &tables()[which];
        let (ta, _) = table.phase_of(a).unwrap();
        let (tb, _) = table.phase_of(a + d).unwrap();
        prop_assert!(tb > ta);
        let (tp, _) = table.phase_of(a + PI).unwrap();
        prop_assert!((tp - ta - TAU).abs() < 1e-9);
    }

    /// A measurement mod π is unwrapped to the turn nearest the prediction.
    #[test]
    fn unwrapping_recovers_the_turn(phi in -100.0f64..100.0, off in -1.5f64..1.5) {
        let wrapped = (phi + 0.5 * PI).rem_euclid(PI) - 0.5 * PI;
        prop_assert!((unwrap_near(wrapped, phi + off) - phi).abs() < 1e-9);
    }

    /// Anti-windup: whatever the samples (noise, drifts, jumps, NaN), the integrator stays
    /// within its bound and finite.
    #[test]
    fn the_integrator_stays_bounded(
        samples in proptest::collection::vec((-10.0f64..10.0, -2.0f64..2.0, any::<bool>()), 1..300),
        bound in 0.01f64..1.0,
    ) {
        let mut o = Observer::new(ObserverSettings {
            integral_time_s: 0.1,
            max_correction_rad: bound,
            gate_rad: 0.06,
            dynamic_allowance_rad: 0.0,
        });
        for (n, &(meas, model, nan)) in samples.iter().enumerate() {
            o.move_anchor(model);
            let m = if nan { f64::NAN } else { meas };
            o.sample(n as u64, m, model, true, 0.3, 0.033);
            prop_assert!(o.delta().is_finite() && o.delta().abs() <= bound + 1e-12);
            prop_assert!(o.slope().abs() <= 0.9);
        }
    }
}

/// At 1000 V (between V̄* and V̄**) a hold inside a band is refused with that band; one
/// outside is accepted. Independent: the band is where a dense scan of every equilibrium at
/// every phase finds no stable shell with that axis.
#[test]
fn a_reference_in_an_unreachable_band_is_refused() {
    let text = |phi: f64| {
        format!(
            "include = \"paper.toml\"\n[waveform]\namplitude_v = 1000.0\nrate_rad_per_s = 1.0\n\
             [servo]\nreference = \"hold\"\nphi_rad = {phi}\n"
        )
    };
    let cfg =
        |phi: f64| Config::from_str_with_name(&text(phi), "t.toml", &EmbeddedResolver).unwrap();
    let l = law(Shape::Cardioid, 1000.0);
    // Every stable axis at 20 000 phases, mod π.
    let mut axes: Vec<f64> = (0..20_000)
        .flat_map(|i| {
            let t = TAU * i as f64 / 20_000.0;
            let eq = equilibria_of(l.cone(), &l.potential(t));
            eq.as_slice()
                .iter()
                .filter(|e| e.stable)
                .map(|e| e.phi.rem_euclid(PI))
                .collect::<Vec<_>>()
        })
        .collect();
    axes.sort_by(f64::total_cmp);
    let distance = |phi: f64| {
        let p = phi.rem_euclid(PI);
        axes.iter()
            .map(|a| {
                let d = (a - p).abs();
                d.min(PI - d)
            })
            .fold(f64::INFINITY, f64::min)
    };
    let reachable = |phi: f64| distance(phi) < 5e-3;
    let mut refused = 0;
    for k in 0..60 {
        let phi = -1.2 + 0.06 * k as f64;
        match Servo::new(&cfg(phi).servo_plan().unwrap()) {
            Ok(_) => assert!(reachable(phi), "φ {phi} accepted but unreachable"),
            Err(ServoError::Unreachable { phi_rad, band, .. }) => {
                refused += 1;
                assert_eq!(phi_rad, phi);
                assert!(band.lo_rad < phi && phi < band.hi_rad, "{band:?}");
                assert!(!reachable(phi), "φ {phi} refused but reachable");
                let msg = Servo::new(&cfg(phi).servo_plan().unwrap())
                    .unwrap_err()
                    .to_string();
                assert!(
                    msg.contains("unreachable band") && msg.contains("amplitude_v = 1000"),
                    "{msg}"
                );
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert!(refused >= 6, "{refused} refused");
}
