//! The operation list: the editing document (`facepem-edit-ops` version 1).
//! Applying it to the take it was made on reproduces the edited take exactly;
//! every edit is undone by dropping it from the list.
//!
//! ```
//! use facepem::edit::ops::{Op, OpList};
//! let list = OpList::from_json(br#"{"format": "facepem-edit-ops", "version": 1, "ops": [
//!     {"op": "scale", "region": "mouth", "factor": 1.3, "frames": [120, 360], "ease": 0.1}]}"#,
//!     "ops.json").unwrap();
//! assert!(matches!(&list.ops[0], Op::Scale { factor, .. } if *factor == 1.3));
//! ```

use crate::emotion::Emotion;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const OPS_FORMAT: &str = "facepem-edit-ops";
pub const OPS_VERSION: u64 = 1;

/// How a key-frame change spreads to the neighbouring frames \[LD07\].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Propagate {
    /// Fades out over `falloff` seconds either side (a raised cosine).
    #[default]
    Falloff,
    /// Follows the region's own similarity to the key frame: frames whose
    /// region shape is like the key frame's change as much (within `falloff`
    /// of it where given, else over the op's frames).
    Similarity,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// One edit. `frames` is the half-open range `[start, end)` it acts on (the
/// whole take when omitted), `ease` the seconds over which it fades in and
/// out at the range's ends inside the take; `frame` a key frame, `falloff`
/// seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "lowercase", deny_unknown_fields)]
pub enum Op {
    /// Raise (or, negative, lower) one POV component by `amount` (0–10 units)
    /// along the direction in LRC space that FacePEM reads as that emotion.
    Emotion {
        emotion: Emotion,
        amount: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        frames: Option<[usize; 2]>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ease: Option<f64>,
    },
    /// Scale a region's motion about its mean over the frames.
    Scale {
        region: String,
        factor: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        frames: Option<[usize; 2]>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ease: Option<f64>,
    },
    /// Offset (`delta`) or set (`value`) one component's weight at a key frame.
    Weight {
        region: String,
        component: usize,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        delta: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        value: Option<f64>,
        frame: usize,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        falloff: Option<f64>,
        #[serde(default, skip_serializing_if = "is_default")]
        propagate: Propagate,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        frames: Option<[usize; 2]>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ease: Option<f64>,
    },
    /// Move a marker by `by` (mm, the take's axes) at a key frame.
    Move {
        marker: String,
        by: [f64; 3],
        frame: usize,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        falloff: Option<f64>,
        #[serde(default, skip_serializing_if = "is_default")]
        propagate: Propagate,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        frames: Option<[usize; 2]>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ease: Option<f64>,
    },
    /// Copy a region's motion from another take of the layout, time-warped
    /// by the phoneme alignments when both takes have them.
    Copy {
        region: String,
        /// The other take; relative to the operation list's folder.
        from: PathBuf,
        /// Its phoneme alignment, when the take file does not carry one.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        alignment: Option<PathBuf>,
        /// Its actor's neutral take (FacePEM+ reads motion against it).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        neutral: Option<PathBuf>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        frames: Option<[usize; 2]>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ease: Option<f64>,
    },
}

/// Seconds of ease at a range's inner ends, when an op does not say.
pub const DEFAULT_EASE_S: f64 = 0.1;
/// Seconds of falloff about a key frame, when an op does not say.
pub const DEFAULT_FALLOFF_S: f64 = 0.2;

