//! The motion-node database of the synthesis (Section 5.1): one node per
//! phoneme occurrence of the corpus — phoneme, its neighbours, emotion label,
//! take and frame range — over two copies of each take's motion in the
//! model's normalised face frame:
//!
//! * the **LRC** (the model's region PCA), the space of FacePEM and of the
//!   search costs;
//! * the **face markers themselves**, at 0.01 mm, the motion the output is
//!   made of: the region PCA keeps 95% of the variance, which is right for
//!   features and wrong for lips that must meet.
//!
//! Each node's FacePEM POV is computed once on a window centred on it
//! (`CalcEmo` of Eq. 8, cached), and nodes whose lips must reach an extreme
//! (closures, rounding: [`super::contact`]) record the frame where they do.
//! Each actor's mean face is kept, so that motion can be moved from one
//! actor's face onto another's as displacement. Consecutive nodes of a take
//! are linked in a motion graph (petgraph), where a join costs nothing.
//!
//! The database records the identities of the model and corpus it was built
//! from; [`super::cache::open_or_build`] rebuilds a file that does not match.

use super::contact;
use super::duration::DurationModel;
use super::exact::JoinSpace;
use super::slab::Slab;
use super::target::contiguous;
use crate::corpus::Corpus;
use crate::emotion::EmotionScores;
use crate::error::{Error, Result};
use crate::layout::Lips;
use crate::metric::FacePem;
use crate::metric::features::Features;
use crate::phoneme::{Alignment, Phoneme, Viseme, inventory};
use crate::take::Take;
use petgraph::graph::{DiGraph, NodeIndex};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};

pub const DB_FORMAT: &str = "facepem-motion-db";
pub const DB_VERSION: u64 = 7;

/// Face-marker trajectories are stored as `i16` in this unit (mm): 0.01 mm.
pub const MARKER_UNIT_MM: f64 = 0.01;

/// Options of a database build, checked by [`DbConfig::check`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DbConfig {
    /// Length of the window each node's POV is computed on, seconds
    /// (centred on the node, clamped to its take).
    pub window_s: f64,
}

impl Default for DbConfig {
    fn default() -> Self {
        DbConfig { window_s: 1.0 }
    }
}

impl DbConfig {
    pub fn check(&self) -> Result<()> {
        if !(self.window_s >= 0.1 && self.window_s <= 30.0) {
            return Err(Error::setting(
                "window_s",
                format!("must be 0.1 to 30 s, got {}", self.window_s),
            ));
        }
        Ok(())
    }
}

/// What a database was built from; a cache is used only when all match.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identity {
    /// Hash of the model's JSON.
    pub model: String,
    /// Hash of the corpus manifest and the sizes and times of its files.
    pub corpus: String,
    pub config: DbConfig,
}

/// A take of the database.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DbTake {
    pub id: String,
    pub actor: String,
    pub sentence: String,
    #[serde(with = "crate::emotion::label_serde")]
    pub emotion: crate::emotion::Label,
    pub frames: usize,
}

/// An actor of the database, with two faces (normalised frame, every
/// layout marker):
///
/// * its **rest face**, the mean of its faces at the contact frames of its
///   bilabial closures — one articulatory state every actor reaches, lips
///   together, with the rest of the face averaged over its speech. Motion
///   moves between actors as displacement from it, so lips that meet on one
///   face meet on another (faces differ in how far apart their lips are on
///   average). An actor without bilabials falls back to the mean of all its
///   frames.
/// * its **neutral face**, which FacePEM+ reads its expressions against: the
///   mean of its neutral take, else of all its takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DbActor {
    pub id: String,
    pub rest: Vec<[f64; 3]>,
    /// The LRC of the rest face.
    pub rest_lrc: Vec<f64>,
    pub neutral: Vec<[f64; 3]>,
}

/// A motion node: one phoneme occurrence, frames `[start, end)` of its take.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Node {
    pub phoneme: Phoneme,
    pub prev: Phoneme,
    pub next: Phoneme,
    pub take: u32,
    pub start: u32,
    pub end: u32,
    /// FacePEM's POV (0–10) of the window around the node.
    pub pov: EmotionScores,
    /// For a phoneme with a lip gesture ([`contact::gesture`]), the frame of
    /// its take in `[start, end)` where the gesture is at its extreme.
    pub contact: Option<u32>,
}

/// Everything but the trajectories: the JSON part of the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DbHeader {
    pub format: String,
    pub version: u64,
    pub identity: Identity,
    pub synthetic: bool,
    /// False when the model had no viewer ratings: the nodes carry no POV.
    #[serde(default = "rated_default")]
    pub rated: bool,
    pub fps: f64,
    pub layout: String,
    /// LRC dimensions of the regions (the model's PCA).
    pub dims: Vec<usize>,
    /// Layout indices of the face markers whose trajectories are stored.
    pub face: Vec<usize>,
    /// Where the stored face markers are measured from (the model's
    /// reference face, at those markers), mm.
    pub anchor: Vec<[f64; 3]>,
    pub actors: Vec<DbActor>,
    pub takes: Vec<DbTake>,
    /// Binary in the file ([`super::cache`]), not JSON: a synthesis reads
    /// every node, and parsing them as text took most of its start.
    #[serde(skip)]
    pub nodes: Vec<Node>,
    pub durations: DurationModel,
}

