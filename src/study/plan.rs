//! The plan of a comparative study (Section 5.3): what to say or which take
//! to show, × target emotions × conditions, and how many participants.
//!
//! A plan (`facepem-study-plan` version 1) is expanded, item by item, emotion
//! by emotion, condition by condition, into the study's clips ([`Plan::clips`]).
//! Conditions: `label` (Eq. 7) and `facepem` (Eq. 8) synthesise the item's
//! text or transcript; `recorded` shows the item's take as captured;
//! `{"name", "ops"}` shows the take edited by an operation list of
//! `facepem edit`. Paths are relative to the plan's folder; a take
//! `corpus:ID` is the take ID of the corpus the clips are synthesised from,
//! read against its actor's neutral take ([`Plan::resolve_corpus`]).
//!
//! ```
//! use facepem::study::plan::Plan;
//! let plan = Plan::from_json(br#"{"format": "facepem-study-plan", "version": 1, "seed": 1,
//!   "participants": 4, "items": [{"application": "synthesis", "text": "Hello there.",
//!   "emotions": ["happy", "sad"], "conditions": ["label", "facepem"]}]}"#, "plan").unwrap();
//! assert_eq!(plan.clips().len(), 4);
//! assert!(Plan::from_json(br#"{"format": "facepem-study-plan", "version": 1, "seed": 1,
//!   "participants": 4, "items": [{"application": "synthesis", "text": "Hi.",
//!   "emotions": ["happy"], "conditions": ["label", "label"]}]}"#, "plan").is_err());
//! ```

use crate::emotion::Emotion;
use crate::error::{Error, Result};
use crate::synth::cost::CostRule;
use serde::Deserialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

pub const PLAN_FORMAT: &str = "facepem-study-plan";
pub const PLAN_VERSION: u64 = 1;
/// More participants than any lab study has; a typo beyond it is refused.
pub const MAX_PARTICIPANTS: usize = 10_000;

/// A checked study plan with its paths resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// xxh3 of the plan's bytes: shards of one plan carry the same.
    pub checksum: String,
    pub seed: u64,
    pub participants: usize,
    pub items: Vec<Item>,
}

/// One stimulus source and the conditions it is shown in.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// `synthesis`, `editing` or another name the analysis groups by.
    pub application: String,
    pub text: Option<String>,
    pub transcript: Option<PathBuf>,
    /// A WAV of the utterance, played with synthesised clips.
    pub audio: Option<PathBuf>,
    pub take: Option<PathBuf>,
    /// The actor's neutral take, read against by the editor's cue.
    pub neutral: Option<PathBuf>,
    pub emotions: Vec<Emotion>,
    pub conditions: Vec<Condition>,
}

/// How a clip of an item is made.
#[derive(Debug, Clone, PartialEq)]
pub enum Condition {
    /// Synthesised with an emotion cost (Eq. 7 or Eq. 8).
    Synth(CostRule),
    /// The item's take as recorded.
    Recorded,
    /// The item's take edited by an operation list.
    Edited { name: String, ops: PathBuf },
}

impl Condition {
    pub fn name(&self) -> &str {
        match self {
            Condition::Synth(CostRule::Label) => "label",
            Condition::Synth(CostRule::Facepem) => "facepem",
            Condition::Recorded => "recorded",
            Condition::Edited { name, .. } => name,
        }
    }
}

/// One clip of the study, before it is made.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedClip {
    /// The item's index: clips of one item and emotion are compared.
    pub item: usize,
    pub emotion: Emotion,
    pub condition: usize,
}

impl Plan {
    pub fn load(path: &Path) -> Result<Plan> {
        let bytes = crate::input::read_limited(path, crate::input::MAX_DATA_BYTES)?;
        let plan = Plan::from_json(&bytes, &path.display().to_string())?;
        Ok(plan.relative_to(path.parent().unwrap_or(Path::new("."))))
    }

    /// Parses and checks a plan (`source` names it in messages).
    pub fn from_json(bytes: &[u8], source: &str) -> Result<Plan> {
        let bad = |msg: String| Error::invalid(format!("{source}: {msg}"));
        let value: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?;
        let found = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
        let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
        crate::error::check_format(found, version, PLAN_FORMAT, PLAN_VERSION).map_err(bad)?;
        let raw: RawPlan = serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
        if !(1..=MAX_PARTICIPANTS).contains(&raw.participants) {
            return Err(bad(format!(
                "participants must be 1 to {MAX_PARTICIPANTS}, not {}",
                raw.participants
            )));
        }
        if raw.items.is_empty() {
            return Err(bad("the plan has no items".into()));
        }
        let items = raw
            .items
            .into_iter()
            .enumerate()
            .map(|(i, it)| it.check().map_err(|m| bad(format!("item {}: {m}", i + 1))))
            .collect::<Result<Vec<_>>>()?;
        Ok(Plan {
            checksum: format!("{:016x}", xxhash_rust::xxh3::xxh3_64(bytes)),
            seed: raw.seed,
            participants: raw.participants,
            items,
        })
    }

    /// The plan with relative paths taken from `base`.
    pub fn relative_to(mut self, base: &Path) -> Plan {
        for it in &mut self.items {
            for p in [
                &mut it.transcript,
                &mut it.audio,
                &mut it.take,
                &mut it.neutral,
            ]
            .into_iter()
            .flatten()
            .filter(|p| corpus_id(p).is_none())
            {
                *p = base.join(&*p);
            }
            for c in &mut it.conditions {
                if let Condition::Edited { ops, .. } = c {
                    *ops = base.join(&*ops);
                }
            }
        }
        self
    }

