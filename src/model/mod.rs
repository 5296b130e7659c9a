//! The uniform-curvature inextensible shell model (paper sections 3–4). Pure: no I/O, no
//! clocks, no logging.
//!
//! - [`params`]: parameters and their validation (eq:Dmatrix);
//! - [`axis`]: the axis φ of the cylinder at a cone angle θ and back (eq:phitheta);
//! - [`cone`]: coordinates k ↔ κ (eq:ccoorho) and the cone (eq:conedef, eq:konC, eq:phitheta);
//! - [`frame`]: the rotated cone frame of a non-orthotropic stiffness (d13, d23 ≠ 0);
//! - [`energy`]: U(θ) and its derivatives (eq:mincone2, eq:kmtheta);
//! - [`equilibria`]: every equilibrium of a target curvature;
//! - [`piezo`]: the MFC map voltages → k̄ (eq:barkv, eq:actuationsplitk);
//! - [`geometry`]: the cylinder shape, peripheral displacement (eq:wkrel) and a mesh;
//! - [`identify`]: parameters from bench measurements (eq:wkrel, eq:stabmarginforf inverted);
//! - [`tracker`]: the quasi-static tracker with snap-through detection;
//! - [`inertia`]: the kinetic energy of the precessing cylinder, I(θ) and I'(θ);
//! - [`dynamic`]: the one-degree-of-freedom dynamic fidelity;
//! - [`simulated`]: the shell driven by voltages, one step per tick ([`ShellSample`] out);
//! - [`threshold`]: the actuation thresholds V̄*, V̄** (eq:rhostar, eq:thresholdUC);
//! - [`fit`]: Levenberg–Marquardt least squares with uncertainties from the Jacobian;
//! - [`precession_fit`]: α, d13, d23, χ scale and phase offset from a measured φ(t).

pub mod axis;
pub mod cone;
pub mod dynamic;
pub mod energy;
pub mod equilibria;
pub mod fit;
pub mod frame;
pub mod geometry;
pub mod identify;
pub mod inertia;
pub mod params;
pub mod piezo;
pub mod precession_fit;
pub mod quartic;
pub mod simulated;
pub mod threshold;
pub mod tracker;

pub use axis::AxisMap;
pub use cone::Cone;
pub use energy::Potential;
pub use equilibria::{Equilibria, Equilibrium, equilibria_of, wrap_tau};
pub use params::{ActuatorParams, Material, ModelError, ShellParams};
pub use simulated::{ShellSample, SimFidelity, SimulatedShell};

/// Every equilibrium of the Voigt target curvature `kbar_voigt` = (k̄11, k̄22, 2k̄12) for a
/// material. Errors on non-finite input.
pub fn equilibria(material: Material, kbar_voigt: [f64; 3]) -> Result<Equilibria, ModelError> {
    for (name, v) in ["kbar11", "kbar22", "kbar12x2"].into_iter().zip(kbar_voigt) {
        if !v.is_finite() {
            return Err(ModelError::NonFiniteInput { name, value: v });
        }
    }
    let cone = Cone::new(material);
    let pot = Potential::from_voigt(&cone, kbar_voigt);
    Ok(equilibria_of(&cone, &pot))
}
