//! Region-based motion reduction (Section 4.2.2): one PCA per facial region,
//! keeping the fewest components that retain more than 95% of the region's
//! motion variance; a frame's coefficients over all regions are its Locally
//! Reduced PCA Coefficients (LRC, κ in the paper).
//!
//! ```
//! use facepem::regions::RegionPca;
//! use facepem::layout::Region;
//! // Two markers moving together along x: one component carries everything.
//! let frames: Vec<Vec<f64>> = (0..50).map(|t| { let s = (t as f64 * 0.3).sin(); vec![s, 0.0, 0.0, 2.0 * s, 1.0, 0.0] }).collect();
//! let pca = RegionPca::fit(Region::mouth(), vec![0, 1], frames.iter().map(|f| f.as_slice()), 0.95).unwrap();
//! assert_eq!(pca.dims(), 1);
//! assert!(pca.retained() > 0.999);
//! ```

use crate::error::{Error, Result};
use crate::layout::Region;
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// The PCA of one region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionPca {
    pub region: Region,
    /// Layout indices of the region's markers.
    pub markers: Vec<usize>,
    /// Mean of the region's coordinates (x, y, z per marker), mm.
    pub mean: Vec<f64>,
    /// Kept principal directions, unit length, largest variance first.
    pub components: Vec<Vec<f64>>,
    /// Variance along each kept direction, mm².
    pub variances: Vec<f64>,
    /// Total variance of the region, mm².
    pub total_variance: f64,
}

impl RegionPca {
    /// Fits the PCA of `markers` over `frames` (each `markers × 3` of the whole
    /// layout, frame-major as in [`crate::take::Take::frame`]); keeps the fewest
    /// components whose variance share exceeds `threshold`.
    pub fn fit<'a>(
        region: Region,
        markers: Vec<usize>,
        frames: impl Iterator<Item = &'a [f64]>,
        threshold: f64,
    ) -> Result<RegionPca> {
        Self::fit_with(region, markers, frames, threshold, false)
    }

    /// The same, counting only the variance above the marker-noise floor:
    /// each eigenvalue less the median eigenvalue (where a region's few
    /// directions of motion leave only noise). Where motion is read relative
    /// to a neutral face, near-rigid regions are mostly noise, and 95% of it
    /// would take nearly every dimension.
    pub fn fit_above_noise<'a>(
        region: Region,
        markers: Vec<usize>,
        frames: impl Iterator<Item = &'a [f64]>,
        threshold: f64,
    ) -> Result<RegionPca> {
        Self::fit_with(region, markers, frames, threshold, true)
    }

    fn fit_with<'a>(
        region: Region,
        markers: Vec<usize>,
        frames: impl Iterator<Item = &'a [f64]>,
        threshold: f64,
        above_noise: bool,
    ) -> Result<RegionPca> {
        let mut moments = RegionMoments::new(&region, markers)?;
        frames.for_each(|f| moments.add(f));
        moments.fit(threshold, above_noise)
    }

    /// Number of kept components.
    pub fn dims(&self) -> usize {
        self.components.len()
    }

    /// Share of the region's variance kept.
    pub fn retained(&self) -> f64 {
        self.variances.iter().sum::<f64>() / self.total_variance
    }

    /// The LRC of one frame (all layout markers × 3) for this region, into `out`.
    pub fn project_into(&self, frame: &[f64], out: &mut [f64]) {
        for (c, o) in self.components.iter().zip(out.iter_mut()) {
            let mut s = 0.0;
            for (k, &j) in self.markers.iter().enumerate() {
                for a in 0..3 {
                    s += c[3 * k + a] * (frame[3 * j + a] - self.mean[3 * k + a]);
                }
            }
            *o = s;
        }
    }

    /// The region's coordinates (markers × 3) from coefficients.
    pub fn reconstruct(&self, coeffs: &[f64]) -> Vec<f64> {
        let mut x = self.mean.clone();
        for (c, &w) in self.components.iter().zip(coeffs) {
            x.iter_mut().zip(c).for_each(|(xi, ci)| *xi += w * ci);
        }
        x
    }
}