fn rated_default() -> bool {
    true
}

/// The database, with its indexes.
pub struct MotionDb {
    pub header: DbHeader,
    /// LRC of every frame of every take, take after take, frame-major.
    lrc: Slab<f32>,
    take_offset: Vec<usize>,
    /// Face markers of every frame of every take (`header.face` × 3 per
    /// frame), as little-endian `i16` in [`MARKER_UNIT_MM`] from the anchor.
    markers: Slab<u8>,
    /// Per take, its actor's index.
    take_actor: Vec<u32>,
    /// Per actor, `anchor − mean face` at the face markers: added to a stored
    /// value it gives the displacement from the actor's mean face.
    to_displacement: Vec<Vec<f64>>,
    /// Consecutive nodes of one take, linked; node `i` is graph node `i`.
    pub graph: DiGraph<u32, ()>,
    successor: Vec<Option<NodeId>>,
    by_phoneme: Vec<Vec<NodeId>>,
    by_viseme: Vec<Vec<NodeId>>,
    /// Per node, the LRC of the displacement from its actor's mean face and
    /// its velocity (per second) at the frame after it (`exit`) and at its
    /// first frame (`entry`): `2K` values each. Joins are blended as
    /// displacement, so a join between actors costs only what moves.
    exit: Slab<f32>,
    entry: Slab<f32>,
    /// The exit and entry states as the exact search compares them, for the
    /// last `τ` asked (built once per database, not once per search; a file
    /// holds the one of the default `τ`).
    joins: Mutex<Option<(u64, Arc<JoinRows>)>>,
}

/// A database's [`JoinSpace`] and each node's row in it.
pub struct JoinRows {
    pub space: JoinSpace,
    pub(crate) row: Slab<u32>,
}

/// A database's arrays as read from its file ([`super::cache`]).
pub(crate) struct FileArrays {
    pub lrc: Slab<f32>,
    pub markers: Slab<u8>,
    pub exit: Slab<f32>,
    pub entry: Slab<f32>,
    /// For `τ` of these bits.
    pub joins: (u64, JoinRows),
}

impl JoinRows {
    pub fn row(&self, node: NodeId) -> u32 {
        self.row[node.index()]
    }

    /// Each node's row, in node order.
    pub fn rows(&self) -> &[u32] {
        &self.row
    }
}

/// A motion node: its index in the database's nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct NodeId(pub u32);

impl NodeId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl MotionDb {
    /// Assembles a database from its header, its LRC (`f32`, every frame of
    /// every take) and its face markers (little-endian `i16` in
    /// [`MARKER_UNIT_MM`] from the anchor, as [`MotionDb::raw_markers`]
    /// gives them), building the indexes.
    pub fn from_parts(header: DbHeader, lrc: Vec<f32>, markers: Vec<u8>) -> Result<MotionDb> {
        let mut db = Self::assemble(header, lrc.into(), markers.into())?;
        let (exit, entry) = db.join_states_of_nodes();
        (db.exit, db.entry) = (exit.into(), entry.into());
        Ok(db)
    }

    /// A database from its file's arrays, checked as [`MotionDb::from_parts`]
    /// checks its own, with the join states and space the file holds.
    pub(crate) fn from_file(header: DbHeader, a: FileArrays) -> Result<MotionDb> {
        let mut db = Self::assemble(header, a.lrc, a.markers)?;
        let (n, (bits, joins)) = (db.header.nodes.len(), a.joins);
        let states = n * 2 * db.dims();
        let rows_ok = joins.row.len() == n
            && joins.space.rows() == n
            && joins.row.iter().all(|&r| (r as usize) < n)
            && joins
                .space
                .successor
                .iter()
                .all(|&r| r == u32::MAX || (r as usize) < n);
        if a.exit.len() != states || a.entry.len() != states || !rows_ok {
            return Err(Error::invalid(
                "motion database: its join states do not match its nodes",
            ));
        }
        (db.exit, db.entry) = (a.exit, a.entry);
        db.joins = Mutex::new(Some((bits, Arc::new(joins))));
        Ok(db)
    }

