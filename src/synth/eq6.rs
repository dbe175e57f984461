//! The search cost of Eq. 6, `Cost = PhoMtchCost + ConstrCost + SmoCost`,
//! over a trellis of candidate motion nodes per target segment:
//!
//! * PhoMtchCost = `w_pho · (identity + ½·ctx(prev) + ½·ctx(next) + ½·|ln(d_node / d_target)|)`,
//!   identity 0 for the same phoneme, 1 for the same viseme class only, 2 for
//!   neither; ctx 0 for the same neighbouring phoneme, ½ for the same viseme, 1 else;
//! * ConstrCost = `EC(node, Emo)` (Eq. 7 or 8, pluggable) + `w_key` × RMS
//!   distance (mm per face marker) of the node to each key shape in its
//!   segment, both as displacement from their neutral faces;
//! * SmoCost = `w_smo` × RMS mismatch (mm per face marker) of the LRC of the
//!   displacement from each node's neutral face and of `τ`× its velocity at
//!   the join, 0 when the nodes follow each other in a take.

use super::cost::{EmotionCost, NodeEmotion};
use super::db::{JoinRows, MotionDb, NodeId};
use super::exact::Layer;
use super::search::Costs;
use super::target::Target;
use crate::error::{Error, Result};
use crate::phoneme::{Phoneme, Segment};
use rayon::prelude::*;
use serde::Serialize;

/// Weights of Eq. 6 and of the search, checked by [`Weights::check`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Weights {
    /// `w_pho`, the weight of PhoMtchCost.
    pub phoneme: f64,
    /// `C` of Eqs. 7–8, the weight of the emotion cost.
    pub emotion: f64,
    /// `w_key`, per mm of distance to a key shape.
    pub key: f64,
    /// `w_smo`, per mm of mismatch at a join.
    pub smooth: f64,
    /// `τ`, seconds: how velocity mismatch (mm/s) weighs against position (mm).
    pub velocity_s: f64,
    /// A beam: candidates kept per segment (the cheapest by PhoMtchCost +
    /// ConstrCost). `None`, the default, searches them all, exactly.
    pub max_candidates: Option<usize>,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            phoneme: 1.0,
            emotion: 2.0,
            key: 5.0,
            smooth: 2.0,
            velocity_s: 0.01,
            max_candidates: None,
        }
    }
}

impl Weights {
    pub fn check(&self) -> Result<()> {
        for (name, v) in [
            ("weights.phoneme", self.phoneme),
            ("weights.emotion", self.emotion),
            ("weights.key", self.key),
            ("weights.smooth", self.smooth),
            ("weights.velocity_s", self.velocity_s),
        ] {
            if !(v.is_finite() && (0.0..=1e6).contains(&v)) {
                return Err(Error::setting(
                    name,
                    format!("must be a number from 0 to 1e6, got {v}"),
                ));
            }
        }
        if let Some(k) = self.max_candidates
            && !(1..=100_000).contains(&k)
        {
            return Err(Error::setting(
                "weights.max_candidates",
                format!("must be 1 to 100000, got {k}"),
            ));
        }
        Ok(())
    }
}

/// The cost terms of one node at one segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Terms {
    pub phoneme_match: f64,
    /// EC plus key shapes.
    pub constraint: f64,
    pub emotion: f64,
}

/// Eq. 6 for one target.
pub struct Eq6<'a> {
    pub db: &'a MotionDb,
    pub target: &'a Target,
    pub ec: &'a dyn EmotionCost,
    pub weights: Weights,
    /// Key shapes per segment: `(fraction of the segment, key index)`.
    keys: Vec<Vec<(f64, usize)>>,
    /// `1 / sqrt(face markers)`: turns LRC distances into RMS mm per marker.
    per_marker: f64,
}

fn context(a: Phoneme, b: Phoneme) -> f64 {
    if a == b {
        0.0
    } else if a.viseme() == b.viseme() {
        0.5
    } else {
        1.0
    }
}

