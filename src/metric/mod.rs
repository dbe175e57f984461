//! FacePEM, the perceptual metric of Section 4: region PCA (4.2.2), one LDS
//! per emotion and region (4.2.3, Eq. 2), the 18 closeness values of Eq. 3–4
//! forming the OMV, and a regression from the OMV to the POV (4.3) that says
//! which emotion a viewer would see and how strongly.
//!
//! A [`FacePem`] is trained by [`train::train`] and persisted as versioned JSON
//! (`facepem-model` version 1). It scores any take of its layout and frame
//! rate: the take is first normalised by [`normalise_take`], the same routine
//! the training takes went through (head motion removed, short gaps filled,
//! aligned to the model's reference face by Horn's method on the head-band and
//! nose markers), then projected and compared with the LDSs (three per region, 18 on the paper's six). [`FacePem::score_frames`] scores a
//! slice of already normalised frames without copying it, for callers (the
//! synthesis) that score many subsequences.

pub mod features;
pub mod omv;
pub mod plot;
pub mod regress;
pub mod split;
pub mod takes;
pub mod train;

use crate::emotion::{Emotion, EmotionScores};
use crate::error::{Error, Result};
use crate::layout::MarkerLayout;
use crate::lds::Lds;
use crate::preprocess::{GapPolicy, fill_gaps, fit_horn, reference_pose, remove_head_motion};
use crate::regions::RegionPca;
use crate::take::Take;
use features::{Features, StaticRegion};
use omv::Closeness;
use regress::{Regressor, Scaler};
use serde::{Deserialize, Serialize};
use std::path::Path;
use xxhash_rust::xxh3::xxh3_64;

pub const MODEL_FORMAT: &str = "facepem-model";
pub const MODEL_VERSION: u64 = 3;

/// Where a model came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub corpus: String,
    pub synthetic: bool,
    pub train_takes: Vec<String>,
    pub test_takes: Vec<String>,
}

/// A trained FacePEM.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FacePem {
    pub format: String,
    pub version: u64,
    pub layout: String,
    /// The layout itself, where it is not built in (an imported corpus's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout_spec: Option<crate::layout::LayoutSpec>,
    /// The layout's marker names: a model only scores takes of this layout.
    pub markers: Vec<String>,
    /// Frame rate of the training takes; the LDS step is in these frames.
    pub fps: f64,
    /// Mean positions (layout order) of the reference face the training takes were aligned to.
    pub reference_face: Vec<[f64; 3]>,
    pub regions: Vec<RegionPca>,
    /// `lds[e * regions + r]` for emotion `e` (happy, angry, sad) and region `r`.
    pub lds: Vec<Lds>,
    pub closeness: Closeness,
    /// What the regression reads ([`features`]).
    pub features: Features,
    /// FacePEM+: the neutral face motion is moved onto, from its actor's own
    /// neutral face, before it is read (the reference actor's).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub neutral_face: Vec<[f64; 3]>,
    /// FacePEM+: the static model of each region.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub statics: Vec<StaticRegion>,
    pub scaler: Scaler,
    pub regressor: Regressor,
    pub provenance: Provenance,
    /// `xxh3-HASH` of the file's content without this field; written by
    /// [`FacePem::to_json`], checked and cleared on load (empty in memory).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub checksum: String,
}

/// What FacePEM says of one motion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Score {
    /// Predicted POV, 0–10.
    pub pov: EmotionScores,
    /// The largest component, and its value.
    pub emotion: Emotion,
    pub scale: f64,
    /// The features read: the OMV first (3 per region: 18 on the paper's
    /// six), then FacePEM+'s static closeness (as many).
    pub omv: Vec<f64>,
    /// How many regions the model reads.
    #[serde(skip)]
    pub regions: usize,
}

impl Score {
    fn new(pov: EmotionScores, omv: Vec<f64>, regions: usize) -> Score {
        let (emotion, scale) = pov.strongest();
        Score {
            pov,
            emotion,
            scale,
            omv,
            regions,
        }
    }

    /// Closeness of region `r` (the model's order) to each emotion's LDS.
    pub fn region(&self, r: usize) -> EmotionScores {
        EmotionScores::from_array([0, 1, 2].map(|e| self.omv[e * self.regions + r]))
    }
}

