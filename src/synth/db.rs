//! The motion-node database of the synthesis (Section 5.1): one node per
//! phoneme occurrence of the corpus — phoneme, its neighbours, emotion label,
//! take and frame range — over the takes' region-PCA trajectories (LRC, the
//! model's own PCA), with each node's FacePEM POV computed once on a window
//! centred on it (`CalcEmo` of Eq. 8, cached). Consecutive nodes of a take are
//! linked in a motion graph (petgraph), where a join costs nothing.
//!
//! The database records the identities of the model and corpus it was built
//! from; [`super::cache::open_or_build`] rebuilds a file that does not match.

use super::duration::DurationModel;
use super::target::contiguous;
use crate::corpus::Corpus;
use crate::error::{Error, Result};
use crate::metric::FacePem;
use crate::metric::omv::{self, OMV_LEN};
use crate::phoneme::{Alignment, Phoneme, Viseme, inventory};
use crate::take::{Emotion, Take};
use petgraph::graph::{DiGraph, NodeIndex};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub const DB_FORMAT: &str = "facepem-motion-db";
pub const DB_VERSION: u64 = 1;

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
            return Err(Error::invalid(format!(
                "--window must be 0.1 to 30 s, got {}",
                self.window_s
            )));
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
    pub emotion: Emotion,
    pub frames: usize,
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
    /// FacePEM POV (happy, angry, sad; 0–10) of the window around the node.
    pub pov: [f64; 3],
}

/// Everything but the trajectories: the JSON part of the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DbHeader {
    pub format: String,
    pub version: u64,
    pub identity: Identity,
    pub synthetic: bool,
    pub fps: f64,
    pub layout: String,
    /// LRC dimensions of the six regions (the model's PCA).
    pub dims: Vec<usize>,
    pub takes: Vec<DbTake>,
    pub nodes: Vec<Node>,
    pub durations: DurationModel,
}

/// The database, with its indexes.
pub struct MotionDb {
    pub header: DbHeader,
    /// LRC of every frame of every take, take after take, frame-major.
    lrc: Vec<f32>,
    take_offset: Vec<usize>,
    /// Consecutive nodes of one take, linked; node `i` is graph node `i`.
    pub graph: DiGraph<u32, ()>,
    successor: Vec<u32>,
    by_phoneme: Vec<Vec<u32>>,
    by_viseme: Vec<Vec<u32>>,
    /// Per node, the LRC and its velocity (per second) at the frame after it
    /// (`exit`) and at its first frame (`entry`): `2K` values each.
    exit: Vec<f32>,
    entry: Vec<f32>,
}

/// No successor in the motion graph.
pub const NONE: u32 = u32::MAX;