    fn assemble(header: DbHeader, lrc: Slab<f32>, markers: Slab<u8>) -> Result<MotionDb> {
        let k: usize = header.dims.iter().sum();
        let mut take_offset = Vec::with_capacity(header.takes.len());
        let mut total = 0;
        for t in &header.takes {
            take_offset.push(total);
            total += t.frames;
        }
        let bad = |m: String| Err(Error::invalid(format!("motion database: {m}")));
        if lrc.len() != total * k || k == 0 {
            return bad(format!(
                "{} trajectory values for {total} frames × {k} dimensions",
                lrc.len()
            ));
        }
        let f = header.face.len();
        if markers.len() != total * f * 6 || f == 0 || header.anchor.len() != f {
            return bad(format!(
                "{} bytes of face markers for {total} frames × {f} markers",
                markers.len()
            ));
        }
        let m = header.actors.first().map_or(0, |a| a.rest.len());
        if header.face.iter().any(|&j| j >= m)
            || header
                .actors
                .iter()
                .any(|a| a.rest.len() != m || a.neutral.len() != m || a.rest_lrc.len() != k)
        {
            return bad("the actors' mean faces do not cover the face markers".into());
        }
        let take_actor = header
            .takes
            .iter()
            .map(|t| {
                header
                    .actors
                    .iter()
                    .position(|a| a.id == t.actor)
                    .map(|i| i as u32)
                    .ok_or_else(|| {
                        Error::invalid(format!("motion database: take {} has no actor entry", t.id))
                    })
            })
            .collect::<Result<Vec<u32>>>()?;
        for (i, n) in header.nodes.iter().enumerate() {
            let ok = (n.take as usize) < header.takes.len()
                && n.start < n.end
                && n.end as usize <= header.takes[n.take as usize].frames
                && n.contact.is_none_or(|c| (n.start..n.end).contains(&c));
            if !ok {
                return bad(format!("node {i} lies outside its take"));
            }
        }
        let to_displacement = header
            .actors
            .iter()
            .map(|a| {
                header
                    .face
                    .iter()
                    .zip(&header.anchor)
                    .flat_map(|(&j, anchor)| (0..3).map(move |c| anchor[c] - a.rest[j][c]))
                    .collect()
            })
            .collect();
        let mut db = MotionDb {
            header,
            lrc,
            take_offset,
            markers,
            take_actor,
            to_displacement,
            graph: DiGraph::new(),
            successor: Vec::new(),
            by_phoneme: Vec::new(),
            by_viseme: Vec::new(),
            exit: Slab::Owned(Vec::new()),
            entry: Slab::Owned(Vec::new()),
            joins: Mutex::new(None),
        };
        db.index();
        Ok(db)
    }

    fn index(&mut self) {
        let nodes = &self.header.nodes;
        let mut graph = DiGraph::with_capacity(nodes.len(), nodes.len());
        for i in 0..nodes.len() {
            graph.add_node(i as u32);
        }
        self.successor = vec![None; nodes.len()];
        for i in 1..nodes.len() {
            let (a, b) = (&nodes[i - 1], &nodes[i]);
            if a.take == b.take && a.end == b.start {
                graph.add_edge(NodeIndex::new(i - 1), NodeIndex::new(i), ());
            }
        }
        for e in graph.raw_edges() {
            self.successor[e.source().index()] = Some(NodeId(e.target().index() as u32));
        }
        self.graph = graph;
        let inv = inventory();
        let n_visemes = inv.visemes().count();
        self.by_phoneme = vec![Vec::new(); inv.len()];
        self.by_viseme = vec![Vec::new(); n_visemes];
        for (i, n) in nodes.iter().enumerate() {
            self.by_phoneme[n.phoneme.index()].push(NodeId(i as u32));
            self.by_viseme[n.phoneme.viseme().index()].push(NodeId(i as u32));
        }
    }

    /// Each node's exit and entry join states (see `exit`, `entry`).
    fn join_states_of_nodes(&self) -> (Vec<f32>, Vec<f32>) {
        let nodes = &self.header.nodes;
        let k = self.dims();
        let rest_lrc: Vec<Vec<f32>> = self
            .header
            .actors
            .iter()
            .map(|a| a.rest_lrc.iter().map(|&x| x as f32).collect())
            .collect();
        let (mut exit, mut entry) = (
            Vec::with_capacity(nodes.len() * 2 * k),
            Vec::with_capacity(nodes.len() * 2 * k),
        );
        for n in nodes {
            let frames = self.header.takes[n.take as usize].frames;
            let mean = &rest_lrc[self.take_actor[n.take as usize] as usize];
            let at = |f: usize, out: &mut Vec<f32>| {
                let o = out.len();
                self.join_state(n.take, f, frames, out);
                out[o..o + k]
                    .iter_mut()
                    .zip(mean)
                    .for_each(|(x, m)| *x -= m);
            };
            at((n.end as usize).min(frames - 1), &mut exit);
            at(n.start as usize, &mut entry);
        }
        (exit, entry)
    }

    /// Position and velocity (backward difference, per second) at frame `f`.
    fn join_state(&self, take: u32, f: usize, frames: usize, out: &mut Vec<f32>) {
        let x = self.frame(take, f);
        let (a, b) = if f > 0 {
            (self.frame(take, f - 1), x)
        } else {
            (x, self.frame(take, (f + 1).min(frames - 1)))
        };
        let fps = self.header.fps as f32;
        out.extend_from_slice(x);
        out.extend(a.iter().zip(b).map(|(a, b)| (b - a) * fps));
    }

