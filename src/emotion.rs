//! The paper's three emotions, and one value per emotion — a POV's
//! components, a regression's outputs, per-emotion figures — as one type.
//!
//! ```
//! use facepem::emotion::{Emotion, EmotionScores};
//! let mut pov = EmotionScores::new(6.5, 1.0, 0.5);
//! pov[Emotion::Sad] += 1.0;
//! assert_eq!(pov[Emotion::Sad], 1.5);
//! assert_eq!(pov.strongest(), (Emotion::Happy, 6.5));
//! assert_eq!(serde_json::to_string(&pov).unwrap(), r#"{"happy":6.5,"angry":1.0,"sad":1.5}"#);
//! ```

use serde::{Deserialize, Serialize};

/// The three emotions of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Emotion {
    Happy,
    Angry,
    Sad,
}

impl Emotion {
    pub const ALL: [Emotion; 3] = [Emotion::Happy, Emotion::Angry, Emotion::Sad];

    pub fn name(self) -> &'static str {
        match self {
            Emotion::Happy => "happy",
            Emotion::Angry => "angry",
            Emotion::Sad => "sad",
        }
    }

    pub fn parse(s: &str) -> Option<Emotion> {
        Self::ALL
            .into_iter()
            .find(|e| e.name().eq_ignore_ascii_case(s.trim()))
    }

    /// Position in [`Emotion::ALL`], for flat tables.
    pub fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for Emotion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One value per emotion (happy, angry, sad): a POV's emotion components
/// (0–10), FacePEM's prediction, a figure per emotion.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EmotionScores {
    pub happy: f64,
    pub angry: f64,
    pub sad: f64,
}

impl EmotionScores {
    pub const fn new(happy: f64, angry: f64, sad: f64) -> EmotionScores {
        EmotionScores { happy, angry, sad }
    }

    /// From values in the order of [`Emotion::ALL`].
    pub fn from_array(v: [f64; 3]) -> EmotionScores {
        EmotionScores::new(v[0], v[1], v[2])
    }

    /// The values in the order of [`Emotion::ALL`].
    pub fn to_array(self) -> [f64; 3] {
        [self.happy, self.angry, self.sad]
    }

    /// Each value mapped by `f`.
    pub fn map(self, f: impl Fn(f64) -> f64) -> EmotionScores {
        EmotionScores::from_array(self.to_array().map(f))
    }

    /// The emotion with the largest value (the first on a tie), and the value.
    pub fn strongest(&self) -> (Emotion, f64) {
        Emotion::ALL.into_iter().map(|e| (e, self[e])).fold(
            (Emotion::Happy, f64::NEG_INFINITY),
            |b, x| {
                if x.1 > b.1 { x } else { b }
            },
        )
    }
}

impl std::ops::Index<Emotion> for EmotionScores {
    type Output = f64;
    fn index(&self, e: Emotion) -> &f64 {
        match e {
            Emotion::Happy => &self.happy,
            Emotion::Angry => &self.angry,
            Emotion::Sad => &self.sad,
        }
    }
}

impl std::ops::IndexMut<Emotion> for EmotionScores {
    fn index_mut(&mut self, e: Emotion) -> &mut f64 {
        match e {
            Emotion::Happy => &mut self.happy,
            Emotion::Angry => &mut self.angry,
            Emotion::Sad => &mut self.sad,
        }
    }
}

/// A take's intended emotion as a corpus labels it: one of the three, or
/// `None` for neutral speech (written `"neutral"`).
pub type Label = Option<Emotion>;

/// The name of a label (`neutral` for `None`).
pub fn label_name(label: Label) -> &'static str {
    label.map_or("neutral", Emotion::name)
}

/// The label of a name (`neutral`, or an emotion's name), any case.
pub fn parse_label(name: &str) -> Option<Label> {
    if name.eq_ignore_ascii_case("neutral") {
        Some(None)
    } else {
        Emotion::parse(&name.to_ascii_lowercase()).map(Some)
    }
}

/// Serde for a [`Label`]: `"happy"`, `"angry"`, `"sad"` or `"neutral"`.
pub mod label_serde {
    use super::{Emotion, Label};
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(label: &Label, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(super::label_name(*label))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Label, D::Error> {
        let name = String::deserialize(d)?;
        if name == "neutral" {
            return Ok(None);
        }
        Emotion::parse(&name).map(Some).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "emotion '{name}' is not happy, angry, sad or neutral"
            ))
        })
    }
}