/// The first and second moments of one region's coordinates, gathered frame
/// by frame: a PCA fitted from them equals one fitted on all the frames at
/// once, so a corpus's takes need not be held in memory together.
#[derive(Debug, Clone)]
pub struct RegionMoments {
    region: Region,
    markers: Vec<usize>,
    sum: DVector<f64>,
    sq: DMatrix<f64>,
    n: usize,
    x: DVector<f64>,
}

impl RegionMoments {
    /// No frames yet, for `markers` of `region`.
    pub fn new(region: &Region, markers: Vec<usize>) -> Result<RegionMoments> {
        let d = 3 * markers.len();
        if d == 0 {
            return Err(Error::invalid(format!(
                "region {} has no markers",
                region.name()
            )));
        }
        Ok(RegionMoments {
            region: region.clone(),
            markers,
            sum: DVector::zeros(d),
            sq: DMatrix::zeros(d, d),
            n: 0,
            x: DVector::zeros(d),
        })
    }

    /// Adds one frame (every layout marker × 3).
    pub fn add(&mut self, frame: &[f64]) {
        gather(frame, &self.markers, self.x.as_mut_slice());
        self.sum += &self.x;
        self.sq.ger(1.0, &self.x, &self.x, 1.0);
        self.n += 1;
    }

    /// The PCA of the frames added: [`RegionPca::fit`], or with
    /// `above_noise` [`RegionPca::fit_above_noise`].
    pub fn fit(self, threshold: f64, above_noise: bool) -> Result<RegionPca> {
        let RegionMoments {
            region,
            markers,
            sum,
            sq,
            n,
            ..
        } = self;
        let d = 3 * markers.len();
        if n < 2 {
            return Err(Error::invalid(format!(
                "region {}: fewer than two frames to fit",
                region.name()
            )));
        }
        let mean = &sum / n as f64;
        let cov = (sq - &mean * mean.transpose() * n as f64) / (n - 1) as f64;
        let eig = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..d).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let vals: Vec<f64> = order.iter().map(|&i| eig.eigenvalues[i].max(0.0)).collect();
        let total: f64 = vals.iter().sum();
        if total.is_nan() || total <= 0.0 {
            return Err(Error::invalid(format!(
                "region {}: the markers do not move",
                region.name()
            )));
        }
        let floor = if above_noise { vals[d / 2] } else { 0.0 };
        let signal: f64 = vals.iter().map(|v| (v - floor).max(0.0)).sum();
        let (kept_total, kept) = if above_noise && signal > 0.0 {
            (
                signal,
                vals.iter()
                    .map(|v| (v - floor).max(0.0))
                    .collect::<Vec<_>>(),
            )
        } else {
            (total, vals.clone())
        };
        let mut k = 0;
        let mut acc = 0.0;
        while k < d && acc / kept_total <= threshold {
            acc += kept[k];
            k += 1;
        }
        Ok(RegionPca {
            region,
            markers,
            mean: mean.as_slice().to_vec(),
            components: order[..k]
                .iter()
                .map(|&i| eig.eigenvectors.column(i).iter().copied().collect())
                .collect(),
            variances: vals[..k].to_vec(),
            total_variance: total,
        })
    }
}

/// The full LRC of one frame: every region's coefficients, region after region.
pub fn project_all(pcas: &[RegionPca], frame: &[f64], out: &mut [f64]) {
    let mut o = 0;
    for p in pcas {
        p.project_into(frame, &mut out[o..o + p.dims()]);
        o += p.dims();
    }
}

fn gather(frame: &[f64], markers: &[usize], out: &mut [f64]) {
    for (k, &j) in markers.iter().enumerate() {
        out[3 * k..3 * k + 3].copy_from_slice(&frame[3 * j..3 * j + 3]);
    }
}
