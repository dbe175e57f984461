//! Expressive motion editing with a live expressiveness cue (Section 5.2).
//!
//! The paper edits takes in a region-based orthogonal blendshape basis with
//! weight propagation \[LD07\] while FacePEM tells the user at once which
//! emotion a viewer would now see and how strongly. Here the basis is the
//! model's own region PCA (Section 4.2.2): an edit changes a take's LRC, the
//! cue is the POV of Eqs. 2–4 and the regression of Section 4.3 on the edited
//! LRC, and only the edited regions' LDS terms are recomputed
//! ([`RegionTerms`]).
//!
//! An [`Editor`] holds one take read as the model reads it (head motion
//! removed, aligned to the reference face, against the actor's neutral face
//! for FacePEM+) and the displacement its edits add there. The written take
//! is the **recorded take plus that displacement** carried back to the take's
//! own axes frame by frame, so nothing the basis does not span is lost and
//! head motion stays as recorded; an empty edit writes the take unchanged.
//! The operation list ([`ops::OpList`]) is the document: applying it again
//! reproduces the edited take exactly.
//!
//! ```no_run
//! use facepem::edit::{Editor, ops::OpList};
//! use facepem::metric::FacePem;
//! use std::sync::Arc;
//! let model = Arc::new(FacePem::shipped()?);
//! let take = facepem::mocap::read_take("take.c3d".as_ref(), None, &Default::default())?;
//! let mut editor = Editor::new(model, take, None, "take.c3d")?;
//! let ops = OpList::load("ops.json".as_ref())?;
//! for op in &ops.ops {
//!     let step = editor.apply(op)?;
//!     println!("{}: happy {:.1}", op.name(), step.pov.happy);
//! }
//! let edited = editor.edited_take();
//! # Ok::<(), facepem::Error>(())
//! ```

mod amplify;
pub mod envelope;
pub mod ops;
pub mod serve;
pub mod warp;

use crate::emotion::EmotionScores;
use crate::error::{Error, Result};
use crate::layout::MarkerLayout;
use crate::metric::FacePem;
use crate::metric::features::{Features, RegionTerms, relative_frames};
use crate::preprocess::fit_horn;
use crate::take::Take;
use envelope::{falloff_weight, range_weights};
use nalgebra::{Matrix3, Vector3};
use ops::{Op, Propagate};
use serde::Serialize;
use std::ops::Range;
use std::sync::Arc;

/// What one applied op did: the cue after it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Step {
    pub op: Op,
    pub pov: EmotionScores,
    /// For an `emotion` op: the POV component it aimed at, 0–10.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<f64>,
}

/// The whole edit's report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EditReport {
    /// The cue of the take before any edit.
    pub before: EmotionScores,
    pub steps: Vec<Step>,
    pub pov: EmotionScores,
}

/// One take being edited.
#[derive(Debug, Clone)]
pub struct Editor {
    model: Arc<FacePem>,
    layout: MarkerLayout,
    /// The take as recorded.
    raw: Take,
    /// The take's column of each layout marker.
    columns: Vec<usize>,
    /// Per frame, the linear map from the model's axes to the take's.
    to_raw: Vec<Matrix3<f64>>,
    /// Displacement the edits add, in the model's axes: frames × markers × 3.
    disp: Vec<f64>,
    /// Per region, the LRC of every frame (frames × dims), as edited.
    lrc: Vec<Vec<f64>>,
    /// Per region, its terms of the features (the cue's cache).
    terms: Vec<RegionTerms>,
    /// The region of each layout marker, if any.
    region_of: Vec<Option<usize>>,
}