    /// Total LRC dimensions `K`.
    pub fn dims(&self) -> usize {
        self.header.dims.iter().sum()
    }

    pub fn nodes(&self) -> &[Node] {
        &self.header.nodes
    }

    pub fn takes(&self) -> &[DbTake] {
        &self.header.takes
    }

    /// The LRC of frame `f` of take `take`.
    pub fn frame(&self, take: u32, f: usize) -> &[f32] {
        let k = self.dims();
        let o = (self.take_offset[take as usize] + f) * k;
        &self.lrc[o..o + k]
    }

    /// Every take's LRC, frame-major (for statistics over the corpus).
    pub fn take_lrc(&self, take: u32) -> &[f32] {
        let k = self.dims();
        let o = self.take_offset[take as usize] * k;
        &self.lrc[o..o + self.header.takes[take as usize].frames * k]
    }

    /// Every take's LRC, take after take, frame-major.
    pub fn raw_lrc(&self) -> &[f32] {
        &self.lrc
    }

    /// Every take's face markers as stored (see [`MotionDb::from_parts`]).
    pub fn raw_markers(&self) -> &[u8] {
        &self.markers
    }

    /// One take's part of [`MotionDb::raw_markers`].
    pub fn take_markers(&self, take: u32) -> &[u8] {
        let w = 6 * self.face_len();
        let o = self.take_offset[take as usize] * w;
        &self.markers[o..o + self.header.takes[take as usize].frames * w]
    }

    /// Number of stored face markers, `F`.
    pub fn face_len(&self) -> usize {
        self.header.face.len()
    }

    /// The index of the actor `id` in `header.actors`.
    pub fn actor_index(&self, id: &str) -> Option<usize> {
        self.header.actors.iter().position(|a| a.id == id)
    }

    /// The index of a take's actor in `header.actors`.
    pub fn actor_of(&self, take: u32) -> usize {
        self.take_actor[take as usize] as usize
    }

    /// The stored face markers of frame `f` of a take as mm from the anchor
    /// (`3F` values): the source of both reads below.
    fn stored(&self, take: u32, f: usize) -> impl Iterator<Item = f64> + '_ {
        let w = 6 * self.face_len();
        let o = (self.take_offset[take as usize] + f) * w;
        self.markers[o..o + w]
            .chunks_exact(2)
            .map(|b| f64::from(i16::from_le_bytes([b[0], b[1]])) * MARKER_UNIT_MM)
    }

    /// Frame `f` of a take's face markers in the normalised frame, mm (`3F` values).
    pub fn face_frame(&self, take: u32, f: usize, out: &mut [f64]) {
        let anchor = self.header.anchor.iter().flatten();
        for ((o, x), a) in out.iter_mut().zip(self.stored(take, f)).zip(anchor) {
            *o = x + a;
        }
    }

    /// The displacement of a take's face markers from its actor's mean face
    /// at fractional frame `s` (linear, clamped to the take), mm (`3F` values).
    pub fn displacement(&self, take: u32, s: f64, out: &mut [f64]) {
        let last = self.header.takes[take as usize].frames - 1;
        let s = s.clamp(0.0, last as f64);
        let f0 = (s.floor() as usize).min(last);
        let f1 = (f0 + 1).min(last);
        let w = s - f0 as f64;
        let to = &self.to_displacement[self.actor_of(take)];
        let pairs = self.stored(take, f0).zip(self.stored(take, f1));
        for ((o, (a, b)), d) in out.iter_mut().zip(pairs).zip(to) {
            *o = a + w * (b - a) + d;
        }
    }

    /// A node by its id.
    pub fn node(&self, id: NodeId) -> &Node {
        &self.header.nodes[id.index()]
    }

    /// Every node's id, in order.
    pub fn ids(&self) -> impl Iterator<Item = NodeId> + '_ {
        (0..self.header.nodes.len() as u32).map(NodeId)
    }

    /// The node that follows `node` in its take (the motion graph's edge), if any.
    pub fn successor(&self, node: NodeId) -> Option<NodeId> {
        self.successor[node.index()]
    }

    pub fn of_phoneme(&self, p: Phoneme) -> &[NodeId] {
        &self.by_phoneme[p.index()]
    }

    pub fn of_viseme(&self, v: Viseme) -> &[NodeId] {
        &self.by_viseme[v.index()]
    }

    /// Whether its arrays — LRC, face markers, join states — and the join
    /// space it holds are read in place from its file (a mapped file on a
    /// little-endian machine), not copied.
    pub fn reads_in_place(&self) -> bool {
        let held = self.joins.lock().unwrap_or_else(|e| e.into_inner());
        let space_in_place = held
            .as_ref()
            .is_some_and(|(_, j)| j.space.in_place() && j.row.in_place());
        space_in_place
            && self.lrc.in_place()
            && self.markers.in_place()
            && self.exit.in_place()
            && self.entry.in_place()
    }

    /// Every node's exit and entry states, node after node (`2K` values each).
    pub fn all_join_states(&self) -> (&[f32], &[f32]) {
        (&self.exit, &self.entry)
    }

    /// `(exit of a, entry of b)` join states, `2K` values each.
    pub fn join_states(&self, a: NodeId, b: NodeId) -> (&[f32], &[f32]) {
        let w = 2 * self.dims();
        let (a, b) = (a.index() * w, b.index() * w);
        (&self.exit[a..a + w], &self.entry[b..b + w])
    }

    /// The exit and entry states of every node, with the velocity half
    /// weighted by `tau`, for [`super::exact::optimum`]; rows in phoneme
    /// order, so that a segment's candidates lie together in memory
    /// ([`JoinRows::row`] maps a node to its row). Built on first use and
    /// kept for the same `tau`.
    pub fn join_space(&self, tau: f64) -> Arc<JoinRows> {
        let mut held = self.joins.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((bits, space)) = held.as_ref()
            && *bits == tau.to_bits()
        {
            return Arc::clone(space);
        }
        let dim = 2 * self.dims();
        let nodes: Vec<NodeId> = self.by_phoneme.iter().flatten().copied().collect();
        let mut row = vec![u32::MAX; self.header.nodes.len()];
        for (r, n) in nodes.iter().enumerate() {
            row[n.index()] = r as u32;
        }
        let successor = nodes
            .iter()
            .map(|n| self.successor[n.index()].map_or(u32::MAX, |s| row[s.index()]))
            .collect();
        // Velocities are weighed by tau (Eq. 6's SmoCost).
        let weigh = |from: &[f32], to: &mut [f64]| {
            for (j, (t, &x)) in to.iter_mut().zip(from).enumerate() {
                *t = f64::from(x) * if j < dim / 2 { 1.0 } else { tau };
            }
        };
        let space = Arc::new(JoinRows {
            space: JoinSpace::filled(dim, nodes.len(), successor, |r, x, y| {
                let at = nodes[r].index() * dim;
                weigh(&self.exit[at..at + dim], x);
                weigh(&self.entry[at..at + dim], y);
            }),
            row: row.into(),
        });
        *held = Some((tau.to_bits(), Arc::clone(&space)));
        space
    }

    /// The intended emotion of a node's take; `None` for neutral speech.
    pub fn label(&self, node: NodeId) -> crate::emotion::Label {
        self.header.takes[self.node(node).take as usize].emotion
    }

    /// Duration of a node, seconds.
    pub fn duration(&self, node: NodeId) -> f64 {
        let n = self.node(node);
        f64::from(n.end - n.start) / self.header.fps
    }
}

