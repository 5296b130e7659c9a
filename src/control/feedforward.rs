//! The feedforward: the inverse of the model's stable branch at the working amplitude, a
//! monotone table axis φ → phase t built at start-up.
//!
//! Nodes are uniform in φ over one half-turn of the axis, `φ_j = φ₀ + jπ/N`; at each, θ_j is
//! the cone angle of that axis ([`AxisMap::theta_of_phi`]) and t_j the phase at which θ_j is a
//! stable equilibrium ([`Law::stable_phase_of`], closed form), unwrapped along j, with the
//! sensitivity dφ/dt there and the natural frequency. Between nodes, t(φ) is a cubic Hermite
//! with the exact slopes dt/dφ, limited (Fritsch–Carlson) so it stays monotone; beyond one
//! half-turn the table repeats with `t(φ + π) = t(φ) + 2π`.
//!
//! Nodes where θ is no stable equilibrium at any phase make **unreachable bands** (at or
//! below V̄**): their edges — the folds — are located by bisection. A band splits the table
//! into pieces; across a band the phase jumps back (the hysteresis of a snap-through).

use std::f64::consts::{PI, TAU};

use super::law::Law;
use crate::model::AxisMap;

/// Nodes per half-turn of the axis.
pub const TABLE_NODES: usize = 4096;
/// Largest number of unreachable bands per half-turn the table keeps.
pub const MAX_BANDS: usize = 8;

/// An open interval of axis angles (lo, hi), rad, repeated every π.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Lower edge, rad.
    pub lo_rad: f64,
    /// Upper edge, rad (lo < hi < lo + π).
    pub hi_rad: f64,
}

impl Band {
    /// The copy of this band (shifted by a multiple of π) whose centre is nearest `phi`.
    pub fn near(&self, phi: f64) -> Band {
        let mid = 0.5 * (self.lo_rad + self.hi_rad);
        let k = ((phi - mid) / PI).round();
        Band {
            lo_rad: self.lo_rad + k * PI,
            hi_rad: self.hi_rad + k * PI,
        }
    }

    /// Whether `phi` (any turn) lies strictly inside.
    pub fn contains(&self, phi: f64) -> bool {
        let b = self.near(phi);
        b.lo_rad < phi && phi < b.hi_rad
    }

