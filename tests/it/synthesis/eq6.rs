//! Eq. 6's terms against the paper's formula, recomputed here from the
//! database's nodes and frames: PhoMtchCost, ConstrCost (Eq. 7 and key
//! shapes) and SmoCost, for random nodes of random targets, at weights that
//! differ from each other and from the defaults, so a term that read
//! another's weight, frame or neighbour would show.

use super::{db, model, random_target};
use facepem::phoneme::Phoneme;
use facepem::synth::cost::LabelCost;
use facepem::synth::db::NodeId;
use facepem::synth::eq6::{Eq6, Weights};
use facepem::synth::face_markers;
use facepem::synth::search::Costs;
use facepem::synth::target::KeyShape;
use rand::{RngExt, SeedableRng};

const WEIGHTS: Weights = Weights {
    phoneme: 1.3,
    emotion: 0.7,
    key: 2.5,
    smooth: 1.7,
    velocity_s: 0.02,
    max_candidates: None,
};

/// PhoMtchCost's identity and context scores (Section 5.1).
fn identity(a: Phoneme, b: Phoneme) -> f64 {
    if a == b {
        0.0
    } else if a.viseme() == b.viseme() {
        1.0
    } else {
        2.0
    }
}

fn context(a: Phoneme, b: Phoneme) -> f64 {
    identity(a, b) / 2.0
}

/// A node's LRC at frame `f` of its take, as f64.
fn lrc(take: u32, f: usize) -> Vec<f64> {
    db().frame(take, f).iter().map(|&x| f64::from(x)).collect()
}

/// Position (displacement from the actor's rest face) and velocity per
/// second (backward difference; forward at a take's first frame).
fn state(take: u32, f: usize) -> (Vec<f64>, Vec<f64>) {
    let d = db();
    let frames = d.takes()[take as usize].frames;
    let rest = &d.header.actors[d.actor_of(take)].rest_lrc;
    let x = lrc(take, f);
    let (a, b) = if f > 0 {
        (lrc(take, f - 1), x.clone())
    } else {
        (x.clone(), lrc(take, (f + 1).min(frames - 1)))
    };
    let fps = d.header.fps;
    (
        x.iter().zip(rest).map(|(x, r)| x - r).collect(),
        a.iter().zip(&b).map(|(a, b)| (b - a) * fps).collect(),
    )
}

/// SmoCost of `b` after `a`: RMS mismatch per face marker of position and
/// `τ` × velocity, from `a`'s frame after its end to `b`'s first.
fn smoothness(a: NodeId, b: NodeId, per_marker: f64) -> f64 {
    let d = db();
    if d.successor(a) == Some(b) {
        return 0.0;
    }
    let (na, nb) = (d.node(a), d.node(b));
    let frames = d.takes()[na.take as usize].frames;
    let (xa, va) = state(na.take, (na.end as usize).min(frames - 1));
    let (xb, vb) = state(nb.take, nb.start as usize);
    let sq = |p: &[f64], q: &[f64]| p.iter().zip(q).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
    let tau = WEIGHTS.velocity_s;
    WEIGHTS.smooth * per_marker * (sq(&xa, &xb) + tau * tau * sq(&va, &vb)).sqrt()
}

/// RMS distance per face marker from the key to the node's displacement
/// at fraction `u` of it, averaged over `KEY_HALF_WIDTH` frames each side.
fn key_distance(node: NodeId, u: f64, key: &KeyShape, per_marker: f64) -> f64 {
    let d = db();
    let n = d.node(node);
    let frames = d.takes()[n.take as usize].frames as i64;
    let centre = i64::from(n.start) + (u * f64::from(n.end - n.start - 1)).round() as i64;
    let h = facepem::synth::KEY_HALF_WIDTH as i64;
    let window: Vec<usize> = (centre - h..=centre + h)
        .filter(|&f| (0..frames).contains(&f))
        .map(|f| f as usize)
        .collect();
    let rest = &d.header.actors[d.actor_of(n.take)].rest_lrc;
    let mut mean = vec![0.0; d.dims()];
    for &f in &window {
        for (m, x) in mean.iter_mut().zip(lrc(n.take, f)) {
            *m += x / window.len() as f64;
        }
    }
    let d2: f64 = (0..mean.len())
        .map(|j| (mean[j] - rest[j] - key.lrc[j]).powi(2))
        .sum();
    d2.sqrt() * per_marker
}

fn close(a: f64, b: f64, tolerance: f64) -> bool {
    (a - b).abs() <= tolerance * (1.0 + b.abs())
}