pub use crate::corpus::Progress;

/// One take's part of a build.
struct TakePart {
    alignment: Alignment,
    frames: usize,
    /// As stored: `f32`.
    lrc: Vec<f32>,
    /// Face markers, little-endian `i16` in [`MARKER_UNIT_MM`] from the anchor.
    markers: Vec<u8>,
    /// For the actor's neutral face.
    neutral: NeutralSum,
    nodes: Vec<Node>,
    /// Each node's FacePEM features, read on the window around it.
    features: Vec<Vec<f64>>,
}

/// Layout indices of the markers the model's regions cover, in layout order.
pub fn face_of(model: &FacePem) -> Vec<usize> {
    let mut face: Vec<usize> = model
        .regions
        .iter()
        .flat_map(|r| r.markers.iter().copied())
        .collect();
    face.sort_unstable();
    face.dedup();
    face
}

/// Builds the database of `corpus` under `model`: every take normalised as
/// FacePEM normalises, projected to the model's LRC, its face markers kept,
/// cut into phoneme nodes and scored on a window around each node, takes in
/// parallel.
pub fn build(
    corpus: &Corpus,
    model: &FacePem,
    identity: Identity,
    progress: Progress,
) -> Result<MotionDb> {
    identity.config.check()?;
    let entries = &corpus.manifest.takes;
    let face = face_of(model);
    let lips = model.layout().ok().and_then(|l| l.lips.clone());
    let neutral = neutral_faces(corpus, model)?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    // Collected whole, so that the error reported is the first in manifest order.
    let parts: Vec<Result<TakePart>> = entries
        .par_iter()
        .enumerate()
        .map(|(i, e)| {
            let raw = corpus.take(e)?;
            let (take, untracked) = model.normalise_bridged(&raw, &e.id)?;
            let source = TakeSource {
                model,
                face: &face,
                lips: lips.as_ref(),
                config: &identity.config,
                neutral: &neutral[&e.actor],
            };
            let part = source
                .part(&take, &untracked, raw.alignment, i as u32)
                .map_err(|m| Error::invalid(format!("{}: {m}", e.id)))?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(n, entries.len());
            Ok(part)
        })
        .collect();
    let mut parts: Vec<TakePart> = parts.into_iter().collect::<Result<_>>()?;
    // Moved out of the parts, not copied: a large corpus's build must not
    // hold its trajectories twice.
    let feats: Vec<Vec<f64>> = parts
        .iter_mut()
        .flat_map(|p| std::mem::take(&mut p.features))
        .collect();
    // Without viewer ratings there is no POV to cache: only Eq. 7 runs.
    let povs = if model.is_rated() {
        model.predict(&feats)?
    } else {
        vec![EmotionScores::default(); feats.len()]
    };
    drop(feats);
    let mut nodes: Vec<Node> = parts
        .iter_mut()
        .flat_map(|p| std::mem::take(&mut p.nodes))
        .collect();
    for (n, pov) in nodes.iter_mut().zip(povs) {
        n.pov = pov;
    }
    let takes: Vec<DbTake> = entries
        .iter()
        .zip(&parts)
        .map(|(e, p)| DbTake {
            id: e.id.clone(),
            actor: e.actor.clone(),
            sentence: e.sentence.clone(),
            emotion: e.emotion,
            frames: p.frames,
        })
        .collect();
    let actors = rest_faces(model, entries, &parts, &neutral);
    let durations = DurationModel::fit(
        parts
            .iter()
            .zip(entries)
            .map(|(p, e)| (&p.alignment, e.emotion)),
    )?;
    let lrc = concat(
        parts
            .iter_mut()
            .map(|p| std::mem::take(&mut p.lrc))
            .collect(),
    );
    let markers = concat(
        parts
            .iter_mut()
            .map(|p| std::mem::take(&mut p.markers))
            .collect(),
    );
    release_freed_memory();
    let header = DbHeader {
        format: DB_FORMAT.into(),
        version: DB_VERSION,
        identity,
        synthetic: corpus.manifest.synthetic,
        rated: model.is_rated(),
        fps: model.fps,
        layout: model.layout.clone(),
        dims: model.regions.iter().map(|r| r.dims()).collect(),
        anchor: face.iter().map(|&j| model.reference_face[j]).collect(),
        face,
        actors,
        takes,
        nodes,
        durations,
    };
    MotionDb::from_parts(header, lrc, markers)
}

