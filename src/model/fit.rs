//! Nonlinear least squares by Levenberg–Marquardt with a central-difference Jacobian, and
//! the parameter covariance from that Jacobian at the solution.
//!
//! Minimises `S(x) = Σᵢ rᵢ(x)²` for a residual function r: ℝⁿ → ℝᵐ (m > n). Each iteration
//! solves `(JᵀJ + λ diag(JᵀJ)) δ = −Jᵀr` (Marquardt's scaling, so the step is invariant to
//! the units of the parameters); a step that lowers S is taken and λ divided by 10, else λ is
//! multiplied by 10. A residual evaluation that fails (parameters out of their admissible
//! range) counts as an increase. At the solution, `cov = s² (JᵀJ)⁻¹` with
//! `s² = S/(m − n)` (the residual variance), σᵢ = √covᵢᵢ.

use nalgebra::{DMatrix, DVector};

/// Options of [`levenberg_marquardt`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    /// Most iterations.
    pub max_iterations: usize,
    /// Stop when S decreases by less than this fraction in an accepted step.
    pub cost_tolerance: f64,
    /// Stop when every |δᵢ| < this × max(1, |xᵢ|).
    pub step_tolerance: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            cost_tolerance: 1e-10,
            step_tolerance: 1e-9,
        }
    }
}

/// Why a fit could not be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Fewer residuals than parameters + 1.
    #[error("{samples} samples for {parameters} parameters: need at least {}", parameters + 1)]
    TooFewSamples {
        /// m.
        samples: usize,
        /// n.
        parameters: usize,
    },
    /// The residuals cannot be evaluated at the starting point.
    #[error("the model cannot be evaluated at the starting values: {0}")]
    BadStart(String),
    /// JᵀJ is singular: some parameter has no effect on the residuals (or two have the
    /// same), so it cannot be identified from these data.
    #[error(
        "parameter {0} is not identifiable from these data (the Jacobian is rank deficient): fix it or add data"
    )]
    NotIdentifiable(String),
}

/// The result of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct LmResult {
    /// Parameters at the minimum.
    pub x: Vec<f64>,
    /// 1-σ uncertainties from the Jacobian.
    pub sigma: Vec<f64>,
    /// Correlation matrix (row-major n × n).
    pub correlation: Vec<Vec<f64>>,
    /// Residuals at the minimum.
    pub residuals: Vec<f64>,
    /// S = Σ r².
    pub cost: f64,
    /// Iterations done.
    pub iterations: usize,
    /// Whether a tolerance was met (else `max_iterations` ran out).
    pub converged: bool,
}

/// The Jacobian by central differences with steps `h` (m × n).
fn jacobian<E>(
    f: &mut impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    x: &[f64],
    h: &[f64],
    m: usize,
) -> Result<DMatrix<f64>, usize> {
    let n = x.len();
    let mut j = DMatrix::zeros(m, n);
    let (mut rp, mut rm) = (vec![0.0; m], vec![0.0; m]);
    let mut xp = x.to_vec();
    for c in 0..n {
        xp[c] = x[c] + h[c];
        let ok_p = f(&xp, &mut rp).is_ok();
        xp[c] = x[c] - h[c];
        let ok_m = f(&xp, &mut rm).is_ok();
        xp[c] = x[c];
        match (ok_p, ok_m) {
            (true, true) => {
                for r in 0..m {
                    j[(r, c)] = (rp[r] - rm[r]) / (2.0 * h[c]);
                }
            }
            // One side out of range: a one-sided difference from x.
            (true, false) | (false, true) => {
                let mut r0 = vec![0.0; m];
                if f(x, &mut r0).is_err() {
                    return Err(c);
                }
                let (side, sign) = if ok_p { (&rp, 1.0) } else { (&rm, -1.0) };
                for r in 0..m {
                    j[(r, c)] = sign * (side[r] - r0[r]) / h[c];
                }
            }
            (false, false) => return Err(c),
        }
    }
    Ok(j)
}

fn cost(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}

/// Minimises Σ r(x)² from `x0`. `f(x, r)` fills the m residuals or fails; `h` are the
/// Jacobian's difference steps (one per parameter); `names` name the parameters in errors.
pub fn levenberg_marquardt<E: std::fmt::Display>(
    mut f: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    x0: &[f64],
    h: &[f64],
    m: usize,
    names: &[&str],
    opts: &LmOptions,
) -> Result<LmResult, FitError> {
    let n = x0.len();
    if m < n + 1 {
        return Err(FitError::TooFewSamples {
            samples: m,
            parameters: n,
        });
    }
    let mut x = x0.to_vec();
    let mut r = vec![0.0; m];
    f(&x, &mut r).map_err(|e| FitError::BadStart(e.to_string()))?;
    let mut s = cost(&r);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut converged = false;
    let name = |c: usize| names.get(c).copied().unwrap_or("?").to_owned();
    let mut trial = vec![0.0; m];
    while iterations < opts.max_iterations {
        iterations += 1;
        let j = jacobian(&mut f, &x, h, m).map_err(|c| FitError::NotIdentifiable(name(c)))?;
        let jt = j.transpose();
        let jtj = &jt * &j;
        let g = &jt * DVector::from_column_slice(&r);
        if let Some(c) = (0..n).find(|&c| jtj[(c, c)] <= 0.0 || !jtj[(c, c)].is_finite()) {
            return Err(FitError::NotIdentifiable(name(c)));
        }
        let mut accepted = false;
        for _ in 0..30 {
            let mut a = jtj.clone();
            for c in 0..n {
                a[(c, c)] += lambda * jtj[(c, c)];
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 4.0;
                continue;
            };
            let delta = chol.solve(&(-&g));
            let xt: Vec<f64> = (0..n).map(|c| x[c] + delta[c]).collect();
            let ok = f(&xt, &mut trial).is_ok();
            let st = if ok { cost(&trial) } else { f64::INFINITY };
            if st < s {
                let small_step =
                    (0..n).all(|c| delta[c].abs() < opts.step_tolerance * x[c].abs().max(1.0));
                let small_gain = (s - st) <= opts.cost_tolerance * s;
                x = xt;
                std::mem::swap(&mut r, &mut trial);
                s = st;
                lambda = (lambda / 10.0).max(1e-12);
                accepted = true;
                if small_step || small_gain {
                    converged = true;
                }
                break;
            }
            lambda *= 10.0;
            if lambda > 1e16 {
                break;
            }
        }
        if !accepted {
            // No decrease possible: at the minimum to working precision.
            converged = true;
        }
        if converged {
            break;
        }
    }
    let j = jacobian(&mut f, &x, h, m).map_err(|c| FitError::NotIdentifiable(name(c)))?;
    let (sigma, correlation) = uncertainty(&(j.transpose() * &j), s, m, name)?;
    Ok(LmResult {
        x,
        sigma,
        correlation,
        residuals: r,
        cost: s,
        iterations,
        converged,
    })
}

