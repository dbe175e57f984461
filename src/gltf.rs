//! glTF 2.0 (`.glb`, `.gltf`): a clip as the face surface the viewer draws,
//! animated by morph targets, for Blender, Unity, Unreal, three.js.
//!
//! - One mesh in metres whose vertices are the layout's face markers in
//!   layout order (their names in the mesh's `extras.markers`), triangulated
//!   as the viewer triangulates them (holes for eyes and mouth).
//! - Morph targets: the principal components of the clip's own face motion
//!   (head motion removed), as many as keep every marker of every frame within
//!   [`MAX_ERROR_MM`] of the clip; a weights animation sampled at the clip's
//!   frame rate (LINEAR).
//! - Head motion, where the clip has the layout's head markers, as the node's
//!   rotation and translation animation (the rigid fit of each frame's head
//!   markers onto their mean pose, inverted).
//! - The node is named after the clip; its `extras` hold the emotion,
//!   `synthetic` and the phoneme segments (`[start, end, label]`).
//!
//! glTF has no standard audio: a clip's WAV is written beside the file.

use crate::error::{Error, Result};
use crate::layout::{MarkerLayout, Role};
use crate::preprocess::fit_rigid;
use crate::take::Take;
use nalgebra::{DMatrix, Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde_json::{Value, json};

/// The largest distance, mm, of a reconstructed marker from the clip's
/// (0.1 mm, less a margin for the file's single precision).
pub const MAX_ERROR_MM: f64 = 0.09;
/// Head motion below these (degrees, mm) over the whole clip is none.
const STILL_DEG: f64 = 0.01;
const STILL_MM: f64 = 0.01;
const MM: f64 = 1000.0;

/// A clip ready to be written as glTF.
struct Clip {
    layout: &'static MarkerLayout,
    /// Take column of each vertex (the layout's face markers).
    columns: Vec<usize>,
    triangles: Vec<[u16; 3]>,
    /// Per frame, the node's pose: rotation and translation (mm).
    poses: Option<Vec<(UnitQuaternion<f64>, Vector3<f64>)>>,
    /// The head-fixed face, frame-major `n × (3·V)`, mm.
    local: DMatrix<f64>,
}

/// The glTF JSON and its binary buffer for `take`, named `name`.
pub fn to_gltf(take: &Take, name: &str) -> Result<(Value, Vec<u8>)> {
    let clip = Clip::new(take)?;
    let n = take.n_frames();
    let v = clip.columns.len();
    let mean: Vec<f64> = (0..3 * v).map(|c| clip.local.column(c).mean()).collect();
    let mut centred = clip.local.clone();
    for (c, m) in mean.iter().enumerate() {
        centred.column_mut(c).add_scalar_mut(-m);
    }
    let (weights, targets) = morph_basis(&centred, v);
    let k = targets.len();

    let mut bin = Bin::default();
    let mut accessors = Vec::new();
    let mut views = Vec::new();
    let mut add = |data: Vec<f32>, kind: &str, count: usize, minmax: bool, target: Option<u32>| {
        let (off, len) = bin.push_f32(&data);
        let mut view = json!({"buffer": 0, "byteOffset": off, "byteLength": len});
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        views.push(view);
        let mut acc = json!({"bufferView": views.len() - 1, "componentType": 5126,
            "count": count, "type": kind});
        if minmax {
            let dim = data.len() / count.max(1);
            let lo: Vec<f32> = (0..dim)
                .map(|d| {
                    data.iter()
                        .skip(d)
                        .step_by(dim)
                        .cloned()
                        .fold(f32::INFINITY, f32::min)
                })
                .collect();
            let hi: Vec<f32> = (0..dim)
                .map(|d| {
                    data.iter()
                        .skip(d)
                        .step_by(dim)
                        .cloned()
                        .fold(f32::NEG_INFINITY, f32::max)
                })
                .collect();
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        accessors.push(acc);
        accessors.len() - 1
    };
    const ARRAY_BUFFER: u32 = 34962;
    let base = add(
        mean.iter().map(|x| (x / MM) as f32).collect(),
        "VEC3",
        v,
        true,
        Some(ARRAY_BUFFER),
    );
    let target_ids: Vec<usize> = targets
        .iter()
        .map(|t| {
            add(
                t.iter().map(|x| (x / MM) as f32).collect(),
                "VEC3",
                v,
                true,
                Some(ARRAY_BUFFER),
            )
        })
        .collect();
    let times: Vec<f32> = (0..n).map(|f| (f as f64 / take.fps()) as f32).collect();
    let time = add(times, "SCALAR", n, true, None);
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    if k > 0 {
        let w = add(
            weights.iter().map(|&x| x as f32).collect(),
            "SCALAR",
            n * k,
            false,
            None,
        );
        samplers.push(json!({"input": time, "output": w, "interpolation": "LINEAR"}));
        channels.push(json!({"sampler": 0, "target": {"node": 0, "path": "weights"}}));
    }
    let mut node = json!({"name": name, "mesh": 0, "extras": extras(take)});
    if let Some(poses) = &clip.poses {
        node["rotation"] = json!(rot_of(&poses[0].0));
        node["translation"] = json!([poses[0].1.x / MM, poses[0].1.y / MM, poses[0].1.z / MM]);
    }
    if let Some(poses) = clip.poses.as_ref().filter(|p| moves(p)) {
        let rot: Vec<f32> = poses
            .iter()
            .flat_map(|(q, _)| [q.i, q.j, q.k, q.w].map(|x| x as f32))
            .collect();
        let tr: Vec<f32> = poses
            .iter()
            .flat_map(|(_, t)| [t.x, t.y, t.z].map(|x| (x / MM) as f32))
            .collect();
        let (r, t) = (
            add(rot, "VEC4", n, false, None),
            add(tr, "VEC3", n, false, None),
        );
        for (out, path) in [(r, "rotation"), (t, "translation")] {
            samplers.push(json!({"input": time, "output": out, "interpolation": "LINEAR"}));
            channels
                .push(json!({"sampler": samplers.len() - 1, "target": {"node": 0, "path": path}}));
        }
    }
    let (ioff, ilen) = bin.push_u16(clip.triangles.iter().flatten().copied());
    views.push(json!({"buffer": 0, "byteOffset": ioff, "byteLength": ilen, "target": 34963}));
    accessors.push(json!({"bufferView": views.len() - 1, "componentType": 5123,
        "count": 3 * clip.triangles.len(), "type": "SCALAR"}));
    let indices = accessors.len() - 1;
    let markers: Vec<&str> = clip
        .columns
        .iter()
        .map(|&c| take.labels()[c].as_str())
        .collect();
    let target_names: Vec<String> = (0..k).map(|i| format!("pc{:03}", i + 1)).collect();
    let mut primitive = json!({"attributes": {"POSITION": base}, "indices": indices, "mode": 4});
    if k > 0 {
        primitive["targets"] = json!(
            target_ids
                .iter()
                .map(|&a| json!({"POSITION": a}))
                .collect::<Vec<_>>()
        );
    }
    let mut mesh = json!({"name": format!("{name} face"), "primitives": [primitive],
        "extras": {"markers": markers, "layout": clip.layout.name, "targetNames": target_names}});
    if k > 0 {
        mesh["weights"] = json!(weights[..k].iter().map(|&x| x as f32).collect::<Vec<_>>());
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": concat!("facepem ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [node],
        "meshes": [mesh],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.0.len()}],
    });
    if !channels.is_empty() {
        doc["animations"] = json!([{"name": name, "samplers": samplers, "channels": channels}]);
    }
    Ok((doc, bin.0))
}

