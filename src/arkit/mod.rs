//! ARKit blendshape curves from a clip, in the Live Link Face CSV layout.
//!
//! The 52 ARKit blendshapes (jawOpen, mouthClose, mouthSmileLeft, …) are
//! what Live Link Face records and ARKit- or MetaHuman-style rigs consume.
//! A clip becomes curves in four steps:
//!
//! 1. the clip's **neutral face** — given (an actor's neutral take, the face
//!    a synthesis was rendered on) or else the clip's own bilabial closures
//!    (all its frames without an alignment);
//! 2. **head motion** removed by the rigid fit of each frame's head markers
//!    onto the neutral's, and reported as yaw, pitch and roll;
//! 3. the neutral mapped onto the basis's by Horn's similarity, so that a
//!    face of any size and pose reads in the basis's millimetres;
//! 4. per frame the weights in [0, 1] that best reproduce the face markers'
//!    displacement from the neutral, with a small temporal smoothness term
//!    ([`solve`]).
//!
//! ```
//! use facepem::arkit::{Basis, NAMES};
//! let basis = Basis::shipped();
//! assert_eq!(basis.shapes.len(), NAMES.len());
//! // jawOpen at 0.4 moves the chin down.
//! let mut w = [0.0; 52];
//! w[17] = 0.4;
//! let face = basis.pose(&w);
//! let chin = basis.markers.iter().position(|m| m == "MENTON").unwrap();
//! assert!(face[chin][1] < basis.neutral[chin][1] - 5.0);
//! ```

pub mod basis;
mod livelink;
pub mod solve;

pub use basis::{Basis, NAMES};
pub use livelink::{LIVE_LINK_FPS, to_live_link_csv};

use crate::error::{Error, Result};
use crate::layout::MarkerLayout;
use crate::preprocess::{Similarity, fit_horn, fit_rigid};
use crate::take::Take;
use nalgebra::{Matrix3, Rotation3, Vector3};

/// Default weight of the smoothness term, mm² per unit weight step between
/// frames: small against every shape's own size (12–16 000 mm²), so that it
/// only steadies the combinations of shapes the markers barely tell apart;
/// at 0.1 the weights of made-up motion already lag by 0.02 where the lip
/// shapes change fast.
pub const SMOOTHNESS: f64 = 0.02;

/// How to solve a clip's curves.
#[derive(Debug, Clone, Copy)]
pub struct ArkitOptions<'a> {
    pub basis: &'a Basis,
    /// λ of [`solve`], ≥ 0.
    pub smoothness: f64,
    pub neutral: Neutral<'a>,
}

/// The face the weights are measured from: one position per marker of the
/// clip (its label order), in the clip's coordinates.
#[derive(Debug, Clone, Copy)]
pub enum Neutral<'a> {
    /// ARKit's neutral itself (jaw closed, lips touching): used as it is.
    Exact(&'a [[f64; 3]]),
    /// A face at rest, from a neutral take ([`neutral_for`]): its lips and
    /// jaw are closed as far as the clip's most closed frames
    /// ([`close_the_lips`], [`close_the_jaw`]).
    AtRest(&'a [[f64; 3]]),
    /// The clip's own face at rest ([`estimate_neutral`]), closed likewise.
    Estimated,
}

/// A clip's blendshape curves.
#[derive(Debug, Clone, PartialEq)]
pub struct Curves {
    pub fps: f64,
    /// Per frame, the 52 weights in [`NAMES`] order.
    pub weights: Vec<[f64; 52]>,
    /// Per frame, the head's yaw, pitch and roll from the neutral, radians:
    /// right-handed about the face's up (y), left (x) and forward (z) axes.
    pub head: Vec<[f64; 3]>,
    /// Per frame, the RMS distance of the face markers from their position
    /// through the weights, in the clip's mm.
    pub residual_mm: Vec<f64>,
    /// How far the neutral's jaw was closed (`jawOpen` of the neutral as
    /// found) before solving; see [`close_the_jaw`].
    pub jaw_closed_by: f64,
    /// How the solve went ([`solve::Solution`]).
    pub steps: usize,
    pub converged: bool,
}

impl Basis {
    /// The face markers at `weights` (one per shape, [`NAMES`] order).
    pub fn pose(&self, weights: &[f64; 52]) -> Vec<[f64; 3]> {
        let mut out = self.neutral.clone();
        for (s, &w) in self.shapes.iter().zip(weights) {
            if w != 0.0 {
                for (p, d) in out.iter_mut().zip(&s.field) {
                    (0..3).for_each(|k| p[k] += w * d[k]);
                }
            }
        }
        out
    }

    /// The built-in layout this basis is for.
    pub fn layout(&self) -> Result<&'static MarkerLayout> {
        MarkerLayout::builtin(&self.layout)
    }
}

