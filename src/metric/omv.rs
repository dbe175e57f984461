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
