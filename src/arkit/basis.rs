//! The ARKit blendshape basis: each of the 52 shapes as a displacement field
//! on the default layout's face markers, from the virtual actors' own rig.
//!
//! The neutral face is the nominal rig ([`FaceRig::nominal`]) with the jaw
//! closed and the lips touching — ARKit's neutral. A shape is what the rig
//! does at the controls it stands for, minus that neutral:
//!
//! * **from the articulation**: `jawOpen` is the jaw opened by
//!   [`JAW_OPEN_MM`] with the lips riding on it; `mouthClose` brings the lips
//!   of that open jaw back together (so `jawOpen = mouthClose = 1` is a closed
//!   mouth on an open jaw, as ARKit defines it); `mouthPucker` is full lip
//!   rounding; `mouthUpperUp` and `mouthLowerDown` the upper and the lower
//!   lip's part of parting the lips by [`PARTED_LIPS_MM`] (each split at the
//!   midline); `mouthStretch` the lips' spreading (split likewise);
//!   `mouthRollLower` the labiodental lip tuck.
//! * **from the action-unit fields** of [`crate::corpus::expression`], each
//!   split at the midline into the face's own left and right (`…Left` is the
//!   actor's left, +x): eyeBlink (AU45), eyeSquint (AU7), eyeWide (AU5),
//!   browDown (AU4), browInnerUp (AU1, both sides), browOuterUp (AU2),
//!   cheekSquint (AU6), noseSneer (AU9), mouthSmile (AU12), mouthFrown
//!   (AU15), mouthPress (AU24), mouthShrugLower (AU17); weight 1 is the
//!   rig's strongest activation ([`AU_MAX`]).
//! * **shapes the virtual actors never make**, defined as bumps of the same
//!   kind so that a rig receives something sensible: mouthDimple (AU14),
//!   mouthFunnel (the lips flared forward and apart; the actors round their
//!   lips without flaring them), mouthShrugUpper, mouthRollUpper,
//!   mouthLeft/Right (the lips 4 mm sideways), jawLeft/Right and jawForward
//!   (the jaw 4 mm sideways or forward), cheekPuff.
//! * **no marker moves** for the eyes' gaze (eyeLook…) and tongueOut: markers
//!   on the skin do not see them, so their weights are always 0.

use crate::corpus::articulation::{APERTURE, JAW, N_PARAMS, ROUND, SPREAD, TUCK};
use crate::corpus::expression::{AU_MAX, Anchor, a, au_field, blink_field, bumps};
use crate::corpus::face::{Controls, FaceRig, jaw_weight};
use crate::error::{Error, Result};
use crate::layout::MarkerLayout;
use serde::{Deserialize, Serialize};
use std::path::Path;
use xxhash_rust::xxh3::xxh3_64;

pub const BASIS_FORMAT: &str = "facepem-arkit-basis";
pub const BASIS_VERSION: u64 = 1;

/// Incisor opening at `jawOpen = 1`, mm: a wide-open mouth (speech reaches ~14).
pub const JAW_OPEN_MM: f64 = 20.0;
/// Lips parted at a closed jaw for `mouthUpperUp` + `mouthLowerDown`, mm.
pub const PARTED_LIPS_MM: f64 = 6.0;

/// The 52 ARKit blendshapes, in ARKit's (and Live Link Face's) order.
pub const NAMES: [&str; 52] = [
    "eyeBlinkLeft",
    "eyeLookDownLeft",
    "eyeLookInLeft",
    "eyeLookOutLeft",
    "eyeLookUpLeft",
    "eyeSquintLeft",
    "eyeWideLeft",
    "eyeBlinkRight",
    "eyeLookDownRight",
    "eyeLookInRight",
    "eyeLookOutRight",
    "eyeLookUpRight",
    "eyeSquintRight",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawRight",
    "jawOpen",
    "mouthClose",
    "mouthFunnel",
    "mouthPucker",
    "mouthLeft",
    "mouthRight",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "noseSneerLeft",
    "noseSneerRight",
    "tongueOut",
];

/// One blendshape: how far each face marker moves at weight 1, mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shape {
    pub name: String,
    /// How it is made (for people reading the file).
    pub source: String,
    pub field: Vec<[f64; 3]>,
}