/// The face markers the curves show, through the basis: a take of the
/// basis's markers in its face-local frame (mm), for checking a solve.
pub fn reconstruct(curves: &Curves, basis: &Basis) -> Result<Take> {
    let positions: Vec<f64> = curves
        .weights
        .iter()
        .flat_map(|w| basis.pose(w).into_iter().flatten())
        .collect();
    let valid = vec![true; positions.len() / 3];
    Take::new(curves.fps, basis.markers.clone(), positions, valid).map_err(Error::Internal)
}

/// A clip's face, read in the basis's frame: per frame the displacement of
/// the basis's markers from the neutral (`3M`, basis mm), and how the clip
/// was mapped there.
#[derive(Debug, Clone)]
pub struct Displacements {
    pub d: Vec<Vec<f64>>,
    /// The clip's neutral face in the basis's frame (the frames are `rest + d`
    /// before [`close_the_lips`] and [`close_the_jaw`]).
    pub rest: Vec<[f64; 3]>,
    /// Clip mm per basis mm is `1 / scale`.
    pub scale: f64,
    /// The clip's axes onto the basis's.
    pub rotation: Matrix3<f64>,
    /// Per frame, the rigid map onto the neutral's head pose (`None`
    /// without three head markers).
    pub stabilise: Vec<Option<Similarity>>,
    /// See [`close_the_lips`], basis mm.
    pub lips_closed_by: f64,
    /// See [`close_the_jaw`].
    pub jaw_closed_by: f64,
}

/// The clip's ARKit curves.
pub fn curves(take: &Take, opts: &ArkitOptions) -> Result<Curves> {
    let x = displacements(take, opts)?;
    let fields = fields(opts.basis);
    let solver = solve::Solver::new(&fields, &rigid_fields(&opts.basis.neutral));
    let sol = solver.solve(&x.d, opts.smoothness);
    let m = opts.basis.markers.len() as f64;
    let residual_mm = sol
        .weights
        .iter()
        .zip(&x.d)
        .map(|(w, d)| {
            let fit = solver.displacement(w);
            let ss: f64 = fit.iter().zip(d).map(|(a, b)| (a - b).powi(2)).sum();
            (ss / m).sqrt() / x.scale
        })
        .collect();
    let weights = sol
        .weights
        .iter()
        .map(|w| {
            let mut all = [0.0; 52];
            for ((&j, o), &x) in solver.shapes.iter().zip(&solver.opposite).zip(w) {
                all[j] = x.max(0.0);
                if let Some(o) = *o {
                    all[o] = (-x).max(0.0);
                }
            }
            all
        })
        .collect();
    let head = x
        .stabilise
        .iter()
        .map(|s| {
            s.as_ref()
                .map_or([0.0; 3], |s| yaw_pitch_roll(&x.rotation, &s.rotation))
        })
        .collect();
    Ok(Curves {
        jaw_closed_by: x.jaw_closed_by,
        fps: take.fps(),
        weights,
        head,
        residual_mm,
        steps: sol.steps,
        converged: sol.converged,
    })
}

/// The six rigid motions of the neutral face (mm per unit; rotations about
/// its centroid, 1 mm at 100 mm): unbounded weights in the fit, which take up
/// what the head markers' fit left of the head's motion (their noise moves
/// the whole face by up to a millimetre), so that no shape has to.
fn rigid_fields(neutral: &[[f64; 3]]) -> Vec<Vec<f64>> {
    let m = neutral.len().max(1) as f64;
    let c = neutral
        .iter()
        .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]])
        .map(|x| x / m);
    let mut out: Vec<Vec<f64>> = (0..3)
        .map(|k| {
            neutral
                .iter()
                .flat_map(|_| [0, 1, 2].map(|j| (j == k) as u8 as f64))
                .collect()
        })
        .collect();
    for axis in 0..3 {
        out.push(
            neutral
                .iter()
                .flat_map(|p| {
                    let r = Vector3::new(p[0] - c[0], p[1] - c[1], p[2] - c[2]) / 100.0;
                    let a = Vector3::ith(axis, 1.0).cross(&r);
                    [a[0], a[1], a[2]]
                })
                .collect(),
        );
    }
    out
}