impl Editor {
    /// Reads `take` as `model` does, against the actor's `neutral` take where given.
    pub fn new(
        model: Arc<FacePem>,
        take: Take,
        neutral: Option<&Take>,
        source: &str,
    ) -> Result<Editor> {
        if !model.is_rated() {
            return Err(Error::invalid(
                "editing needs a model trained with ratings: the cue is its POV",
            ));
        }
        let layout = model.layout()?.into_owned();
        let normalised = model.normalise(&take, source)?;
        let neutral = neutral
            .map(|n| model.neutral_face_of(n, &format!("{source} (neutral take)")))
            .transpose()?;
        let columns: Vec<usize> = layout
            .markers
            .iter()
            .map(|m| take.marker_index(&m.name))
            .collect::<Option<_>>()
            .ok_or_else(|| Error::Internal("normalise bound a marker the take lacks".into()))?;
        let to_raw = frame_maps(&take, &normalised, &columns);
        let read = read_frames(&model, normalised.positions(), neutral.as_deref());
        let lrc = crate::metric::omv::lrc(&model.regions, &read, layout.len(), 1);
        let mut region_of = vec![None; layout.len()];
        for (r, pca) in model.regions.iter().enumerate() {
            pca.markers.iter().for_each(|&j| region_of[j] = Some(r));
        }
        let mut editor = Editor {
            disp: vec![0.0; read.len()],
            terms: vec![],
            model,
            layout,
            raw: take,
            columns,
            to_raw,
            lrc,
            region_of,
        };
        editor.terms = (0..editor.lrc.len())
            .map(|r| editor.region_terms(r, &editor.lrc[r]))
            .collect::<Result<_>>()?;
        Ok(editor)
    }

    pub fn model(&self) -> &FacePem {
        &self.model
    }

    pub fn layout(&self) -> &MarkerLayout {
        &self.layout
    }

    /// The take as recorded.
    pub fn take(&self) -> &Take {
        &self.raw
    }

    pub fn n_frames(&self) -> usize {
        self.raw.n_frames()
    }

    /// Region `r`'s LRC at frame `f`, as edited.
    pub fn weights(&self, r: usize, f: usize) -> &[f64] {
        let k = self.model.regions[r].dims();
        &self.lrc[r][f * k..(f + 1) * k]
    }

    /// The cue: FacePEM's POV of the take as edited (0–10).
    pub fn pov(&self) -> Result<EmotionScores> {
        self.pov_of(&self.terms).map(clamp)
    }

    /// The unclamped regression output for a set of region terms.
    fn pov_of(&self, terms: &[RegionTerms]) -> Result<EmotionScores> {
        let features = self.model.reader().assemble(terms);
        self.model.predict_unclamped(&features)
    }

    /// Region `r`'s terms for an LRC sequence of every frame.
    fn region_terms(&self, r: usize, lrc: &[f64]) -> Result<RegionTerms> {
        let k = self.model.regions[r].dims();
        let step = self.model.lds.first().map_or(1, |l| l.step);
        let sampled: Vec<f64> = lrc
            .chunks_exact(k)
            .step_by(step)
            .flatten()
            .copied()
            .collect();
        self.model
            .reader()
            .region_terms(r, &sampled)
            .ok_or_else(|| {
                Error::invalid("the take is too short to score (fewer frames than the LDS order)")
            })
    }