/// The `.glb` file: a JSON chunk and a binary chunk.
pub fn to_glb(take: &Take, name: &str) -> Result<Vec<u8>> {
    let (doc, bin) = to_gltf(take, name)?;
    let mut json = serde_json::to_vec(&doc).map_err(|e| Error::Internal(e.to_string()))?;
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((json.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(json);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    Ok(out)
}

/// The `.gltf` file: JSON with the buffer inline (a data URI).
pub fn to_gltf_json(take: &Take, name: &str) -> Result<Vec<u8>> {
    use base64::Engine;
    let (mut doc, bin) = to_gltf(take, name)?;
    doc["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    ));
    let mut out = serde_json::to_vec_pretty(&doc).map_err(|e| Error::Internal(e.to_string()))?;
    out.push(b'\n');
    Ok(out)
}

fn extras(take: &Take) -> Value {
    let phonemes: Vec<Value> = take
        .alignment
        .iter()
        .flat_map(|a| a.segments())
        .map(|s| json!([s.start, s.end, s.phoneme.symbol()]))
        .collect();
    json!({
        "emotion": take.meta.emotion.map(|e| e.name()),
        "synthetic": take.meta.synthetic,
        "text": take.meta.text,
        "actor": take.meta.actor,
        "phonemes": phonemes,
    })
}

/// Whether the head moves over the clip (else its first pose is the node's, still).
fn moves(poses: &[(UnitQuaternion<f64>, Vector3<f64>)]) -> bool {
    let (q0, t0) = poses[0];
    poses
        .iter()
        .any(|(q, t)| q0.angle_to(q).to_degrees() > STILL_DEG || (t - t0).norm() > STILL_MM)
}

fn rot_of(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

impl Clip {
    fn new(take: &Take) -> Result<Clip> {
        let (layout, columns) = face_columns(take)?;
        let v = columns.len();
        if v > u16::MAX as usize {
            return Err(Error::invalid("glTF: more than 65 535 face markers"));
        }
        for f in 0..take.n_frames() {
            if let Some(&c) = columns.iter().find(|&&c| !take.is_valid(f, c)) {
                return Err(Error::invalid(format!(
                    "glTF cannot hold a gap: marker {} is missing at frame {f} (fill gaps first: facepem preprocess)",
                    take.labels()[c]
                )));
            }
        }
        let mesh = crate::view::mesh::layout_mesh(layout).ok_or_else(|| {
            Error::invalid(format!(
                "layout '{}' has no rest face to triangulate",
                layout.name
            ))
        })?;
        let index: std::collections::HashMap<usize, u16> = layout
            .markers
            .iter()
            .enumerate()
            .filter(|(_, m)| m.role == Role::Face)
            .enumerate()
            .map(|(vert, (i, _))| (i, vert as u16))
            .collect();
        let triangles = mesh
            .triangles
            .iter()
            .filter_map(|t| Some([*index.get(&t[0])?, *index.get(&t[1])?, *index.get(&t[2])?]))
            .collect();
        // A still head is one pose, so that the node's static pose is exact.
        let poses = head_poses(take, layout).map(|p| match moves(&p) {
            true => p,
            false => vec![p[0]; p.len()],
        });
        let n = take.n_frames();
        let mut local = DMatrix::zeros(n, 3 * v);
        for f in 0..n {
            let inv = poses.as_ref().map(|p| (p[f].0.inverse(), p[f].1));
            for (k, &c) in columns.iter().enumerate() {
                let p = Vector3::from(take.point(f, c));
                let q = match &inv {
                    Some((r, t)) => r * (p - t),
                    None => p,
                };
                (0..3).for_each(|d| local[(f, 3 * k + d)] = q[d]);
            }
        }
        Ok(Clip {
            layout,
            columns,
            triangles,
            poses,
            local,
        })
    }
}

/// The built-in layout whose face markers the take all has, and their columns.
fn face_columns(take: &Take) -> Result<(&'static MarkerLayout, Vec<usize>)> {
    MarkerLayout::builtin_names()
        .filter_map(|n| MarkerLayout::builtin(n).ok())
        .find_map(|l| {
            let cols: Option<Vec<usize>> = l
                .markers
                .iter()
                .filter(|m| m.role == Role::Face)
                .map(|m| take.marker_index(&m.name))
                .collect();
            cols.map(|c| (l, c))
        })
        .ok_or_else(|| {
            Error::invalid(
                "glTF needs the face markers of a built-in layout (facepem-103, ibug-68 or mediapipe-169)",
            )
        })
}

/// Per frame the node's pose: the inverse of the rigid fit of the frame's
/// head markers onto their mean; `None` without (all valid) head markers.
fn head_poses(
    take: &Take,
    layout: &MarkerLayout,
) -> Option<Vec<(UnitQuaternion<f64>, Vector3<f64>)>> {
    let cols: Vec<usize> = layout
        .markers
        .iter()
        .filter(|m| m.role == Role::Head)
        .map(|m| take.marker_index(&m.name))
        .collect::<Option<_>>()?;
    if cols.len() < 3 {
        return None;
    }
    let n = take.n_frames();
    if (0..n).any(|f| cols.iter().any(|&c| !take.is_valid(f, c))) {
        return None;
    }
    let mean: Vec<[f64; 3]> = cols
        .iter()
        .map(|&c| {
            let s = (0..n).fold([0.0; 3], |a, f| {
                let p = take.point(f, c);
                [a[0] + p[0], a[1] + p[1], a[2] + p[2]]
            });
            s.map(|x| x / n as f64)
        })
        .collect();
    let mut prev: Option<UnitQuaternion<f64>> = None;
    (0..n)
        .map(|f| {
            let pts: Vec<[f64; 3]> = cols.iter().map(|&c| take.point(f, c)).collect();
            // World = R · local + t, where local is the head's mean pose.
            let s = fit_rigid(&mean, &pts)?;
            let r: Matrix3<f64> = s.rotation;
            let mut q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            if prev.is_some_and(|p| p.coords.dot(&q.coords) < 0.0) {
                q = UnitQuaternion::new_unchecked(-q.into_inner());
            }
            prev = Some(q);
            Some((q, s.translation))
        })
        .collect()
}

/// Morph targets and weights from the centred head-fixed motion: principal
/// components added until every marker of every frame is within
/// [`MAX_ERROR_MM`]. Returns the weights (frame-major `n × k`) and each
/// target's displacement (mm, `V × 3` flattened), scaled so that the weights
/// stay within [-1, 1].
fn morph_basis(centred: &DMatrix<f64>, v: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = centred.nrows();
    let mut residual = centred.clone();
    let within = |r: &DMatrix<f64>| {
        (0..n).all(|f| {
            (0..v).all(|k| {
                let d2: f64 = (0..3).map(|d| r[(f, 3 * k + d)].powi(2)).sum();
                d2 <= MAX_ERROR_MM * MAX_ERROR_MM
            })
        })
    };
    if within(&residual) {
        return (Vec::new(), Vec::new());
    }
    let svd = centred.clone().svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return (Vec::new(), Vec::new());
    };
    // Components by decreasing singular value.
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let mut cols: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    for &i in &order {
        let sigma = svd.singular_values[i];
        let w: Vec<f64> = (0..n).map(|f| u[(f, i)] * sigma).collect();
        let d: Vec<f64> = (0..3 * v).map(|c| vt[(i, c)]).collect();
        for f in 0..n {
            for c in 0..3 * v {
                residual[(f, c)] -= w[f] * d[c];
            }
        }
        let scale = w.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-12);
        cols.push((
            w.iter().map(|x| x / scale).collect(),
            d.iter().map(|x| x * scale).collect(),
        ));
        if within(&residual) {
            break;
        }
    }
    let k = cols.len();
    let weights = (0..n)
        .flat_map(|f| cols.iter().map(move |c| c.0[f]))
        .collect::<Vec<_>>();
    debug_assert_eq!(weights.len(), n * k);
    (weights, cols.into_iter().map(|c| c.1).collect())
}

/// The binary buffer, each part 4-byte aligned.
#[derive(Default)]
struct Bin(Vec<u8>);

impl Bin {
    fn push_f32(&mut self, xs: &[f32]) -> (usize, usize) {
        let off = self.0.len();
        self.0.extend(xs.iter().flat_map(|x| x.to_le_bytes()));
        self.pad();
        (off, 4 * xs.len())
    }

    fn push_u16(&mut self, xs: impl Iterator<Item = u16>) -> (usize, usize) {
        let off = self.0.len();
        self.0.extend(xs.flat_map(|x| x.to_le_bytes()));
        let len = self.0.len() - off;
        self.pad();
        (off, len)
    }

    fn pad(&mut self) {
        while self.0.len() % 4 != 0 {
            self.0.push(0);
        }
    }
}
