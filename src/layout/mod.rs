//! Marker layouts: which markers a take has, what each is for (face, head,
//! neck) and which of the paper's six facial regions (Section 4.2.2) it
//! belongs to.
//!
//! Layouts are data files (`models/layouts/*.json`, format `facepem-layout`
//! version 1). Three ship embedded in the binary:
//!
//! * `facepem-103`: 95 face + 4 head + 4 neck markers, like the paper's Fig. 1,
//!   with rest positions on a plausible face (mm; x to the actor's left, y up,
//!   z forward).
//! * `ibug-68`: the common 68-landmark scheme (dlib, OpenFace), brows standing
//!   in for the forehead region.
//! * `mediapipe-169`: 169 MediaPipe Face Mesh landmarks (`MPnnn`), the
//!   selection of the GRID landmark corpus: lips, eyes, brows, oval, nose,
//!   cheeks; head motion removed on the forehead, nose bridge, eye corners.
//!
//! ```
//! use facepem::layout::{MarkerLayout, Region};
//! let layout = MarkerLayout::builtin("facepem-103").unwrap();
//! assert_eq!(layout.len(), 103);
//! assert_eq!(layout.region_markers(&Region::mouth()).len(), 25);
//! assert_eq!(layout.regions(), Region::paper());
//! ```

pub mod infer;

use crate::error::{Error, Result, check_format};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;
use std::sync::OnceLock;

/// What a marker is attached to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Moves with facial expression and speech.
    Face,
    /// Rigid with the skull (a head band); used to remove head motion.
    Head,
    /// On the neck; neither rigid with the head nor part of the face.
    Neck,
}

/// A facial region (Section 4.2.2): a named group of face markers with its
/// own PCA and LDSs. The paper's six ([`Region::paper`]) are the default
/// layout's; a layout may name any others.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Region(String);

/// The paper's six regions, in its order.
const PAPER_REGIONS: [&str; 6] = [
    "forehead",
    "eye",
    "left_cheek",
    "right_cheek",
    "mouth",
    "nose",
];

impl Region {
    /// A region by name.
    pub fn new(name: impl Into<String>) -> Region {
        Region(name.into())
    }

    /// The paper's six regions (forehead, eye, left cheek, right cheek,
    /// mouth, nose), in its order.
    pub fn paper() -> [Region; 6] {
        PAPER_REGIONS.map(Region::new)
    }

    pub fn mouth() -> Region {
        Region::new("mouth")
    }

    pub fn nose() -> Region {
        Region::new("nose")
    }

    pub fn eye() -> Region {
        Region::new("eye")
    }

    pub fn name(&self) -> &str {
        &self.0
    }

    /// Position among the paper's six, if it is one of them.
    fn paper_rank(&self) -> Option<usize> {
        PAPER_REGIONS.iter().position(|n| *n == self.0)
    }
}

impl std::fmt::Display for Region {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// One marker of a layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    pub name: String,
    pub role: Role,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<Region>,
    /// Rest (neutral) position in mm, where the layout defines one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest: Option<[f64; 3]>,
}

/// A named set of markers with roles and regions.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerLayout {
    pub name: String,
    pub description: String,
    pub markers: Vec<Marker>,
    /// Markers that move rigidly with the skull, used for head-motion removal.
    pub head_reference: Vec<usize>,
    /// Loops of markers bounding openings of the face (mouth, eyes).
    pub holes: Vec<Vec<usize>>,
    /// The lip markers articulation is measured on, where the layout names them.
    pub lips: Option<Lips>,
    by_name: HashMap<String, usize>,
}

/// The lip markers articulation is measured on: inner-lip pairs that meet in
/// a bilabial closure (upper, lower) and the two mouth corners.
#[derive(Debug, Clone, PartialEq)]
pub struct Lips {
    pub pairs: Vec<[usize; 2]>,
    pub corners: [usize; 2],
    /// Per pair, the unit direction from the lower to the upper marker at
    /// rest (the face's "up" at the lips; +y where the layout has no rest).
    pub up: Vec<[f64; 3]>,
}

fn distance(frame: &[f64], a: usize, b: usize) -> f64 {
    (0..3)
        .map(|k| (frame[3 * a + k] - frame[3 * b + k]).powi(2))
        .sum::<f64>()
        .sqrt()
}