    /// Applies one op and returns the cue after it. On error nothing changes.
    pub fn apply(&mut self, op: &Op) -> Result<Step> {
        op.check_values().map_err(Error::invalid)?;
        let n = self.n_frames();
        let range = self.range(op)?;
        let fps = self.raw.fps();
        let weights = range_weights(n, &range, op.ease() * fps);
        let mut target = None;
        match op {
            Op::Scale { region, factor, .. } => {
                let r = self.region(region)?;
                let k = self.model.regions[r].dims();
                let mean = self.mean_lrc(r, &range);
                let delta = self.per_frame(r, |f, w| {
                    (0..k)
                        .map(|c| weights[f] * (factor - 1.0) * (w[c] - mean[c]))
                        .collect()
                });
                self.add_lrc(r, &delta);
            }
            Op::Weight {
                region,
                component,
                delta,
                value,
                frame,
                falloff,
                propagate,
                ..
            } => {
                let r = self.region(region)?;
                let k = self.model.regions[r].dims();
                if *component >= k {
                    return Err(Error::invalid(format!(
                        "region {region} has {k} components (0 to {}), not {component}",
                        k - 1
                    )));
                }
                self.check_key(*frame, &range, op)?;
                let change = delta
                    .unwrap_or_else(|| value.unwrap_or(0.0) - self.weights(r, *frame)[*component]);
                let spread = self.spread(r, *frame, *falloff, *propagate, &weights);
                let delta = self.per_frame(r, |f, _| {
                    let mut d = vec![0.0; k];
                    d[*component] = spread[f] * change;
                    d
                });
                self.add_lrc(r, &delta);
            }
            Op::Move {
                marker,
                by,
                frame,
                falloff,
                propagate,
                ..
            } => {
                self.check_key(*frame, &range, op)?;
                let j = self.layout.index_of(marker).ok_or_else(|| {
                    Error::invalid(format!(
                        "layout '{}' has no marker {marker}",
                        self.layout.name
                    ))
                })?;
                let r = self.region_of[j].ok_or_else(|| {
                    Error::invalid(format!(
                        "{marker} is in no facial region (head markers carry no expression)"
                    ))
                })?;
                let spread = self.spread(r, *frame, *falloff, *propagate, &weights);
                self.move_marker(r, j, *by, *frame, &spread);
            }
            Op::Copy {
                region,
                from,
                alignment,
                neutral,
                ..
            } => {
                let r = self.region(region)?;
                let other = self.read_other(r, from, alignment.as_deref(), neutral.as_deref())?;
                let k = self.model.regions[r].dims();
                let delta = self.per_frame(r, |f, w| {
                    let o = &other[f * k..(f + 1) * k];
                    (0..k).map(|c| weights[f] * (o[c] - w[c])).collect()
                });
                self.add_lrc(r, &delta);
            }
            Op::Emotion {
                emotion, amount, ..
            } => {
                let now = self.pov()?[*emotion];
                let goal = (now + amount).clamp(0.0, 10.0);
                self.amplify(*emotion, goal, &weights, &range)?;
                target = Some(goal);
            }
        }
        Ok(Step {
            op: op.clone(),
            pov: self.pov()?,
            target,
        })
    }

    /// Applies a whole list, stopping at the first op in error.
    pub fn apply_all(&mut self, ops: &[Op]) -> Result<EditReport> {
        let before = self.pov()?;
        let steps = ops
            .iter()
            .enumerate()
            .map(|(i, op)| {
                self.apply(op)
                    .map_err(|e| Error::invalid(format!("op {} ({}): {e}", i + 1, op.name())))
            })
            .collect::<Result<Vec<Step>>>()?;
        Ok(EditReport {
            before,
            steps,
            pov: self.pov()?,
        })
    }

    /// The take as edited: the recorded samples plus the edits' displacement
    /// in the take's own axes (samples a gap left out stay out).
    pub fn edited_take(&self) -> Take {
        let mut take = self.raw.clone();
        let m = self.layout.len();
        for f in 0..take.n_frames() {
            for (j, &col) in self.columns.iter().enumerate() {
                let d = &self.disp[3 * (f * m + j)..3 * (f * m + j) + 3];
                if d.iter().all(|&x| x == 0.0) || !take.is_valid(f, col) {
                    continue;
                }
                let v = self.to_raw[f] * Vector3::new(d[0], d[1], d[2]);
                let p = take.point(f, col);
                take.set_point(f, col, [p[0] + v.x, p[1] + v.y, p[2] + v.z]);
            }
        }
        take
    }

    /// The op's frame range, checked against the take.
    fn range(&self, op: &Op) -> Result<Range<usize>> {
        let n = self.n_frames();
        match op.frames() {
            None => Ok(0..n),
            Some([a, b]) if b <= n && a < b => Ok(a..b),
            Some([a, b]) => Err(Error::invalid(format!(
                "frames [{a}, {b}] are outside the take (frames 0 to {n})"
            ))),
        }
    }

    fn check_key(&self, frame: usize, range: &Range<usize>, op: &Op) -> Result<()> {
        if range.contains(&frame) {
            return Ok(());
        }
        Err(Error::invalid(format!(
            "frame {frame} is outside {} (frames {} to {})",
            if op.frames().is_some() {
                "its frames"
            } else {
                "the take"
            },
            range.start,
            range.end
        )))
    }