/// Each shape's field, flattened (`3M`).
fn fields(basis: &Basis) -> Vec<Vec<f64>> {
    basis
        .shapes
        .iter()
        .map(|s| s.field.iter().flatten().copied().collect())
        .collect()
}

/// The clip's face in the basis's frame, ready to solve (module doc, steps 1–3).
pub fn displacements(take: &Take, opts: &ArkitOptions) -> Result<Displacements> {
    if !(opts.smoothness.is_finite() && opts.smoothness >= 0.0) {
        return Err(Error::setting(
            "smoothness",
            format!("must be a finite number ≥ 0, got {}", opts.smoothness),
        ));
    }
    let basis = opts.basis;
    let layout = basis.layout()?;
    let face = columns(take, &basis.markers, &basis.layout)?;
    let n = take.n_frames();
    if let Some((f, c)) = (0..n)
        .flat_map(|f| face.iter().map(move |&c| (f, c)))
        .find(|&(f, c)| !take.is_valid(f, c))
    {
        return Err(Error::invalid(format!(
            "ARKit curves cannot be solved across a gap: marker {} is missing at frame {f} (fill gaps first: facepem preprocess)",
            take.labels()[c]
        )));
    }
    let (neutral, at_rest): (Vec<[f64; 3]>, bool) = match opts.neutral {
        Neutral::Exact(n) | Neutral::AtRest(n) if n.len() != take.n_markers() => {
            return Err(Error::invalid(format!(
                "the neutral face has {} markers; the clip has {}",
                n.len(),
                take.n_markers()
            )));
        }
        Neutral::Exact(n) => (n.to_vec(), false),
        Neutral::AtRest(n) => (n.to_vec(), true),
        Neutral::Estimated => (estimate_neutral(take, layout), true),
    };
    let head: Vec<usize> = layout
        .head_reference
        .iter()
        .filter_map(|&i| take.marker_index(&layout.markers[i].name))
        .filter(|&c| (0..n).all(|f| take.is_valid(f, c)))
        .collect();
    // Frame → neutral's head pose; the identity without three head markers.
    let stabilise: Vec<Option<Similarity>> = (0..n)
        .map(|f| match head.len() >= 3 {
            true => {
                let src: Vec<[f64; 3]> = head.iter().map(|&c| take.point(f, c)).collect();
                let dst: Vec<[f64; 3]> = head.iter().map(|&c| neutral[c]).collect();
                fit_rigid(&src, &dst)
            }
            false => None,
        })
        .collect();
    let neutral_face: Vec<[f64; 3]> = face.iter().map(|&c| neutral[c]).collect();
    let onto = fit_horn(&neutral_face, &basis.neutral).ok_or_else(|| {
        Error::invalid("the neutral face's markers are (nearly) collinear: no face to read")
    })?;
    let into_basis = |p: [f64; 3]| onto.apply(p);
    let rest: Vec<[f64; 3]> = neutral_face.iter().map(|&p| into_basis(p)).collect();
    let mut d: Vec<Vec<f64>> = (0..n)
        .map(|f| {
            face.iter()
                .zip(&rest)
                .flat_map(|(&c, r)| {
                    let p = take.point(f, c);
                    let p = stabilise[f].as_ref().map_or(p, |s| s.apply(p));
                    let q = into_basis(p);
                    [q[0] - r[0], q[1] - r[1], q[2] - r[2]]
                })
                .collect()
        })
        .collect();
    let (lips_closed_by, jaw_closed_by) = match at_rest {
        true => (
            close_the_lips(&mut d, &rest, basis, layout),
            close_the_jaw(&mut d, &fields(basis)),
        ),
        false => (0.0, 0.0),
    };
    Ok(Displacements {
        d,
        rest,
        lips_closed_by,
        scale: onto.scale,
        rotation: onto.rotation,
        stabilise,
        jaw_closed_by,
    })
}

