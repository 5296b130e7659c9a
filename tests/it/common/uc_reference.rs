//! Independent reference computations for the model tests, written from the paper's
//! equations (eq:ccoorho, eq:defsemiaxes, eq:kmtheta) without using `precess::model`.

use std::f64::consts::TAU;

/// Cone coordinates κ̄ of a Voigt curvature, eq:ccoorho, written out.
pub fn kappa_of(nu: f64, beta: f64, alpha: f64, k: [f64; 3]) -> [f64; 3] {
    let sb = beta.sqrt();
    let k12 = 0.5 * k[2];
    [
        (1.0 + nu / sb).sqrt() * (k[0] + k[1] * sb) / 2.0,
        (1.0 - nu / sb).sqrt() * (k[1] * sb - k[0]) / 2.0,
        ((1.0 - nu) * alpha).sqrt() * k12,
    ]
}

/// Semi-axes a, b (eq:defsemiaxes).
pub fn semi_axes(nu: f64, beta: f64, alpha: f64) -> (f64, f64) {
    let sb = beta.sqrt();
    (
        ((sb - nu) / (sb + nu)).sqrt(),
        (alpha * (1.0 - nu) / (sb + nu)).sqrt(),
    )
}

/// The second of eq:kmtheta as written in the paper (left minus right side).
pub fn kmtheta_residual(a: f64, b: f64, kb: [f64; 3], theta: f64) -> f64 {
    let [km, kd, kt] = kb;
    kt * b * (1.0 + a * a) / (a * (1.0 + b * b)) * theta.cos()
        + km * (a * a - b * b) / (2.0 * a * (1.0 + b * b)) * (2.0 * theta).sin()
        - kd * theta.sin()
}

/// U(θ) of eq:mincone2 with κm from the first of eq:kmtheta.
pub fn energy(a: f64, b: f64, kb: [f64; 3], theta: f64) -> f64 {
    let [km, kd, kt] = kb;
    let (s, c) = theta.sin_cos();
    let kappa_m = (km + a * kd * c + b * kt * s) / (a * a * c * c + b * b * s * s + 1.0);
    0.5 * ((kappa_m - km).powi(2) + (kappa_m * a * c - kd).powi(2) + (kappa_m * b * s - kt).powi(2))
}

/// Roots of the second of eq:kmtheta by a dense scan (n points) and bisection.
pub fn scan_roots(a: f64, b: f64, kb: [f64; 3], n: usize) -> Vec<f64> {
    scan_bisect(|t| kmtheta_residual(a, b, kb, t), TAU, n)
}

/// Zeros of `f` on [0, period): a dense scan of `n` intervals, each sign change bisected to
/// the last bit (an exact zero at a sample is a root).
pub fn scan_bisect(f: impl Fn(f64) -> f64, period: f64, n: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let (mut ta, mut fa) = (0.0, f(0.0));
    for i in 1..=n {
        let tb = period * i as f64 / n as f64;
        let fb = f(tb);
        if fa == 0.0 {
            out.push(ta);
        } else if (fa < 0.0) != (fb < 0.0) && fb != 0.0 {
            let (mut lo, mut hi) = (ta, tb);
            for _ in 0..200 {
                let m = 0.5 * (lo + hi);
                if m <= lo || m >= hi {
                    break;
                }
                if (f(m) < 0.0) == (fa < 0.0) {
                    lo = m
                } else {
                    hi = m
                }
            }
            out.push(0.5 * (lo + hi));
        }
        ta = tb;
        fa = fb;
    }
    out
}

/// Distance between two angles on the circle.
pub fn angle_dist(x: f64, y: f64) -> f64 {
    let d = (x - y).rem_euclid(TAU);
    d.min(TAU - d)
}

/// U'' by a central difference of [`energy`].
pub fn d2_energy(a: f64, b: f64, kb: [f64; 3], theta: f64, h: f64) -> f64 {
    (energy(a, b, kb, theta + h) - 2.0 * energy(a, b, kb, theta) + energy(a, b, kb, theta - h))
        / (h * h)
}

/// Result of [`gradient_flow_cycle`].
pub struct Flow {
    /// θ at each phase, unwrapped.
    pub path: Vec<f64>,
    /// Whether any flow iterate sat where U'' < 0 (the shell crossed a concave region: a
    /// snap-through).
    pub visited_concave: bool,
}

/// An independent overdamped simulation of one cardioid cycle: explicit gradient flow on
/// [`energy`] (finite-difference derivatives), `phases` phase steps with `relax` flow
/// steps each (step 1/max|U''| of a 16-point sample, refreshed every 64 phases), started
/// at `theta0`.
pub fn gradient_flow_cycle(
    a: f64,
    b: f64,
    kbar_at: impl Fn(f64) -> [f64; 3],
    theta0: f64,
    phases: usize,
    relax: usize,
) -> Flow {
    let mut th = theta0;
    let mut path = Vec::with_capacity(phases + 1);
    let mut visited_concave = false;
    let h = 1e-5;
    let mut eta = 0.0;
    for i in 0..=phases {
        let t = TAU * i as f64 / phases as f64;
        let kb = kbar_at(t);
        if i % 64 == 0 {
            let m = (0..16)
                .map(|j| d2_energy(a, b, kb, TAU * j as f64 / 16.0, 1e-4).abs())
                .fold(0.0, f64::max);
            eta = 0.5 / m.max(1e-300);
        }
        for _ in 0..relax {
            let (em, e0, ep) = (
                energy(a, b, kb, th - h),
                energy(a, b, kb, th),
                energy(a, b, kb, th + h),
            );
            let g = (ep - em) / (2.0 * h);
            let d2 = (ep - 2.0 * e0 + em) / (h * h);
            if d2 < 0.0 && g.abs() > 1e-9 {
                visited_concave = true;
            }
            th -= eta * g;
        }
        path.push(th);
    }
    Flow {
        path,
        visited_concave,
    }
}