/// No number in a trained model comes near this (coordinates are mm, the
/// largest values are LDS sample counts); beyond it a value was tampered with.
const MAX_MAGNITUDE: f64 = 1e9;

/// The path of the first number in `v` beyond `limit` in magnitude.
fn out_of_range(v: &serde_json::Value, path: &str, limit: f64) -> Option<String> {
    use serde_json::Value;
    match v {
        Value::Number(n) => {
            (!n.as_f64().is_some_and(|x| x.abs() <= limit)).then(|| path.to_string())
        }
        Value::Array(a) => a.iter().find_map(|x| out_of_range(x, path, limit)),
        Value::Object(o) => o
            .iter()
            .find_map(|(k, x)| out_of_range(x, &format!("{path}.{k}"), limit)),
        _ => None,
    }
}

/// The model shipped in `models/facepem.json`, embedded in the build.
const SHIPPED: &str = include_str!("../../models/facepem.json");

impl FacePem {
    /// The shipped model (trained on the default virtual-actor corpus, seed 1).
    pub fn shipped() -> Result<FacePem> {
        let mut model: FacePem = serde_json::from_str(SHIPPED)
            .map_err(|e| Error::Internal(format!("the embedded model: {e}")))?;
        // Its checksum and value ranges are checked by a unit test, not on
        // every run: they cost more than a tenth of a synthesis.
        model.checksum.clear();
        crate::error::check_format(&model.format, model.version, MODEL_FORMAT, MODEL_VERSION)
            .and_then(|()| model.validate())
            .map_err(|e| Error::Internal(format!("the embedded model: {e}")))?;
        Ok(model)
    }

    pub fn load(path: &Path) -> Result<FacePem> {
        let bytes = crate::input::read_limited(path, crate::input::MAX_DATA_BYTES)?;
        FacePem::from_json(&bytes).map_err(|msg| Error::Parse {
            path: path.to_path_buf(),
            pos: "file".into(),
            msg,
        })
    }

    /// A model from a file's bytes, checked as [`FacePem::load`] checks it.
    pub fn from_json(bytes: &[u8]) -> std::result::Result<FacePem, String> {
        let value: serde_json::Value = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
        let found = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
        let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
        crate::error::check_format(found, version, MODEL_FORMAT, MODEL_VERSION)?;
        let mut model: FacePem = serde_json::from_value(value).map_err(|e| e.to_string())?;
        model.check_integrity()?;
        Ok(model)
    }