/// A neutral face at rest has the lips apart by a millimetre or so; ARKit's
/// has them touching. The lips are taken to touch where they are most
/// closed in the clip ([`CLOSED_QUANTILE`] of its frames by inner-lip
/// aperture: its bilabial closures) — markers sit a little off the lip's
/// edge, so a marker aperture of 0 is not contact. The neutral's aperture `a`
/// above that is the lips parted by `a`: that much of mouthUpperUp and
/// mouthLowerDown (both sides) is added to every frame's displacement, so
/// that lips which meet in the clip meet on the rig. Returns `a`, basis mm
/// (0 when the neutral's lips are already the most closed).
pub fn close_the_lips(
    d: &mut [Vec<f64>],
    rest: &[[f64; 3]],
    basis: &Basis,
    layout: &MarkerLayout,
) -> f64 {
    let Some(lips) = &layout.lips else {
        return 0.0;
    };
    let at = |i: usize| {
        basis
            .markers
            .iter()
            .position(|m| *m == layout.markers[i].name)
    };
    let Some(pairs) = lips
        .pairs
        .iter()
        .zip(&lips.up)
        .map(|(&[u, l], up)| Some((at(u)?, at(l)?, *up)))
        .collect::<Option<Vec<_>>>()
    else {
        return 0.0;
    };
    if d.is_empty() || pairs.is_empty() {
        return 0.0;
    }
    // Per pair, (upper − lower) · up: the smallest is the aperture.
    let aperture = |p: &dyn Fn(usize) -> [f64; 3]| {
        pairs
            .iter()
            .map(|&(u, l, up)| (0..3).map(|k| (p(u)[k] - p(l)[k]) * up[k]).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
    };
    let mut apertures: Vec<f64> = d
        .iter()
        .map(|d| aperture(&|i| [0, 1, 2].map(|k| rest[i][k] + d[3 * i + k])))
        .collect();
    let contact = quantile(&mut apertures, CLOSED_QUANTILE);
    let a = (aperture(&|i| rest[i]) - contact).max(0.0);
    if a > 0.0 {
        let k = a / basis::PARTED_LIPS_MM;
        let parts: Vec<&Vec<[f64; 3]>> = basis
            .shapes
            .iter()
            .filter(|s| s.name.starts_with("mouthUpperUp") || s.name.starts_with("mouthLowerDown"))
            .map(|s| &s.field)
            .collect();
        for d in d.iter_mut() {
            for f in &parts {
                for (x, v) in d.iter_mut().zip(f.iter().flatten()) {
                    *x += k * v;
                }
            }
        }
    }
    a
}

fn quantile(xs: &mut [f64], q: f64) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[((xs.len() - 1) as f64 * q).round() as usize]
}

/// The share of a clip's frames taken to have the lips together
/// ([`close_the_lips`]) and the jaw closed ([`close_the_jaw`]).
pub const CLOSED_QUANTILE: f64 = 0.05;

/// A neutral found at the bilabial closures has the lips together but the
/// jaw as open as the neighbouring vowels leave it; ARKit's neutral has it
/// closed. The jaw is taken to be as closed as in the clip's most closed
/// frames ([`CLOSED_QUANTILE`], by the displacement's projection on
/// jawOpen): the neutral found is then that neutral plus `e` of jawOpen and
/// of mouthClose (the lips together on a jaw open by `e`), which is added to
/// every frame's displacement. Returns `e` (0 when the neutral's jaw is
/// already the most closed).
pub fn close_the_jaw(d: &mut [Vec<f64>], fields: &[Vec<f64>]) -> f64 {
    let at = |name: &str| NAMES.iter().position(|n| *n == name).expect("ARKit name");
    let (jaw, close) = (&fields[at("jawOpen")], &fields[at("mouthClose")]);
    let jj: f64 = jaw.iter().map(|x| x * x).sum();
    if d.is_empty() || jj == 0.0 {
        return 0.0;
    }
    let mut open: Vec<f64> = d
        .iter()
        .map(|d| d.iter().zip(jaw).map(|(a, b)| a * b).sum::<f64>() / jj)
        .collect();
    let e = (-quantile(&mut open, CLOSED_QUANTILE)).max(0.0);
    if e > 0.0 {
        for d in d.iter_mut() {
            for ((x, j), c) in d.iter_mut().zip(jaw).zip(close) {
                *x += e * (j + c);
            }
        }
    }
    e
}

