//! What FacePEM reads from a motion: the paper's OMV, or FacePEM+'s.
//!
//! * [`Features::Paper`]: the OMV of Section 4.2.3 exactly — per region and
//!   emotion, the closeness of the region's LRC to the emotion's LDS (Eqs.
//!   2–4), 18 values.
//! * [`Features::Plus`]: the same pipeline on motion read **relative to the
//!   actor's neutral face** (the motion minus the actor's neutral face, on the
//!   model's own neutral face), as expression recognisers read a face against
//!   its own neutral, so that another actor's face shape is not mistaken for
//!   an expression; the dynamic closeness made **relative across the three
//!   emotions** of each region (each minus the region's mean over emotions:
//!   which emotion fits best, not how well anything fits, which a systematic
//!   difference in a new face spoils for all three at once); and 18
//!   **static** closeness values beside them — per region and emotion, the
//!   Gaussian log-likelihood of the region's mean and spread of LRC under the
//!   emotion's training takes (class means, pooled shrunk covariance), so
//!   that a held smile counts even when its dynamics look like another
//!   actor's; and those statistics themselves (each region's mean and spread
//!   of LRC, mm), for the regressions that can use them directly (PLS).

use super::omv::{self, Closeness};
use crate::error::{Error, Result};
use crate::lds::Lds;
use crate::regions::RegionPca;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Which features a model reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Features {
    #[default]
    Paper,
    Plus,
}

impl Features {
    pub fn name(self) -> &'static str {
        match self {
            Features::Paper => "paper",
            Features::Plus => "plus",
        }
    }

    /// Length of the feature vector for regions of `dims` LRC dimensions.
    pub fn len(self, dims: impl Iterator<Item = usize>) -> usize {
        let dims: Vec<usize> = dims.collect();
        let omv = omv::omv_len(dims.len());
        match self {
            Features::Paper => omv,
            Features::Plus => 2 * omv + 2 * dims.iter().sum::<usize>(),
        }
    }
}

/// The static model of one region: per emotion the mean of the take
/// statistics ([`region_stats`]), and the precision (inverse covariance)
/// pooled over the emotions, shrunk towards its diagonal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticRegion {
    /// `means[e]`: happy, angry, sad; each `2·dims` (mean, then spread).
    pub means: Vec<Vec<f64>>,
    /// `2·dims × 2·dims`, row-major.
    pub precision: Vec<f64>,
}

/// A region's statistics over a motion: the mean of each LRC component, then
/// its standard deviation (`lrc`: `T × dims`).
pub fn region_stats(lrc: &[f64], dims: usize) -> Vec<f64> {
    let t = (lrc.len() / dims.max(1)).max(1) as f64;
    let mut out = vec![0.0; 2 * dims];
    for row in lrc.chunks_exact(dims) {
        for (k, &x) in row.iter().enumerate() {
            out[k] += x;
            out[dims + k] += x * x;
        }
    }
    for k in 0..dims {
        let m = out[k] / t;
        out[k] = m;
        out[dims + k] = (out[dims + k] / t - m * m).max(0.0).sqrt();
    }
    out
}

/// How the regressions treat the parts of a feature vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Blocks {
    /// Features that share one scale ([`super::regress::Scaler::fit_pooled`]):
    /// FacePEM+'s region statistics, in mm.
    pub pooled: std::ops::Range<usize>,
    /// Features the PLS regression reads: every one of the paper's; FacePEM+'s
    /// region statistics (few samples of many correlated shape measures,
    /// what PLS is for).
    pub pls: std::ops::Range<usize>,
}

impl Blocks {
    /// The blocks of a feature vector of length `n` over `regions` regions.
    pub fn of(f: Features, n: usize, regions: usize) -> Blocks {
        let stats = 2 * omv::omv_len(regions);
        match f {
            Features::Paper => Blocks {
                pooled: 0..0,
                pls: 0..n,
            },
            Features::Plus => Blocks {
                pooled: stats..n,
                pls: stats..n,
            },
        }
    }
}

/// Shrinkage of the pooled covariance towards its diagonal.
const SHRINK: f64 = 0.3;

/// Fits one region's static model from training takes' statistics and labels
/// (0 happy, 1 angry, 2 sad).
pub fn fit_static(stats: &[&[f64]], labels: &[usize]) -> Result<StaticRegion> {
    let d = stats.first().map_or(0, |s| s.len());
    let mut means = vec![vec![0.0; d]; 3];
    let mut counts = [0usize; 3];
    for (s, &e) in stats.iter().zip(labels) {
        means[e].iter_mut().zip(s.iter()).for_each(|(m, x)| *m += x);
        counts[e] += 1;
    }
    if counts.contains(&0) {
        return Err(Error::invalid(
            "FacePEM+ needs training takes of every emotion",
        ));
    }
    for (m, &n) in means.iter_mut().zip(&counts) {
        m.iter_mut().for_each(|x| *x /= n as f64);
    }
    let mut cov = DMatrix::<f64>::zeros(d, d);
    for (s, &e) in stats.iter().zip(labels) {
        let r = DMatrix::from_fn(d, 1, |i, _| s[i] - means[e][i]);
        cov += &r * r.transpose();
    }
    cov /= (stats.len().saturating_sub(3)).max(1) as f64;
    let diag = DMatrix::from_diagonal(&cov.diagonal());
    let floor = 1e-6 * (cov.trace() / d.max(1) as f64).max(1e-12);
    let shrunk = cov * (1.0 - SHRINK) + diag * SHRINK + DMatrix::identity(d, d) * floor;
    let precision = shrunk
        .try_inverse()
        .ok_or_else(|| Error::Internal("static covariance is singular".into()))?;
    Ok(StaticRegion {
        means,
        precision: precision.transpose().as_slice().to_vec(),
    })
}

