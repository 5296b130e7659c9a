//! Config errors as the user reads them: one fixture per error class under
//! `tests/fixtures/config/`, each checked against the exact full message (SPEC §8, STYLE 8),
//! the second-stage tables (`[servo]`, `[sensor]`, `[plant]`, `[waveform] shape`) included;
//! plus the good configs in `config/`.

use std::f64::consts::PI;
use std::path::Path;

use precess::backend::BackendKind;
use precess::config::{Config, ConfigError, EmbeddedResolver};

const DIR: &str = "tests/fixtures/config";

fn load_err(name: &str) -> ConfigError {
    let path = format!("{DIR}/{name}");
    match Config::load(Path::new(&path)) {
        Ok(_) => panic!("{path} loaded but should fail"),
        Err(e) => e,
    }
}

/// Each fixture and the exact message it must give.
const CASES: &[(&str, &str)] = &[
    (
        "unknown_key.toml",
        "tests/fixtures/config/unknown_key.toml: unknown key `amplitude` in [waveform]",
    ),
    (
        "included_typo.toml",
        "tests/fixtures/config/paper_typo.toml: unknown key `alpah` in [shell]",
    ),
    (
        "widened_limits.toml",
        "tests/fixtures/config/widened_limits.toml: limits.min_v = -600: must lie in [-500, 0] V \
         (narrow the hard window [-500, 1500] V, never widen it; 0 V must stay inside)",
    ),
    (
        "amplitude_2000.toml",
        "tests/fixtures/config/amplitude_2000.toml: waveform.amplitude_v = 2000: must lie in \
         (0, 1500] V",
    ),
    (
        "nan_value.toml",
        "tests/fixtures/config/nan_value.toml: waveform.rate_rad_per_s = NaN: must be finite and \
         > 0 rad/s, at most 2π rad/s (one cycle per second; the paper's rates are π/150 to π/30)",
    ),
    (
        "bad_angle.toml",
        "tests/fixtures/config/bad_angle.toml: waveform.rate_rad_per_s = \"pi/x\": not an angle: \
         give a number or a multiple of pi such as \"pi/150\", \"2*pi/3\", \"3pi/4\", \"-pi/6\"",
    ),
    (
        "cycle_a.toml",
        "tests/fixtures/config/cycle_b.toml: include = \"cycle_a.toml\": include cycle: \
         tests/fixtures/config/cycle_a.toml -> tests/fixtures/config/cycle_b.toml -> \
         tests/fixtures/config/cycle_a.toml",
    ),
    (
        "missing_include.toml",
        "tests/fixtures/config/missing_include.toml: include = \"does_not_exist.toml\": cannot \
         read tests/fixtures/config/does_not_exist.toml: No such file or directory (os error 2)",
    ),
    (
        "nu_squared.toml",
        "tests/fixtures/config/nu_squared.toml: shell.nu = 1.2: nu² = 1.44 must be below \
         shell.beta = 1 (paper eq:Dmatrix)",
    ),
    (
        "cycles_and_duration.toml",
        "tests/fixtures/config/cycles_and_duration.toml: waveform.duration_s = 30: give \
         waveform.cycles or waveform.duration_s, not both",
    ),
    (
        "bad_node_id.toml",
        "tests/fixtures/config/bad_node_id.toml: backend.slcan.node_id = 128: must lie in 1..=127",
    ),
    (
        "syntax_error.toml",
        "tests/fixtures/config/syntax_error.toml: TOML parse error at line 5, column 23\n  |\n5 | \
         rate_rad_per_s = [1.0,\n  |                       ^\nunclosed array, expected `]`",
    ),
    (
        "missing_shell.toml",
        "tests/fixtures/config/missing_shell.toml: missing table [shell] (needed in this file or \
         in one of its includes)",
    ),
    (
        "wrong_type.toml",
        "tests/fixtures/config/wrong_type.toml: loop.rate_hz: invalid type: string \"fast\", \
         expected u32",
    ),
    (
        "not_positive_definite.toml",
        "tests/fixtures/config/not_positive_definite.toml: shell.d23 = 0.6: the bending stiffness \
         must stay positive definite: with shell.d13 = 0.1, shell.d23 = 0.6, (beta d13² - 2 nu \
         d13 d23 + d23²)/(beta - nu²) = 0.370638 must be below alpha (1 - nu)/2 = 0.362340",
    ),
    (
        "bad_density.toml",
        "tests/fixtures/config/bad_density.toml: shell.density_kg_per_m3 = -8960: must lie in \
         (0, 100000] kg/m³",
    ),
    (
        "servo_bad_reference.toml",
        "tests/fixtures/config/servo_bad_reference.toml: servo.reference: unknown variant `spin`, expected one of `hold`, `steps`, `rate`, `trajectory`",
    ),
    (
        "servo_abort_before_timeout.toml",
        "tests/fixtures/config/servo_abort_before_timeout.toml: servo.feedback_abort_ms = 100: must lie in (servo.feedback_timeout_ms = 200, 600000] ms",
    ),
    (
        "servo_no_steps.toml",
        "tests/fixtures/config/servo_no_steps.toml: servo.steps = []: reference = \"steps\" needs at least one [t_s, phi_rad] pair",
    ),
    (
        "servo_bad_step_angle.toml",
        "tests/fixtures/config/servo_bad_step_angle.toml: servo.steps[1][1] = \"pi/x\": not an angle: give a number or a multiple of pi such as \"pi/150\", \"2*pi/3\", \"3pi/4\", \"-pi/6\"",
    ),
    (
        "servo_bad_gain.toml",
        "tests/fixtures/config/servo_bad_gain.toml: servo.integral_time_s = 0: must lie in [0.001, 100] s",
    ),
    (
        "servo_missing_csv.toml",
        "tests/fixtures/config/servo_missing_csv.toml: servo.trajectory_csv = \"no_such.csv\": cannot read tests/fixtures/config/no_such.csv: No such file or directory (os error 2)",
    ),
    (
        "sensor_rate_too_high.toml",
        "tests/fixtures/config/sensor_rate_too_high.toml: sensor.rate_hz = 5000: must lie in (0, loop.rate_hz = 1000] Hz",
    ),
    (
        "sensor_negative_noise.toml",
        "tests/fixtures/config/sensor_negative_noise.toml: sensor.noise_rad = -0.01: must lie in [0, 1] rad",
    ),
    (
        "plant_bad_alpha.toml",
        "tests/fixtures/config/plant_bad_alpha.toml: plant.alpha = 0: must lie in (0, 100] (paper eq:Dmatrix)",
    ),
    (
        "plant_unknown_key.toml",
        "tests/fixtures/config/plant_unknown_key.toml: unknown key `alfa` in [plant]",
    ),
    (
        "plant_nan_chi_scale.toml",
        "tests/fixtures/config/plant_nan_chi_scale.toml: plant.chi_scale = NaN: must lie in (0, 10]",
    ),
    (
        "shape_unknown.toml",
        "tests/fixtures/config/shape_unknown.toml: waveform.shape: unknown variant `square`, expected `cardioid` or `window`",
    ),
    (
        "window_amplitude_too_high.toml",
        "tests/fixtures/config/window_amplitude_too_high.toml: waveform.amplitude_v = 2100: must lie in (0, limits.max_v − limits.min_v = 2000] V for shape = \"window\"",
    ),
    (
        "bad_on_trip.toml",
        "tests/fixtures/config/bad_on_trip.toml: backend.on_trip: unknown variant `retry`, \
         expected `stop` or `recover`",
    ),
    (
        "bad_max_recoveries.toml",
        "tests/fixtures/config/bad_max_recoveries.toml: backend.max_recoveries = 20000: must \
         lie in 0..=10000",
    ),
    (
        "bad_readback.toml",
        "tests/fixtures/config/bad_readback.toml: backend.slcan.readback: invalid type: string \
         \"yes\", expected a boolean",
    ),
    (
        "can_unknown_key.toml",
        "tests/fixtures/config/can_unknown_key.toml: unknown key `node` in [backend.can]",
    ),
    (
        "can_bad_heartbeat.toml",
        "tests/fixtures/config/can_bad_heartbeat.toml: backend.can.heartbeat_ms: invalid type: \
         string \"fast\", expected u32",
    ),
    (
        "hardware_no_calibration.toml",
        "tests/fixtures/config/hardware_no_calibration.toml: backend.kind = \"can\": a hardware \
         backend needs [backend.calibration] (gain and offset from the amplifier's manual, DAC \
         range and bits)",
    ),
];

