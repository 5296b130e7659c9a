//! The `sim` backend: the uniform-curvature shell in-process, driven by the voltages the
//! safety chain outputs (quasi-static tracker by default, the 1-DOF `dynamic` model when
//! configured). Cannot fail; needs no arming.

use std::f64::consts::PI;

use super::{BackendError, DacBackend, ShellSample, Telemetry};
use crate::model::dynamic::DynamicShell;
use crate::model::geometry::{POINT_A_PSI_RAD, peripheral_displacement_m};
use crate::model::piezo::PiezoMap;
use crate::model::tracker::QuasiStaticTracker;
use crate::model::{ActuatorParams, Cone, Potential, ShellParams, equilibria_of, wrap_tau};

/// Which shell model runs behind the sim backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimFidelity {
    /// One quasi-static tracker step per tick (also used for `analysis`).
    QuasiStatic,
    /// Inertia and damping: snaps take finite time. Damping ratio ζ.
    Dynamic {
        /// Modal damping ratio.
        damping_ratio: f64,
    },
}

// The tracker is stored inline on purpose (it steps every tick); with a non-orthotropic
// stiffness its cone carries the rotated frame, which makes it the larger variant.
#[allow(clippy::large_enum_variant)]
enum Shell {
    QuasiStatic(QuasiStaticTracker),
    Dynamic(Box<DynamicShell>),
}

/// The simulated amplifier output + shell.
pub struct SimBackend {
    shell_params: ShellParams,
    cone: Cone,
    piezo: PiezoMap,
    shell: Shell,
    tick_rate_hz: f64,
    last_tick: Option<u64>,
    sample: ShellSample,
    volts: [f64; 3],
}

impl SimBackend {
    /// Starts at 0 V in the stable equilibrium whose axis φ is closest to `initial_phi_rad`
    /// (0: configuration (a) of the paper, where the cardioid law starts; for the paper's
    /// shell θ = π). At 0 V the two stable states of a bistable shell have equal energy, so
    /// "the global minimum" would be ambiguous: the experimenter chooses, as in the paper.
    pub fn new(
        shell: ShellParams,
        actuators: &ActuatorParams,
        fidelity: SimFidelity,
        tick_rate_hz: f64,
        initial_phi_rad: f64,
    ) -> Self {
        let cone = Cone::new(shell.material);
        let piezo = PiezoMap::new(actuators, &shell.material, shell.plastic_curvature_per_m);
        let k0 = piezo.kbar_voigt([0.0; 3]);
        let pot = Potential::from_voigt(&cone, k0);
        let axis_dist = |phi: f64| {
            let d = (phi - initial_phi_rad).rem_euclid(PI);
            d.min(PI - d)
        };
        let theta0 = equilibria_of(&cone, &pot)
            .as_slice()
            .iter()
            .filter(|e| e.stable)
            .min_by(|a, b| axis_dist(a.phi).total_cmp(&axis_dist(b.phi)))
            .map_or(0.0, |e| e.theta);
        let model = match fidelity {
            SimFidelity::QuasiStatic => {
                Shell::QuasiStatic(QuasiStaticTracker::new(cone, k0, theta0))
            }
            SimFidelity::Dynamic { damping_ratio } => Shell::Dynamic(Box::new(
                DynamicShell::new_at(shell, k0, damping_ratio, theta0),
            )),
        };
        let mut me = Self {
            shell_params: shell,
            cone,
            piezo,
            shell: model,
            tick_rate_hz,
            last_tick: None,
            sample: ShellSample::default(),
            volts: [0.0; 3],
        };
        let theta = me.theta();
        me.sample = me.sample_at(k0, theta, None);
        me
    }

    fn theta(&self) -> f64 {
        match &self.shell {
            Shell::QuasiStatic(t) => t.theta_unwrapped(),
            Shell::Dynamic(d) => d.state().0,
        }
    }

    /// The voltages last applied.
    pub fn volts(&self) -> [f64; 3] {
        self.volts
    }

    /// The latest shell state.
    pub fn sample(&self) -> ShellSample {
        self.sample
    }

    fn sample_at(&self, kbar: [f64; 3], theta: f64, snap: Option<(f64, f64)>) -> ShellSample {
        let pot = Potential::from_voigt(&self.cone, kbar);
        let kappa_m = pot.kappa_m(theta);
        let (k, phi) = self.cone.cylinder(kappa_m, theta);
        ShellSample {
            theta_rad: wrap_tau(theta),
            theta_unwrapped_rad: theta,
            phi_rad: phi,
            k_per_m: k,
            kappa_m,
            kbar_voigt: kbar,
            energy: pot.energy(theta),
            w_a_m: peripheral_displacement_m(k, phi, self.shell_params.radius_m, POINT_A_PSI_RAD),
            snap,
        }
    }

    fn apply(&mut self, tick: u64, volts: [f64; 3]) {
        let kbar = self.piezo.kbar_voigt(volts);
        let ticks = self.last_tick.map_or(1, |l| tick.saturating_sub(l).max(1));
        let dt_s = ticks as f64 / self.tick_rate_hz;
        let (theta, snap) = match &mut self.shell {
            Shell::QuasiStatic(t) => {
                let out = t.step(kbar);
                (
                    out.theta_unwrapped,
                    out.snap.map(|s| (s.fraction, s.dtheta())),
                )
            }
            Shell::Dynamic(d) => {
                let out = d.step(kbar, dt_s);
                (
                    out.theta_unwrapped,
                    out.fold.map(|s| (s.fraction, s.dtheta())),
                )
            }
        };
        self.last_tick = Some(tick);
        self.volts = volts;
        self.sample = self.sample_at(kbar, theta, snap);
    }
}

impl DacBackend for SimBackend {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        self.apply(tick, volts);
        Ok(())
    }

    fn safe_state(&mut self) -> Result<(), BackendError> {
        let tick = self.last_tick.map_or(0, |t| t + 1);
        self.apply(tick, [0.0; 3]);
        Ok(())
    }

    fn telemetry(&mut self) -> Telemetry {
        Telemetry::Simulated(self.sample)
    }
}

/// φ continuous (mod π) from the previous value: for plots.
pub fn unwrap_axis(prev: f64, phi: f64) -> f64 {
    phi + PI * ((prev - phi) / PI).round()
}