impl StaticRegion {
    /// `−½ (s − μ_e)ᵀ P (s − μ_e)` for each emotion.
    pub fn closeness(&self, s: &[f64]) -> [f64; 3] {
        let d = s.len();
        std::array::from_fn(|e| {
            let r: Vec<f64> = s.iter().zip(&self.means[e]).map(|(a, b)| a - b).collect();
            let mut q = 0.0;
            for i in 0..d {
                let row = &self.precision[i * d..(i + 1) * d];
                q += r[i] * row.iter().zip(&r).map(|(p, x)| p * x).sum::<f64>();
            }
            -0.5 * q
        })
    }
}

/// The OMV with each region's three values centred on their mean (the OMV
/// is emotion-major: `omv[e * regions + r]`).
pub fn relative_across_emotions(omv: &[f64]) -> Vec<f64> {
    let regions = omv.len() / 3;
    let mut out = omv.to_vec();
    for r in 0..regions {
        let mean = (0..3).map(|e| omv[e * regions + r]).sum::<f64>() / 3.0;
        (0..3).for_each(|e| out[e * regions + r] -= mean);
    }
    out
}

/// `frames` (layout order, frame-major, `markers` per frame) moved from the
/// actor's neutral face onto `onto`: each marker minus `neutral` plus `onto`.
pub fn relative_frames(frames: &[f64], neutral: &[[f64; 3]], onto: &[[f64; 3]]) -> Vec<f64> {
    let offset: Vec<f64> = neutral
        .iter()
        .zip(onto)
        .flat_map(|(n, o)| [o[0] - n[0], o[1] - n[1], o[2] - n[2]])
        .collect();
    let mut out = Vec::with_capacity(frames.len());
    for f in frames.chunks_exact(offset.len().max(1)) {
        out.extend(f.iter().zip(&offset).map(|(x, d)| x + d));
    }
    out
}

/// Reads features from each region's LRC sampled at the LDS step, with a
/// set of fitted models (a model's own, or a training cross-fit's).
pub struct FeatureReader<'a> {
    pub lds: &'a [Lds],
    pub statics: &'a [StaticRegion],
    pub regions: &'a [RegionPca],
    pub closeness: Closeness,
    pub features: Features,
}

/// What one region contributes to the features: its closeness to each
/// emotion's LDS (Eqs. 3–4) and, for FacePEM+, its statistics and their
/// static closeness. The features are these, region by region, so that an
/// edit of one region recomputes only its own terms.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionTerms {
    pub dynamic: [f64; 3],
    pub statics: [f64; 3],
    pub stats: Vec<f64>,
}

impl FeatureReader<'_> {
    /// `None` when the motion is shorter than the LDS order.
    pub fn read(&self, lrc: &[Vec<f64>]) -> Option<Vec<f64>> {
        let terms: Option<Vec<RegionTerms>> = lrc
            .iter()
            .enumerate()
            .map(|(r, x)| self.region_terms(r, x))
            .collect();
        Some(self.assemble(&terms?))
    }

    /// Region `r`'s terms from its LRC sampled at the LDS step.
    pub fn region_terms(&self, r: usize, lrc: &[f64]) -> Option<RegionTerms> {
        let regions = self.regions.len();
        let mut dynamic = [0.0; 3];
        for (e, d) in dynamic.iter_mut().enumerate() {
            *d = omv::closeness(&self.lds[e * regions + r], lrc, self.closeness)?;
        }
        Some(match self.features {
            Features::Paper => RegionTerms {
                dynamic,
                statics: [0.0; 3],
                stats: vec![],
            },
            Features::Plus => {
                let stats = region_stats(lrc, self.regions[r].dims());
                RegionTerms {
                    dynamic,
                    statics: self.statics[r].closeness(&stats),
                    stats,
                }
            }
        })
    }

    /// The feature vector from every region's terms (emotion-major blocks:
    /// `omv[e * regions + r]`).
    pub fn assemble(&self, terms: &[RegionTerms]) -> Vec<f64> {
        let regions = terms.len();
        let block = |f: &dyn Fn(&RegionTerms) -> [f64; 3]| {
            let mut out = vec![0.0; omv::omv_len(regions)];
            for (r, t) in terms.iter().enumerate() {
                (0..3).for_each(|e| out[e * regions + r] = f(t)[e]);
            }
            out
        };
        let omv = block(&|t| t.dynamic);
        match self.features {
            Features::Paper => omv,
            Features::Plus => relative_across_emotions(&omv)
                .into_iter()
                .chain(block(&|t| t.statics))
                .chain(terms.iter().flat_map(|t| t.stats.iter().copied()))
                .collect(),
        }
    }
}