    /// The model's JSON with its checksum (one line).
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let mut v = self.body()?;
        let sum = format!(",\"checksum\":\"xxh3-{:016x}\"}}\n", xxh3_64(&v));
        v.pop(); // the closing brace, written again after the checksum
        v.extend_from_slice(sum.as_bytes());
        Ok(v)
    }

    /// The JSON of everything but the checksum.
    fn body(&self) -> Result<Vec<u8>> {
        let unsummed = FacePem {
            checksum: String::new(),
            ..self.clone()
        };
        serde_json::to_vec(&unsummed).map_err(|e| Error::Internal(e.to_string()))
    }

    /// Checks the checksum of a loaded model (then clears it), the shapes
    /// it must have, and the ranges a trained model's values stay in.
    fn check_integrity(&mut self) -> std::result::Result<(), String> {
        let want = std::mem::take(&mut self.checksum);
        let want = want
            .strip_prefix("xxh3-")
            .and_then(|h| u64::from_str_radix(h, 16).ok())
            .ok_or("the model has no checksum")?;
        let body = self.body().map_err(|e| e.to_string())?;
        let have = xxh3_64(&body);
        if have != want {
            return Err(format!(
                "damaged: its content does not match its checksum (xxh3 {have:016x}, recorded {want:016x})"
            ));
        }
        let value: serde_json::Value = serde_json::from_slice(&body).map_err(|e| e.to_string())?;
        if let Some(path) = out_of_range(&value, "", MAX_MAGNITUDE) {
            return Err(format!(
                "malformed model: {path} exceeds {MAX_MAGNITUDE:e} in magnitude"
            ));
        }
        self.validate()
    }

    /// False for a motion basis fitted without viewer ratings
    /// ([`train::fit_basis`]), which predicts no POV.
    pub fn is_rated(&self) -> bool {
        self.regressor != Regressor::Unrated
    }

    /// The layout the model reads: its own copy, or the built-in one it names.
    pub fn layout(&self) -> Result<std::borrow::Cow<'static, MarkerLayout>> {
        match &self.layout_spec {
            Some(spec) => MarkerLayout::from_spec(spec)
                .map(std::borrow::Cow::Owned)
                .map_err(|m| Error::invalid(format!("the model's layout: {m}"))),
            None => MarkerLayout::builtin(&self.layout).map(std::borrow::Cow::Borrowed),
        }
    }

    /// Normalises a raw take exactly as the training takes were ([`normalise_take`]).
    pub fn normalise(&self, take: &Take, source: &str) -> Result<Take> {
        let layout = self.layout()?;
        bind(take, &layout, source)?; // the layout first: it is the more basic mismatch
        if (take.fps() - self.fps).abs() > 1e-6 * self.fps {
            return Err(Error::invalid(format!(
                "{source}: recorded at {} fps, but this model was trained at {} fps (its LDS steps are in those frames)",
                take.fps(),
                self.fps
            )));
        }
        normalise_take(take, &layout, &self.reference_face, source)
    }

    /// [`normalise`](Self::normalise) for a take with gaps longer than the
    /// 0.25 s limit (a tracker that lost the face, damaged video): they are
    /// bridged first (held at the take's ends, cubic inside) and returned as
    /// a mask of frames that hold no recorded motion.
    pub fn normalise_bridged(&self, take: &Take, source: &str) -> Result<(Take, Vec<bool>)> {
        let mask = long_gap_frames(take);
        if !mask.contains(&true) {
            return Ok((self.normalise(take, source)?, mask));
        }
        let mut bridged = take.clone();
        crate::preprocess::fill_gaps(
            &mut bridged,
            &crate::preprocess::GapPolicy {
                max_gap_s: f64::INFINITY,
                allow_long: false,
            },
            source,
        )?;
        Ok((self.normalise(&bridged, source)?, mask))
    }

    /// Checks the shapes of a loaded model, so that a damaged file is refused
    /// rather than scoring nonsense.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let m = self.markers.len();
        let ok = |c: bool, what: &str| {
            if c {
                Ok(())
            } else {
                Err(format!("malformed model: {what}"))
            }
        };
        ok(self.fps.is_finite() && self.fps > 0.0, "frame rate")?;
        ok(self.reference_face.len() == m, "reference face size")?;
        ok(!self.regions.is_empty(), "no region")?;
        for r in &self.regions {
            let d = 3 * r.markers.len();
            ok(
                r.markers.iter().all(|&j| j < m) && r.mean.len() == d,
                "region markers",
            )?;
            ok(
                !r.components.is_empty() && r.components.iter().all(|c| c.len() == d),
                "region components",
            )?;
        }
        ok(
            self.lds.len() == 3 * self.regions.len(),
            "three LDSs per region",
        )?;
        let step = self.lds[0].step;
        for (i, l) in self.lds.iter().enumerate() {
            let k = self.regions[i % self.regions.len()].dims();
            ok(
                l.dim == k && l.step == step && l.step >= 1 && l.order >= 1,
                "LDS dimensions",
            )?;
            ok(
                l.a.len() == l.order && l.a.iter().all(|a| a.len() == k * k),
                "LDS coefficients",
            )?;
            ok(l.b.len() == k && l.noise.len() == k * k, "LDS noise")?;
            let sigma = nalgebra::DMatrix::from_row_slice(k, k, &l.noise);
            ok(
                sigma.cholesky().is_some(),
                "LDS noise is not positive definite",
            )?;
        }
        let n = self.features.len(self.regions.iter().map(|r| r.dims()));
        ok(
            self.scaler.mean.len() == n && self.scaler.std.len() == n,
            "feature scaler",
        )?;
        ok(
            self.scaler.std.iter().all(|&s| s.is_finite() && s > 1e-12),
            "feature scales must be positive",
        )?;
        if self.features == Features::Plus {
            ok(self.neutral_face.len() == m, "neutral face size")?;
            ok(self.statics.len() == self.regions.len(), "static models")?;
            for (s, r) in self.statics.iter().zip(&self.regions) {
                let d = 2 * r.dims();
                ok(
                    s.means.len() == 3
                        && s.means.iter().all(|m| m.len() == d)
                        && s.precision.len() == d * d,
                    "static model shapes",
                )?;
            }
        }
        self.regressor.validate(n)
    }

    /// The features of normalised frames (layout order, frame-major) of an
    /// actor whose neutral face is `neutral` (FacePEM+ reads motion relative
    /// to it; without one, the model's own neutral face stands in, and a face
    /// unlike it is read less reliably). `None` when the motion is shorter
    /// than the LDS order.
    pub fn features_of(&self, frames: &[f64], neutral: Option<&[[f64; 3]]>) -> Option<Vec<f64>> {
        // A face of another layout cannot be read against (score_frames says so).
        if neutral.is_some_and(|n| n.len() != self.markers.len()) {
            return None;
        }
        let step = self.lds.first().map_or(1, |l| l.step);
        let lrc = match self.features {
            Features::Paper => omv::lrc(&self.regions, frames, self.markers.len(), step),
            Features::Plus => {
                let neutral = neutral.unwrap_or(&self.neutral_face);
                let moved = features::relative_frames(frames, neutral, &self.neutral_face);
                omv::lrc(&self.regions, &moved, self.markers.len(), step)
            }
        };
        self.features_of_lrc(&lrc)
    }

    /// The features from each region's LRC, sampled at the LDS step (and,
    /// for FacePEM+, of motion already moved onto the model's neutral face).
    pub fn features_of_lrc(&self, lrc: &[Vec<f64>]) -> Option<Vec<f64>> {
        self.reader().read(lrc)
    }

    /// What reads the model's features, region by region.
    pub fn reader(&self) -> features::FeatureReader<'_> {
        features::FeatureReader {
            lds: &self.lds,
            statics: &self.statics,
            regions: &self.regions,
            closeness: self.closeness,
            features: self.features,
        }
    }

    /// The regression's output for one feature vector, not clamped to 0–10
    /// (for searches that need its slope beyond the range).
    pub fn predict_unclamped(&self, features: &[f64]) -> Result<EmotionScores> {
        let x = self.scaler.apply(features);
        let p = self.regressor.predict(std::slice::from_ref(&x))?;
        Ok(EmotionScores::from_array(p[0]))
    }

    /// The neutral face of an actor from a raw neutral take: the mean of its
    /// frames, normalised as every take is.
    pub fn neutral_face_of(&self, neutral: &Take, source: &str) -> Result<Vec<[f64; 3]>> {
        let t = self.normalise(neutral, source)?;
        let all: Vec<usize> = (0..t.n_markers()).collect();
        crate::preprocess::mean_positions(&[&t], &all)
            .ok_or_else(|| Error::invalid(format!("{source}: a marker is never present")))
    }

    /// POVs for many feature vectors at once.
    pub fn predict(&self, omvs: &[Vec<f64>]) -> Result<Vec<EmotionScores>> {
        let x: Vec<Vec<f64>> = omvs.iter().map(|o| self.scaler.apply(o)).collect();
        Ok(self
            .regressor
            .predict(&x)?
            .into_iter()
            .map(|p| EmotionScores::from_array(p.map(|v| v.clamp(0.0, 10.0))))
            .collect())
    }

    /// Scores normalised frames of an actor with neutral face `neutral` (see [`FacePem::features_of`]).
    pub fn score_frames(&self, frames: &[f64], neutral: Option<&[[f64; 3]]>) -> Result<Score> {
        if let Some(n) = neutral.filter(|n| n.len() != self.markers.len()) {
            return Err(Error::invalid(format!(
                "the neutral face has {} markers; this model reads {}",
                n.len(),
                self.markers.len()
            )));
        }
        let omv = self.features_of(frames, neutral).ok_or_else(|| {
            Error::invalid("the motion is too short to score (fewer frames than the LDS order)")
        })?;
        let pov = self.predict(std::slice::from_ref(&omv))?[0];
        Ok(Score::new(pov, omv, self.regions.len()))
    }

    /// Normalises and scores a raw take, read against the actor's raw
    /// neutral take where one is given.
    pub fn score_take(&self, take: &Take, neutral: Option<&Take>, source: &str) -> Result<Score> {
        let t = self.normalise(take, source)?;
        let face = neutral
            .map(|n| self.neutral_face_of(n, &format!("{source} (neutral take)")))
            .transpose()?;
        self.score_frames(t.positions(), face.as_deref())
    }
}

