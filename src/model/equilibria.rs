//! Every equilibrium of a given target curvature: the roots of G(θ) = P cos θ − R sin θ +
//! S sin θ cos θ (the second of eq:kmtheta), classified by the sign of U''.
//!
//! Method (no division by cos θ or cos t anywhere):
//! 1. normalise the coefficients by their largest magnitude (θ is scale invariant);
//! 2. rotate θ = θ₀ + φ with θ₀ among eight multiples of π/4 chosen so that |G(θ₀ + π)| is
//!    largest (at least ~½ after normalisation, by Parseval on eight samples), so the
//!    half-angle substitution u = tan(φ/2) has a well-conditioned leading coefficient and no
//!    root sits near u = ∞ (the "θ = π end");
//! 3. solve the real quartic in u (Ferrari + Newton), map real (and nearly real) roots back;
//! 4. polish each on G by Newton in θ, dedupe;
//! 5. verify against the exact root count (the astroid `|P|^{2/3} + |R|^{2/3} < |S|^{2/3}` ⇔
//!    four roots) and against the sign changes of the eight samples; a near-double pair the
//!    quartic returned as complex is recovered on both sides of the extremum of G between
//!    them.

use std::f64::consts::{FRAC_PI_4, PI, TAU};

use super::cone::Cone;
use super::energy::Potential;
use super::quartic::solve_quartic;

/// Relative tolerance under which U(θ) counts as constant (neutral): 64 ulp of the
/// coefficient scale. α = 1 ± 1e−12 is well above it and is reported as (weakly) bistable.
pub const NEUTRAL_RELATIVE_TOLERANCE: f64 = 64.0 * f64::EPSILON;

/// One equilibrium of the shell.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Equilibrium {
    /// Angular coordinate on the cone, wrapped to [0, 2π).
    pub theta: f64,
    /// Axial coordinate κm (eq:kmtheta, first).
    pub kappa_m: f64,
    /// Curvature magnitude k, 1/m (eq:phitheta; negative on the other nappe).
    pub k: f64,
    /// Axis of maximal curvature φ ∈ (−π/2, π/2], rad.
    pub phi: f64,
    /// Energy U = ½‖κ − κ̄‖² (eq:mincone).
    pub energy: f64,
    /// U''(θ) > 0.
    pub stable: bool,
    /// Voigt curvature (k11, k22, 2k12), 1/m.
    pub k_voigt: [f64; 3],
    /// U''(θ) (per unit 2D).
    #[serde(skip)]
    pub d2u: f64,
    /// U/scale² of the normalised target (see [`Potential`]): finite at every scale, used to
    /// compare energies when U itself over- or underflows.
    #[serde(skip)]
    pub energy_unit: f64,
}

impl Equilibrium {
    /// An all-zero record: the filler of unused slots in [`Roots`] (never read).
    const ZERO: Self = Self {
        theta: 0.0,
        kappa_m: 0.0,
        k: 0.0,
        phi: 0.0,
        energy: 0.0,
        stable: false,
        k_voigt: [0.0; 3],
        d2u: 0.0,
        energy_unit: 0.0,
    };
}

/// All equilibria of one target curvature.
// Stored inline on purpose: the solver runs on the tick path and must not allocate.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Equilibria {
    /// U(θ) is constant: every θ is an equilibrium (perfect isotropy, or k̄ = 0 where every θ
    /// is the flat shell). `energy` is that constant and `kappa_m` the common κm.
    Neutral {
        /// The constant energy.
        energy: f64,
        /// κm (the same for all θ).
        kappa_m: f64,
    },
    /// Two to four isolated equilibria, sorted by θ ∈ [0, 2π).
    Isolated(Roots),
}

/// Up to four equilibria, stored inline (no allocation).
#[derive(Debug, Clone, Copy)]
pub struct Roots {
    len: usize,
    items: [Equilibrium; 4],
}