    /// Whether the closed interval [a, b] (any order) meets the band (any turn).
    pub fn meets(&self, a: f64, b: f64) -> bool {
        let (a, b) = (a.min(b), a.max(b));
        if b - a >= PI {
            return true;
        }
        let k0 = ((a - self.hi_rad) / PI).floor() as i64;
        (k0..=k0 + 2).any(|k| {
            let s = k as f64 * PI;
            self.lo_rad + s < b && a < self.hi_rad + s
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    /// Phase, rad (unwrapped along the table); NaN where unreachable.
    t: f64,
    /// dt/dφ (Hermite slope, limited), rad/rad.
    slope: f64,
    /// dφ/dt, the sensitivity of the axis to the phase.
    dphi_dt: f64,
    /// Natural frequency, rad/s.
    omega_n: f64,
}

/// Where the feedforward is undefined.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("axis {phi_rad} rad lies in the unreachable band ({} , {}) rad", band.lo_rad, band.hi_rad)]
pub struct Unreachable {
    /// The axis asked for, rad.
    pub phi_rad: f64,
    /// The band (the copy nearest the axis).
    pub band: Band,
}

/// The inverse table of the model's stable branch.
#[derive(Debug, Clone)]
pub struct InverseTable {
    axis: AxisMap,
    phi0: f64,
    h: f64,
    nodes: Vec<Node>,
    bands: [Option<Band>; MAX_BANDS],
    band_count: usize,
    omega_n_min: f64,
    dphi_dt_min: f64,
    amplitude_v: f64,
}

impl InverseTable {
    /// Builds the table of `law` starting at the axis `phi0` (the shell's start, where the
    /// phase is the one nearest `t0`).
    pub fn build(law: &Law, phi0: f64, t0: f64) -> Self {
        let axis = AxisMap::of_shell(law.shell());
        let n = TABLE_NODES;
        let h = PI / n as f64;
        let mut nodes = Vec::with_capacity(n + 1);
        let mut near = t0;
        let dphi_dtheta = |theta: f64| {
            let e = 1e-6;
            let mut d = axis.phi_of_theta(theta + e) - axis.phi_of_theta(theta - e);
            d -= PI * (d / PI).round();
            d / (2.0 * e)
        };
        for j in 0..=n {
            let phi = phi0 + h * j as f64;
            let theta = axis.theta_of_phi(phi);
            match law.stable_phase_of(theta, near) {
                Some(r) => {
                    near = r.t + 2.0 * h;
                    let dphi_dt = dphi_dtheta(theta) * r.dtheta_dt;
                    nodes.push(Node {
                        t: r.t,
                        slope: 1.0 / dphi_dt,
                        dphi_dt,
                        omega_n: law.natural_frequency_rad_per_s(theta, r.t, r.d2u),
                    });
                }
                None => {
                    near += 2.0 * h;
                    nodes.push(Node {
                        t: f64::NAN,
                        slope: f64::NAN,
                        dphi_dt: f64::NAN,
                        omega_n: f64::NAN,
                    });
                }
            }
        }
        let mut me = Self {
            axis,
            phi0,
            h,
            nodes,
            bands: [None; MAX_BANDS],
            band_count: 0,
            omega_n_min: f64::INFINITY,
            dphi_dt_min: f64::INFINITY,
            amplitude_v: law.amplitude_v(),
        };
        me.limit_slopes();
        me.find_bands(law);
        for nd in me.nodes.iter().filter(|n| n.t.is_finite()) {
            me.omega_n_min = me.omega_n_min.min(nd.omega_n);
            me.dphi_dt_min = me.dphi_dt_min.min(nd.dphi_dt.abs());
        }
        me
    }

    /// Fritsch–Carlson: within each interval of two reachable nodes, slopes that would make
    /// the cubic non-monotone are scaled down.
    fn limit_slopes(&mut self) {
        for j in 0..self.nodes.len() - 1 {
            let (a, b) = (self.nodes[j], self.nodes[j + 1]);
            if !(a.t.is_finite() && b.t.is_finite()) {
                continue;
            }
            let delta = (b.t - a.t) / self.h;
            if delta <= 0.0 || delta.is_nan() {
                continue;
            }
            let (al, be) = (a.slope / delta, b.slope / delta);
            let r = al * al + be * be;
            if r > 9.0 {
                let tau = 3.0 / r.sqrt();
                self.nodes[j].slope = tau * al * delta;
                self.nodes[j + 1].slope = tau * be * delta;
            }
        }
    }

    fn reachable(law: &Law, axis: &AxisMap, phi: f64) -> bool {
        law.stable_phase_of(axis.theta_of_phi(phi), 0.0).is_some()
    }

    /// Maximal runs of unreachable nodes, their edges refined to the folds by bisection.
    fn find_bands(&mut self, law: &Law) {
        let n = self.nodes.len();
        let bad = |j: usize| !self.nodes[j].t.is_finite();
        let mut j = 0;
        let mut found = Vec::new();
        while j < n {
            if !bad(j) {
                j += 1;
                continue;
            }
            let start = j;
            while j < n && bad(j) {
                j += 1;
            }
            found.push((start, j - 1));
        }
        // A band across the table's end is the same band as the one at its start.
        if let (Some(&(s0, _)), Some(&(_, e1))) = (found.first(), found.last())
            && s0 == 0
            && e1 == n - 1
            && found.len() > 1
        {
            let (_, e0) = found.remove(0);
            let last = found.len() - 1;
            found[last].1 = e0 + (n - 1);
        }
        for (s, e) in found.into_iter().take(MAX_BANDS) {
            let phi = |j: usize| self.phi0 + self.h * j as f64;
            let refine = |good: f64, bad: f64| {
                let (mut g, mut b) = (good, bad);
                for _ in 0..50 {
                    let m = 0.5 * (g + b);
                    if Self::reachable(law, &self.axis, m) {
                        g = m
                    } else {
                        b = m
                    }
                }
                g
            };
            let lo = refine(phi(s) - self.h, phi(s));
            let hi = refine(phi(e) + self.h, phi(e));
            self.bands[self.band_count] = Some(Band {
                lo_rad: lo,
                hi_rad: hi,
            });
            self.band_count += 1;
        }
    }

    /// The unreachable bands of the model at this amplitude (empty above V̄**).
    pub fn bands(&self) -> impl Iterator<Item = Band> + '_ {
        self.bands[..self.band_count].iter().flatten().copied()
    }

    /// The band containing `phi`, if any.
    pub fn band_of(&self, phi: f64) -> Option<Band> {
        self.bands().find(|b| b.contains(phi)).map(|b| b.near(phi))
    }

    /// The amplitude the table was built for, volts.
    pub fn amplitude_v(&self) -> f64 {
        self.amplitude_v
    }

    /// The smallest natural frequency along the reachable branch, rad/s.
    pub fn omega_n_min(&self) -> f64 {
        self.omega_n_min
    }

    /// The smallest |dφ/dt| along the reachable branch.
    pub fn dphi_dt_min(&self) -> f64 {
        self.dphi_dt_min
    }

    /// The cone relation of the model.
    pub fn axis(&self) -> &AxisMap {
        &self.axis
    }

    /// Index and fraction of `phi` in the table, and its turn k (φ = φ₀ + kπ + …).
    #[inline]
    fn locate(&self, phi: f64) -> (usize, f64, f64) {
        let u = phi - self.phi0;
        let k = (u / PI).floor();
        let r = (u - k * PI) / self.h;
        let j = (r.floor() as usize).min(TABLE_NODES - 1);
        (j, r - j as f64, k)
    }

    /// The phase t at which the model's axis is `phi` (unwrapped: `phi + π` gives `t + 2π`),
    /// with dφ/dt there. Allocation-free, O(1).
    #[inline]
    pub fn phase_of(&self, phi: f64) -> Result<(f64, f64), Unreachable> {
        if !phi.is_finite() {
            return Err(Unreachable {
                phi_rad: phi,
                band: Band {
                    lo_rad: f64::NAN,
                    hi_rad: f64::NAN,
                },
            });
        }
        let (j, x, k) = self.locate(phi);
        let (a, b) = (self.nodes[j], self.nodes[j + 1]);
        if !(a.t.is_finite() && b.t.is_finite()) {
            let band = self.band_of(phi).unwrap_or(Band {
                lo_rad: phi,
                hi_rad: phi,
            });
            return Err(Unreachable { phi_rad: phi, band });
        }
        let h = self.h;
        let (x2, x3) = (x * x, x * x * x);
        let h00 = 2.0 * x3 - 3.0 * x2 + 1.0;
        let h10 = x3 - 2.0 * x2 + x;
        let h01 = -2.0 * x3 + 3.0 * x2;
        let h11 = x3 - x2;
        let t = h00 * a.t + h10 * h * a.slope + h01 * b.t + h11 * h * b.slope;
        let dphi_dt = a.dphi_dt + x * (b.dphi_dt - a.dphi_dt);
        Ok((t + TAU * k, dphi_dt))
    }

    /// The natural frequency at `phi`, rad/s (NaN in a band).
    pub fn omega_n_at(&self, phi: f64) -> f64 {
        let (j, x, _) = self.locate(phi);
        let (a, b) = (self.nodes[j], self.nodes[j + 1]);
        a.omega_n + x * (b.omega_n - a.omega_n)
    }

    /// The model's axis at phase `t` (the inverse of [`phase_of`](Self::phase_of)) on the
    /// piece of the branch nearest `near_phi`: bisection on the monotone table.
    pub fn phi_of(&self, t: f64, near_phi: f64) -> f64 {
        // Bracket within a half-turn around near_phi where phase_of is defined.
        let (mut lo, mut hi) = (near_phi - 0.5 * PI, near_phi + 0.5 * PI);
        let f = |phi: f64| self.phase_of(phi).map(|(tp, _)| tp - t);
        // Shrink the bracket to defined ends (bands: step inwards).
        for _ in 0..64 {
            if f(lo).is_ok() {
                break;
            }
            lo += self.h;
        }
        for _ in 0..64 {
            if f(hi).is_ok() {
                break;
            }
            hi -= self.h;
        }
        let (Ok(flo), Ok(fhi)) = (f(lo), f(hi)) else {
            return near_phi;
        };
        if flo > 0.0 {
            return lo;
        }
        if fhi < 0.0 {
            return hi;
        }
        for _ in 0..60 {
            let m = 0.5 * (lo + hi);
            match f(m) {
                Ok(v) if v < 0.0 => lo = m,
                Ok(_) => hi = m,
                // Inside a band: the side nearest `near_phi` stays.
                Err(_) => {
                    if m < near_phi {
                        lo = m
                    } else {
                        hi = m
                    }
                }
            }
        }
        0.5 * (lo + hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::Shape;
    use crate::model::tracker::QuasiStaticTracker;
    use crate::model::{ActuatorParams, ShellParams};

    fn table(shape: Shape, v: f64) -> (Law, InverseTable) {
        let law = Law::new(&ShellParams::paper(), &ActuatorParams::paper(), shape, v);
        let t = InverseTable::build(&law, 0.0, 0.0);
        (law, t)
    }

    /// Independent: the model's own tracker driven to the table's phase lands on the axis
    /// asked for.
    #[test]
    fn inverse_is_the_tracked_branch() {
        for (shape, v) in [
            (Shape::Cardioid, 1500.0),
            (Shape::window(-500.0, 1500.0), 2000.0),
        ] {
            let (law, tab) = table(shape, v);
            assert_eq!(tab.bands().count(), 0);
            let mut tr = QuasiStaticTracker::new(*law.cone(), law.kbar(0.0), PI);
            let steps = 20_000;
            let mut worst = 0.0f64;
            for i in 1..=steps {
                let t = TAU * i as f64 / steps as f64;
                let theta = tr.step(law.kbar(t)).theta_unwrapped;
                let phi_true = (PI - theta) / 2.0; // β = 1, unwrapped from φ = 0
                let (tp, _) = tab.phase_of(phi_true).unwrap();
                worst = worst.max((tp - t).abs());
            }
            assert!(worst < 1e-7, "{shape:?}: max phase error {worst}");
        }
    }

    #[test]
    fn table_is_monotone_and_periodic() {
        let (_, tab) = table(Shape::Cardioid, 1500.0);
        let mut prev = f64::NEG_INFINITY;
        for i in 0..50_000 {
            let phi = -2.0 + 8.0 * i as f64 / 50_000.0;
            let (t, s) = tab.phase_of(phi).unwrap();
            assert!(t > prev, "not monotone at φ = {phi}");
            assert!(s > 0.0);
            prev = t;
            let (t2, _) = tab.phase_of(phi + PI).unwrap();
            assert!((t2 - t - TAU).abs() < 1e-9);
        }
        assert!(tab.phase_of(0.0).unwrap().0.abs() < 1e-12);
    }

    #[test]
    fn forward_map_inverts_the_table() {
        let (_, tab) = table(Shape::window(-500.0, 1500.0), 2000.0);
        for i in 0..300 {
            let phi = -3.0 + 0.021 * i as f64;
            let (t, _) = tab.phase_of(phi).unwrap();
            let back = tab.phi_of(t, phi + 0.3);
            assert!((back - phi).abs() < 1e-9, "{phi} -> {t} -> {back}");
        }
    }

    #[test]
    fn bands_below_v_double_star_are_the_folds() {
        // 1000 V: between V̄* = 637 V and V̄** = 1264 V, snaps at every half-turn.
        let (law, tab) = table(Shape::Cardioid, 1000.0);
        let bands: Vec<Band> = tab.bands().collect();
        assert_eq!(bands.len(), 2, "{bands:?}");
        // Independent: every θ inside a band has no stable phase at any t (dense scan of
        // the model's own equilibria), and just outside it has.
        for b in &bands {
            for k in 1..20 {
                let phi = b.lo_rad + (b.hi_rad - b.lo_rad) * k as f64 / 20.0;
                let theta = tab.axis().theta_of_phi(phi);
                let stable_somewhere = (0..4000).any(|i| {
                    let t = TAU * i as f64 / 4000.0;
                    let eq = crate::model::equilibria_of(law.cone(), &law.potential(t));
                    eq.as_slice().iter().any(|e| {
                        e.stable && ((e.theta - theta + PI).rem_euclid(TAU) - PI).abs() < 2e-3
                    })
                });
                assert!(!stable_somewhere, "φ {phi} in {b:?} is reachable");
            }
            assert!(tab.phase_of(b.lo_rad - 1e-3).is_ok());
            assert!(tab.phase_of(b.hi_rad + 1e-3).is_ok());
            let err = tab.phase_of(0.5 * (b.lo_rad + b.hi_rad)).unwrap_err();
            assert_eq!(err.band, *b);
        }
    }
}
