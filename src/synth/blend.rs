//! From chosen nodes to motion, in marker space: the face markers of the
//! chosen nodes as recorded, moved onto one face as displacement from each
//! actor's mean face, joined so that position and velocity are continuous,
//! with every lip gesture reached exactly as recorded.
//!
//! 1. **Time-warp.** Segment `i` covers output frames `[a, b)` (its times
//!    rounded to frames, as the nodes were cut); its node's frames
//!    `[start, end)` are mapped linearly onto them and the node's take
//!    continues past both ends. A node shown at its own take's timing is
//!    therefore shown frame for frame.
//! 2. **Joins.** Between consecutive pieces, at the midpoint `τ` between
//!    their frames, the pieces differ by `d` in position and `v` in velocity.
//!    A displacement map (after Kovar and Gleicher's motion graphs) moves
//!    every frame before the join by `α·d` and every frame after it by
//!    `−(1 − α)·d`, each fading out with a C¹ smoothstep over its side's
//!    reach, and likewise `α·v·(t − τ)` and `−(1 − α)·v·(t − τ)` over the
//!    (shorter) velocity reach: the corrected pieces meet with equal velocity.
//! 3. **Contacts.** A node with a lip gesture ([`super::contact`]) is shown
//!    as recorded at its contact frame, and so is the node under each key
//!    shape at the key's time: no join's reach crosses such a frame (each side reaches at most `spread`, and never past the nearest
//!    contact on that side), and each side takes the share of the offset
//!    its reach allows, `α = reach_before / (reach_before + reach_after)`.
//!    So the lips meet where the recording's met, whatever the neighbours
//!    were, and a free neighbour absorbs what a pinned piece cannot.

use super::db::{MotionDb, NodeId};
use crate::phoneme::Segment;
use rayon::prelude::*;

/// The C¹ step from 0 (u ≤ 0) to 1 (u ≥ 1).
fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// The C¹ fade from 1 (u = 0) to 0 (u ≥ 1), flat at both ends.
fn fade(u: f64) -> f64 {
    1.0 - smoothstep(u.abs())
}

/// Widths of the blend, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlendWidths {
    /// How far each side of a join its velocity mismatch is absorbed.
    pub velocity: f64,
    /// How far each side of a join its position offset is spread.
    pub spread: f64,
    /// How far a join may move off its segment boundary to where the two
    /// pieces match best.
    pub shift: f64,
}

/// One segment: its node warped onto output frames `[a, b)`, shown on
/// frames `[from, to)` (the join between two pieces may move a little off
/// the segment boundary, to where they match best), with the output frames
/// that must show it as recorded (its contact, key shapes), in order.
#[derive(Debug, Clone)]
struct Piece {
    a: usize,
    b: usize,
    from: usize,
    to: usize,
    node: NodeId,
    pins: Vec<usize>,
}

impl Piece {
    /// The node's (fractional) frame shown at output frame position `f`.
    fn source(&self, db: &MotionDb, f: f64) -> f64 {
        let n = db.node(self.node);
        let rate = f64::from(n.end - n.start) / (self.b - self.a) as f64;
        f64::from(n.start) + (f - self.a as f64) * rate
    }

    fn sample(&self, db: &MotionDb, f: f64, out: &mut [f64]) {
        let take = db.node(self.node).take;
        db.displacement(take, self.source(db, f), out);
    }

    /// The output frame showing the node's contact frame, if it has one.
    fn contact(&self, db: &MotionDb) -> Option<usize> {
        let n = db.node(self.node);
        let c = n.contact?;
        let f = self.a as f64
            + f64::from(c - n.start) * (self.b - self.a) as f64 / f64::from(n.end - n.start);
        Some((f.round() as usize).clamp(self.a, self.b - 1))
    }
}