impl MotionDb {
    /// Assembles a database from its parts, building the indexes.
    pub fn from_parts(header: DbHeader, lrc: Vec<f32>) -> Result<MotionDb> {
        let k: usize = header.dims.iter().sum();
        let mut take_offset = Vec::with_capacity(header.takes.len());
        let mut total = 0;
        for t in &header.takes {
            take_offset.push(total * k);
            total += t.frames;
        }
        if lrc.len() != total * k || k == 0 {
            return Err(Error::invalid(format!(
                "motion database: {} trajectory values for {total} frames × {k} dimensions",
                lrc.len()
            )));
        }
        for (i, n) in header.nodes.iter().enumerate() {
            let ok = (n.take as usize) < header.takes.len()
                && n.start < n.end
                && n.end as usize <= header.takes[n.take as usize].frames;
            if !ok {
                return Err(Error::invalid(format!(
                    "motion database: node {i} lies outside its take"
                )));
            }
        }
        let mut db = MotionDb {
            header,
            lrc,
            take_offset,
            graph: DiGraph::new(),
            successor: Vec::new(),
            by_phoneme: Vec::new(),
            by_viseme: Vec::new(),
            exit: Vec::new(),
            entry: Vec::new(),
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
        self.successor = vec![NONE; nodes.len()];
        for i in 1..nodes.len() {
            let (a, b) = (&nodes[i - 1], &nodes[i]);
            if a.take == b.take && a.end == b.start {
                graph.add_edge(NodeIndex::new(i - 1), NodeIndex::new(i), ());
            }
        }
        for e in graph.raw_edges() {
            self.successor[e.source().index()] = e.target().index() as u32;
        }
        self.graph = graph;
        let inv = inventory();
        let n_visemes = inv.visemes().count();
        self.by_phoneme = vec![Vec::new(); inv.len()];
        self.by_viseme = vec![Vec::new(); n_visemes];
        for (i, n) in nodes.iter().enumerate() {
            self.by_phoneme[n.phoneme.index()].push(i as u32);
            self.by_viseme[n.phoneme.viseme().index()].push(i as u32);
        }
        let k = self.dims();
        let (mut exit, mut entry) = (
            Vec::with_capacity(nodes.len() * 2 * k),
            Vec::with_capacity(nodes.len() * 2 * k),
        );
        for n in nodes {
            let frames = self.header.takes[n.take as usize].frames;
            let at = |f: usize, out: &mut Vec<f32>| self.join_state(n.take, f, frames, out);
            at((n.end as usize).min(frames - 1), &mut exit);
            at(n.start as usize, &mut entry);
        }
        self.exit = exit;
        self.entry = entry;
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
        let o = self.take_offset[take as usize] + f * k;
        &self.lrc[o..o + k]
    }

    /// Every take's LRC, frame-major (for statistics over the corpus).
    pub fn take_lrc(&self, take: u32) -> &[f32] {
        let k = self.dims();
        let o = self.take_offset[take as usize];
        &self.lrc[o..o + self.header.takes[take as usize].frames * k]
    }

    pub(crate) fn raw_lrc(&self) -> &[f32] {
        &self.lrc
    }

    /// The LRC at fractional frame `s` of a take (linear, clamped to the take).
    pub fn sample(&self, take: u32, s: f64, out: &mut [f64]) {
        let last = self.header.takes[take as usize].frames - 1;
        let s = s.clamp(0.0, last as f64);
        let f0 = (s.floor() as usize).min(last);
        let f1 = (f0 + 1).min(last);
        let w = (s - f0 as f64) as f32;
        let (a, b) = (self.frame(take, f0), self.frame(take, f1));
        for ((o, a), b) in out.iter_mut().zip(a).zip(b) {
            *o = f64::from(a + w * (b - a));
        }
    }

    /// The node that follows `node` in its take, or [`NONE`].
    pub fn successor(&self, node: u32) -> u32 {
        self.successor[node as usize]
    }

    pub fn of_phoneme(&self, p: Phoneme) -> &[u32] {
        &self.by_phoneme[p.index()]
    }

    pub fn of_viseme(&self, v: Viseme) -> &[u32] {
        &self.by_viseme[v.index()]
    }

    /// `(exit of a, entry of b)` join states, `2K` values each.
    pub fn join_states(&self, a: u32, b: u32) -> (&[f32], &[f32]) {
        let w = 2 * self.dims();
        let (a, b) = (a as usize * w, b as usize * w);
        (&self.exit[a..a + w], &self.entry[b..b + w])
    }

    pub fn label(&self, node: u32) -> Emotion {
        self.header.takes[self.header.nodes[node as usize].take as usize].emotion
    }

    /// Duration of a node, seconds.
    pub fn duration(&self, node: u32) -> f64 {
        let n = &self.header.nodes[node as usize];
        f64::from(n.end - n.start) / self.header.fps
    }
}

pub use crate::corpus::Progress;

/// One take's part of a build.
struct TakePart {
    alignment: Alignment,
    frames: usize,
    lrc: Vec<f64>,
    nodes: Vec<Node>,
    omvs: Vec<[f64; OMV_LEN]>,
}

/// Builds the database of `corpus` under `model`: every take normalised as
/// FacePEM normalises, projected to the model's LRC, cut into phoneme nodes
/// and scored on a window around each node, takes in parallel.
pub fn build(
    corpus: &Corpus,
    model: &FacePem,
    identity: Identity,
    progress: Progress,
) -> Result<MotionDb> {
    identity.config.check()?;
    let entries = &corpus.manifest.takes;
    let done = std::sync::atomic::AtomicUsize::new(0);
    // Collected whole, so that the error reported is the first in manifest order.
    let parts: Vec<Result<TakePart>> = entries
        .par_iter()
        .enumerate()
        .map(|(i, e)| {
            let raw = corpus.take(e)?;
            let take = model.normalise(&raw, &e.id)?;
            let part = take_part(model, &take, raw.alignment, i as u32, &identity.config)
                .map_err(|m| Error::invalid(format!("{}: {m}", e.id)))?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(n, entries.len());
            Ok(part)
        })
        .collect();
    let parts: Vec<TakePart> = parts.into_iter().collect::<Result<_>>()?;
    let omvs: Vec<[f64; OMV_LEN]> = parts.iter().flat_map(|p| p.omvs.clone()).collect();
    let povs = model.predict(&omvs)?;
    let mut nodes: Vec<Node> = parts.iter().flat_map(|p| p.nodes.clone()).collect();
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
    let durations = DurationModel::fit(
        parts
            .iter()
            .zip(entries)
            .map(|(p, e)| (&p.alignment, e.emotion)),
    )?;
    let lrc: Vec<f32> = parts
        .iter()
        .flat_map(|p| p.lrc.iter().map(|&x| x as f32))
        .collect();
    let header = DbHeader {
        format: DB_FORMAT.into(),
        version: DB_VERSION,
        identity,
        synthetic: corpus.manifest.synthetic,
        fps: model.fps,
        layout: model.layout.clone(),
        dims: model.regions.iter().map(|r| r.dims()).collect(),
        takes,
        nodes,
        durations,
    };
    MotionDb::from_parts(header, lrc)
}

/// The LRC of every frame, the nodes and their window OMVs.
fn take_part(
    model: &FacePem,
    take: &Take,
    alignment: Option<Alignment>,
    index: u32,
    config: &DbConfig,
) -> std::result::Result<TakePart, String> {
    let alignment = alignment.ok_or("the take has no phoneme alignment")?;
    let dims: Vec<usize> = model.regions.iter().map(|r| r.dims()).collect();
    let k: usize = dims.iter().sum();
    let n = take.n_frames();
    let mut lrc = vec![0.0; n * k];
    for (f, out) in lrc.chunks_exact_mut(k).enumerate() {
        crate::regions::project_all(&model.regions, take.frame(f), out);
    }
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
        .map(|(i, &(phoneme, start, end))| Node {
            phoneme,
            prev: if i > 0 { spans[i - 1].0 } else { sil },
            next: spans.get(i + 1).map_or(sil, |s| s.0),
            take: index,
            start,
            end,
            pov: [0.0; 3],
        })
        .collect();
    let window = ((config.window_s * fps).round() as usize).clamp(1, n);
    let omvs = nodes
        .iter()
        .map(|node| {
            let centre = (node.start + node.end) as usize / 2;
            let lo = centre.saturating_sub(window / 2).min(n - window);
            window_omv(model, &lrc, &dims, lo..lo + window)
                .ok_or_else(|| "the take is too short to score".to_string())
        })
        .collect::<std::result::Result<_, _>>()?;
    Ok(TakePart {
        alignment,
        frames: n,
        lrc,
        nodes,
        omvs,
    })
}

/// The OMV of frames `range` from a take's full-rate LRC (every LDS step).
fn window_omv(
    model: &FacePem,
    lrc: &[f64],
    dims: &[usize],
    range: std::ops::Range<usize>,
) -> Option<[f64; OMV_LEN]> {
    let k: usize = dims.iter().sum();
    let step = model.lds.first().map_or(1, |l| l.step).max(1);
    let mut offset = 0;
    let seqs: Vec<Vec<f64>> = dims
        .iter()
        .map(|&d| {
            let s = range
                .clone()
                .step_by(step)
                .flat_map(|f| lrc[f * k + offset..f * k + offset + d].iter().copied())
                .collect();
            offset += d;
            s
        })
        .collect();
    omv::omv(&model.lds, &seqs, model.closeness)
}
