//! The analysis of a comparative study (Section 5.3, Fig. 11): the POV of
//! every clip (Eq. 1), and per application and target emotion a one-way
//! ANOVA between the conditions of the per-response score — the
//! expressiveness a viewer gave when the emotion they perceived is the clip's
//! target emotion, else 0 (Eq. 1 before its average).
//!
//! The study's private key (`facepem-study-key` version 1) says which
//! condition, application and target emotion each blind clip id stands for.

use super::anova::{Anova, one_way};
use super::{Perceived, Pov, Rating, povs};
use crate::emotion::Emotion;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub const KEY_FORMAT: &str = "facepem-study-key";
pub const KEY_VERSION: u64 = 1;

/// What a blind clip id stands for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyClip {
    pub clip: String,
    /// `synthesis` or `editing`.
    pub application: String,
    /// `label`, `facepem`, `recorded` or an edit's name.
    pub condition: String,
    /// The target emotion.
    pub emotion: Emotion,
    /// The text, transcript or take the clip was made from.
    pub source: String,
}

/// The study's private key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyKey {
    pub format: String,
    pub version: u64,
    pub clips: Vec<KeyClip>,
}

impl StudyKey {
    pub fn load(path: &Path) -> Result<StudyKey> {
        let key: StudyKey = crate::error::read_versioned_json(path, KEY_FORMAT, KEY_VERSION)?;
        let bad = |msg: String| Error::Parse {
            path: path.to_path_buf(),
            pos: "file".into(),
            msg,
        };
        let mut seen = std::collections::BTreeSet::new();
        if let Some(c) = key.clips.iter().find(|c| !seen.insert(c.clip.as_str())) {
            return Err(bad(format!("clip {} is listed twice", c.clip)));
        }
        Ok(key)
    }
}

/// One comparison of Fig. 11: the conditions of one application and emotion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    pub application: String,
    pub emotion: Emotion,
    /// Mean score per condition.
    pub means: BTreeMap<String, f64>,
    /// Half-width of each mean's 95% confidence interval (Student's t).
    pub ci95: BTreeMap<String, f64>,
    /// Responses per condition.
    pub n: BTreeMap<String, usize>,
    pub f: f64,
    pub df: [usize; 2],
    pub p: f64,
    pub eta2: f64,
}

/// A clip's POV (Eq. 1) beside what it stands for.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClipPov {
    #[serde(flatten)]
    pub clip: KeyClip,
    pub pov: Pov,
    pub responses: usize,
}

/// The analysis of a study.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    pub anova: Vec<Comparison>,
    pub pov: Vec<ClipPov>,
}

/// Analyses `ratings` of the clips in `key`. Every rating must name a clip of
/// the key; a comparison needs two conditions with responses.
pub fn analyze(key: &StudyKey, ratings: &[Rating]) -> Result<Analysis> {
    let by_clip: BTreeMap<&str, &KeyClip> =
        key.clips.iter().map(|c| (c.clip.as_str(), c)).collect();
    if let Some(r) = ratings
        .iter()
        .find(|r| !by_clip.contains_key(r.clip.as_str()))
    {
        return Err(Error::invalid(format!(
            "a rating of clip {} (participant {}), which the study's key does not list",
            r.clip, r.participant
        )));
    }
    let pov = povs(ratings)
        .into_iter()
        .map(|(clip, pov)| ClipPov {
            clip: by_clip[clip.as_str()].clone(),
            pov,
            responses: ratings.iter().filter(|r| r.clip == clip).count(),
        })
        .collect();
    // (application, emotion) → condition → per-response scores.
    let mut scores: BTreeMap<(&str, Emotion), BTreeMap<&str, Vec<f64>>> = BTreeMap::new();
    for c in &key.clips {
        scores
            .entry((c.application.as_str(), c.emotion))
            .or_default()
            .entry(c.condition.as_str())
            .or_default();
    }
    for r in ratings {
        let c = by_clip[r.clip.as_str()];
        let hit = r.emotion == Perceived::from(c.emotion);
        if let Some(v) = scores
            .get_mut(&(c.application.as_str(), c.emotion))
            .and_then(|m| m.get_mut(c.condition.as_str()))
        {
            v.push(if hit { r.expressiveness as f64 } else { 0.0 });
        }
    }
    let mut anova = Vec::new();
    for ((application, emotion), by_condition) in &scores {
        let rated: Vec<(&str, &Vec<f64>)> = by_condition
            .iter()
            .filter(|(_, v)| !v.is_empty())
            .map(|(c, v)| (*c, v))
            .collect();
        if rated.len() < 2 {
            continue;
        }
        let groups: Vec<&[f64]> = rated.iter().map(|(_, v)| v.as_slice()).collect();
        let Anova {
            means,
            f,
            df,
            p,
            eta2,
        } = one_way(&groups)
            .map_err(|e| Error::invalid(format!("{application}, {emotion}: {e}")))?;
        anova.push(Comparison {
            application: application.to_string(),
            emotion: *emotion,
            means: rated
                .iter()
                .zip(&means)
                .map(|((c, _), m)| (c.to_string(), *m))
                .collect(),
            ci95: rated
                .iter()
                .map(|(c, v)| (c.to_string(), ci95(v)))
                .collect(),
            n: rated
                .iter()
                .map(|(c, v)| (c.to_string(), v.len()))
                .collect(),
            f,
            df,
            p,
            eta2,
        });
    }
    Ok(Analysis { anova, pov })
}

/// Half-width of the 95% confidence interval of a mean (0 for one value).
fn ci95(v: &[f64]) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    let n = v.len() as f64;
    if v.len() < 2 {
        return 0.0;
    }
    let m = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    StudentsT::new(0.0, 1.0, n - 1.0).map_or(f64::NAN, |t| t.inverse_cdf(0.975)) * sd / n.sqrt()
}
