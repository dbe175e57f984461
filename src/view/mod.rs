//! `facepem view`: one self-contained HTML file (no network, no CDN) that
//! plays a take in 3D — the markers drawn as a shaded face surface, with
//! play/pause, a scrubber, the frame and time, the phoneme and emotion under
//! the playhead, and the audio when given. Works on any take: the surface
//! comes from the layout's rest face when the markers match a layout, and
//! from the take's own mean frame otherwise.

pub mod mesh;

use crate::error::{Error, Result};
use crate::layout::{MarkerLayout, Role};
use crate::preprocess::fit_rigid;
use crate::take::Take;
use mesh::{FaceMesh, layout_mesh, triangulate};
use serde::Serialize;

const TEMPLATE: &str = include_str!("viewer.html");
const DATA_SLOT: &str = "/*FACEPEM_DATA*/null";
/// The face drawing both the viewer and the editor page use.
const FACE_JS: &str = include_str!("face.js");
const FACE_SLOT: &str = "/*FACE_JS*/";

/// What to put in the page besides the take.
#[derive(Debug, Clone, Default)]
pub struct ViewOptions {
    /// WAV file bytes to embed and play in sync.
    pub audio_wav: Option<Vec<u8>>,
    pub title: String,
}

#[derive(Serialize)]
struct PageData {
    title: String,
    fps: f64,
    frames: usize,
    markers: Vec<String>,
    /// Float32 little-endian, frame-major `frames × markers × 3`, base64.
    positions: String,
    /// One byte per sample (1 = present), base64.
    valid: String,
    triangles: Vec<[usize; 3]>,
    /// Maps take coordinates to a frontal view: `q = R p + t` (R row-major).
    rotation: [f64; 9],
    translation: [f64; 3],
    segments: Vec<(f64, f64, String)>,
    emotion: Option<String>,
    synthetic: bool,
    audio: Option<String>,
}

/// Renders the viewer page for `take`.
pub fn render_html(take: &Take, opts: &ViewOptions) -> Result<String> {
    Ok(fill_page(TEMPLATE, &page_data(take, opts)?))
}

/// A study stimulus: the page data of `take` with nothing a participant
/// must not see (no title, emotion label, phonemes or provenance), and its audio.
pub fn stimulus_data(take: &Take, audio_wav: Option<Vec<u8>>) -> Result<String> {
    let mut blind = take.clone();
    blind.meta.emotion = None;
    blind.meta.text = None;
    blind.meta.synthetic = false;
    blind.alignment = None;
    page_data(
        &blind,
        &ViewOptions {
            audio_wav,
            title: String::new(),
        },
    )
}

/// The page data of `take` as JSON: what [`FACE_JS`] draws.
pub(crate) fn page_data(take: &Take, opts: &ViewOptions) -> Result<String> {
    let mean = mean_frame(take);
    let (mesh, rotation, translation) = surface_and_view(take, &mean)?;
    let data = PageData {
        title: opts.title.clone(),
        fps: take.fps(),
        frames: take.n_frames(),
        markers: take.labels().to_vec(),
        positions: base64(&f32_bytes(take.positions())),
        valid: base64(
            &take
                .validity()
                .iter()
                .map(|&v| v as u8)
                .collect::<Vec<u8>>(),
        ),
        triangles: mesh.triangles,
        rotation,
        translation,
        segments: take
            .alignment
            .iter()
            .flat_map(|a| a.segments())
            .map(|s| (s.start, s.end, s.phoneme.symbol().to_string()))
            .collect(),
        emotion: take.meta.emotion.map(|e| e.name().to_string()),
        synthetic: take.meta.synthetic,
        audio: opts.audio_wav.as_deref().map(base64),
    };
    serde_json::to_string(&data).map_err(|e| Error::Internal(e.to_string()))
}

/// A page template with the face drawing and `json` (the page data) put in.
pub(crate) fn fill_page(template: &str, json: &str) -> String {
    // JSON inside <script>: keep "</script>" from closing it.
    template
        .replace(FACE_SLOT, FACE_JS)
        .replace(DATA_SLOT, &json.replace("</", "<\\/"))
}

/// Coordinates as little-endian `f32`, as the pages read them.
pub(crate) fn f32_bytes(xs: &[f64]) -> Vec<u8> {
    xs.iter().flat_map(|x| (*x as f32).to_le_bytes()).collect()
}

/// Per-marker mean over valid samples; `None` for a marker never seen.
fn mean_frame(take: &Take) -> Vec<Option<[f64; 3]>> {
    (0..take.n_markers())
        .map(|j| {
            let pts: Vec<[f64; 3]> = (0..take.n_frames())
                .filter(|&f| take.is_valid(f, j))
                .map(|f| take.point(f, j))
                .collect();
            let n = pts.len() as f64;
            (!pts.is_empty()).then(|| {
                pts.iter().fold([0.0; 3], |a, p| {
                    [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]
                })
            })
        })
        .collect()
}