/// The clip's columns of `markers`, or which are missing.
fn columns(take: &Take, markers: &[String], layout: &str) -> Result<Vec<usize>> {
    let missing: Vec<&str> = markers
        .iter()
        .filter(|m| take.marker_index(m).is_none())
        .map(|m| m.as_str())
        .collect();
    if !missing.is_empty() {
        return Err(Error::invalid(format!(
            "the ARKit basis is for layout '{layout}'; the clip lacks {} of its face markers ({}{})",
            missing.len(),
            missing[..missing.len().min(4)].join(", "),
            if missing.len() > 4 { ", …" } else { "" }
        )));
    }
    Ok(markers
        .iter()
        .filter_map(|m| take.marker_index(m))
        .collect())
}

/// The neutral face of `clip` from a neutral take of the same face (see
/// [`estimate_neutral`]), one position per marker of the clip.
pub fn neutral_for(clip: &Take, neutral: &Take, basis: &Basis) -> Result<Vec<[f64; 3]>> {
    let layout = basis.layout()?;
    let face = estimate_neutral(neutral, layout);
    clip.labels()
        .iter()
        .map(|l| match neutral.marker_index(l) {
            Some(c) => Ok(face[c]),
            None => Err(Error::invalid(format!(
                "the neutral take has no marker {l}, which the clip has"
            ))),
        })
        .collect()
}

/// A take's own neutral face: the mean of its silences (at least
/// [`MIN_SILENCE_S`] of them, the face at rest) where it has an alignment,
/// else of its bilabial closures (the lips together, though the jaw and
/// the lips' rounding follow the neighbouring vowels), else of all its frames.
pub fn estimate_neutral(take: &Take, layout: &MarkerLayout) -> Vec<[f64; 3]> {
    let n = take.n_frames();
    let fps = take.fps();
    let frames_of = |segs: &mut dyn Iterator<Item = &crate::phoneme::Segment>| -> Vec<usize> {
        segs.flat_map(|s| {
            let a = ((s.start * fps).round().max(0.0) as usize).min(n);
            let b = ((s.end * fps).round().max(0.0) as usize).min(n);
            a..b
        })
        .collect()
    };
    let silences = match &take.alignment {
        Some(a) => frames_of(&mut a.segments().iter().filter(|s| s.phoneme.is_silence())),
        None => Vec::new(),
    };
    let closures = match (&layout.lips, &take.alignment, layout.bind(take.labels())) {
        (Some(lips), Some(a), Ok(cols)) if (silences.len() as f64) < MIN_SILENCE_S * fps => {
            let frames: Vec<Vec<f64>> = (0..n)
                .map(|f| cols.iter().flat_map(|&c| take.point(f, c)).collect())
                .collect();
            crate::synth::contact::closure_frames(lips, a.segments(), fps, n, |f| &frames[f])
        }
        _ => Vec::new(),
    };
    let frames: Vec<usize> = if silences.len() as f64 >= MIN_SILENCE_S * fps {
        silences
    } else if !closures.is_empty() {
        closures
    } else {
        (0..n).collect()
    };
    (0..take.n_markers())
        .map(|c| {
            let valid: Vec<[f64; 3]> = frames
                .iter()
                .filter(|&&f| take.is_valid(f, c))
                .map(|&f| take.point(f, c))
                .collect();
            let k = valid.len().max(1) as f64;
            valid
                .iter()
                .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]])
                .map(|x| x / k)
        })
        .collect()
}

/// Silence a take needs for its neutral face to be read there, seconds.
pub const MIN_SILENCE_S: f64 = 0.1;

/// The head's rotation from the neutral (`stabilise` undoes it), in the
/// basis's axes (`onto` maps the clip's onto them), as yaw, pitch, roll.
fn yaw_pitch_roll(onto: &Matrix3<f64>, stabilise: &Matrix3<f64>) -> [f64; 3] {
    let r = onto * stabilise.transpose() * onto.transpose();
    // Permute (x, y, z) → (z, x, y) so that nalgebra's roll-pitch-yaw
    // (about x, y, z) is ours about forward, left and up.
    let p = Matrix3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    let (roll, pitch, yaw) = Rotation3::from_matrix_unchecked(p * r * p.transpose()).euler_angles();
    [yaw, pitch, roll]
}