impl Lips {
    /// Inner-lip aperture of one frame (all layout markers × 3), mm: the
    /// smallest separation of an upper/lower pair along the face's up
    /// direction — 0 when the lips meet, negative when a lower lip marker
    /// has passed through the upper one (which no face can do).
    pub fn aperture(&self, frame: &[f64]) -> f64 {
        self.pairs
            .iter()
            .zip(&self.up)
            .map(|(&[u, l], up)| {
                (0..3)
                    .map(|k| (frame[3 * u + k] - frame[3 * l + k]) * up[k])
                    .sum::<f64>()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Mouth width (corner to corner) of one frame, mm: it narrows in rounding.
    pub fn width(&self, frame: &[f64]) -> f64 {
        distance(frame, self.corners[0], self.corners[1])
    }
}

/// The lip markers of a layout file, by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LipsSpec {
    pub pairs: Vec<[String; 2]>,
    pub corners: [String; 2],
}

/// A layout as its file holds it (`facepem-layout` version 1): markers by
/// name. Models trained on a layout that is not built in carry it in this form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayoutSpec {
    pub format: String,
    pub version: u64,
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default = "default_units")]
    pub units: String,
    /// Three or more markers rigid with the skull, or none (head motion is
    /// then not removed).
    #[serde(default)]
    pub head_reference: Vec<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub holes: Vec<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lips: Option<LipsSpec>,
    pub markers: Vec<Marker>,
}

pub const LAYOUT_FORMAT: &str = "facepem-layout";

fn default_units() -> String {
    "mm".into()
}

const BUILTIN: [(&str, &str); 3] = [
    (
        "facepem-103",
        include_str!("../../models/layouts/facepem-103.json"),
    ),
    ("ibug-68", include_str!("../../models/layouts/ibug-68.json")),
    (
        "mediapipe-169",
        include_str!("../../models/layouts/mediapipe-169.json"),
    ),
];