impl Op {
    pub fn name(&self) -> &'static str {
        match self {
            Op::Emotion { .. } => "emotion",
            Op::Scale { .. } => "scale",
            Op::Weight { .. } => "weight",
            Op::Move { .. } => "move",
            Op::Copy { .. } => "copy",
        }
    }

    pub fn frames(&self) -> Option<[usize; 2]> {
        match self {
            Op::Emotion { frames, .. }
            | Op::Scale { frames, .. }
            | Op::Weight { frames, .. }
            | Op::Move { frames, .. }
            | Op::Copy { frames, .. } => *frames,
        }
    }

    pub fn ease(&self) -> f64 {
        match self {
            Op::Emotion { ease, .. }
            | Op::Scale { ease, .. }
            | Op::Weight { ease, .. }
            | Op::Move { ease, .. }
            | Op::Copy { ease, .. } => ease.unwrap_or(DEFAULT_EASE_S),
        }
    }

    /// The op's paths made relative ones relative to `base`.
    pub fn resolved(&self, base: &Path) -> Op {
        let mut op = self.clone();
        if let Op::Copy {
            from,
            alignment,
            neutral,
            ..
        } = &mut op
        {
            let join = |p: &mut PathBuf| {
                if p.is_relative() {
                    *p = base.join(&*p);
                }
            };
            join(from);
            alignment.iter_mut().for_each(join);
            neutral.iter_mut().for_each(join);
        }
        op
    }

    /// Checks the op's numbers on their own (the take and model are checked
    /// when it is applied).
    pub fn check_values(&self) -> std::result::Result<(), String> {
        let finite = |x: f64, what: &str| {
            if x.is_finite() {
                Ok(())
            } else {
                Err(format!("{what} must be a finite number"))
            }
        };
        let seconds = |x: Option<f64>, what: &str| match x {
            Some(s) if !(s.is_finite() && (0.0..=60.0).contains(&s)) => {
                Err(format!("{what} must be 0 to 60 s, got {s}"))
            }
            _ => Ok(()),
        };
        if let Some([a, b]) = self.frames()
            && a >= b
        {
            return Err(format!(
                "frames [{a}, {b}] is empty (start must be before end)"
            ));
        }
        match self {
            Op::Emotion { amount, ease, .. } => {
                finite(*amount, "amount")?;
                if amount.abs() > 10.0 {
                    return Err(format!("amount must be -10 to 10 POV units, got {amount}"));
                }
                seconds(*ease, "ease")
            }
            Op::Scale { factor, ease, .. } => {
                if !(factor.is_finite() && (0.0..=10.0).contains(factor)) {
                    return Err(format!("factor must be 0 to 10, got {factor}"));
                }
                seconds(*ease, "ease")
            }
            Op::Weight {
                delta,
                value,
                falloff,
                ease,
                ..
            } => {
                let (w, what) = match (delta, value) {
                    (Some(d), None) => (*d, "delta"),
                    (None, Some(v)) => (*v, "value"),
                    _ => return Err("give exactly one of delta and value".into()),
                };
                finite(w, what)?;
                // A weight is mm of motion along a unit direction.
                if w.abs() > 1000.0 {
                    return Err(format!("{what} must be within 1000, got {w}"));
                }
                seconds(*falloff, "falloff")?;
                seconds(*ease, "ease")
            }
            Op::Move {
                by, falloff, ease, ..
            } => {
                by.iter().try_for_each(|&x| finite(x, "by"))?;
                if by.iter().any(|x| x.abs() > 1000.0) {
                    return Err("by must be within 1000 mm".into());
                }
                seconds(*falloff, "falloff")?;
                seconds(*ease, "ease")
            }
            Op::Copy { ease, .. } => seconds(*ease, "ease"),
        }
    }
}

/// The document: a versioned list of ops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpList {
    pub format: String,
    pub version: u64,
    pub ops: Vec<Op>,
}

impl Default for OpList {
    fn default() -> Self {
        OpList::new(vec![])
    }
}

impl OpList {
    pub fn new(ops: Vec<Op>) -> OpList {
        OpList {
            format: OPS_FORMAT.into(),
            version: OPS_VERSION,
            ops,
        }
    }

    /// Reads a list; copy sources relative to the list's folder are made so.
    pub fn load(path: &Path) -> Result<OpList> {
        let bytes = crate::input::read_limited(path, crate::input::MAX_DATA_BYTES)?;
        let list = OpList::from_json(&bytes, &path.display().to_string())?;
        let base = path.parent().unwrap_or(Path::new("."));
        Ok(OpList::new(
            list.ops.iter().map(|o| o.resolved(base)).collect(),
        ))
    }

    /// Parses and checks a list (`source` names it in messages).
    pub fn from_json(bytes: &[u8], source: &str) -> Result<OpList> {
        let bad = |msg: String| Error::invalid(format!("{source}: {msg}"));
        let value: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?;
        let found = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
        let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
        crate::error::check_format(found, version, OPS_FORMAT, OPS_VERSION).map_err(bad)?;
        let raw = value
            .get("ops")
            .and_then(|o| o.as_array())
            .ok_or_else(|| bad("no \"ops\" list".into()))?;
        let ops = raw
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let op: Op = serde_json::from_value(v.clone())
                    .map_err(|e| bad(format!("op {}: {e}", i + 1)))?;
                op.check_values()
                    .map_err(|m| bad(format!("op {} ({}): {m}", i + 1, op.name())))?;
                Ok(op)
            })
            .collect::<Result<Vec<Op>>>()?;
        Ok(OpList::new(ops))
    }

    /// The list as written by the editor's save (one op per line).
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let ops = self
            .ops
            .iter()
            .map(serde_json::to_string)
            .collect::<std::result::Result<Vec<String>, _>>()
            .map_err(|e| Error::invalid(format!("the operation list: {e}")))?;
        Ok(format!(
            "{{\"format\": \"{OPS_FORMAT}\", \"version\": {OPS_VERSION}, \"ops\": [\n{}\n]}}\n",
            ops.join(",\n")
        )
        .into_bytes())
    }
}