/// A blendshape basis over a layout's face markers (`facepem-arkit-basis` v1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Basis {
    pub format: String,
    pub version: u64,
    /// The layout whose face markers these are.
    pub layout: String,
    pub markers: Vec<String>,
    /// The neutral face (jaw closed, lips touching), face-local mm.
    pub neutral: Vec<[f64; 3]>,
    /// The 52 shapes, in [`NAMES`] order.
    pub shapes: Vec<Shape>,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub checksum: String,
}

impl Basis {
    /// The basis shipped as `models/arkit-facepem-103.json`.
    pub fn shipped() -> &'static Basis {
        static B: std::sync::OnceLock<Basis> = std::sync::OnceLock::new();
        B.get_or_init(|| {
            Basis::from_json(include_bytes!("../../models/arkit-facepem-103.json"))
                .unwrap_or_else(|e| panic!("models/arkit-facepem-103.json: {e}"))
        })
    }

    /// Builds the basis of `layout` from the virtual actors' rig (module doc).
    pub fn build(layout: &MarkerLayout) -> Basis {
        let face = layout.face_markers();
        let rig = FaceRig::nominal(layout);
        let pose = |art: [f64; N_PARAMS]| {
            let au = [0.0; crate::corpus::actor::N_AUS];
            let c = Controls {
                articulation: art,
                au: &au,
                blink: 0.0,
            };
            let mut out = Vec::new();
            rig.pose(&c, &mut out);
            out
        };
        // Jaw closed, lips touching, nothing else.
        let closed = [0.0; N_PARAMS];
        let neutral = pose(closed);
        let minus = |p: &[[f64; 3]], q: &[[f64; 3]]| -> Vec<[f64; 3]> {
            p.iter()
                .zip(q)
                .map(|(p, q)| [p[0] - q[0], p[1] - q[1], p[2] - q[2]])
                .collect()
        };
        let with = |k: usize, v: f64| {
            let mut a = closed;
            a[k] = v;
            a
        };
        // The lips riding on the jaw: the neutral's touching lips, rotated.
        let jaw_open = jaw_opened(&neutral, layout);
        let jaw_closed_lips = {
            let mut a = closed;
            a[JAW] = JAW_OPEN_MM;
            pose(a)
        };

        // Weight 1 is the rig's strongest activation.
        let au = |n: u8| scaled(&au_field(layout, n), AU_MAX);
        let parted = minus(&pose(with(APERTURE, PARTED_LIPS_MM)), &neutral);
        // The upper lip's part of parting the lips moves up, the lower lip's down.
        let lip_part = |up: bool| -> Vec<[f64; 3]> {
            parted
                .iter()
                .map(|d| if (d[1] > 0.0) == up { *d } else { [0.0; 3] })
                .collect()
        };
        let jaw_w: Vec<f64> = layout
            .markers
            .iter()
            .map(|m| {
                jaw_weight(
                    m.role,
                    m.region.as_ref(),
                    m.rest.expect("the basis needs rest positions"),
                )
            })
            .collect();
        let jaw_shift = |d: [f64; 3]| -> Vec<[f64; 3]> {
            jaw_w
                .iter()
                .map(|w| [w * d[0], w * d[1], w * d[2]])
                .collect()
        };
        let zero = vec![[0.0; 3]; layout.len()];
        let defs: Vec<(&str, String, Vec<[f64; 3]>)> = NAMES
            .iter()
            .map(|&name| {
                let (source, f): (&str, Vec<[f64; 3]>) = match name {
                    "eyeBlinkLeft" | "eyeBlinkRight" => ("AU45 (the blink)", blink_field(layout)),
                    "eyeSquintLeft" | "eyeSquintRight" => ("AU7", au(7)),
                    "eyeWideLeft" | "eyeWideRight" => ("AU5", au(5)),
                    "jawOpen" => ("jaw opened, lips riding on it", minus(&jaw_open, &neutral)),
                    "mouthClose" => (
                        "lips of the open jaw brought together",
                        minus(&jaw_closed_lips, &jaw_open),
                    ),
                    "mouthPucker" => ("lip rounding", minus(&pose(with(ROUND, 1.0)), &neutral)),
                    "mouthRollLower" => (
                        "labiodental lip tuck",
                        minus(&pose(with(TUCK, 1.0)), &neutral),
                    ),
                    "mouthSmileLeft" | "mouthSmileRight" => ("AU12", au(12)),
                    "mouthStretchLeft" | "mouthStretchRight" => {
                        ("lip spreading", minus(&pose(with(SPREAD, 1.0)), &neutral))
                    }
                    "mouthUpperUpLeft" | "mouthUpperUpRight" => {
                        ("the upper lip's part of parting the lips", lip_part(true))
                    }
                    "mouthLowerDownLeft" | "mouthLowerDownRight" => {
                        ("the lower lip's part of parting the lips", lip_part(false))
                    }
                    "mouthFrownLeft" | "mouthFrownRight" => ("AU15", au(15)),
                    "mouthPressLeft" | "mouthPressRight" => ("AU24", au(24)),
                    "mouthShrugLower" => ("AU17", au(17)),
                    "browDownLeft" | "browDownRight" => ("AU4", au(4)),
                    "browInnerUp" => ("AU1", au(1)),
                    "browOuterUpLeft" | "browOuterUpRight" => ("AU2", au(2)),
                    "cheekSquintLeft" | "cheekSquintRight" => ("AU6", au(6)),
                    "noseSneerLeft" | "noseSneerRight" => ("AU9", au(9)),
                    "jawForward" => (
                        "jaw 4 mm forward (not in the corpus)",
                        jaw_shift([0.0, 0.0, 4.0]),
                    ),
                    "jawLeft" => (
                        "jaw 4 mm to the left (not in the corpus)",
                        jaw_shift([4.0, 0.0, 0.0]),
                    ),
                    "jawRight" => (
                        "jaw 4 mm to the right (not in the corpus)",
                        jaw_shift([-4.0, 0.0, 0.0]),
                    ),
                    "tongueOut" => ("no marker sees it", zero.clone()),
                    n if n.starts_with("eyeLook") => ("no marker sees it", zero.clone()),
                    n => (
                        "bumps (not in the corpus)",
                        bumps(layout, &extra_anchors(n)),
                    ),
                };
                let f = match side_of(name) {
                    Some(left) => half(layout, &f, left),
                    None => f,
                };
                (name, source.to_string(), f)
            })
            .collect();
        let basis = Basis {
            format: BASIS_FORMAT.into(),
            version: BASIS_VERSION,
            layout: layout.name.clone(),
            markers: face
                .iter()
                .map(|&i| layout.markers[i].name.clone())
                .collect(),
            neutral: face.iter().map(|&i| neutral[i]).collect(),
            shapes: defs
                .into_iter()
                .map(|(name, source, f)| Shape {
                    name: name.into(),
                    source,
                    field: face.iter().map(|&i| round6(f[i])).collect(),
                })
                .collect(),
            checksum: String::new(),
        };
        Basis {
            neutral: basis.neutral.iter().map(|&p| round6(p)).collect(),
            ..basis
        }
    }

    /// Reads and checks a basis file.
    pub fn load(path: &Path) -> Result<Basis> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Basis::from_json(&bytes).map_err(|msg| Error::Unsupported {
            path: path.to_path_buf(),
            msg,
        })
    }

    /// A basis from a file's bytes: format, version, checksum and shapes checked.
    pub fn from_json(bytes: &[u8]) -> std::result::Result<Basis, String> {
        let value: serde_json::Value = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
        let found = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
        let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
        crate::error::check_format(found, version, BASIS_FORMAT, BASIS_VERSION)?;
        let mut b: Basis = serde_json::from_value(value).map_err(|e| e.to_string())?;
        let want = std::mem::take(&mut b.checksum);
        if want != b.checksum_of()? {
            return Err(format!(
                "damaged: its content does not match its checksum ({want})"
            ));
        }
        b.validate()?;
        Ok(b)
    }

    /// The basis's JSON with its checksum.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let sum = self.checksum_of().map_err(Error::Internal)?;
        let b = Basis {
            checksum: sum,
            ..self.clone()
        };
        let mut v = serde_json::to_vec(&b).map_err(|e| Error::Internal(e.to_string()))?;
        v.push(b'\n');
        Ok(v)
    }

    fn checksum_of(&self) -> std::result::Result<String, String> {
        let body = serde_json::to_vec(&Basis {
            checksum: String::new(),
            ..self.clone()
        })
        .map_err(|e| e.to_string())?;
        Ok(format!("xxh3-{:016x}", xxh3_64(&body)))
    }

    fn validate(&self) -> std::result::Result<(), String> {
        let m = self.markers.len();
        if m == 0 || self.neutral.len() != m {
            return Err(format!(
                "{} markers but {} neutral positions",
                m,
                self.neutral.len()
            ));
        }
        let names: Vec<&str> = self.shapes.iter().map(|s| s.name.as_str()).collect();
        if names != NAMES {
            return Err("the shapes must be the 52 ARKit blendshapes in ARKit's order".into());
        }
        if let Some(s) = self.shapes.iter().find(|s| s.field.len() != m) {
            return Err(format!(
                "shape {} has {} markers, not {m}",
                s.name,
                s.field.len()
            ));
        }
        let finite = |p: &[f64; 3]| p.iter().all(|x| x.is_finite() && x.abs() < 1e4);
        if !self.neutral.iter().all(finite)
            || !self.shapes.iter().all(|s| s.field.iter().all(finite))
        {
            return Err("a position or displacement is not a finite number of mm below 1e4".into());
        }
        Ok(())
    }
}

