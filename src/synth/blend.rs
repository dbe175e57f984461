//! From chosen nodes to motion. Each node is time-warped onto its target
//! segment (a linear map of time, continued past the segment's ends into the
//! node's own take). At each join `b_j` the two pieces differ by an offset
//! `d_j`; a displacement map (after Kovar and Gleicher's motion graphs) moves
//! each piece by half of it, fading out over `spread` on either side, so
//! that the pieces meet. The corrected pieces are then joined by a smooth
//! partition of unity: the weight moves from one piece to the next by the C¹
//! smoothstep over `[b_j − h, b_j + h]`. Position and velocity are
//! continuous at every join. Markers are then reconstructed from the region PCA.

use super::db::MotionDb;
use crate::metric::FacePem;
use crate::phoneme::Segment;

/// The C¹ step from 0 (u ≤ 0) to 1 (u ≥ 1).
fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Widths of the blend, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlendWidths {
    /// Half-width `h` of the cross-fade at each join.
    pub crossfade: f64,
    /// How far each side of a join its offset is spread.
    pub spread: f64,
}

/// Blended LRC, `n_frames × K`, frame `f` at time `f / fps`.
pub fn render_lrc(
    db: &MotionDb,
    segments: &[Segment],
    nodes: &[u32],
    n_frames: usize,
    fps: f64,
    widths: BlendWidths,
) -> Vec<f64> {
    let k = db.dims();
    let h = widths.crossfade.max(1e-6);
    let spread = widths.spread.max(1e-6);
    let offsets = join_offsets(db, segments, nodes);
    let rise = |t: f64, j: usize| smoothstep((t - segments[j].end + h) / (2.0 * h));
    let mut out = vec![0.0; n_frames * k];
    let mut piece = vec![0.0; k];
    let (mut lo, mut jlo) = (0, 0);
    for f in 0..n_frames {
        let t = f as f64 / fps;
        while lo + 1 < segments.len() && segments[lo].end + h <= t {
            lo += 1;
        }
        while jlo + 1 < segments.len() && segments[jlo].end + spread <= t {
            jlo += 1;
        }
        let row = &mut out[f * k..(f + 1) * k];
        for i in lo..segments.len() {
            if segments[i].start - h > t {
                break;
            }
            let left = if i == 0 { 1.0 } else { rise(t, i - 1) };
            let right = if i + 1 == segments.len() {
                0.0
            } else {
                rise(t, i)
            };
            let w = left - right;
            if w <= 0.0 {
                continue;
            }
            warped(db, &segments[i], nodes[i], t, &mut piece);
            // Piece i takes +½ d_j of the joins at or after its end, −½ d_j before it.
            for j in jlo..segments.len() - 1 {
                let u = (t - segments[j].end).abs() / spread;
                if segments[j].end - spread >= t {
                    break;
                }
                let fade = 1.0 - smoothstep(u);
                if fade > 0.0 {
                    let s = if j >= i { 0.5 } else { -0.5 } * fade;
                    let d = &offsets[j * k..(j + 1) * k];
                    piece.iter_mut().zip(d).for_each(|(p, d)| *p += s * d);
                }
            }
            row.iter_mut().zip(&piece).for_each(|(o, p)| *o += w * p);
        }
    }
    out
}

/// `d_j = X_{j+1}(b_j) − X_j(b_j)` for each join, flat `joins × K`.
fn join_offsets(db: &MotionDb, segments: &[Segment], nodes: &[u32]) -> Vec<f64> {
    let k = db.dims();
    let mut out = vec![0.0; segments.len().saturating_sub(1) * k];
    let (mut a, mut b) = (vec![0.0; k], vec![0.0; k]);
    for j in 0..segments.len().saturating_sub(1) {
        let t = segments[j].end;
        warped(db, &segments[j], nodes[j], t, &mut a);
        warped(db, &segments[j + 1], nodes[j + 1], t, &mut b);
        for (o, (a, b)) in out[j * k..(j + 1) * k].iter_mut().zip(a.iter().zip(&b)) {
            *o = b - a;
        }
    }
    out
}

/// Node `node` warped onto `seg`, at time `t` (possibly outside `seg`).
fn warped(db: &MotionDb, seg: &Segment, node: u32, t: f64, out: &mut [f64]) {
    let n = &db.nodes()[node as usize];
    let len = f64::from(n.end - n.start);
    let s = f64::from(n.start) + (t - seg.start) / seg.duration().max(1e-9) * len;
    db.sample(n.take, s, out);
}

/// Marker positions (layout order, frame-major) from LRC: each region's
/// markers from its PCA; the others (head, neck) at the reference face.
pub fn reconstruct(model: &FacePem, lrc: &[f64]) -> Vec<f64> {
    let k: usize = model.regions.iter().map(|r| r.dims()).sum();
    let m = model.markers.len();
    let n = lrc.len() / k.max(1);
    let rest: Vec<f64> = model.reference_face.iter().flatten().copied().collect();
    let mut out = Vec::with_capacity(n * m * 3);
    for f in 0..n {
        out.extend_from_slice(&rest);
        let frame = &mut out[f * m * 3..];
        let mut o = f * k;
        for r in &model.regions {
            let coords = r.reconstruct(&lrc[o..o + r.dims()]);
            for (q, &j) in r.markers.iter().enumerate() {
                frame[3 * j..3 * j + 3].copy_from_slice(&coords[3 * q..3 * q + 3]);
            }
            o += r.dims();
        }
    }
    out
}