#[test]
fn eq6s_terms_equal_the_papers_formula_from_the_databases_frames() {
    let d = db();
    let ec = LabelCost { c: WEIGHTS.emotion };
    let per_marker = 1.0 / (face_markers(model()) as f64).sqrt();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
    let (mut checked, mut keyed, mut by_identity) = (0, 0, [0; 3]);
    for _ in 0..6 {
        let mut t = random_target(&mut rng);
        // Key shapes: some frame's displacement, at random times (the first
        // at the very start, where a window is cut by the take's edge).
        for k in 0..3 {
            let n = d.node(NodeId(rng.random_range(0..d.nodes().len() as u32)));
            let (x, _) = state(n.take, n.start as usize);
            let time = if k == 0 {
                0.0
            } else {
                rng.random_range(0.0..t.duration())
            };
            t.keys.push(KeyShape { time, lrc: x });
        }
        let eq6 = Eq6::new(d, &t, &ec, WEIGHTS, face_markers(model()));
        let n_seg = t.segments.len();
        // Each key belongs to the first segment that ends after it.
        let segment_of = |time: f64| {
            t.segments
                .iter()
                .position(|s| time < s.end)
                .unwrap_or(n_seg - 1)
        };
        let neighbour = |i: usize, step: isize| {
            let j = i as isize + step;
            if j < 0 || j as usize >= n_seg {
                Phoneme::silence()
            } else {
                t.segments[j as usize].phoneme
            }
        };
        for (i, seg) in t.segments.iter().enumerate() {
            // The phoneme rule: the segment's phoneme, else its viseme class, else all.
            let pool = eq6.pool(i);
            let same: Vec<NodeId> = d
                .ids()
                .filter(|&n| d.node(n).phoneme == seg.phoneme)
                .collect();
            let class: Vec<NodeId> = d
                .ids()
                .filter(|&n| d.node(n).phoneme.viseme() == seg.phoneme.viseme())
                .collect();
            let want = [same, class]
                .into_iter()
                .find(|c| !c.is_empty())
                .unwrap_or_else(|| d.ids().collect());
            assert_eq!(pool, want, "the pool of segment {i} ({})", seg.phoneme);
            // Nodes from the pool and from anywhere (other phonemes and classes).
            let mut nodes: Vec<NodeId> = (0..4)
                .map(|_| pool[rng.random_range(0..pool.len())])
                .collect();
            nodes.extend((0..4).map(|_| NodeId(rng.random_range(0..d.nodes().len() as u32))));
            for node in nodes {
                let n = d.node(node);
                let id = identity(n.phoneme, seg.phoneme);
                by_identity[id as usize] += 1;
                let duration = f64::from(n.end - n.start) / d.header.fps;
                let pho = WEIGHTS.phoneme
                    * (id
                        + 0.5 * context(n.prev, neighbour(i, -1))
                        + 0.5 * context(n.next, neighbour(i, 1))
                        + 0.5 * (duration / seg.duration().max(1e-3)).ln().abs());
                // Eq. 7 at the segment's middle.
                let target = t.emotion.at(0.5 * (seg.start + seg.end));
                let emo = WEIGHTS.emotion
                    * if d.label(node) == Some(target) {
                        0.0
                    } else {
                        1.0
                    };
                let keys: f64 = t
                    .keys
                    .iter()
                    .filter(|k| segment_of(k.time) == i)
                    .map(|k| {
                        keyed += 1;
                        let u = ((k.time - seg.start) / seg.duration()).clamp(0.0, 1.0);
                        key_distance(node, u, k, per_marker)
                    })
                    .sum();
                let terms = eq6.terms(i, node);
                assert!(
                    close(terms.phoneme_match, pho, 1e-12),
                    "PhoMtchCost {} vs {pho}",
                    terms.phoneme_match
                );
                assert!(
                    close(terms.emotion, emo, 1e-12),
                    "EC {} vs {emo}",
                    terms.emotion
                );
                let constraint = emo + WEIGHTS.key * keys;
                assert!(
                    close(terms.constraint, constraint, 1e-9),
                    "ConstrCost {} vs {constraint}",
                    terms.constraint
                );
                assert!(close(eq6.unary(i, node.index()), pho + constraint, 1e-9));
                checked += 1;
            }
        }
        // SmoCost: random pairs and each take's own continuations.
        for _ in 0..40 {
            let a = NodeId(rng.random_range(0..d.nodes().len() as u32));
            let b = match d.successor(a) {
                Some(s) if rng.random_bool(0.3) => s,
                _ => NodeId(rng.random_range(0..d.nodes().len() as u32)),
            };
            let want = smoothness(a, b, per_marker);
            let have = eq6.smoothness(a, b);
            // The database keeps its join states as f32.
            assert!(close(have, want, 1e-4), "SmoCost {have} vs {want}");
            assert_eq!(eq6.pair(0, a.index(), b.index()), have);
            assert_eq!(
                have == 0.0,
                d.successor(a) == Some(b),
                "zero only for a continuation"
            );
        }
    }
    eprintln!("{checked} terms checked, {keyed} with a key; identity 0/1/2: {by_identity:?}");
    assert!(by_identity.iter().all(|&n| n >= 10), "{by_identity:?}");
    assert!(keyed >= 10, "{keyed} keyed terms");
}

/// The beam keeps the cheapest `k` of the pool by own cost, ties by node.
#[test]
fn eq6s_beam_is_the_pools_cheapest_by_own_cost() {
    let d = db();
    let ec = LabelCost { c: WEIGHTS.emotion };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let t = random_target(&mut rng);
    let eq6 = Eq6::new(d, &t, &ec, WEIGHTS, face_markers(model()));
    for i in 0..t.segments.len() {
        let mut all: Vec<(f64, NodeId)> = eq6
            .pool(i)
            .into_iter()
            .map(|n| (eq6.unary(i, n.index()), n))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for k in [1, 7, all.len(), all.len() + 5] {
            let want: Vec<NodeId> = all.iter().take(k).map(|x| x.1).collect();
            assert_eq!(eq6.candidates(i, k), want, "segment {i}, k {k}");
        }
    }
}