    /// The model's index of a region, or a clear error.
    fn region(&self, name: &str) -> Result<usize> {
        self.model
            .regions
            .iter()
            .position(|p| p.region.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = self.model.regions.iter().map(|p| p.region.name()).collect();
                Error::invalid(format!(
                    "layout '{}' has no region {name} (its regions: {})",
                    self.layout.name,
                    names.join(", ")
                ))
            })
    }

    /// Region `r`'s mean LRC over `range`.
    fn mean_lrc(&self, r: usize, range: &Range<usize>) -> Vec<f64> {
        let k = self.model.regions[r].dims();
        let mut mean = vec![0.0; k];
        for f in range.clone() {
            mean.iter_mut()
                .zip(self.weights(r, f))
                .for_each(|(m, w)| *m += w);
        }
        mean.iter_mut().for_each(|m| *m /= range.len() as f64);
        mean
    }

    /// A change per frame from `each(frame, weights)`, flattened.
    fn per_frame(&self, r: usize, mut each: impl FnMut(usize, &[f64]) -> Vec<f64>) -> Vec<f64> {
        (0..self.n_frames())
            .flat_map(|f| each(f, self.weights(r, f)))
            .collect()
    }

    /// How much of a key-frame change each frame receives \[LD07\].
    fn spread(
        &self,
        r: usize,
        key: usize,
        falloff: Option<f64>,
        propagate: Propagate,
        weights: &[f64],
    ) -> Vec<f64> {
        let fps = self.raw.fps();
        let window = |f: usize, s: f64| falloff_weight(f, key, s * fps);
        match propagate {
            Propagate::Falloff => {
                let s = falloff.unwrap_or(ops::DEFAULT_FALLOFF_S);
                (0..self.n_frames())
                    .map(|f| weights[f] * window(f, s))
                    .collect()
            }
            Propagate::Similarity => {
                let at_key = self.weights(r, key).to_vec();
                let mean = self.mean_lrc(r, &(0..self.n_frames()));
                let dist = |w: &[f64], c: &[f64]| {
                    w.iter().zip(c).map(|(a, b)| (a - b).powi(2)).sum::<f64>()
                };
                let var = (0..self.n_frames())
                    .map(|f| dist(self.weights(r, f), &mean))
                    .sum::<f64>()
                    / self.n_frames() as f64;
                (0..self.n_frames())
                    .map(|f| {
                        let near =
                            (-dist(self.weights(r, f), &at_key) / (2.0 * var.max(1e-12))).exp();
                        weights[f] * near * falloff.map_or(1.0, |s| window(f, s))
                    })
                    .collect()
            }
        }
    }

    /// Adds `delta` (frames × dims) to region `r`'s LRC and the matching
    /// displacement `C δ` to its markers.
    fn add_lrc(&mut self, r: usize, delta: &[f64]) {
        let pca = &self.model.regions[r];
        let (k, m) = (pca.dims(), self.layout.len());
        for (f, d) in delta.chunks_exact(k).enumerate() {
            if d.iter().all(|&x| x == 0.0) {
                continue;
            }
            for (c, comp) in pca.components.iter().enumerate() {
                self.lrc[r][f * k + c] += d[c];
                for (i, &j) in pca.markers.iter().enumerate() {
                    for a in 0..3 {
                        self.disp[3 * (f * m + j) + a] += d[c] * comp[3 * i + a];
                    }
                }
            }
        }
        self.refresh(r);
    }

    /// Recomputes region `r`'s terms (the only ones an edit of it changes).
    fn refresh(&mut self, r: usize) {
        if let Ok(t) = self.region_terms(r, &self.lrc[r]) {
            self.terms[r] = t;
        }
    }

    /// Moves marker `j` (region `r`) by `by` in the take's axes at `key`:
    /// the least-squares change of the region's weights, propagated by
    /// `spread`, and what the basis cannot reach on the marker itself.
    fn move_marker(&mut self, r: usize, j: usize, by: [f64; 3], key: usize, spread: &[f64]) {
        let pca = &self.model.regions[r];
        let (k, m) = (pca.dims(), self.layout.len());
        let i = pca.markers.iter().position(|&x| x == j).unwrap_or(0);
        let target = self.to_raw[key]
            .try_inverse()
            .unwrap_or_else(Matrix3::identity)
            * Vector3::from(by);
        // The marker's rows of the basis: 3 × k.
        let c = nalgebra::DMatrix::from_fn(3, k, |a, col| pca.components[col][3 * i + a]);
        let t = nalgebra::DVector::from_column_slice(target.as_slice());
        let dw = c
            .clone()
            .svd(true, true)
            .solve(&t, 1e-6)
            .unwrap_or_else(|_| nalgebra::DVector::zeros(k));
        // What the basis cannot reach goes to the marker alone. It is
        // orthogonal to the marker's rows of the basis (but for directions of
        // singular value under 1e-6), so it changes no weight: the LRC stays
        // the projection of the edited face.
        let rest = &t - &c * &dw;
        let delta: Vec<f64> = (0..self.n_frames())
            .flat_map(|f| (0..k).map(move |col| (f, col)))
            .map(|(f, col)| spread[f] * dw[col])
            .collect();
        self.add_lrc(r, &delta);
        for (f, &s) in spread.iter().enumerate() {
            for a in 0..3 {
                self.disp[3 * (f * m + j) + a] += s * rest[a];
            }
        }
    }

    /// Region `r`'s LRC of another take, warped onto this take's frames.
    fn read_other(
        &self,
        r: usize,
        from: &std::path::Path,
        alignment: Option<&std::path::Path>,
        neutral: Option<&std::path::Path>,
    ) -> Result<Vec<f64>> {
        let read = |p: &std::path::Path| crate::mocap::read_take(p, None, &Default::default());
        let mut other = read(from)?;
        if let Some(a) = alignment {
            crate::phoneme::formats::attach_alignment(&mut other, a, &Default::default())?;
        }
        let source = from.display().to_string();
        let face = neutral
            .map(|p| read(p).and_then(|t| self.model.neutral_face_of(&t, &p.display().to_string())))
            .transpose()?;
        let norm = self.model.normalise(&other, &source)?;
        let frames = read_frames(&self.model, norm.positions(), face.as_deref());
        let pca = &self.model.regions[r];
        let k = pca.dims();
        let src = crate::metric::omv::lrc(std::slice::from_ref(pca), &frames, self.layout.len(), 1)
            .remove(0);
        let pins = warp::pins(
            self.raw.alignment.as_ref(),
            other.alignment.as_ref(),
            self.raw.duration(),
            other.duration(),
        );
        let (fps, last) = (self.raw.fps(), other.n_frames().saturating_sub(1));
        let mut out = Vec::with_capacity(self.n_frames() * k);
        for f in 0..self.n_frames() {
            let at = (warp::warp(&pins, f as f64 / fps) * other.fps()).clamp(0.0, last as f64);
            let (lo, frac) = (at.floor() as usize, at.fract());
            let hi = (lo + 1).min(last);
            out.extend((0..k).map(|c| src[lo * k + c] * (1.0 - frac) + src[hi * k + c] * frac));
        }
        Ok(out)
    }
}