/// The takes' arrays end to end, copied in parallel (a large corpus's are
/// hundreds of MB).
fn concat<T: Copy + Default + Send + Sync>(parts: Vec<Vec<T>>) -> Vec<T> {
    let mut all = vec![T::default(); parts.iter().map(Vec::len).sum()];
    let mut rest = &mut all[..];
    let mut pieces = Vec::with_capacity(parts.len());
    for p in &parts {
        let (head, tail) = rest.split_at_mut(p.len());
        pieces.push((head, p));
        rest = tail;
    }
    pieces
        .into_par_iter()
        .for_each(|(to, from)| to.copy_from_slice(from));
    all
}

/// Hands memory freed on the heap back to the system. glibc keeps freed
/// blocks in its heaps: without this a large corpus's build holds its
/// takes' arrays twice (0.5 GB at 10× the default) while the file is
/// written.
fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free heap pages to the system.
    unsafe {
        libc::malloc_trim(0);
    }
}

/// A running sum of faces (every layout marker).
#[derive(Clone, Default)]
struct FaceSum {
    sum: Vec<[f64; 3]>,
    n: usize,
}

impl FaceSum {
    fn add(&mut self, take: &Take, f: usize) {
        self.sum.resize(take.n_markers(), [0.0; 3]);
        for (j, s) in self.sum.iter_mut().enumerate() {
            let p = take.point(f, j);
            (0..3).for_each(|c| s[c] += p[c]);
        }
        self.n += 1;
    }

    fn merge(&mut self, other: &FaceSum) {
        // An empty sum (a take without closures) has no markers to add.
        if other.n == 0 {
            return;
        }
        self.sum.resize(other.sum.len(), [0.0; 3]);
        for (s, x) in self.sum.iter_mut().zip(&other.sum) {
            (0..3).for_each(|c| s[c] += x[c]);
        }
        self.n += other.n;
    }

    fn mean(&self) -> Vec<[f64; 3]> {
        self.sum
            .iter()
            .map(|s| s.map(|x| x / self.n as f64))
            .collect()
    }
}

/// What a neutral face ([`DbActor`]) is the mean of, summed over takes:
/// every frame, and the contact frames of the bilabial closures.
#[derive(Clone, Default)]
pub struct NeutralSum {
    all: FaceSum,
    closed: FaceSum,
}

impl NeutralSum {
    /// Adds a normalised take with the contact frames of its closures.
    pub fn add_take(&mut self, take: &Take, closures: impl Iterator<Item = usize>) {
        (0..take.n_frames()).for_each(|f| self.all.add(take, f));
        closures.for_each(|f| self.closed.add(take, f));
    }

    /// [`add_take`](Self::add_take) leaving out the `untracked` frames.
    fn add_take_tracked(
        &mut self,
        take: &Take,
        untracked: &[bool],
        closures: impl Iterator<Item = usize>,
    ) {
        (0..take.n_frames())
            .filter(|&f| !untracked[f])
            .for_each(|f| self.all.add(take, f));
        closures.for_each(|f| self.closed.add(take, f));
    }