    /// Replaces each `corpus:ID` take by the corpus's file, its neutral take
    /// (unless the item names one) by the actor's.
    pub fn resolve_corpus(&mut self, corpus: &crate::corpus::Corpus) -> Result<()> {
        for it in &mut self.items {
            let Some(id) = it.take.as_deref().and_then(corpus_id) else {
                continue;
            };
            let m = &corpus.manifest;
            let e = m.takes.iter().find(|t| t.id == id).ok_or_else(|| {
                Error::invalid(format!(
                    "take corpus:{id}: the corpus {} has no take {id}",
                    corpus.dir.display()
                ))
            })?;
            if it.neutral.is_none() {
                it.neutral = m
                    .neutral
                    .iter()
                    .find(|n| n.actor == e.actor)
                    .map(|n| corpus.dir.join(&n.file));
            }
            it.take = Some(corpus.dir.join(&e.file));
        }
        Ok(())
    }

    /// Whether a take is a `corpus:ID` not yet resolved.
    pub fn names_corpus_takes(&self) -> bool {
        self.items
            .iter()
            .any(|i| i.take.as_deref().and_then(corpus_id).is_some())
    }

    /// Every clip: item by item, emotion by emotion, condition by condition.
    pub fn clips(&self) -> Vec<PlannedClip> {
        let mut out = Vec::new();
        for (i, it) in self.items.iter().enumerate() {
            for &emotion in &it.emotions {
                for condition in 0..it.conditions.len() {
                    out.push(PlannedClip {
                        item: i,
                        emotion,
                        condition,
                    });
                }
            }
        }
        out
    }
}

/// `ID` of a `corpus:ID` take.
fn corpus_id(p: &Path) -> Option<&str> {
    p.to_str()?.strip_prefix("corpus:")
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlan {
    #[allow(dead_code)]
    format: String,
    #[allow(dead_code)]
    version: u64,
    seed: u64,
    participants: usize,
    items: Vec<RawItem>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawItem {
    application: String,
    text: Option<String>,
    transcript: Option<PathBuf>,
    audio: Option<PathBuf>,
    take: Option<PathBuf>,
    neutral: Option<PathBuf>,
    emotions: Vec<Emotion>,
    conditions: Vec<RawCondition>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawCondition {
    Named(String),
    Edit { name: String, ops: PathBuf },
}

impl RawItem {
    fn check(self) -> std::result::Result<Item, String> {
        let application = self.application.trim().to_string();
        if application.is_empty() || application.len() > 64 {
            return Err("\"application\" must be a name of 1 to 64 characters".into());
        }
        if self.text.is_some() && self.transcript.is_some() {
            return Err("give \"text\" or \"transcript\", not both".into());
        }
        if self.emotions.is_empty() {
            return Err("no target emotions".into());
        }
        let unique: BTreeSet<_> = self.emotions.iter().map(|e| e.name()).collect();
        if unique.len() != self.emotions.len() {
            return Err("an emotion is listed twice".into());
        }
        if self.conditions.is_empty() {
            return Err("no conditions".into());
        }
        let says = self.text.is_some() || self.transcript.is_some();
        let conditions = self
            .conditions
            .into_iter()
            .map(|c| match c {
                RawCondition::Named(n) => match n.as_str() {
                    "label" | "facepem" if !says => {
                        Err(format!("condition '{n}' needs a \"text\" or \"transcript\""))
                    }
                    "label" => Ok(Condition::Synth(CostRule::Label)),
                    "facepem" => Ok(Condition::Synth(CostRule::Facepem)),
                    "recorded" => Ok(Condition::Recorded),
                    other => Err(format!(
                        "unknown condition '{other}' (label, facepem, recorded or {{\"name\", \"ops\"}})"
                    )),
                },
                RawCondition::Edit { name, ops } => {
                    let ok = !name.is_empty()
                        && name.len() <= 64
                        && name
                            .chars()
                            .all(|c| c.is_ascii_alphanumeric() || "-_".contains(c));
                    match ok {
                        true => Ok(Condition::Edited { name, ops }),
                        false => Err(format!(
                            "condition name '{name}': 1 to 64 letters, digits, '-' or '_'"
                        )),
                    }
                }
            })
            .collect::<std::result::Result<Vec<_>, String>>()?;
        let names: BTreeSet<&str> = conditions.iter().map(|c| c.name()).collect();
        if names.len() != conditions.len() {
            return Err("a condition is listed twice".into());
        }
        let shows_take = conditions
            .iter()
            .any(|c| matches!(c, Condition::Recorded | Condition::Edited { .. }));
        if shows_take && self.take.is_none() {
            return Err("conditions 'recorded' and edits need a \"take\"".into());
        }
        if shows_take && self.emotions.len() > 1 {
            return Err("a take is one clip per condition: give it one target emotion".into());
        }
        if self.audio.is_some() && self.transcript.is_none() {
            return Err("\"audio\" needs the \"transcript\" it was aligned with".into());
        }
        Ok(Item {
            application,
            text: self.text,
            transcript: self.transcript,
            audio: self.audio,
            take: self.take,
            neutral: self.neutral,
            emotions: self.emotions,
            conditions,
        })
    }
}
