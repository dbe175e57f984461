//! The blend (`synth::blend::render`) recomputed from its module's
//! description alone, frame by frame: the time-warp, the pinned frames
//! (contacts and key shapes), the joins moved to where the pieces differ
//! least, the reaches stopped at pinned frames, and the displacement map of
//! each join's position and velocity offsets. Any change to what the viewer
//! sees between the chosen nodes shows here.

use super::small;
use facepem::phoneme::Segment;
use facepem::synth::blend::{BlendWidths, render};
use facepem::synth::db::{MotionDb, NodeId};

/// One node warped onto output frames `[a, b)` and shown on `[from, to)`.
#[derive(Clone)]
struct Shown {
    node: NodeId,
    a: usize,
    b: usize,
    from: usize,
    to: usize,
    pins: Vec<usize>,
}

impl Shown {
    /// The node's displacement at output frame position `t`: its frames
    /// `[start, end)` mapped linearly onto `[a, b)`.
    fn at(&self, db: &MotionDb, t: f64) -> Vec<f64> {
        let n = db.node(self.node);
        let s = f64::from(n.start)
            + (t - self.a as f64) * f64::from(n.end - n.start) / (self.b - self.a) as f64;
        let mut out = vec![0.0; 3 * db.face_len()];
        db.displacement(n.take, s, &mut out);
        out
    }
}

fn sub(x: &[f64], y: &[f64]) -> Vec<f64> {
    x.iter().zip(y).map(|(a, b)| a - b).collect()
}

fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    3.0 * u * u - 2.0 * u * u * u
}

/// The blend as the module's documentation describes it; also returns each
/// node's layout.
fn oracle(
    db: &MotionDb,
    segments: &[Segment],
    path: &[NodeId],
    n: usize,
    fps: f64,
    w: BlendWidths,
    keys: &[f64],
) -> (Vec<f64>, Vec<Shown>) {
    let frame = |t: f64| ((t * fps).round().max(0.0) as usize).min(n);
    let mut shown: Vec<Shown> = segments
        .iter()
        .zip(path)
        .map(|(s, &node)| (frame(s.start), frame(s.end), node))
        .filter(|&(a, b, _)| b > a)
        .map(|(a, b, node)| Shown {
            node,
            a,
            b,
            from: a,
            to: b,
            pins: vec![],
        })
        .collect();
    let last = shown.len() - 1;
    (shown[0].a, shown[0].from) = (0, 0);
    (shown[last].b, shown[last].to) = (n, n);
    let keys: Vec<usize> = keys.iter().map(|&t| frame(t).min(n - 1)).collect();
    for p in &mut shown {
        let node = db.node(p.node);
        if let Some(c) = node.contact {
            let f = p.a as f64
                + f64::from(c - node.start) * (p.b - p.a) as f64 / f64::from(node.end - node.start);
            p.pins.push((f.round() as usize).clamp(p.a, p.b - 1));
        }
        p.pins.extend(keys.iter().filter(|&&k| p.a <= k && k < p.b));
        p.pins.sort();
    }
    // Each join, left to right, moves up to `shift` frames to the cut where
    // the pieces differ least in position and velocity (one frame each side
    // at least, never past a pinned frame); ties go to the boundary, then the
    // earlier frame.
    let shift = (w.shift * fps).round() as usize;
    for j in 0..last {
        let (p, q) = (&shown[j], &shown[j + 1]);
        let nominal = p.to;
        let lo = (p.from + 1)
            .max(p.pins.last().map_or(0, |c| c + 1))
            .max(nominal.saturating_sub(shift));
        let hi = (q.to - 1)
            .min(q.pins.first().copied().unwrap_or(n))
            .min(nominal + shift);
        let cost = |cut: usize| {
            let t = cut as f64 - 0.5;
            [(0.0, 1.0), (-2.0, 0.5), (2.0, 0.5)]
                .iter()
                .map(|&(h, weight)| {
                    weight
                        * sub(&p.at(db, t + h), &q.at(db, t + h))
                            .iter()
                            .map(|d| d * d)
                            .sum::<f64>()
                })
                .sum::<f64>()
        };
        let costs: Vec<(usize, f64)> = (lo..=hi).map(|c| (c, cost(c))).collect();
        let least = costs.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
        let cut = costs
            .iter()
            .filter(|c| c.1 <= least + 1e-9)
            .min_by_key(|c| (c.0.abs_diff(nominal), c.0))
            .map_or(nominal, |c| c.0);
        shown[j].to = cut;
        shown[j + 1].from = cut;
    }
    // Each join's offsets, shared by the reach each side allows (up to
    // `spread`, and never past a pinned frame).
    let spread = (w.spread * fps).max(1.0);
    let velocity = (w.velocity * fps).max(1.0);
    let pins: Vec<f64> = shown
        .iter()
        .flat_map(|p| p.pins.iter().map(|&c| c as f64))
        .collect();
    struct Join {
        at: f64,
        d: Vec<f64>,
        v: Vec<f64>,
        alpha: f64,
        before: f64,
        after: f64,
    }
    let joins: Vec<Join> = (0..last)
        .map(|j| {
            let (p, q) = (&shown[j], &shown[j + 1]);
            let at = p.to as f64 - 0.5;
            let before = pins
                .iter()
                .filter(|&&c| c < at)
                .map(|c| at - c)
                .fold(spread, f64::min);
            let after = pins
                .iter()
                .filter(|&&c| c > at)
                .map(|c| c - at)
                .fold(spread, f64::min);
            let slope = |s: &Shown| sub(&s.at(db, at + 2.0), &s.at(db, at - 2.0));
            Join {
                at,
                d: sub(&q.at(db, at), &p.at(db, at)),
                v: sub(&slope(q), &slope(p)).iter().map(|x| x / 4.0).collect(),
                alpha: before / (before + after),
                before,
                after,
            }
        })
        .collect();
    let width = 3 * db.face_len();
    let mut out = vec![0.0; n * width];
    for (i, p) in shown.iter().enumerate() {
        for f in p.from..p.to {
            let t = f as f64;
            let mut x = p.at(db, t);
            for (j, join) in joins.iter().enumerate() {
                // Frames of pieces before the join take α of it, after it α − 1.
                let (share, reach) = if i <= j {
                    (join.alpha, join.before)
                } else {
                    (join.alpha - 1.0, join.after)
                };
                let dt = t - join.at;
                if dt.abs() >= reach {
                    continue;
                }
                let fade = |u: f64| 1.0 - smoothstep(u.abs());
                let (a, b) = (
                    share * fade(dt / reach),
                    share * dt * fade(dt / velocity.min(reach)),
                );
                for ((x, d), v) in x.iter_mut().zip(&join.d).zip(&join.v) {
                    *x += a * d + b * v;
                }
            }
            out[f * width..][..width].copy_from_slice(&x);
        }
    }
    (out, shown)
}