/// The take's markers in layout order, or a clear error for another layout.
fn bind(take: &Take, layout: &MarkerLayout, source: &str) -> Result<Take> {
    let order: Option<Vec<usize>> = layout
        .markers
        .iter()
        .map(|m| take.marker_index(&m.name))
        .collect();
    match order {
        Some(order) if take.n_markers() == layout.len() => Ok(take.select_markers(&order)),
        _ => Err(Error::invalid(format!(
            "{source}: its {} markers are not those of layout '{}' ({} markers) that this model was trained on",
            take.n_markers(),
            layout.name,
            layout.len()
        ))),
    }
}

/// Per frame, whether some marker is missing there in a run longer than the
/// 0.25 s that normalisation bridges.
pub fn long_gap_frames(take: &Take) -> Vec<bool> {
    let limit =
        (crate::preprocess::GapPolicy::default().max_gap_s * take.fps() + 1e-9).floor() as usize;
    let mut mask = vec![false; take.n_frames()];
    for j in 0..take.n_markers() {
        for (start, end) in crate::preprocess::runs_missing(take, j) {
            if end - start > limit {
                mask[start..end].iter_mut().for_each(|m| *m = true);
            }
        }
    }
    mask
}

/// Head motion removed (onto the take's own first complete head pose; left
/// in where the layout has no head markers) and gaps up to 0.25 s filled.
pub fn stabilise_take(take: &Take, layout: &MarkerLayout, source: &str) -> Result<Take> {
    let mut t = bind(take, layout, source)?;
    if layout.has_head() {
        let pose = reference_pose(&t, &layout.head_reference).ok_or_else(|| {
            Error::invalid(format!("{source}: no frame has all head markers present"))
        })?;
        remove_head_motion(&mut t, &layout.head_reference, &pose);
    }
    fill_gaps(
        &mut t,
        &GapPolicy {
            allow_long: true,
            ..GapPolicy::default()
        },
        source,
    )?;
    Ok(t)
}

