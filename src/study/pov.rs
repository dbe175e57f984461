//! Perceptual Outcome Vectors, Eq. 1 of the paper:
//! `S_i^θ = (Σ_j δ_ij^θ · E_ij^θ) / N` — the expressiveness each viewer gave to
//! the emotion they chose, summed per emotion and divided by the number of
//! participants `N`.
//!
//! ```
//! use facepem::study::{Perceived, Rating, povs};
//! let r = |p: &str, e, x| Rating { participant: p.into(), clip: "c".into(), emotion: e, expressiveness: x };
//! let pov = &povs(&[r("a", Perceived::Happy, 9), r("b", Perceived::Happy, 7), r("c", Perceived::Na, 2)])[0].1;
//! assert!((pov.emotions.happy - 16.0 / 3.0).abs() < 1e-12 && (pov.na - 2.0 / 3.0).abs() < 1e-12);
//! ```

use super::{Perceived, Rating};
use crate::emotion::{Emotion, EmotionScores};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `(S^happy, S^angry, S^sad, S^n/a)` on the 0–10 scale.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pov {
    /// The emotion components (the FacePEM regression target, which drops N/A).
    #[serde(flatten)]
    pub emotions: EmotionScores,
    pub na: f64,
}

impl Pov {
    pub fn get(&self, e: Emotion) -> f64 {
        self.emotions[e]
    }

    /// The emotion with the largest component; `None` when no emotion
    /// component is positive or two share the maximum.
    pub fn dominant(&self) -> Option<Emotion> {
        let (e, max) = self.emotions.strongest();
        let ties = Emotion::ALL
            .iter()
            .filter(|&&x| self.emotions[x] == max)
            .count();
        (max > 0.0 && ties == 1).then_some(e)
    }

    fn slot(&mut self, p: Perceived) -> &mut f64 {
        match p {
            Perceived::Happy => &mut self.emotions.happy,
            Perceived::Angry => &mut self.emotions.angry,
            Perceived::Sad => &mut self.emotions.sad,
            Perceived::Na => &mut self.na,
        }
    }
}

/// POV per clip by Eq. 1, clips in sorted order. `N` is the number of
/// participants in the study (everyone in `ratings`): a participant who did
/// not rate a clip counts as choosing nothing for it.
pub fn povs(ratings: &[Rating]) -> Vec<(String, Pov)> {
    let participants: std::collections::BTreeSet<&str> =
        ratings.iter().map(|r| r.participant.as_str()).collect();
    let n = participants.len().max(1) as f64;
    let mut sums: BTreeMap<&str, Pov> = BTreeMap::new();
    for r in ratings {
        *sums.entry(r.clip.as_str()).or_default().slot(r.emotion) += r.expressiveness as f64;
    }
    sums.into_iter()
        .map(|(clip, p)| {
            (
                clip.to_string(),
                Pov {
                    emotions: p.emotions.map(|v| v / n),
                    na: p.na / n,
                },
            )
        })
        .collect()
}