/// A deterministic path: random nodes, some followed by their take's next
/// node at its own timing, segments from one to 25 frames (times off the
/// frame grid; closures often one or two), and a few key-shape times.
fn fixture(db: &MotionDb, seed: u64) -> (Vec<Segment>, Vec<NodeId>, Vec<f64>) {
    let mut state = seed;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let fps = db.header.fps;
    let count = db.nodes().len();
    let (mut segments, mut path) = (Vec::new(), Vec::new());
    let mut t = 0.0;
    while path.len() < 60 {
        let node = match path.last().and_then(|&p| db.successor(p)) {
            Some(s) if next() < 0.3 => s,
            _ => NodeId((next() * count as f64) as u32 % count as u32),
        };
        // Closures squeezed into a frame or two as well: their contact may
        // round to the piece's end.
        let frames = if db.node(node).contact.is_some() && next() < 0.4 {
            1.0 + next()
        } else if next() < 0.5 {
            f64::from(db.node(node).end - db.node(node).start)
        } else {
            1.0 + (next() * 24.0).floor() + next() * 0.8
        };
        let end = t + frames / fps;
        segments.push(Segment {
            phoneme: db.node(node).phoneme,
            start: t,
            end,
        });
        path.push(node);
        t = end;
    }
    // One key at the very end, which the last frame shows.
    let keys = (0..4).map(|_| next() * t).chain([t]).collect();
    (segments, path, keys)
}

#[test]
fn the_blend_is_the_displacement_map_its_module_describes() {
    let (_, _, db) = small();
    let fps = db.header.fps;
    let width = 3 * db.face_len();
    let defaults = BlendWidths {
        velocity: 0.05,
        spread: 0.25,
        shift: 0.03,
    };
    let wide = BlendWidths {
        velocity: 0.08,
        spread: 0.6,
        shift: 0.06,
    };
    let (mut moved, mut cuts, mut pinned, mut short) = (0, 0, 0, 0);
    for (seed, widths) in [(1, defaults), (2, wide), (3, wide)] {
        let (segments, path, keys) = fixture(db, seed);
        let n = (segments.last().unwrap().end * fps).round() as usize;
        let got = render(db, &segments, &path, n, fps, widths, &keys);
        let (want, shown) = oracle(db, &segments, &path, n, fps, widths, &keys);
        assert_eq!(got.len(), n * width);
        let (worst, at) = got
            .iter()
            .zip(&want)
            .enumerate()
            .map(|(i, (a, b))| ((a - b).abs(), i / width))
            .fold((0.0, 0), |m, c| if c.0 > m.0 { c } else { m });
        assert!(
            worst <= 1e-9,
            "seed {seed}: frame {at} is {worst} mm off the documented blend"
        );
        // Pinned frames show the recording itself.
        for p in &shown {
            for &f in &p.pins {
                let raw = p.at(db, f as f64);
                let off = (0..width)
                    .map(|k| (got[f * width + k] - raw[k]).abs())
                    .fold(0.0, f64::max);
                assert!(
                    off <= 1e-9,
                    "seed {seed}: pinned frame {f} is {off} mm off its recording"
                );
            }
        }
        moved += shown.windows(2).filter(|p| p[0].to != p[1].a).count();
        cuts += shown.len() - 1;
        pinned += shown.iter().map(|p| p.pins.len()).sum::<usize>();
        short += shown.iter().filter(|p| p.b - p.a <= 3).count();
    }
    // The fixture exercises every rule: joins moved, frames pinned, pieces
    // too short to move a join far.
    assert!(
        moved * 5 >= cuts && moved < cuts,
        "{moved} of {cuts} joins moved"
    );
    assert!(pinned >= 20, "{pinned} pinned frames");
    assert!(short >= 5, "{short} pieces of three frames or fewer");
    eprintln!(
        "{moved} of {cuts} joins moved, {pinned} frames pinned, {short} pieces of ≤ 3 frames"
    );
}