impl MarkerLayout {
    /// The names of the embedded layouts.
    pub fn builtin_names() -> impl Iterator<Item = &'static str> {
        BUILTIN.iter().map(|(n, _)| *n)
    }

    /// An embedded layout by name (`facepem-103`, `ibug-68`, `mediapipe-169`).
    pub fn builtin(name: &str) -> Result<&'static MarkerLayout> {
        static CACHE: OnceLock<Vec<MarkerLayout>> = OnceLock::new();
        let all = CACHE.get_or_init(|| {
            BUILTIN
                .iter()
                .map(|(n, text)| {
                    MarkerLayout::from_json(text)
                        .unwrap_or_else(|e| panic!("embedded layout {n} is invalid: {e}"))
                })
                .collect()
        });
        all.iter().find(|l| l.name == name).ok_or_else(|| {
            Error::invalid(format!(
                "unknown layout '{name}' (built in: {})",
                Self::builtin_names().collect::<Vec<_>>().join(", ")
            ))
        })
    }

    /// The default 103-marker layout.
    pub fn default_103() -> &'static MarkerLayout {
        Self::builtin("facepem-103").expect("embedded layout")
    }

    /// The 68-landmark layout.
    pub fn ibug_68() -> &'static MarkerLayout {
        Self::builtin("ibug-68").expect("embedded layout")
    }

    /// A layout file's content.
    pub fn from_bytes(bytes: &[u8]) -> Result<MarkerLayout, String> {
        let file: LayoutSpec = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
        Self::from_spec(&file)
    }

    /// Loads a layout file.
    pub fn load(path: &Path) -> Result<MarkerLayout> {
        let bytes = crate::input::read_limited(path, crate::input::MAX_DATA_BYTES)?;
        Self::from_bytes(&bytes).map_err(|msg| Error::Parse {
            path: path.to_path_buf(),
            pos: "file".into(),
            msg,
        })
    }

    /// Resolves `--layout`: a built-in name or a layout file.
    pub fn resolve(name_or_path: &str) -> Result<MarkerLayout> {
        match Self::builtin(name_or_path) {
            Ok(l) => Ok(l.clone()),
            Err(_) if Path::new(name_or_path).exists() => Self::load(Path::new(name_or_path)),
            Err(e) => Err(e),
        }
    }

    fn from_json(text: &str) -> Result<MarkerLayout, String> {
        let file: LayoutSpec = serde_json::from_str(text).map_err(|e| e.to_string())?;
        Self::from_spec(&file)
    }

    /// The layout as its file would hold it.
    pub fn to_spec(&self) -> LayoutSpec {
        let name = |j: &usize| self.markers[*j].name.clone();
        LayoutSpec {
            format: LAYOUT_FORMAT.into(),
            version: 1,
            name: self.name.clone(),
            description: self.description.clone(),
            units: "mm".into(),
            head_reference: self.head_reference.iter().map(name).collect(),
            holes: self
                .holes
                .iter()
                .map(|h| h.iter().map(name).collect())
                .collect(),
            lips: self.lips.as_ref().map(|l| LipsSpec {
                pairs: l.pairs.iter().map(|[u, d]| [name(u), name(d)]).collect(),
                corners: [name(&l.corners[0]), name(&l.corners[1])],
            }),
            markers: self.markers.clone(),
        }
    }

    /// A layout from its file form, validated.
    pub fn from_spec(file: &LayoutSpec) -> Result<MarkerLayout, String> {
        let file = file.clone();
        check_format(&file.format, file.version, LAYOUT_FORMAT, 1)?;
        if file.units != "mm" {
            return Err(format!("units must be mm, found '{}'", file.units));
        }
        let mut layout = Self::new(
            file.name,
            file.description,
            file.markers,
            &file.head_reference,
        )?;
        layout.holes = file
            .holes
            .iter()
            .map(|lp| {
                lp.iter()
                    .map(|n| {
                        layout
                            .index_of(n)
                            .ok_or_else(|| format!("holes name unknown marker '{n}'"))
                    })
                    .collect::<Result<Vec<_>, _>>()
            })
            .collect::<Result<_, _>>()?;
        if let Some(lips) = &file.lips {
            let index = |n: &String| {
                layout
                    .index_of(n)
                    .ok_or_else(|| format!("lips name unknown marker '{n}'"))
            };
            let pairs = lips
                .pairs
                .iter()
                .map(|[u, l]| Ok([index(u)?, index(l)?]))
                .collect::<Result<Vec<_>, String>>()?;
            if pairs.is_empty() {
                return Err("lips: at least one upper/lower pair is needed".into());
            }
            let corners = [index(&lips.corners[0])?, index(&lips.corners[1])?];
            let up = pairs
                .iter()
                .map(|&[u, l]| {
                    let rest = |j: usize| layout.markers[j].rest;
                    let d = match (rest(u), rest(l)) {
                        (Some(a), Some(b)) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]],
                        _ => [0.0, 1.0, 0.0],
                    };
                    let n = d.iter().map(|x| x * x).sum::<f64>().sqrt();
                    if n > 0.0 {
                        d.map(|x| x / n)
                    } else {
                        [0.0, 1.0, 0.0]
                    }
                })
                .collect();
            layout.lips = Some(Lips { pairs, corners, up });
        }
        Ok(layout)
    }

    /// Builds and validates a layout.
    pub fn new(
        name: String,
        description: String,
        markers: Vec<Marker>,
        head_reference: &[String],
    ) -> Result<MarkerLayout, String> {
        let mut by_name = HashMap::new();
        for (i, m) in markers.iter().enumerate() {
            if by_name.insert(m.name.clone(), i).is_some() {
                return Err(format!("marker '{}' is listed twice", m.name));
            }
            match (m.role, &m.region) {
                (Role::Face, None) => {
                    return Err(format!("face marker '{}' has no region", m.name));
                }
                (Role::Head | Role::Neck, Some(_)) => {
                    return Err(format!(
                        "marker '{}' is not a face marker but has a region",
                        m.name
                    ));
                }
                _ => {}
            }
        }
        let head_reference = head_reference
            .iter()
            .map(|n| {
                by_name
                    .get(n)
                    .copied()
                    .ok_or_else(|| format!("head_reference names unknown marker '{n}'"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        if matches!(head_reference.len(), 1 | 2) {
            return Err(
                "head_reference needs at least 3 markers (or none, to leave head motion in)".into(),
            );
        }
        if !markers.iter().any(|m| m.role == Role::Face) {
            return Err("the layout has no face marker".into());
        }
        Ok(MarkerLayout {
            name,
            description,
            markers,
            head_reference,
            holes: Vec::new(),
            lips: None,
            by_name,
        })
    }

    pub fn len(&self) -> usize {
        self.markers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.markers.is_empty()
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    pub fn names(&self) -> Vec<String> {
        self.markers.iter().map(|m| m.name.clone()).collect()
    }

    /// Indices of the markers in a region, in layout order.
    pub fn region_markers(&self, region: &Region) -> Vec<usize> {
        self.indices_where(|m| m.region.as_ref() == Some(region))
    }

    /// The layout's regions: the paper's, in its order, then any others in
    /// the order their first marker appears.
    pub fn regions(&self) -> Vec<Region> {
        let mut out: Vec<Region> = Vec::new();
        for r in self.markers.iter().filter_map(|m| m.region.as_ref()) {
            if !out.contains(r) {
                out.push(r.clone());
            }
        }
        out.sort_by_key(|r| r.paper_rank().unwrap_or(usize::MAX));
        out
    }

    /// True when head motion can be removed (the layout names head markers).
    pub fn has_head(&self) -> bool {
        !self.head_reference.is_empty()
    }

    /// The markers a face is aligned on (Horn): those expression does not
    /// move — the head band and the nose — or, where a layout has fewer
    /// than three of them, every face marker.
    pub fn stable_markers(&self) -> Vec<usize> {
        let mut stable = self.head_reference.clone();
        stable.extend(self.region_markers(&Region::nose()));
        if stable.len() < 3 {
            stable = self.face_markers();
        }
        stable
    }

    /// Indices of the face markers.
    pub fn face_markers(&self) -> Vec<usize> {
        self.indices_where(|m| m.role == Role::Face)
    }

    fn indices_where(&self, keep: impl Fn(&Marker) -> bool) -> Vec<usize> {
        (0..self.markers.len())
            .filter(|&i| keep(&self.markers[i]))
            .collect()
    }

    /// The embedded layout whose markers are exactly `labels` (in any order).
    pub fn detect(labels: &[String]) -> Option<&'static MarkerLayout> {
        Self::builtin_names()
            .filter_map(|n| Self::builtin(n).ok())
            .find(|l| l.len() == labels.len() && labels.iter().all(|x| l.index_of(x).is_some()))
    }

    /// For each layout marker, its column among `labels`; names the missing ones.
    pub fn bind(&self, labels: &[String]) -> Result<Vec<usize>, String> {
        let pos: HashMap<&str, usize> = labels
            .iter()
            .enumerate()
            .map(|(i, l)| (l.as_str(), i))
            .collect();
        let missing: Vec<&str> = self
            .markers
            .iter()
            .filter(|m| !pos.contains_key(m.name.as_str()))
            .map(|m| m.name.as_str())
            .collect();
        if !missing.is_empty() {
            return Err(format!(
                "{} marker(s) of layout '{}' are missing: {}",
                missing.len(),
                self.name,
                abbreviate(&missing, 8)
            ));
        }
        Ok(self.markers.iter().map(|m| pos[m.name.as_str()]).collect())
    }
}

/// `a, b, c, … (+N more)` for error messages.
pub(crate) fn abbreviate(items: &[&str], max: usize) -> String {
    let mut s = items
        .iter()
        .take(max)
        .copied()
        .collect::<Vec<_>>()
        .join(", ");
    if items.len() > max {
        s.push_str(&format!(", … (+{} more)", items.len() - max));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::{Marker, MarkerLayout, Region, Role};

    fn layout(head: usize, nose: usize, other: usize) -> MarkerLayout {
        let m = |name: String, role, region: Option<&str>| Marker {
            name,
            role,
            region: region.map(Region::new),
            rest: None,
        };
        let mut markers: Vec<Marker> = (0..head)
            .map(|i| m(format!("H{i}"), Role::Head, None))
            .collect();
        markers.extend((0..nose).map(|i| m(format!("N{i}"), Role::Face, Some("nose"))));
        markers.extend((0..other).map(|i| m(format!("F{i}"), Role::Face, Some("lips"))));
        let head: Vec<String> = (0..head).map(|i| format!("H{i}")).collect();
        MarkerLayout::new("t".into(), String::new(), markers, &head).unwrap()
    }

    #[test]
    fn faces_align_on_head_and_nose_or_on_every_face_marker_when_fewer_than_three() {
        assert_eq!(layout(3, 0, 4).stable_markers(), [0, 1, 2]);
        assert_eq!(layout(0, 3, 4).stable_markers(), [0, 1, 2]);
        assert_eq!(layout(3, 2, 4).stable_markers(), [0, 1, 2, 3, 4]);
        assert_eq!(layout(0, 2, 4).stable_markers(), [0, 1, 2, 3, 4, 5]);
        assert_eq!(layout(0, 0, 4).stable_markers(), [0, 1, 2, 3]);
        assert!(!layout(0, 2, 4).has_head() && layout(3, 0, 1).has_head());
        // The paper's regions first, in its order; others as they appear.
        assert_eq!(
            layout(0, 2, 4).regions(),
            [Region::nose(), Region::new("lips")]
        );
        let mixed = MarkerLayout::new(
            "m".into(),
            String::new(),
            ["lips", "zone", "mouth", "eye"]
                .iter()
                .map(|r| Marker {
                    name: format!("M_{r}"),
                    role: Role::Face,
                    region: Some(Region::new(*r)),
                    rest: None,
                })
                .collect(),
            &[],
        )
        .unwrap();
        let names: Vec<String> = mixed.regions().iter().map(|r| r.to_string()).collect();
        assert_eq!(names, ["eye", "mouth", "lips", "zone"]);
    }
}