/// A join between consecutive pieces at frame position `at` (between two
/// frames): the offsets `d` and `v` (per frame), `3F` values each, the share
/// `alpha` taken before it, and how far it reaches on each side (frames).
struct Join {
    at: f64,
    d: Vec<f64>,
    v: Vec<f64>,
    alpha: f64,
    before: f64,
    after: f64,
}

/// Frame step of the velocity estimate at a join (two frames each side: the
/// one-frame difference is mostly marker noise).
const VELOCITY_STEP: f64 = 2.0;

/// The pieces of `segments` that cover at least one of `n_frames` frames.
fn pieces(segments: &[Segment], nodes: &[NodeId], n_frames: usize, fps: f64) -> Vec<Piece> {
    let frame = |t: f64| ((t * fps).round().max(0.0) as usize).min(n_frames);
    let mut out: Vec<Piece> = segments
        .iter()
        .zip(nodes)
        .map(|(s, &node)| {
            let (a, b) = (frame(s.start), frame(s.end));
            Piece {
                a,
                b,
                from: a,
                to: b,
                node,
                pins: Vec::new(),
            }
        })
        .filter(|p| p.b > p.a)
        .collect();
    // The first piece starts the clip and the last one ends it.
    if let Some(p) = out.first_mut() {
        (p.a, p.from) = (0, 0);
    }
    if let Some(p) = out.last_mut() {
        (p.b, p.to) = (n_frames, n_frames);
    }
    out
}

/// Moves each join by up to `shift` frames to where its two pieces differ
/// least (position, and velocity per frame), keeping every piece at least a
/// frame long and every contact frame inside its own piece.
fn place_joins(db: &MotionDb, pieces: &mut [Piece], shift: usize, w: usize) {
    let (mut x, mut y) = (vec![0.0; w], vec![0.0; w]);
    for j in 0..pieces.len().saturating_sub(1) {
        let (p, q) = (&pieces[j], &pieces[j + 1]);
        let lo = (p.from + 1).max(p.pins.last().map_or(0, |c| c + 1));
        let hi = (q.to - 1).min(q.pins.first().copied().unwrap_or(usize::MAX));
        let nominal = p.to;
        let mut best = (f64::INFINITY, nominal);
        for cut in nominal.saturating_sub(shift).max(lo)..=(nominal + shift).min(hi) {
            let at = cut as f64 - 0.5;
            let mut cost = 0.0;
            for (h, weight) in [(0.0, 1.0), (-VELOCITY_STEP, 0.5), (VELOCITY_STEP, 0.5)] {
                p.sample(db, at + h, &mut x);
                q.sample(db, at + h, &mut y);
                cost += weight * x.iter().zip(&y).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
            }
            // Ties go to the segment boundary, then to the earlier frame.
            let key = (cost, cut.abs_diff(nominal));
            if key.0 < best.0 - 1e-9
                || ((key.0 - best.0).abs() <= 1e-9 && key.1 < best.1.abs_diff(nominal))
            {
                best = (cost, cut);
            }
        }
        pieces[j].to = best.1;
        pieces[j + 1].from = best.1;
    }
}

/// The offsets between `p` and the following `q` at their join, reaching
/// at most `spread` frames to each side and never past a contact.
fn join(db: &MotionDb, p: &Piece, q: &Piece, w: usize, reach: (f64, f64)) -> Join {
    let at = p.to as f64 - 0.5;
    let (mut x, mut y) = (vec![0.0; w], vec![0.0; w]);
    let mut d = vec![0.0; w];
    p.sample(db, at, &mut x);
    q.sample(db, at, &mut y);
    d.iter_mut()
        .zip(x.iter().zip(&y))
        .for_each(|(d, (x, y))| *d = y - x);
    let mut v = vec![0.0; w];
    let h = VELOCITY_STEP;
    for (piece, sign) in [(q, 1.0), (p, -1.0)] {
        piece.sample(db, at + h, &mut x);
        piece.sample(db, at - h, &mut y);
        v.iter_mut()
            .zip(x.iter().zip(&y))
            .for_each(|(v, (a, b))| *v += sign * (a - b) / (2.0 * h));
    }
    let (before, after) = reach;
    Join {
        at,
        d,
        v,
        alpha: before / (before + after),
        before,
        after,
    }
}

