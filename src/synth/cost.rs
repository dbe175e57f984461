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
//! use facepem::emotion::EmotionScores;
//! let node = NodeEmotion { label: Some(Emotion::Happy), pov: EmotionScores::new(4.0, 1.0, 0.5) };
//! assert_eq!(LabelCost { c: 2.0 }.cost(&node, Emotion::Happy), 0.0);
//! assert!((FacePemCost { c: 2.0 }.cost(&node, Emotion::Happy) - 1.2).abs() < 1e-12);
//! ```

use crate::emotion::{Emotion, EmotionScores};

/// What the emotion costs know of a motion node: its take's intended label
/// (`None` for neutral speech) and its cached FacePEM POV (0–10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeEmotion {
    pub label: crate::emotion::Label,
    pub pov: EmotionScores,
}

/// An emotion cost rule; a new rule is one new type implementing this.
pub trait EmotionCost: Sync {
    fn name(&self) -> &'static str;
    fn cost(&self, node: &NodeEmotion, target: Emotion) -> f64;
    /// Whether the rule reads the nodes' POVs (a database built without
    /// viewer ratings has none).
    fn needs_pov(&self) -> bool {
        true
    }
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
        self.c * if node.label == Some(target) { 0.0 } else { 1.0 }
    }

    fn needs_pov(&self) -> bool {
        false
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
        self.c * (1.0 - (node.pov[target] / 10.0).clamp(0.0, 1.0))
    }
}

/// The emotion costs this crate has, by name.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum CostRule {
    /// Eq. 7, the 0/1 label rule.
    Label,
    /// Eq. 8, FacePEM's POV.
    #[default]
    Facepem,
}

impl CostRule {
    pub fn name(self) -> &'static str {
        match self {
            CostRule::Label => "label",
            CostRule::Facepem => "facepem",
        }
    }

    /// The rule of a name (`label`, `facepem`).
    pub fn from_name(name: &str) -> Option<CostRule> {
        [CostRule::Label, CostRule::Facepem]
            .into_iter()
            .find(|r| r.name() == name)
    }

    /// The rule with constant `c`.
    pub fn with_c(self, c: f64) -> Box<dyn EmotionCost> {
        match self {
            CostRule::Label => Box::new(LabelCost { c }),
            CostRule::Facepem => Box::new(FacePemCost { c }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{CostRule, EmotionCost, FacePemCost, LabelCost};

    /// A database built without viewer ratings holds no POVs: only the label
    /// rule may run on it (the synthesis refuses the others by this flag).
    #[test]
    fn only_the_facepem_rule_reads_povs() {
        assert!(FacePemCost { c: 1.0 }.needs_pov());
        assert!(!LabelCost { c: 1.0 }.needs_pov());
    }

    #[test]
    fn rules_are_found_by_their_names_only() {
        for r in [CostRule::Label, CostRule::Facepem] {
            assert_eq!(CostRule::from_name(r.name()), Some(r));
        }
        assert_eq!(CostRule::from_name("label"), Some(CostRule::Label));
        for bad in ["", "eq9", "Label ", "face"] {
            assert_eq!(CostRule::from_name(bad), None, "{bad}");
        }
    }
}