/// Equal when the equilibria are (the unused slots are not compared).
impl PartialEq for Roots {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl Roots {
    /// The equilibria as a slice.
    pub fn as_slice(&self) -> &[Equilibrium] {
        &self.items[..self.len]
    }
}

impl Equilibria {
    /// The isolated equilibria (empty when neutral).
    pub fn as_slice(&self) -> &[Equilibrium] {
        match self {
            Equilibria::Neutral { .. } => &[],
            Equilibria::Isolated(r) => r.as_slice(),
        }
    }
    /// Whether U is constant.
    pub fn is_neutral(&self) -> bool {
        matches!(self, Equilibria::Neutral { .. })
    }
    /// The stable equilibrium of lowest energy (None when neutral).
    pub fn global_minimum(&self) -> Option<Equilibrium> {
        self.as_slice()
            .iter()
            .filter(|e| e.stable)
            .min_by(|x, y| x.energy_unit.total_cmp(&y.energy_unit))
            .copied()
    }
}

/// Wraps an angle to [0, 2π) (never returns 2π).
#[inline]
pub fn wrap_tau(theta: f64) -> f64 {
    let w = rem_tau(theta);
    if w >= TAU { 0.0 } else { w }
}

/// `x.rem_euclid(2π)`, bit for bit, without the division loop of `fmod` for the arguments
/// the solvers produce (|x| < 4π): on [0, 2π) it is `x`, on [2π, 4π) `x − 2π` (exact,
/// as fmod's remainder is), on (−2π, 0) `x + 2π` (fmod returns `x`, then the same sum);
/// anything else goes to `rem_euclid` itself.
#[inline]
pub fn rem_tau(x: f64) -> f64 {
    if (0.0..TAU).contains(&x) {
        x
    } else if (TAU..2.0 * TAU).contains(&x) {
        x - TAU
    } else if -TAU < x && x < 0.0 {
        x + TAU
    } else {
        x.rem_euclid(TAU)
    }
}

/// Normalised G coefficients and evaluation.
#[derive(Clone, Copy)]
struct Trig {
    p: f64,
    r: f64,
    s: f64,
}

impl Trig {
    #[inline]
    fn g(&self, th: f64) -> f64 {
        let (sn, c) = th.sin_cos();
        self.p * c - self.r * sn + self.s * sn * c
    }
    #[inline]
    fn g_dg_d2g(&self, th: f64) -> (f64, f64, f64) {
        let (sn, c) = th.sin_cos();
        let g = self.p * c - self.r * sn + self.s * sn * c;
        let dg = -self.p * sn - self.r * c + self.s * (c * c - sn * sn);
        let d2g = -self.p * c + self.r * sn - 4.0 * self.s * sn * c;
        (g, dg, d2g)
    }
    /// Newton polish of a root of G; returns the polished angle and |G| before the last
    /// (sub-ulp) step.
    fn polish(&self, mut th: f64) -> (f64, f64) {
        let mut res = f64::INFINITY;
        for _ in 0..6 {
            let (sn, c) = th.sin_cos();
            let g = self.p * c - self.r * sn + self.s * sn * c;
            let dg = -self.p * sn - self.r * c + self.s * (c * c - sn * sn);
            res = g.abs();
            if dg == 0.0 {
                break;
            }
            let step = g / dg;
            if !step.is_finite() || step.abs() > 0.5 {
                break;
            }
            th -= step;
            if step.abs() < 1e-14 {
                break;
            }
        }
        (th, res)
    }
    /// Root of G in [lo, hi] where G changes sign: Newton safeguarded by bisection.
    fn bracketed(&self, mut lo: f64, mut hi: f64) -> f64 {
        let mut glo = self.g(lo);
        let mut th = 0.5 * (lo + hi);
        for _ in 0..100 {
            let (g, dg, _) = self.g_dg_d2g(th);
            if g == 0.0 {
                return th;
            }
            if (g < 0.0) == (glo < 0.0) {
                lo = th;
                glo = g;
            } else {
                hi = th;
            }
            let newton = th - g / dg;
            th = if dg != 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo < 4.0 * f64::EPSILON * (1.0 + th.abs()) {
                break;
            }
        }
        th
    }
    /// Extremum of G near th (Newton on G').
    fn extremum(&self, mut th: f64) -> f64 {
        for _ in 0..20 {
            let (_, dg, d2g) = self.g_dg_d2g(th);
            if d2g == 0.0 {
                break;
            }
            let step = dg / d2g;
            if !step.is_finite() || step.abs() > 0.3 {
                break;
            }
            th -= step;
            if step.abs() < 1e-15 {
                break;
            }
        }
        th
    }
}

/// Inline set of candidate root angles (wrapped), deduplicated.
struct Set {
    len: usize,
    v: [f64; 8],
}

impl Set {
    fn new() -> Self {
        Self {
            len: 0,
            v: [0.0; 8],
        }
    }
    fn dist(a: f64, b: f64) -> f64 {
        let d = rem_tau(a - b);
        d.min(TAU - d)
    }
    fn insert(&mut self, th: f64) {
        let th = wrap_tau(th);
        if self.v[..self.len]
            .iter()
            .any(|&x| Self::dist(x, th) < 1e-11)
        {
            return;
        }
        if self.len < self.v.len() {
            self.v[self.len] = th;
            self.len += 1;
        }
    }
    fn contains_in(&self, lo: f64, hi: f64) -> bool {
        // Any member inside the arc [lo, hi] (hi − lo < 2π), wrapped.
        self.v[..self.len].iter().any(|&x| {
            let d = rem_tau(x - lo);
            d <= (hi - lo) + 1e-12
        })
    }
}

/// Roots of G, wrapped to [0, 2π), sorted; None when G ≡ 0 to tolerance (neutral).
pub fn roots_of_g(pot: &Potential) -> Option<([f64; 4], usize)> {
    let m = pot.p.abs().max(pot.r.abs()).max(pot.s.abs());
    let scale = pot.g_scale();
    if m.is_nan() || m <= NEUTRAL_RELATIVE_TOLERANCE * scale || m == 0.0 {
        return None;
    }
    let t = Trig {
        p: pot.p / m,
        r: pot.r / m,
        s: pot.s / m,
    };
    // Eight samples; pick the rotation with the largest |G(θ0 + π)|.
    const H: f64 = std::f64::consts::FRAC_1_SQRT_2;
    const SC8: [(f64, f64); 8] = [
        (0.0, 1.0),
        (H, H),
        (1.0, 0.0),
        (H, -H),
        (0.0, -1.0),
        (-H, -H),
        (-1.0, 0.0),
        (-H, H),
    ];
    let mut samples = [0.0; 8];
    let mut best = 0;
    for k in 0..8 {
        let (sn, c) = SC8[k];
        samples[k] = t.p * c - t.r * sn + t.s * sn * c;
        if samples[k].abs() > samples[best].abs() {
            best = k;
        }
    }
    let theta0 = best as f64 * FRAC_PI_4 - PI;
    // θ0 = best·π/4 − π: sin/cos from the table (shift by π flips both signs).
    let (s0, c0) = (-SC8[best].0, -SC8[best].1);
    let (s20, c20) = SC8[(2 * best) % 8];
    // G(θ0 + φ) = c1 cos φ + d1 sin φ + c2 cos 2φ + d2 sin 2φ.
    let (a1, b1, b2) = (t.p, -t.r, 0.5 * t.s);
    let c1 = a1 * c0 + b1 * s0;
    let d1 = b1 * c0 - a1 * s0;
    let c2 = b2 * s20;
    let d2 = b2 * c20;
    let e = [
        -c1 + c2,
        2.0 * d1 - 4.0 * d2,
        -6.0 * c2,
        2.0 * d1 + 4.0 * d2,
        c1 + c2,
    ];
    let zs = solve_quartic(e);
    let mut set = Set::new();
    let mut near_real = [0.0f64; 4];
    let mut n_near = 0;
    for z in zs {
        if !(z.re.is_finite() && z.im.is_finite()) {
            continue;
        }
        let th = theta0 + 2.0 * z.re.atan();
        if z.im.abs() <= 1e-7 * (1.0 + z.re.abs()) {
            let (pol, res) = t.polish(th);
            if res <= 1e-12 {
                set.insert(pol);
                continue;
            }
        }
        if z.im.abs() <= 1e-2 * (1.0 + z.re.abs()) {
            near_real[n_near] = th;
            n_near += 1;
        }
    }
    // Recovery 1: near-double pairs returned as complex (the exact root count is needed
    // only when such a candidate exists).
    if n_near > 0 && set.len < 4 && (set.len % 2 == 1 || pot.root_discriminant() < 0.0) {
        for &th in &near_real[..n_near] {
            let ext = t.extremum(th);
            let ge = t.g(ext);
            for dir in [-1.0, 1.0] {
                let mut h = 1e-6;
                while h < 0.5 {
                    let x = ext + dir * h;
                    if (t.g(x) < 0.0) != (ge < 0.0) {
                        let (lo, hi) = if dir < 0.0 { (x, ext) } else { (ext, x) };
                        set.insert(t.bracketed(lo, hi));
                        break;
                    }
                    h *= 4.0;
                }
            }
        }
    }
    // Recovery 2: every sign change among the eight samples must hold a found root.
    for k in 0..8 {
        let (ga, gb) = (samples[k], samples[(k + 1) % 8]);
        if (ga < 0.0) != (gb < 0.0) && ga != 0.0 && gb != 0.0 {
            let lo = k as f64 * FRAC_PI_4;
            let hi = lo + FRAC_PI_4;
            if !set.contains_in(lo, hi) {
                set.insert(t.bracketed(lo, hi));
            }
        } else if ga == 0.0 {
            set.insert(k as f64 * FRAC_PI_4);
        }
    }
    let mut out = [0.0; 4];
    let n = set.len.min(4);
    // If more than four (impossible for a degree-2 polynomial): keep the four best residuals.
    let mut v = set.v;
    let vs = &mut v[..set.len];
    if vs.len() > 4 {
        vs.sort_by(|a, b| t.g(*a).abs().total_cmp(&t.g(*b).abs()));
    }
    out[..n].copy_from_slice(&vs[..n]);
    out[..n].sort_by(f64::total_cmp);
    Some((out, n))
}

/// The equilibrium record at a root θ of G. Everything is computed on the normalised
/// target (stability from the sign of the normalised U'') and scaled back.
pub fn equilibrium_at(cone: &Cone, pot: &Potential, theta: f64) -> Equilibrium {
    let theta = wrap_tau(theta);
    let (s, c) = theta.sin_cos();
    let (n, q) = pot.nq(s, c);
    let kappa_m_unit = n / q;
    let (_, dg) = pot.g_dg_sc(s, c);
    // At a root, U'' = −N G'/(2Q²).
    let d2u_unit = -n * dg / (2.0 * q * q);
    let sc = pot.scale;
    let k_voigt = cone.voigt_at_sc(kappa_m_unit, s, c).map(|x| x * sc);
    let (k, phi) = Cone::cylinder_of_voigt(k_voigt);
    let energy_unit = pot.energy_unit_at(s, c, kappa_m_unit);
    Equilibrium {
        theta,
        kappa_m: kappa_m_unit * sc,
        k,
        phi,
        energy: energy_unit * sc * sc,
        stable: d2u_unit > 0.0,
        k_voigt,
        d2u: d2u_unit * sc * sc,
        energy_unit,
    }
}

/// Every equilibrium of target κ̄ (as a [`Potential`]).
pub fn equilibria_of(cone: &Cone, pot: &Potential) -> Equilibria {
    match roots_of_g(pot) {
        None => Equilibria::Neutral {
            energy: pot.energy(0.0),
            kappa_m: pot.kappa_m(0.0),
        },
        Some((thetas, n)) => {
            // Unused slots stay zeroed: only `len` of them are ever read.
            let mut items = [Equilibrium::ZERO; 4];
            for (slot, &th) in items.iter_mut().zip(&thetas[..n]) {
                *slot = equilibrium_at(cone, pot, th);
            }
            Equilibria::Isolated(Roots { len: n, items })
        }
    }
}