type View = (FaceMesh, [f64; 9], [f64; 3]);

/// The layout most of the take's markers belong to (at least 80% of its
/// markers present), with each layout marker's column, if the take has it.
fn partial_layout(labels: &[String]) -> Option<(&'static MarkerLayout, Vec<Option<usize>>)> {
    MarkerLayout::builtin_names()
        .filter_map(|n| MarkerLayout::builtin(n).ok())
        .map(|l| {
            (
                l,
                l.markers
                    .iter()
                    .map(|m| labels.iter().position(|x| *x == m.name))
                    .collect::<Vec<_>>(),
            )
        })
        .filter(|(l, cols)| cols.iter().flatten().count() * 5 >= l.len() * 4)
        .max_by_key(|(_, cols)| cols.iter().flatten().count())
}

/// The surface (take columns) and the transform to a frontal view. Markers
/// never seen in the take are left out of both.
fn surface_and_view(take: &Take, mean: &[Option<[f64; 3]>]) -> Result<View> {
    let Some((layout, column)) = partial_layout(take.labels()) else {
        return Ok(unknown_markers(mean));
    };
    let seen = |i: usize| {
        column[i]
            .and_then(|c| mean[c])
            .map(|p| (column[i].unwrap_or(0), p))
    };
    let face: Vec<usize> = (0..layout.len())
        .filter(|&i| layout.markers[i].role == Role::Face && seen(i).is_some())
        .collect();
    let by_layout = match layout_mesh(layout) {
        Some(m) => (*m).clone(),
        None => {
            let pts: Vec<[f64; 3]> = face.iter().map(|&i| seen(i).expect("seen").1).collect();
            triangulate(&face, &pts, &layout.holes, &|i| i)
        }
    };
    let triangles = by_layout
        .triangles
        .iter()
        .filter_map(|t| Some([seen(t[0])?.0, seen(t[1])?.0, seen(t[2])?.0]))
        .collect();
    let pairs: Option<Vec<([f64; 3], [f64; 3])>> = face
        .iter()
        .map(|&i| Some((seen(i)?.1, layout.markers[i].rest?)))
        .collect();
    let fit = pairs.and_then(|pairs| {
        let (src, dst): (Vec<_>, Vec<_>) = pairs.into_iter().unzip();
        fit_rigid(&src, &dst)
    });
    let (r, t) = match fit {
        Some(s) => {
            let m = s.rotation;
            (
                [
                    m[(0, 0)],
                    m[(0, 1)],
                    m[(0, 2)],
                    m[(1, 0)],
                    m[(1, 1)],
                    m[(1, 2)],
                    m[(2, 0)],
                    m[(2, 1)],
                    m[(2, 2)],
                ],
                [s.translation.x, s.translation.y, s.translation.z],
            )
        }
        None => {
            let pts: Vec<[f64; 3]> = face.iter().map(|&i| seen(i).expect("seen").1).collect();
            let c = centroid(&pts);
            (
                [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                [-c[0], -c[1], -c[2]],
            )
        }
    };
    Ok((FaceMesh { triangles }, r, t))
}

/// Markers of no known layout: view them square-on to their principal plane
/// (largest spread across, next up), triangulated as seen from there.
fn unknown_markers(mean: &[Option<[f64; 3]>]) -> View {
    let ids: Vec<usize> = (0..mean.len()).filter(|&j| mean[j].is_some()).collect();
    let pts: Vec<[f64; 3]> = ids.iter().map(|&j| mean[j].expect("seen")).collect();
    let c = centroid(&pts);
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for p in &pts {
        let d = nalgebra::Vector3::new(p[0] - c[0], p[1] - c[1], p[2] - c[2]);
        cov += d * d.transpose();
    }
    let eig = nalgebra::SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let x = eig.eigenvectors.column(order[0]).into_owned();
    let y = eig.eigenvectors.column(order[1]).into_owned();
    let z = x.cross(&y);
    let r = [x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]];
    let t = [0, 1, 2].map(|k| -(r[3 * k] * c[0] + r[3 * k + 1] * c[1] + r[3 * k + 2] * c[2]));
    let flat: Vec<[f64; 3]> = pts
        .iter()
        .map(|p| {
            [0, 1, 2].map(|k| r[3 * k] * p[0] + r[3 * k + 1] * p[1] + r[3 * k + 2] * p[2] + t[k])
        })
        .collect();
    (triangulate(&ids, &flat, &[], &|i| i), r, t)
}

fn centroid(p: &[[f64; 3]]) -> [f64; 3] {
    let n = p.len().max(1) as f64;
    p.iter().fold([0.0; 3], |a, x| {
        [a[0] + x[0] / n, a[1] + x[1] / n, a[2] + x[2] / n]
    })
}

/// Standard base64 with padding (RFC 4648), as the pages decode it.
fn base64(bytes: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}