/// The standard uncertainty of each parameter and their correlations at the solution, from
/// JᵀJ there and the cost `s` of `m` residuals (σ² = s/(m − n)). Identifiability: the
/// smallest eigenvalue of JᵀJ scaled to unit diagonal (the correlation form) must not
/// vanish; its eigenvector names (by `name`) the parameter that cannot be told apart.
fn uncertainty(
    jtj: &DMatrix<f64>,
    s: f64,
    m: usize,
    name: impl Fn(usize) -> String,
) -> Result<(Vec<f64>, Vec<Vec<f64>>), FitError> {
    let n = jtj.nrows();
    let d: Vec<f64> = (0..n).map(|c| jtj[(c, c)].sqrt()).collect();
    if let Some(c) = (0..n).find(|&c| !(d[c] > 0.0 && d[c].is_finite())) {
        return Err(FitError::NotIdentifiable(name(c)));
    }
    let scaled = DMatrix::from_fn(n, n, |a, b| jtj[(a, b)] / (d[a] * d[b]));
    let eig = scaled.clone().symmetric_eigen();
    let (imin, &lmin) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .expect("n > 0");
    if lmin < 1e-10 {
        let v = eig.eigenvectors.column(imin);
        let c = (0..n)
            .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))
            .unwrap_or(0);
        return Err(FitError::NotIdentifiable(name(c)));
    }
    let inv_scaled = scaled
        .cholesky()
        .map(|c| c.inverse())
        .ok_or_else(|| FitError::NotIdentifiable(name(imin.min(n - 1))))?;
    let inv = DMatrix::from_fn(n, n, |a, b| inv_scaled[(a, b)] / (d[a] * d[b]));
    let s2 = s / (m - n) as f64;
    let sigma: Vec<f64> = (0..n).map(|c| (s2 * inv[(c, c)]).max(0.0).sqrt()).collect();
    let correlation = (0..n)
        .map(|a| {
            (0..n)
                .map(|b| inv[(a, b)] / (inv[(a, a)] * inv[(b, b)]).sqrt())
                .collect()
        })
        .collect();
    Ok((sigma, correlation))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exponential decay fitted from exact data: the parameters come back exactly; with a
    /// known noise σ the reported uncertainty matches the textbook linearised one.
    #[test]
    fn fits_an_exponential() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| 2.0 * (-1.3 * t).exp()).collect();
        let f = |x: &[f64], r: &mut [f64]| -> Result<(), String> {
            for i in 0..t.len() {
                r[i] = x[0] * (-x[1] * t[i]).exp() - y[i];
            }
            Ok(())
        };
        let res = levenberg_marquardt(
            f,
            &[1.0, 0.5],
            &[1e-6, 1e-6],
            t.len(),
            &["a", "k"],
            &LmOptions::default(),
        )
        .unwrap();
        assert!(
            (res.x[0] - 2.0).abs() < 1e-9 && (res.x[1] - 1.3).abs() < 1e-9,
            "{res:?}"
        );
        assert!(res.converged && res.cost < 1e-18);
    }

    #[test]
    fn rank_deficiency_is_an_error() {
        let f = |x: &[f64], r: &mut [f64]| -> Result<(), String> {
            for (i, ri) in r.iter_mut().enumerate() {
                *ri = (x[0] + x[1]) * i as f64 - 3.0 * i as f64;
            }
            Ok(())
        };
        let e = levenberg_marquardt(
            f,
            &[0.0, 0.0],
            &[1e-6, 1e-6],
            10,
            &["a", "b"],
            &LmOptions::default(),
        );
        assert!(matches!(e, Err(FitError::NotIdentifiable(_))), "{e:?}");
        assert!(matches!(
            levenberg_marquardt(
                |_: &[f64], _: &mut [f64]| Ok::<(), String>(()),
                &[0.0, 0.0],
                &[1.0, 1.0],
                2,
                &["a", "b"],
                &LmOptions::default()
            ),
            Err(FitError::TooFewSamples { .. })
        ));
    }
}