    /// Every tracked frame of a take, no closures.
    fn add_frames(&mut self, take: &Take, untracked: &[bool]) {
        self.add_take_tracked(take, untracked, std::iter::empty());
    }

    pub fn merge(&mut self, other: &NeutralSum) {
        self.all.merge(&other.all);
        self.closed.merge(&other.closed);
    }

    /// The mean face at the closures, else of every frame.
    pub fn face(&self) -> Vec<[f64; 3]> {
        if self.closed.n > 0 {
            self.closed.mean()
        } else {
            self.all.mean()
        }
    }
}

/// Each actor's rest and neutral faces ([`DbActor`]), in order of first appearance.
fn rest_faces(
    model: &FacePem,
    entries: &[crate::corpus::TakeEntry],
    parts: &[TakePart],
    neutral: &std::collections::BTreeMap<String, Vec<[f64; 3]>>,
) -> Vec<DbActor> {
    let mut actors: Vec<(String, NeutralSum)> = Vec::new();
    for (e, p) in entries.iter().zip(parts) {
        let i = match actors.iter().position(|a| a.0 == e.actor) {
            Some(i) => i,
            None => {
                actors.push((e.actor.clone(), NeutralSum::default()));
                actors.len() - 1
            }
        };
        actors[i].1.merge(&p.neutral);
    }
    actors
        .into_iter()
        .map(|(id, sum)| {
            let rest = sum.face();
            DbActor {
                rest_lrc: lrc_of(model, &rest),
                rest,
                neutral: neutral[&id].clone(),
                id,
            }
        })
        .collect()
}

/// The LRC of one face (every layout marker).
pub fn lrc_of(model: &FacePem, face: &[[f64; 3]]) -> Vec<f64> {
    let frame: Vec<f64> = face.iter().flatten().copied().collect();
    let mut lrc = vec![0.0; model.regions.iter().map(|r| r.dims()).sum()];
    crate::regions::project_all(&model.regions, &frame, &mut lrc);
    lrc
}

/// What every take of a build is cut and scored with.
struct TakeSource<'a> {
    model: &'a FacePem,
    face: &'a [usize],
    lips: Option<&'a Lips>,
    config: &'a DbConfig,
    /// The take's actor's neutral face, for FacePEM+.
    neutral: &'a [[f64; 3]],
}

impl TakeSource<'_> {
    /// The LRC and face markers of every frame, the nodes and their window OMVs.
    /// `untracked` marks frames that held no recorded motion (bridged long
    /// gaps): no node covers them.
    fn part(
        &self,
        take: &Take,
        untracked: &[bool],
        alignment: Option<Alignment>,
        index: u32,
    ) -> std::result::Result<TakePart, String> {
        let model = self.model;
        let alignment = alignment.ok_or("the take has no phoneme alignment")?;
        let dims: Vec<usize> = model.regions.iter().map(|r| r.dims()).collect();
        let k: usize = dims.iter().sum();
        let n = take.n_frames();
        let mut lrc = vec![0.0; n * k];
        for (f, out) in lrc.chunks_exact_mut(k).enumerate() {
            crate::regions::project_all(&model.regions, take.frame(f), out);
        }
        let markers = self.quantise(take)?;
        let fps = take.fps();
        let spans: Vec<(Phoneme, u32, u32)> = contiguous(alignment.segments(), take.duration())
            .iter()
            .filter_map(|s| {
                let a = ((s.start * fps).round() as usize).min(n);
                let b = ((s.end * fps).round() as usize).min(n);
                (b > a).then_some((s.phoneme, a as u32, b as u32))
            })
            .collect();
        let sil = Phoneme::silence();
        let nodes: Vec<Node> = spans
            .iter()
            .enumerate()
            .filter(|(_, (_, start, end))| {
                !untracked[*start as usize..*end as usize].contains(&true)
            })
            .map(|(i, &(phoneme, start, end))| Node {
                phoneme,
                prev: if i > 0 { spans[i - 1].0 } else { sil },
                next: spans.get(i + 1).map_or(sil, |s| s.0),
                take: index,
                start,
                end,
                pov: EmotionScores::default(),
                contact: self.contact(take, phoneme, start, end),
            })
            .collect();
        let window = ((self.config.window_s * fps).round() as usize).clamp(1, n);
        let read = self.readable_lrc(&lrc);
        let features = nodes
            .iter()
            .map(|node| {
                let centre = (node.start + node.end) as usize / 2;
                let lo = centre.saturating_sub(window / 2).min(n - window);
                window_features(model, &read, &dims, lo..lo + window)
                    .ok_or_else(|| "the take is too short to score".to_string())
            })
            .collect::<std::result::Result<_, _>>()?;
        let mut neutral = NeutralSum::default();
        let closures = nodes.iter().filter_map(|node| {
            let closure = contact::gesture(node.phoneme) == Some(contact::Gesture::Closure);
            node.contact.filter(|_| closure).map(|c| c as usize)
        });
        neutral.add_take_tracked(take, untracked, closures);
        Ok(TakePart {
            alignment,
            frames: n,
            lrc: lrc.iter().map(|&x| x as f32).collect(),
            markers,
            neutral,
            nodes,
            features,
        })
    }

    /// The LRC FacePEM reads: for FacePEM+, moved from the actor's neutral
    /// face onto the model's (an offset, the projection being affine).
    fn readable_lrc(&self, lrc: &[f64]) -> Vec<f64> {
        if self.model.features == Features::Paper {
            return lrc.to_vec();
        }
        let from = lrc_of(self.model, self.neutral);
        let onto = lrc_of(self.model, &self.model.neutral_face);
        let offset: Vec<f64> = onto.iter().zip(&from).map(|(a, b)| a - b).collect();
        lrc.chunks_exact(offset.len())
            .flat_map(|row| row.iter().zip(&offset).map(|(x, d)| x + d))
            .collect()
    }

    /// The face markers of every frame in [`MARKER_UNIT_MM`] from the anchor.
    fn quantise(&self, take: &Take) -> std::result::Result<Vec<u8>, String> {
        let reference = &self.model.reference_face;
        let mut out = Vec::with_capacity(take.n_frames() * self.face.len() * 6);
        for f in 0..take.n_frames() {
            for &j in self.face {
                let p = take.point(f, j);
                for c in 0..3 {
                    let q = ((p[c] - reference[j][c]) / MARKER_UNIT_MM).round();
                    if q.is_nan() || q.abs() > f64::from(i16::MAX) {
                        return Err(format!(
                            "frame {f}: marker {} lies {:.1} mm from the model's reference face (at most 327 mm can be stored)",
                            take.labels()[j],
                            p[c] - reference[j][c]
                        ));
                    }
                    out.extend_from_slice(&(q as i16).to_le_bytes());
                }
            }
        }
        Ok(out)
    }

    /// The frame of a node's lip gesture at its extreme, if its phoneme has one.
    fn contact(&self, take: &Take, p: Phoneme, start: u32, end: u32) -> Option<u32> {
        let g = contact::gesture(p)?;
        let frames = (start as usize..end as usize).map(|f| take.frame(f));
        Some(start + contact::extreme(self.lips?, g, frames) as u32)
    }
}

