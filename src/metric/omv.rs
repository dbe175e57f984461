//! The Objective Matchness Vector (Section 4.2.3): for a motion, the closeness
//! of each region's LRC sequence to each emotion's LDS: three values per
//! region, 18 on the paper's six.
//!
//! Closeness is Eq. 3–4 in log space and per step: with `r_t` the one-step
//! residuals of `LDS_{emo,reg}` on the region's LRC `x_{1:T}`,
//!
//! * `LogLikelihood` (default): `ln P / (T − m) = (1/(T−m)) Σ_t ln N(r_t; 0, Σ)`,
//!   the first line of Eq. 4 with the LDS's full residual covariance \[CH07\];
//! * `Isotropic`: `−(1/(T−m)) Σ_t ‖r_t‖²`, the paper's last line with `C = 1`.
//!
//! Departures from the paper, and why: the paper's `P = e^{−E}` underflows to 0
//! for takes of a few seconds because `E` grows with `T`, so the OMV holds
//! `−E/(T − m)` (larger is closer, as in the paper), which keeps takes of any
//! length comparable.

use crate::lds::Lds;
use crate::regions::RegionPca;
use serde::{Deserialize, Serialize};

/// How closeness is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Closeness {
    /// The Gaussian log-likelihood of the residuals.
    #[value(name = "loglik")]
    LogLikelihood,
    /// C·Σ‖r‖², the paper's isotropic form.
    Isotropic,
}

/// Emotions × regions: 18 on the paper's six regions.
pub const fn omv_len(regions: usize) -> usize {
    3 * regions
}

/// LRC of every `step`-th frame (from the first): one `T' × dims` buffer per region.
pub fn lrc(pcas: &[RegionPca], frames: &[f64], markers: usize, step: usize) -> Vec<Vec<f64>> {
    let w = 3 * markers;
    let picked: Vec<&[f64]> = frames.chunks_exact(w).step_by(step.max(1)).collect();
    pcas.iter()
        .map(|p| {
            let k = p.dims();
            let mut out = vec![0.0; picked.len() * k];
            for (f, frame) in picked.iter().enumerate() {
                p.project_into(frame, &mut out[f * k..(f + 1) * k]);
            }
            out
        })
        .collect()
}

/// One region's closeness to one LDS (Eqs. 3–4, per step).
pub fn closeness(lds: &Lds, seq: &[f64], closeness: Closeness) -> Option<f64> {
    match closeness {
        Closeness::LogLikelihood => lds.mean_log_likelihood_sampled(seq),
        Closeness::Isotropic => lds.mean_squared_residual_sampled(seq).map(|e| -e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `x_{t+1} = a·x_t + noise` in two dimensions, with deterministic noise.
    fn ar(a: f64, noise: f64, n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut x = vec![0.0; 2 * n];
        for t in 1..n {
            for k in 0..2 {
                x[2 * t + k] = a * x[2 * (t - 1) + k] + noise * next();
            }
        }
        x
    }

    /// Either closeness ranks motion of the process an LDS was fitted on
    /// above motion of another (Eqs. 3–4: higher is closer).
    #[test]
    fn both_closenesses_rank_the_fitted_process_first() {
        let lds = Lds::fit(&[&ar(0.9, 1.0, 400, 1)], 2, 1, 1).unwrap();
        let (own, other) = (ar(0.9, 1.0, 200, 2), ar(-0.5, 3.0, 200, 3));
        for c in [Closeness::LogLikelihood, Closeness::Isotropic] {
            let (a, b) = (
                closeness(&lds, &own, c).unwrap(),
                closeness(&lds, &other, c).unwrap(),
            );
            assert!(a > b, "{c:?}: {a} for its own process, {b} for another");
        }
        // The isotropic form is minus the mean squared residual.
        let e = lds.mean_squared_residual_sampled(&own).unwrap();
        assert!(e > 0.0);
        assert_eq!(closeness(&lds, &own, Closeness::Isotropic), Some(-e));
    }
}