/// The jaw of `neutral` opened by [`JAW_OPEN_MM`] with nothing else moved.
fn jaw_opened(neutral: &[[f64; 3]], layout: &MarkerLayout) -> Vec<[f64; 3]> {
    let theta = JAW_OPEN_MM / crate::corpus::face::INCISOR_RADIUS_MM;
    neutral
        .iter()
        .zip(&layout.markers)
        .map(|(p, m)| {
            let w = jaw_weight(m.role, m.region.as_ref(), m.rest.expect("rest positions"));
            crate::corpus::face::rotate_about_x(*p, crate::corpus::face::JAW_PIVOT, w * theta)
        })
        .collect()
}

/// `Some(true)` for a `…Left` shape, `Some(false)` for `…Right`.
fn side_of(name: &str) -> Option<bool> {
    // The jaw and the whole mouth move sideways; they are not halves of a field.
    if matches!(name, "jawLeft" | "jawRight" | "mouthLeft" | "mouthRight") {
        return None;
    }
    match () {
        _ if name.ends_with("Left") => Some(true),
        _ if name.ends_with("Right") => Some(false),
        _ => None,
    }
}

/// One side of a field: markers left of the midline (+x) for `left`; the
/// midline's markers take half, so the two halves add up to the whole.
fn half(layout: &MarkerLayout, f: &[[f64; 3]], left: bool) -> Vec<[f64; 3]> {
    f.iter()
        .zip(&layout.markers)
        .map(|(d, m)| {
            let x = m.rest.map_or(0.0, |r| r[0]);
            let share = if x.abs() < 1e-9 {
                0.5
            } else if (x > 0.0) == left {
                1.0
            } else {
                0.0
            };
            d.map(|v| v * share)
        })
        .collect()
}