/// The features of frames `range` from a take's full-rate LRC, as FacePEM
/// reads it (every LDS step).
fn window_features(
    model: &FacePem,
    lrc: &[f64],
    dims: &[usize],
    range: std::ops::Range<usize>,
) -> Option<Vec<f64>> {
    let k: usize = dims.iter().sum();
    let step = model.lds.first().map_or(1, |l| l.step).max(1);
    let mut offset = 0;
    let samples = range.len().div_ceil(step);
    let seqs: Vec<Vec<f64>> = dims
        .iter()
        .map(|&d| {
            // Sized up front: grown sample by sample, the reallocations of
            // every node's window contend for the allocator across threads.
            let mut s = Vec::with_capacity(samples * d);
            for f in range.clone().step_by(step) {
                s.extend_from_slice(&lrc[f * k + offset..f * k + offset + d]);
            }
            offset += d;
            s
        })
        .collect();
    model.features_of_lrc(&seqs)
}

/// Each actor's neutral face, as FacePEM+ reads expressions against it: its
/// neutral take in the corpus, else the mean of all its takes.
fn neutral_faces(
    corpus: &Corpus,
    model: &FacePem,
) -> Result<std::collections::BTreeMap<String, Vec<[f64; 3]>>> {
    let mut actors: Vec<&str> = corpus
        .manifest
        .takes
        .iter()
        .map(|e| e.actor.as_str())
        .collect();
    actors.sort_unstable();
    actors.dedup();
    actors
        .par_iter()
        .map(|&a| {
            let face = match corpus.neutral(a)? {
                Some(n) => model.neutral_face_of(&n, &format!("{a}'s neutral take"))?,
                None => {
                    let mut sum = NeutralSum::default();
                    for e in corpus.manifest.takes.iter().filter(|e| e.actor == a) {
                        let (t, untracked) = model.normalise_bridged(&corpus.take(e)?, &e.id)?;
                        sum.add_frames(&t, &untracked);
                    }
                    sum.face()
                }
            };
            Ok((a.to_string(), face))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::FaceSum;

    #[test]
    fn an_empty_sum_merged_in_keeps_what_was_summed() {
        let mut a = FaceSum {
            sum: vec![[2.0, 4.0, 6.0]; 3],
            n: 2,
        };
        a.merge(&FaceSum::default());
        assert_eq!(a.n, 2);
        assert_eq!(a.mean(), vec![[1.0, 2.0, 3.0]; 3]);
        let mut b = FaceSum::default();
        b.merge(&a);
        assert_eq!(b.mean(), a.mean());
    }
}
