//! What a user would otherwise pick, to measure the synthesis against.
//!
//! * [`VisemeKeys`]: lip sync the way Rhubarb-style tools animate — one pose
//!   per viseme class, placed at each segment's centre and interpolated
//!   smoothly (a C¹ Catmull–Rom spline through the keys).
//! * [`warp_onto`]: another speaker — the same sentence said by another
//!   actor, time-warped segment by segment onto the target's alignment. A
//!   ceiling more than a baseline: real speech, someone else's.

use crate::phoneme::{Segment, inventory};
use crate::synth::db::MotionDb;
use crate::synth::target::contiguous;

/// One displacement from the neutral face (`3F` values, the database's face
/// markers) per viseme class: the mean over the database's nodes of that
/// class at their centre frames.
pub struct VisemeKeys {
    keys: Vec<Option<Vec<f64>>>,
}

impl VisemeKeys {
    pub fn from_db(db: &MotionDb) -> VisemeKeys {
        let w = 3 * db.face_len();
        let n = inventory().visemes().count();
        let mut sums = vec![(vec![0.0; w], 0usize); n];
        let mut x = vec![0.0; w];
        for node in db.nodes() {
            let centre = f64::from(node.start + node.end - 1) / 2.0;
            db.displacement(node.take, centre.floor(), &mut x);
            let s = &mut sums[node.phoneme.viseme().index()];
            s.0.iter_mut().zip(&x).for_each(|(s, x)| *s += x);
            s.1 += 1;
        }
        VisemeKeys {
            keys: sums
                .into_iter()
                .map(|(s, k)| (k > 0).then(|| s.into_iter().map(|v| v / k as f64).collect()))
                .collect(),
        }
    }

    /// The displacement of every frame (`n_frames × 3F`): a key at each
    /// segment's centre, a Catmull–Rom spline between, held before the first
    /// and after the last. Visemes the database never saw are left out.
    pub fn render(&self, segments: &[Segment], n_frames: usize, fps: f64) -> Vec<f64> {
        let keys: Vec<(f64, &[f64])> = segments
            .iter()
            .filter_map(|s| {
                let k = self.keys[s.phoneme.viseme().index()].as_deref()?;
                Some((0.5 * (s.start + s.end) * fps, k))
            })
            .collect();
        let w = self.keys.iter().flatten().next().map_or(0, Vec::len);
        let mut out = vec![0.0; n_frames * w];
        if keys.is_empty() {
            return out;
        }
        // Tangents (per frame) by central differences, zero at the ends.
        let tangent = |i: usize, c: usize| -> f64 {
            if i == 0 || i + 1 == keys.len() {
                return 0.0;
            }
            let (a, b) = (&keys[i - 1], &keys[i + 1]);
            (b.1[c] - a.1[c]) / (b.0 - a.0).max(1e-9)
        };
        let mut k = 0;
        for f in 0..n_frames {
            let t = f as f64;
            let row = &mut out[f * w..(f + 1) * w];
            if t <= keys[0].0 {
                row.copy_from_slice(keys[0].1);
                continue;
            }
            while k + 1 < keys.len() && keys[k + 1].0 < t {
                k += 1;
            }
            if k + 1 == keys.len() {
                row.copy_from_slice(keys[k].1);
                continue;
            }
            let (t0, t1) = (keys[k].0, keys[k + 1].0);
            let h = (t1 - t0).max(1e-9);
            let u = ((t - t0) / h).clamp(0.0, 1.0);
            let (h00, h10, h01, h11) = (
                2.0 * u.powi(3) - 3.0 * u * u + 1.0,
                u.powi(3) - 2.0 * u * u + u,
                -2.0 * u.powi(3) + 3.0 * u * u,
                u.powi(3) - u * u,
            );
            for (c, o) in row.iter_mut().enumerate() {
                *o = h00 * keys[k].1[c]
                    + h10 * h * tangent(k, c)
                    + h01 * keys[k + 1].1[c]
                    + h11 * h * tangent(k + 1, c);
            }
        }
        out
    }
}

/// Another speaker's take (`positions`: frames × `width`, aligned by
/// `segments`) time-warped onto `target` at `fps`: each target segment shows
/// the same segment of the other take, linearly; when the two do not say the
/// same phonemes, the whole take is scaled to the target's length instead.
pub fn warp_onto(
    positions: &[f64],
    width: usize,
    segments: &[Segment],
    target: &[Segment],
    n_frames: usize,
    fps: f64,
) -> Vec<f64> {
    let frames = positions.len() / width.max(1);
    let src_end = segments.last().map_or(0.0, |s| s.end);
    let (src, dst) = (
        contiguous(segments, src_end),
        contiguous(target, n_frames as f64 / fps),
    );
    let same = src.len() == dst.len() && src.iter().zip(&dst).all(|(a, b)| a.phoneme == b.phoneme);
    let mut out = vec![0.0; n_frames * width];
    let mut i = 0;
    for f in 0..n_frames {
        let t = f as f64 / fps;
        let s = if same {
            while i + 1 < dst.len() && dst[i].end <= t {
                i += 1;
            }
            let u = ((t - dst[i].start) / dst[i].duration().max(1e-9)).clamp(0.0, 1.0);
            (src[i].start + u * src[i].duration()) * fps
        } else {
            t / (n_frames as f64 / fps).max(1e-9) * src_end * fps
        };
        let s = s.clamp(0.0, (frames - 1) as f64);
        let (f0, w) = (s.floor() as usize, s - s.floor());
        let f1 = (f0 + 1).min(frames - 1);
        for c in 0..width {
            out[f * width + c] =
                positions[f0 * width + c] * (1.0 - w) + positions[f1 * width + c] * w;
        }
    }
    out
}
