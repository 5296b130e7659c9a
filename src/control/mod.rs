//! The servo (SPEC §11): closed-loop control of the shell's axis of maximal curvature.
//!
//! One tick: the **reference** ([`reference`]) gives the wanted axis φ_r(τ); known
//! unreachable bands replace an angle inside them by the band's edge on the shell's side;
//! the **rate limit** ([`shaper`]) smooths it into φ_s with bounded axis speed and
//! acceleration (quasi-static shell, voltages within the slew limit); the **feedback**
//! ([`feedback`]) subtracts the estimated model mismatch δ̂; the **feedforward**
//! ([`feedforward`]), the inverse of the model's stable branch, turns `φ_s − δ̂` into the phase
//! t of the voltage law ([`law`]). The phase then goes through the unchanged actuation path
//! (law × ramp envelope → safety chain → backend). Each measured sample updates δ̂ against
//! the model's prediction for the phase applied when the sample was taken.
//!
//! The servo never sees the simulator's truth: only the samples the backend delivers
//! (the sim backend's `[sensor]`, or the far end's feedback frames).
//!
//! See `docs/servo.md` for the design, its defaults and the bench.

pub mod feedback;
pub mod feedforward;
pub mod law;
pub mod plan;
pub mod reference;
mod servo;
pub mod shaper;

pub use feedforward::{Band, InverseTable, Unreachable};
pub use law::{Law, ShapeThresholds, shape_thresholds};
pub use plan::{FeedforwardKind, ServoPlan, ServoSettings};
pub use reference::Reference;
pub use servo::{Servo, ServoError, ServoEvent, ServoReport, ServoTick};