#[test]
fn every_error_class_gives_its_exact_message() {
    let mut failures = Vec::new();
    for (name, want) in CASES {
        let e = load_err(name);
        assert_eq!(e.exit_code(), 2, "{name}");
        let got = e.to_string();
        if got != *want {
            failures.push(format!("{name}:\n  got:  {got:?}\n  want: {want:?}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_fixture_is_covered() {
    // Fixtures that are not error cases by themselves.
    let helpers = [
        "paper.toml",
        "paper_typo.toml",
        "cycle_b.toml",
        "good_hardware.toml",
        "sweep.toml",
    ];
    for entry in std::fs::read_dir(DIR).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        assert!(
            helpers.contains(&name.as_str()) || CASES.iter().any(|(n, _)| *n == name),
            "fixture {name} has no test"
        );
    }
}

#[test]
fn missing_file_names_it() {
    let e = Config::load(Path::new("tests/fixtures/config/nope.toml")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "tests/fixtures/config/nope.toml: cannot read: No such file or directory (os error 2)"
    );
    assert_eq!(e.exit_code(), 2);
}

#[test]
fn sim_config_loads_with_paper_values() {
    let c = Config::load(Path::new("config/sim.toml")).unwrap();
    assert_eq!(c.waveform.rate_rad_per_s, PI / 30.0);
    assert_eq!(c.waveform.amplitude_v, 1500.0);
    assert_eq!(c.waveform.cycles, Some(1.0));
    assert_eq!((c.waveform.ramp_in_s, c.waveform.ramp_out_s), (2.0, 2.0));
    assert_eq!(c.r#loop.rate_hz, 1000);
    assert_eq!(c.backend.kind, BackendKind::Sim);
    assert_eq!(c.log.path, "runs/{timestamp}.mcap");
    assert_eq!(c.log.scene_hz, 0.0);
    // From the include.
    assert_eq!(c.provenance.file_of("shell.alpha"), "config/paper.toml");
    assert_eq!(
        c.provenance.file_of("waveform.rate_rad_per_s"),
        "config/sim.toml"
    );
    let s = &c.shell;
    assert_eq!(
        [
            s.bending_stiffness_nm3,
            s.nu,
            s.beta,
            s.alpha,
            s.radius_m,
            s.thickness_m
        ],
        [0.0183, 0.329, 1.0, 1.08, 0.1225, 0.0003]
    );
    assert_eq!(s.plastic_curvature_per_m, 3.28);
    assert_eq!(c.actuators.chi1_per_v_m, -2.46e-4);
    assert_eq!(c.actuators.chi2_per_v_m, 1.07e-4);
    assert_eq!(c.actuators.directions_rad, [PI / 2.0, -PI / 6.0, PI / 6.0]);
    // Defaults.
    assert_eq!(
        (c.limits.min_v, c.limits.max_v, c.limits.slew_v_per_s),
        (-500.0, 1500.0, 20000.0)
    );
    assert_eq!(c.model.damping_ratio, 0.05);
    assert!(c.sweep.is_none());
    // ramp in + one cycle of 60 s + ramp out.
    assert!((c.duration_s() - 64.0).abs() < 1e-12);
}

#[test]
fn embedded_default_equals_the_files() {
    let files = Config::load(Path::new("config/sim.toml")).unwrap();
    let embedded = Config::load_embedded_default().unwrap();
    assert_eq!(
        files.to_toml_string().unwrap(),
        embedded.to_toml_string().unwrap()
    );
    assert_eq!(
        embedded.provenance.file_of("shell.nu"),
        "<embedded>/paper.toml"
    );
}

#[test]
fn written_config_loads_back_equal() {
    for path in [
        "config/sim.toml",
        "tests/fixtures/config/good_hardware.toml",
        "tests/fixtures/config/sweep.toml",
    ] {
        let c = Config::load(Path::new(path)).unwrap();
        let text = c.to_toml_string().unwrap();
        assert!(!text.contains("include"));
        let again = Config::from_str_with_name(&text, "written.toml", &EmbeddedResolver).unwrap();
        let mut a = again.clone();
        a.provenance = c.provenance.clone();
        assert_eq!(a, c, "{path}:\n{text}");
        assert!(c.to_json().unwrap().starts_with('{'));
    }
}

#[test]
fn hardware_config_keeps_its_values_and_fills_defaults() {
    let c = Config::load(Path::new("tests/fixtures/config/good_hardware.toml")).unwrap();
    assert_eq!(c.backend.kind, BackendKind::Slcan);
    let sl = c.backend.slcan.as_ref().unwrap();
    assert_eq!(sl.port.as_deref(), Some("/dev/ttyACM0"));
    assert_eq!(sl.baud, 115_200);
    let co = sl.canopen();
    assert_eq!((co.node_id, co.heartbeat_ms, co.bitrate), (5, 100, 500_000));
    let cal = c.backend.calibration.as_ref().unwrap();
    assert_eq!(cal.offset_v, [0.0; 3]);
    // Trips: stop by default, 3 recoveries when recovering; readback on.
    assert_eq!(c.backend.on_trip, precess::config::OnTrip::Stop);
    assert_eq!(c.backend.max_recoveries, 3);
    assert!(sl.readback);
    assert_eq!(c.waveform.rate_rad_per_s, PI / 150.0);
    assert_eq!(c.waveform.cycles, None);
    // 0 s ramp in + 30 s + default 2 s ramp out.
    assert_eq!(c.duration_s(), 32.0);
    let l = c.limits().unwrap();
    assert_eq!(
        (l.min_v(), l.max_v(), l.slew_v_per_s()),
        (-100.0, 1400.0, 5000.0)
    );
    let mut a = c.actuator().unwrap();
    // No ramp in: the first tick is slew limited from 0 V (5 V per tick at 1 kHz).
    let first = a.command(0);
    assert_eq!(first.envelope, 1.0);
    assert_eq!(first.out.out_v[0], 5.0);
    assert!(first.out.slew_limited[0]);
}

#[test]
fn sweep_config_supplies_the_waveform() {
    let c = Config::load(Path::new("tests/fixtures/config/sweep.toml")).unwrap();
    let sw = c.sweep.as_ref().unwrap();
    assert_eq!(sw.rates_rad_per_s, vec![PI / 30.0, PI / 90.0, PI / 150.0]);
    assert_eq!(sw.amplitudes_v, vec![1500.0]);
    assert!(sw.thresholds);
    assert_eq!(c.waveform.rate_rad_per_s, PI / 30.0);
    assert_eq!(c.waveform.amplitude_v, 1500.0);
    assert_eq!(c.waveform.cycles, Some(1.0));
}

#[test]
fn including_file_overrides_key_by_key() {
    let text = "include = \"paper.toml\"\n[shell]\nalpha = 0.9\n\
                [waveform]\namplitude_v = 10\nrate_rad_per_s = 2\n";
    let c = Config::from_str_with_name(text, "<embedded>/run.toml", &EmbeddedResolver).unwrap();
    assert_eq!(c.shell.alpha, 0.9);
    assert_eq!(c.shell.nu, 0.329); // untouched keys of the table come from the include
    assert_eq!(c.waveform.rate_rad_per_s, 2.0);
}

#[test]
fn second_stage_shell_keys_default_and_load() {
    // config/paper.toml keeps the paper's printed density; absent keys give copper and an
    // orthotropic D.
    let c = Config::load(Path::new("config/sim.toml")).unwrap();
    assert_eq!(c.shell.density_kg_per_m3, 9690.0);
    assert_eq!((c.shell.d13, c.shell.d23), (0.0, 0.0));
    let s = c.shell_params().unwrap();
    assert_eq!(s.density_kg_per_m3, 9690.0);
    assert!(s.material.is_orthotropic());
    let f = Config::load(Path::new("tests/fixtures/config/nu_squared.toml"));
    assert!(f.is_err());
    let text = "include = \"paper.toml\"\n[shell]\nd13 = 0.02\nd23 = -0.01\n\
                [waveform]\namplitude_v = 1500.0\nrate_rad_per_s = 0.1\n";
    let c = Config::from_str_with_name(
        text,
        "tests/fixtures/config/inline.toml",
        &precess::config::FsResolver,
    )
    .unwrap();
    assert_eq!(c.shell.density_kg_per_m3, 8960.0);
    let s = c.shell_params().unwrap();
    assert_eq!((s.material.d13, s.material.d23), (0.02, -0.01));
    assert!(!s.material.is_orthotropic());
}

#[test]
fn trip_policy_keys_load() {
    for (path, max) in [
        ("tests/fixtures/hil/slcan-recover.toml", 3),
        ("tests/fixtures/hil/serial-recover.toml", 3),
        ("tests/fixtures/hil/can-recover.toml", 3),
        ("tests/fixtures/hil/soak-slcan.toml", 10_000),
    ] {
        let c = Config::load(Path::new(path)).unwrap();
        assert_eq!(
            c.backend.on_trip,
            precess::config::OnTrip::Recover,
            "{path}"
        );
        assert_eq!(c.backend.max_recoveries, max, "{path}");
        let again = Config::from_str_with_name(
            &c.to_toml_string().unwrap(),
            "written.toml",
            &EmbeddedResolver,
        )
        .unwrap();
        assert_eq!(again.backend.on_trip, c.backend.on_trip);
    }
}
