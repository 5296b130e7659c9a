//! Conversion of the validated `[shell]`, `[actuators]` and `[model]` tables into model
//! parameters: everything that builds a model from a config (the sim backend, `hil-sim`,
//! sweeps, scenes, `uc`) gets d13, d23 and the density through [`Config::shell_params`].

use crate::model::{ActuatorParams, Material, ModelError, ShellParams, SimFidelity};

use super::{Config, Fidelity};

impl Config {
    /// The shell of `[shell]` as model parameters (already validated; a model error here
    /// names the parameter).
    pub fn shell_params(&self) -> Result<ShellParams, ModelError> {
        let s = &self.shell;
        ShellParams::new(
            Material::with_coupling(s.nu, s.beta, s.alpha, s.d13, s.d23)?,
            s.bending_stiffness_nm3,
            s.radius_m,
            s.thickness_m,
            s.plastic_curvature_per_m,
        )?
        .with_density(s.density_kg_per_m3)
    }

    /// The actuators of `[actuators]` as model parameters.
    pub fn actuator_params(&self) -> Result<ActuatorParams, ModelError> {
        let a = &self.actuators;
        ActuatorParams::new(a.chi1_per_v_m, a.chi2_per_v_m, a.directions_rad)
    }

    /// The simulated shell's model for `[model]`: `dynamic` with its damping ratio, else the
    /// quasi-static tracker (also for `analysis`). Used by the `sim` backend and `hil-sim`.
    pub fn sim_fidelity(&self) -> SimFidelity {
        match self.model.fidelity {
            Fidelity::Dynamic => SimFidelity::Dynamic {
                damping_ratio: self.model.damping_ratio,
            },
            Fidelity::QuasiStatic | Fidelity::Analysis => SimFidelity::QuasiStatic,
        }
    }
}
