//! The emotion cost `EC(s, Emo)` of a motion subsequence `s` for a target
//! emotion, one type per rule behind one trait:
//!
//! * [`LabelCost`], Eq. 7: `EC = C · (1 − Same(Emo, EmoLabel(s)))` — the 0/1
//!   rule of \[DN06, DN08\] on the recorded take's intended label;
//! * [`FacePemCost`], Eq. 8: `EC = C · (1 − CalcEmo(s)[Emo])` — FacePEM's POV of
//!   the subsequence, normalised to 0–1.
//!
//! ```
//! use facepem::synth::cost::{EmotionCost, FacePemCost, LabelCost, NodeEmotion};
//! use facepem::take::Emotion;
//! let node = NodeEmotion { label: Emotion::Happy, pov: [4.0, 1.0, 0.5] };
//! assert_eq!(LabelCost { c: 2.0 }.cost(&node, Emotion::Happy), 0.0);
//! assert!((FacePemCost { c: 2.0 }.cost(&node, Emotion::Happy) - 1.2).abs() < 1e-12);
//! ```

use crate::take::Emotion;

/// What the emotion costs know of a motion node: its take's intended label
/// and its cached FacePEM POV (happy, angry, sad; 0–10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeEmotion {
    pub label: Emotion,
    pub pov: [f64; 3],
}

/// An emotion cost rule; a new rule is one new type implementing this.
pub trait EmotionCost: Sync {
    fn name(&self) -> &'static str;
    fn cost(&self, node: &NodeEmotion, target: Emotion) -> f64;
}

/// Eq. 7: the 0/1 label rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelCost {
    pub c: f64,
}

impl EmotionCost for LabelCost {
    fn name(&self) -> &'static str {
        "label"
    }

    fn cost(&self, node: &NodeEmotion, target: Emotion) -> f64 {
        self.c * if node.label == target { 0.0 } else { 1.0 }
    }
}

/// Eq. 8: the FacePEM rule, `CalcEmo(s)[Emo]` = POV component / 10.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FacePemCost {
    pub c: f64,
}

impl EmotionCost for FacePemCost {
    fn name(&self) -> &'static str {
        "facepem"
    }

    fn cost(&self, node: &NodeEmotion, target: Emotion) -> f64 {
        self.c * (1.0 - (node.pov[target as usize] / 10.0).clamp(0.0, 1.0))
    }
}

/// The emotion costs by name (`label`, `facepem`), with constant `c`.
pub fn by_name(name: &str, c: f64) -> Option<Box<dyn EmotionCost>> {
    match name {
        "label" => Some(Box::new(LabelCost { c })),
        "facepem" => Some(Box::new(FacePemCost { c })),
        _ => None,
    }
}

/// The names [`by_name`] knows.
pub const NAMES: [&str; 2] = ["label", "facepem"];