fn clamp(p: EmotionScores) -> EmotionScores {
    EmotionScores::from_array(p.to_array().map(|v| v.clamp(0.0, 10.0)))
}

/// Normalised frames as the model reads them (FacePEM+: against the neutral face).
fn read_frames(model: &FacePem, frames: &[f64], neutral: Option<&[[f64; 3]]>) -> Vec<f64> {
    match model.features {
        Features::Paper => frames.to_vec(),
        Features::Plus => {
            let neutral = neutral.unwrap_or(&model.neutral_face);
            relative_frames(frames, neutral, &model.neutral_face)
        }
    }
}

/// Per frame, the linear part of the map from the normalised face back to
/// the recorded one (a similarity per frame: head pose, then alignment).
fn frame_maps(raw: &Take, norm: &Take, columns: &[usize]) -> Vec<Matrix3<f64>> {
    let mut maps = Vec::with_capacity(raw.n_frames());
    let mut last = None;
    for f in 0..raw.n_frames() {
        let (src, dst): (Vec<[f64; 3]>, Vec<[f64; 3]>) = columns
            .iter()
            .enumerate()
            .filter(|&(_, &c)| raw.is_valid(f, c))
            .map(|(j, &c)| (norm.point(f, j), raw.point(f, c)))
            .unzip();
        let map = fit_horn(&src, &dst)
            .map(|h| h.rotation * h.scale)
            .or(last)
            .unwrap_or_else(Matrix3::identity);
        last = Some(map);
        maps.push(map);
    }
    maps
}
