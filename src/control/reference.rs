//! The reference: the wanted axis φ(τ) (unwrapped) and its rate, τ measured from the end of
//! the ramp in. Built once from `[servo]`; evaluated every tick without allocating.

/// The wanted axis over the plateau.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// Hold one angle.
    Hold {
        /// φ, rad.
        phi_rad: f64,
    },
    /// Piecewise constant `(t_s, φ)`; before the first step, the start angle.
    Steps {
        /// The axis before the first step, rad.
        start_rad: f64,
        /// `(t_s, φ)`, times increasing.
        steps: Vec<[f64; 2]>,
    },
    /// Turning at a constant rate, then holding.
    Rate {
        /// Start angle, rad.
        start_rad: f64,
        /// Axis rate, rad/s.
        rate_rad_per_s: f64,
        /// Time the turning stops, s.
        end_s: f64,
    },
    /// Linear interpolation of samples `(t_s, φ)`; constant outside.
    Trajectory {
        /// Samples, times increasing.
        samples: Vec<[f64; 2]>,
    },
}

impl Reference {
    /// (φ, dφ/dτ) at τ (s since the end of the ramp in; negative: before it).
    #[inline]
    pub fn at(&self, tau_s: f64) -> (f64, f64) {
        match self {
            Reference::Hold { phi_rad } => (*phi_rad, 0.0),
            Reference::Steps { start_rad, steps } => {
                // Steps are few: a linear scan from the end is cheap and allocation-free.
                let phi = steps
                    .iter()
                    .rev()
                    .find(|s| s[0] <= tau_s)
                    .map_or(*start_rad, |s| s[1]);
                (phi, 0.0)
            }
            Reference::Rate {
                start_rad,
                rate_rad_per_s,
                end_s,
            } => {
                let tt = tau_s.clamp(0.0, *end_s);
                let moving = tau_s >= 0.0 && tau_s < *end_s;
                (
                    start_rad + rate_rad_per_s * tt,
                    if moving { *rate_rad_per_s } else { 0.0 },
                )
            }
            Reference::Trajectory { samples } => {
                let (first, last) = (samples[0], samples[samples.len() - 1]);
                if tau_s <= first[0] {
                    return (first[1], 0.0);
                }
                if tau_s >= last[0] {
                    return (last[1], 0.0);
                }
                // Binary search: the segment [i, i + 1] with t_i ≤ τ < t_{i+1}.
                let i = samples.partition_point(|s| s[0] <= tau_s) - 1;
                let (a, b) = (samples[i], samples[i + 1]);
                let rate = (b[1] - a[1]) / (b[0] - a[0]);
                (a[1] + rate * (tau_s - a[0]), rate)
            }
        }
    }

    /// Every interval of axis angles the reference passes through, as `(from, to)` pairs
    /// (a held angle is `(φ, φ)`): what must be reachable.
    pub fn covered_intervals(&self) -> Vec<(f64, f64)> {
        match self {
            Reference::Hold { phi_rad } => vec![(*phi_rad, *phi_rad)],
            Reference::Steps { start_rad, steps } => std::iter::once((*start_rad, *start_rad))
                .chain(steps.iter().map(|s| (s[1], s[1])))
                .collect(),
            Reference::Rate {
                start_rad,
                rate_rad_per_s,
                end_s,
            } => vec![(*start_rad, start_rad + rate_rad_per_s * end_s)],
            Reference::Trajectory { samples } => {
                if samples.len() == 1 {
                    vec![(samples[0][1], samples[0][1])]
                } else {
                    samples.windows(2).map(|w| (w[0][1], w[1][1])).collect()
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_evaluate() {
        let s = Reference::Steps {
            start_rad: 0.1,
            steps: vec![[1.0, 0.5], [3.0, -0.2]],
        };
        assert_eq!(s.at(0.5), (0.1, 0.0));
        assert_eq!(s.at(1.0), (0.5, 0.0));
        assert_eq!(s.at(10.0), (-0.2, 0.0));
        let r = Reference::Rate {
            start_rad: 0.0,
            rate_rad_per_s: -0.5,
            end_s: 4.0,
        };
        assert_eq!(r.at(-1.0), (0.0, 0.0));
        assert_eq!(r.at(2.0), (-1.0, -0.5));
        assert_eq!(r.at(9.0), (-2.0, 0.0));
        let t = Reference::Trajectory {
            samples: vec![[0.0, 0.0], [2.0, 1.0], [3.0, 0.0]],
        };
        assert_eq!(t.at(-1.0), (0.0, 0.0));
        assert_eq!(t.at(1.0), (0.5, 0.5));
        assert_eq!(t.at(2.5), (0.5, -1.0));
        assert_eq!(t.at(5.0), (0.0, 0.0));
        assert_eq!(t.covered_intervals(), vec![(0.0, 1.0), (1.0, 0.0)]);
    }
}
