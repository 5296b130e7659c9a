//! The simulated shell: the uniform-curvature model driven by three voltages through the MFC
//! map, one step per tick (quasi-static tracker by default, the 1-DOF `dynamic` model when
//! configured). The in-process `sim` backend and `hil-sim`'s plant both run it.

use std::f64::consts::PI;

use super::dynamic::DynamicShell;
use super::geometry::{POINT_A_PSI_RAD, peripheral_displacement_m};
use super::piezo::PiezoMap;
use super::tracker::QuasiStaticTracker;
use super::{ActuatorParams, Cone, Potential, ShellParams, equilibria_of, wrap_tau};

/// The fields of a [`ShellSample`] that `/shell/state` logs, in the log's order and with the
/// docs its schema carries: the one definition of both (see [`crate::fields`]).
#[macro_export]
#[doc(hidden)]
macro_rules! shell_sample_fields {
    ($then:ident, { $($before:tt)* }, { $($after:tt)* }) => {
        $then! { $($before)* {
            /// Cone parameter θ wrapped into [0, 2π), radians.
            pub theta_rad: f64,
            /// θ unwrapped (continuous over the run), radians.
            pub theta_unwrapped_rad: f64,
            /// Axis of maximal curvature φ, radians.
            pub phi_rad: f64,
            /// Curvature magnitude k, 1/m.
            pub k_per_m: f64,
            /// Mean curvature coordinate κm.
            pub kappa_m: f64,
            /// Inelastic curvature k̄ in Voigt form (k11, k22, 2k12), 1/m.
            pub kbar_voigt: [f64; 3],
            /// Energy U = ½‖κ − κ̄‖².
            pub energy: f64,
            /// Displacement of the peripheral point A, metres.
            pub w_a_m: f64,
        } $($after)* }
    };
}

use crate::fields_struct;

shell_sample_fields!(fields_struct, {
    /// State of the simulated shell after a tick (plain data: no allocation). θ is wrapped to
    /// [0, 2π), φ ∈ (−π/2, π/2].
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct ShellSample {}
}, {
    {
        /// A snap-through during this tick: (fraction of the tick at the fold, Δθ rad).
        pub snap: Option<(f64, f64)>,
    }
});

/// Which shell model runs in a [`SimulatedShell`].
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

/// The shell driven by voltages, one step per tick.
pub struct SimulatedShell {
    shell_params: ShellParams,
    cone: Cone,
    piezo: PiezoMap,
    shell: Shell,
    tick_rate_hz: f64,
    last_tick: Option<u64>,
    sample: ShellSample,
    volts: [f64; 3],
    budget_exceeded: bool,
}

impl SimulatedShell {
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
            budget_exceeded: false,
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

    /// The tick of the last [`apply`](Self::apply), if any.
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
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

    /// Applies `volts` at tick `tick` (the time step is the ticks since the last one, at
    /// least one) and steps the model.
    pub fn apply(&mut self, tick: u64, volts: [f64; 3]) {
        let kbar = self.piezo.kbar_voigt(volts);
        let ticks = self.last_tick.map_or(1, |l| tick.saturating_sub(l).max(1));
        let dt_s = ticks as f64 / self.tick_rate_hz;
        let (theta, snap, over_budget) = match &mut self.shell {
            Shell::QuasiStatic(t) => {
                let out = t.step(kbar);
                (
                    out.theta_unwrapped,
                    out.snap.map(|s| (s.fraction, s.dtheta())),
                    out.budget_exceeded,
                )
            }
            Shell::Dynamic(d) => {
                let out = d.step(kbar, dt_s);
                (
                    out.theta_unwrapped,
                    out.fold.map(|s| (s.fraction, s.dtheta())),
                    out.budget_exceeded,
                )
            }
        };
        self.budget_exceeded |= over_budget;
        self.last_tick = Some(tick);
        self.volts = volts;
        self.sample = self.sample_at(kbar, theta, snap);
    }
}

impl SimulatedShell {
    /// Whether any step so far ran out of the model's iteration budget
    /// ([`super::tracker::MAX_STEP_ITERATIONS`], [`super::dynamic::MAX_SUBSTEPS`]): the
    /// state is then not to be trusted. A fault for the caller.
    pub fn budget_exceeded(&self) -> bool {
        self.budget_exceeded
    }
}

/// φ continuous (mod π) from the previous value: for plots.
pub fn unwrap_axis(prev: f64, phi: f64) -> f64 {
    phi + PI * ((prev - phi) / PI).round()
}
