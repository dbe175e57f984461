//! Amplifying or attenuating an emotion: a move in LRC space that raises or
//! lowers one POV component to a goal.
//!
//! The move is, per region, an offset of the LRC (in units of each
//! component's standard deviation over the training motion: a held change
//! of shape) and a scale of the region's motion about its mean (a change of
//! how much it moves). Its direction is the gradient of the regression's
//! output through the OMV (Sections 4.2.3 and 4.3), by central finite
//! differences, each of which recomputes only the region it perturbs; a few
//! damped Newton steps along it reach the goal. Regions holding the markers
//! the face is aligned on (the nose: [`MarkerLayout::stable_markers`]) are
//! left alone: moving them would move the alignment, not the expression.
//!
//! [`MarkerLayout::stable_markers`]: crate::layout::MarkerLayout::stable_markers

use super::Editor;
use crate::emotion::Emotion;
use crate::error::Result;
use crate::metric::features::RegionTerms;
use std::ops::Range;

/// Finite-difference step (standard deviations; log scale).
const H: f64 = 0.05;
/// Largest move per step and in all (the norm of the parameters).
const MAX_STEP: f64 = 1.5;
const MAX_NORM: f64 = 5.0;
const MAX_ITER: usize = 20;
/// Close enough to the goal, POV units.
const TOL: f64 = 0.05;

/// The parameters of one region's move: offsets, then the log scale.
type Params = Vec<Vec<f64>>;

impl Editor {
    pub(super) fn amplify(
        &mut self,
        emotion: Emotion,
        goal: f64,
        weights: &[f64],
        range: &Range<usize>,
    ) -> Result<()> {
        let regions = self.model.regions.len();
        let means: Vec<Vec<f64>> = (0..regions).map(|r| self.mean_lrc(r, range)).collect();
        let mv = Move {
            weights,
            means: &means,
        };
        let movable = self.movable_regions();
        let mut p: Params = self
            .model
            .regions
            .iter()
            .map(|pca| vec![0.0; pca.dims() + 1])
            .collect();
        let mut terms = self.terms.clone();
        let mut value = self.pov_of(&terms)?[emotion];
        for _ in 0..MAX_ITER {
            let err = goal - value;
            if err.abs() < TOL {
                break;
            }
            let g = self.gradient(emotion, &mv, &p, &terms, &movable)?;
            let gg: f64 = g.iter().flatten().map(|x| x * x).sum();
            if gg.is_nan() || gg <= 1e-12 {
                break;
            }
            let mut step = (err / gg).clamp(-MAX_STEP / gg.sqrt(), MAX_STEP / gg.sqrt());
            let mut accepted = false;
            for _ in 0..6 {
                let cand = clip(add(&p, &g, step));
                let t = (0..regions)
                    .map(|r| self.moved_terms(r, &mv, &cand[r]))
                    .collect::<Result<Vec<_>>>()?;
                let v = self.pov_of(&t)?[emotion];
                if (goal - v).abs() < err.abs() {
                    (p, terms, value, accepted) = (cand, t, v, true);
                    break;
                }
                step /= 2.0;
            }
            if !accepted {
                break;
            }
        }
        for (r, pr) in p.iter().enumerate() {
            if pr.iter().any(|&x| x != 0.0) {
                let delta = mv.delta(self, r, pr);
                self.add_lrc(r, &delta);
            }
        }
        Ok(())
    }

    /// ∂POV_e/∂p by central differences, one region at a time.
    fn gradient(
        &self,
        emotion: Emotion,
        mv: &Move,
        p: &Params,
        terms: &[RegionTerms],
        movable: &[usize],
    ) -> Result<Params> {
        let mut g: Params = p.iter().map(|pr| vec![0.0; pr.len()]).collect();
        let mut t = terms.to_vec();
        for &r in movable {
            for i in 0..p[r].len() {
                let mut side = |h: f64| -> Result<f64> {
                    let mut pr = p[r].clone();
                    pr[i] += h;
                    t[r] = self.moved_terms(r, mv, &pr)?;
                    Ok(self.pov_of(&t)?[emotion])
                };
                g[r][i] = (side(H)? - side(-H)?) / (2.0 * H);
            }
            t[r] = terms[r].clone();
        }
        Ok(g)
    }

    /// The regions an emotion move may change: those without a marker the
    /// face is aligned on (all of them where every marker is one).
    fn movable_regions(&self) -> Vec<usize> {
        let stable = self.layout.stable_markers();
        let free: Vec<usize> = (0..self.model.regions.len())
            .filter(|&r| {
                !self.model.regions[r]
                    .markers
                    .iter()
                    .any(|j| stable.contains(j))
            })
            .collect();
        if free.is_empty() {
            (0..self.model.regions.len()).collect()
        } else {
            free
        }
    }

    /// Region `r`'s terms after the move `pr`.
    fn moved_terms(&self, r: usize, mv: &Move, pr: &[f64]) -> Result<RegionTerms> {
        let delta = mv.delta(self, r, pr);
        let lrc: Vec<f64> = self.lrc[r].iter().zip(&delta).map(|(a, d)| a + d).collect();
        self.region_terms(r, &lrc)
    }
}

/// What a move acts on: the frames' weights and each region's mean LRC.
struct Move<'a> {
    weights: &'a [f64],
    means: &'a [Vec<f64>],
}

impl Move<'_> {
    /// Region `r`'s LRC change (frames × dims) for parameters `pr`.
    fn delta(&self, ed: &Editor, r: usize, pr: &[f64]) -> Vec<f64> {
        let pca = &ed.model.regions[r];
        let k = pca.dims();
        let scale = pr[k].exp() - 1.0;
        let offset: Vec<f64> = (0..k).map(|c| pr[c] * pca.variances[c].sqrt()).collect();
        let mean = &self.means[r];
        ed.per_frame(r, |f, w| {
            (0..k)
                .map(|c| self.weights[f] * (offset[c] + scale * (w[c] - mean[c])))
                .collect()
        })
    }
}

fn add(p: &Params, g: &Params, step: f64) -> Params {
    p.iter()
        .zip(g)
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x + step * y).collect())
        .collect()
}

/// The parameters shrunk to norm [`MAX_NORM`] at most: a move stays within
/// a few standard deviations of the motion the model was trained on.
fn clip(mut p: Params) -> Params {
    let norm = p.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    if norm > MAX_NORM {
        p.iter_mut().flatten().for_each(|x| *x *= MAX_NORM / norm);
    }
    p
}