/// The one normalisation of FacePEM, for training and scoring alike: the
/// take stabilised, then moved by Horn's similarity \[HHN88\] onto
/// `reference_face`, fitted on the markers that expression does not move
/// (head band and nose; [`MarkerLayout::stable_markers`]), so that an expressive take is not "aligned away".
pub fn normalise_take(
    take: &Take,
    layout: &MarkerLayout,
    reference_face: &[[f64; 3]],
    source: &str,
) -> Result<Take> {
    let mut t = stabilise_take(take, layout, source)?;
    let stable = layout.stable_markers();
    let src = crate::preprocess::mean_positions(&[&t], &stable).ok_or_else(|| {
        Error::invalid(format!(
            "{source}: a marker the face is aligned on is never present"
        ))
    })?;
    let dst: Vec<[f64; 3]> = stable.iter().map(|&j| reference_face[j]).collect();
    let h = fit_horn(&src, &dst)
        .ok_or_else(|| Error::invalid(format!("{source}: the face is degenerate")))?;
    t.map_points(|_, p| h.apply(p));
    if t.n_missing() > 0 {
        return Err(Error::invalid(format!(
            "{source}: {} samples are missing for longer than 0.25 s; FacePEM needs complete motion (fill them with `facepem preprocess --max-gap`, or leave the take out)",
            t.n_missing()
        )));
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `shipped` skips the checks a loaded model gets; this is where the
    /// embedded bytes get them.
    #[test]
    fn the_embedded_model_passes_every_check_of_a_loaded_one() {
        let checked = FacePem::from_json(SHIPPED.as_bytes()).expect("the embedded model checks");
        assert_eq!(FacePem::shipped().unwrap(), checked);
        let mut damaged = SHIPPED.replacen("\"std\":[", "\"std\":[1e300,", 1);
        assert!(FacePem::from_json(damaged.as_bytes()).is_err());
        let sum = &SHIPPED[SHIPPED.find("xxh3-").unwrap()..][..21];
        damaged = SHIPPED.replacen(sum, "xxh3-0123456789abcdef", 1);
        assert!(FacePem::from_json(damaged.as_bytes()).is_err());
    }
}