/// The blend of one clip.
struct Blend<'a> {
    db: &'a MotionDb,
    pieces: Vec<Piece>,
    /// `joins[j]` lies between `pieces[j]` and `pieces[j + 1]`.
    joins: Vec<Join>,
    /// Velocity reach, frames.
    velocity: f64,
}

impl Blend<'_> {
    /// Piece `i` at output frame `f`, with its join displacements added.
    fn corrected(&self, i: usize, f: usize, out: &mut [f64]) {
        let t = f as f64;
        self.pieces[i].sample(self.db, t, out);
        for (j, join) in self.joins.iter().enumerate() {
            let dt = t - join.at;
            // Frames before the join take α of it, frames after it 1 − α.
            let (share, reach) = if j >= i {
                (join.alpha, join.before)
            } else {
                (join.alpha - 1.0, join.after)
            };
            let u = dt / reach;
            if u.abs() >= 1.0 {
                continue;
            }
            let (a, b) = (
                share * fade(u),
                share * dt * fade(dt / self.velocity.min(reach)),
            );
            for ((o, d), v) in out.iter_mut().zip(&join.d).zip(&join.v) {
                *o += a * d + b * v;
            }
        }
    }
}

/// The blended displacement from the neutral face, `n_frames × 3F` (the
/// database's face markers), frame `f` at time `f / fps`; besides the
/// contacts, the frames of `keys` (seconds) are shown as recorded.
pub fn render(
    db: &MotionDb,
    segments: &[Segment],
    nodes: &[NodeId],
    n_frames: usize,
    fps: f64,
    widths: BlendWidths,
    keys: &[f64],
) -> Vec<f64> {
    let w = 3 * db.face_len();
    if n_frames == 0 {
        return Vec::new();
    }
    let mut pieces = pieces(segments, nodes, n_frames, fps);
    let keys: Vec<usize> = keys
        .iter()
        .map(|&t| ((t * fps).round().max(0.0) as usize).min(n_frames - 1))
        .collect();
    for p in &mut pieces {
        p.pins = p
            .contact(db)
            .into_iter()
            .chain(keys.iter().copied().filter(|k| (p.a..p.b).contains(k)))
            .collect();
        p.pins.sort_unstable();
    }
    place_joins(db, &mut pieces, (widths.shift * fps).round() as usize, w);
    let spread = (widths.spread * fps).max(1.0);
    let contacts: Vec<f64> = pieces
        .iter()
        .flat_map(|p| p.pins.iter().map(|&c| c as f64))
        .collect();
    let joins = pieces
        .windows(2)
        .map(|p| {
            let at = p[0].to as f64 - 0.5;
            let before = contacts
                .iter()
                .rev()
                .find(|&&c| c < at)
                .map_or(spread, |c| (at - c).min(spread));
            let after = contacts
                .iter()
                .find(|&&c| c > at)
                .map_or(spread, |c| (c - at).min(spread));
            join(db, &p[0], &p[1], w, (before, after))
        })
        .collect();
    let blend = Blend {
        db,
        pieces,
        joins,
        velocity: (widths.velocity * fps).max(1.0),
    };
    // Each frame is its piece's, corrected: independent, so in parallel.
    let mut piece = vec![None; n_frames];
    for (i, p) in blend.pieces.iter().enumerate() {
        piece[p.from..p.to].fill(Some(i));
    }
    let mut out = vec![0.0; n_frames * w];
    out.par_chunks_mut(w)
        .zip(&piece)
        .enumerate()
        .for_each(|(f, (o, i))| {
            if let Some(i) = *i {
                blend.corrected(i, f, o);
            }
        });
    out
}