/// Bumps for the shapes the virtual actors never make (module doc).
fn extra_anchors(name: &str) -> Vec<Anchor> {
    match name {
        "mouthLeft" | "mouthRight" => {
            let s = if name == "mouthLeft" { 4.0 } else { -4.0 };
            vec![
                a("ULIP_OUT2", [s, 0.0, 0.0], 14.0),
                a("LLIP_OUT2", [s, 0.0, 0.0], 14.0),
            ]
        }
        "mouthDimpleLeft" | "mouthDimpleRight" => vec![a("MOUTH_CORNER_L", [-1.5, 0.3, -2.0], 6.0)],
        // The lips flared forward and apart around a narrowed mouth.
        "mouthFunnel" => vec![
            a("ULIP_OUT2", [0.0, 1.5, 3.0], 7.0),
            a("LLIP_OUT2", [0.0, -1.5, 3.0], 7.0),
            a("MOUTH_CORNER_L", [-2.5, 0.0, 0.5], 5.0),
        ],
        "mouthShrugUpper" => vec![a("ULIP_OUT2", [0.0, 1.5, 1.0], 10.0)],
        "mouthRollUpper" => vec![a("ULIP_OUT2", [0.0, -1.5, -2.5], 9.0)],
        "cheekPuff" => vec![
            a("CHEEK07_L", [2.5, 0.0, 2.0], 12.0),
            a("CHEEK10_L", [2.0, 0.0, 1.5], 10.0),
        ],
        _ => Vec::new(),
    }
}

fn scaled(f: &[[f64; 3]], k: f64) -> Vec<[f64; 3]> {
    f.iter().map(|d| d.map(|x| x * k)).collect()
}

fn round6(p: [f64; 3]) -> [f64; 3] {
    p.map(|x| {
        let r = (x * 1e6).round() / 1e6;
        if r == 0.0 { 0.0 } else { r }
    })
}