impl<'a> Eq6<'a> {
    pub fn new(
        db: &'a MotionDb,
        target: &'a Target,
        ec: &'a dyn EmotionCost,
        weights: Weights,
        face_markers: usize,
    ) -> Eq6<'a> {
        let mut keys = vec![Vec::new(); target.segments.len()];
        for (k, key) in target.keys.iter().enumerate() {
            if target.segments.is_empty() {
                break;
            }
            let i = target
                .segments
                .iter()
                .position(|s| key.time < s.end)
                .unwrap_or(target.segments.len() - 1);
            let s = &target.segments[i];
            keys[i].push((((key.time - s.start) / s.duration()).clamp(0.0, 1.0), k));
        }
        Eq6 {
            db,
            target,
            ec,
            weights,
            keys,
            per_marker: 1.0 / (face_markers.max(1) as f64).sqrt(),
        }
    }

    fn segment(&self, i: usize) -> &Segment {
        &self.target.segments[i]
    }

    fn neighbour(&self, i: usize, d: isize) -> Phoneme {
        let j = i as isize + d;
        if j < 0 {
            return Phoneme::silence();
        }
        self.target
            .segments
            .get(j as usize)
            .map_or(Phoneme::silence(), |s| s.phoneme)
    }

    /// The three terms of `node` at segment `i`.
    pub fn terms(&self, i: usize, node: NodeId) -> Terms {
        let n = self.db.node(node);
        let seg = self.segment(i);
        let identity = if n.phoneme == seg.phoneme {
            0.0
        } else if n.phoneme.viseme() == seg.phoneme.viseme() {
            1.0
        } else {
            2.0
        };
        let ratio = (self.db.duration(node) / seg.duration().max(1e-3))
            .ln()
            .abs();
        let pho = identity
            + 0.5 * context(n.prev, self.neighbour(i, -1))
            + 0.5 * context(n.next, self.neighbour(i, 1))
            + 0.5 * ratio;
        let emo = NodeEmotion {
            label: self.db.label(node),
            pov: n.pov,
        };
        let target = self.target.emotion.at(0.5 * (seg.start + seg.end));
        let ec = self.ec.cost(&emo, target);
        let key: f64 = self.keys[i]
            .iter()
            .map(|&(u, k)| self.key_distance(node, u, &self.target.keys[k].lrc))
            .sum();
        Terms {
            phoneme_match: self.weights.phoneme * pho,
            constraint: ec + self.weights.key * key,
            emotion: ec,
        }
    }

    /// RMS distance (mm per marker) of the node's displacement from its
    /// actor's neutral face at fraction `u` to the key's (both as LRC).
    fn key_distance(&self, node: NodeId, u: f64, key: &[f64]) -> f64 {
        let n = self.db.node(node);
        let f = n.start as usize + (u * f64::from(n.end - n.start - 1)).round() as usize;
        let h = super::KEY_HALF_WIDTH;
        let around = f.saturating_sub(h)..(f + h + 1).min(self.db.takes()[n.take as usize].frames);
        let w = 1.0 / around.len() as f64;
        let rest = &self.db.header.actors[self.db.actor_of(n.take)].rest_lrc;
        let d2: f64 = (0..key.len())
            .map(|j| {
                let x: f64 = around
                    .clone()
                    .map(|g| f64::from(self.db.frame(n.take, g)[j]))
                    .sum();
                (x * w - rest[j] - key[j]).powi(2)
            })
            .sum();
        d2.sqrt() * self.per_marker
    }

    /// SmoCost of `b` following `a`.
    pub fn smoothness(&self, a: NodeId, b: NodeId) -> f64 {
        if self.db.successor(a) == Some(b) {
            return 0.0;
        }
        let (exit, entry) = self.db.join_states(a, b);
        let k = exit.len() / 2;
        let (mut p, mut v) = (0.0f64, 0.0f64);
        for j in 0..k {
            let d = f64::from(exit[j]) - f64::from(entry[j]);
            p += d * d;
            let d = f64::from(exit[k + j]) - f64::from(entry[k + j]);
            v += d * d;
        }
        let tau = self.weights.velocity_s;
        self.smooth_scale() * (p + tau * tau * v).sqrt()
    }

    /// Every candidate the phoneme rule admits at segment `i`: the nodes of its
    /// phoneme, else of its viseme class, else every node.
    pub fn pool(&self, i: usize) -> Vec<NodeId> {
        let p = self.segment(i).phoneme;
        [self.db.of_phoneme(p), self.db.of_viseme(p.viseme())]
            .into_iter()
            .find(|c| !c.is_empty())
            .map_or_else(|| self.db.ids().collect(), <[NodeId]>::to_vec)
    }

    /// The whole trellis of [`Eq6::pool`]s for [`super::exact::optimum`],
    /// in the rows of `joins`.
    pub fn exact_layers(&self, joins: &JoinRows) -> (Vec<Layer>, Vec<Vec<NodeId>>) {
        let pools: Vec<Vec<NodeId>> = (0..self.target.segments.len())
            .map(|i| self.pool(i))
            .collect();
        let layers = pools
            .par_iter()
            .enumerate()
            .map(|(i, pool)| Layer {
                rows: pool.iter().map(|&n| joins.row(n)).collect(),
                unary: pool.iter().map(|&n| self.unary(i, n.index())).collect(),
            })
            .collect();
        (layers, pools)
    }

    /// SmoCost per unit of distance in [`MotionDb::join_space`].
    pub fn smooth_scale(&self) -> f64 {
        self.weights.smooth * self.per_marker
    }

    /// The beam of segment `i`: the cheapest `k` of its [`Eq6::pool`] by their
    /// own terms (ties by node order, so the result never depends on threads).
    pub fn candidates(&self, i: usize, k: usize) -> Vec<NodeId> {
        let mut scored: Vec<(f64, NodeId)> = self
            .pool(i)
            .into_iter()
            .map(|n| (self.unary(i, n.index()), n))
            .collect();
        let keep = k.min(scored.len());
        let by = |a: &(f64, NodeId), b: &(f64, NodeId)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        if keep < scored.len() {
            scored.select_nth_unstable_by(keep, by);
            scored.truncate(keep);
        }
        scored.sort_by(by);
        scored.into_iter().map(|(_, n)| n).collect()
    }
}

impl Costs for Eq6<'_> {
    fn unary(&self, i: usize, node: usize) -> f64 {
        let t = self.terms(i, NodeId(node as u32));
        t.phoneme_match + t.constraint
    }

    fn pair(&self, _i: usize, prev: usize, node: usize) -> f64 {
        self.smoothness(NodeId(prev as u32), NodeId(node as u32))
    }
}
