//! The virtual-actor corpus: the embedded default stand-in for the paper's
//! capture session (Sections 3 and 4.1). **All of it is synthetic**, and says
//! so in every file it writes.
//!
//! Four actors (by default) each read six passages of Harvard sentences in
//! happy, angry and sad: 72 takes of about 7–12 s at 120 Hz on the `facepem-103`
//! layout, each with its phoneme alignment, emotion label and latent truth
//! (per-frame intended intensity), plus one neutral take per actor and a
//! simulated panel's ratings of what the motion shows ([`raters`]). The
//! motion is built from physiology, not noise around templates: CMUdict
//! pronunciations timed per phoneme ([`script`]), Cohen–Massaro coarticulation
//! through second-order articulator dynamics ([`articulation`]), a jaw that
//! rotates ([`face`]), FACS action-unit fields with time-varying intensity
//! ([`expression`]), emotion-dependent blinks, brow accents and head motion
//! ([`gesture`]), and capture artefacts ([`take_gen`]).
//!
//! Generation is deterministic: the same seed gives byte-identical files on
//! any number of threads (every take draws from its own seeded stream).

pub mod actor;
pub mod articulation;
mod cache;
pub mod expression;
pub mod face;
pub mod gesture;
pub mod import;
pub mod raters;
mod rng;
pub mod script;
pub mod sight;
pub mod stats;
pub mod take_gen;

pub use cache::{cache_root, default_corpus, default_corpus_with};
use std::collections::BTreeMap;
pub use take_gen::{Capture, Intent, Latent};

use crate::emotion::{Emotion, EmotionScores};
use crate::error::{Error, Result, check_format};
use crate::layout::MarkerLayout;
use crate::mocap::{ReadOptions, TakeFormat, WriteOptions};
use crate::phoneme::formats::{AlignmentFormat, AlignmentOptions};
use crate::study::{Rating, parse_ratings, write_ratings};
use crate::take::Take;
use actor::Actor;
use rand::RngExt;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Bumped whenever generated motion changes; part of the cache key.
pub const GENERATOR_VERSION: u32 = 4;
pub const MANIFEST_FORMAT: &str = "facepem-corpus";

/// What to generate, validated by [`CorpusConfig::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct CorpusConfig {
    pub seed: u64,
    pub actors: usize,
    /// Passages per actor (each read in all three emotions).
    pub sentences: usize,
    pub raters: usize,
    pub capture: Capture,
    /// Rate the actors' neutral takes too (they are left out of the ratings by default).
    pub rate_neutral: bool,
}

impl Default for CorpusConfig {
    fn default() -> Self {
        CorpusConfig {
            seed: 1,
            actors: 4,
            sentences: 6,
            raters: 30,
            capture: Capture {
                noise: true,
                dropouts: true,
            },
            rate_neutral: false,
        }
    }
}

impl CorpusConfig {
    pub fn check(&self) -> Result<()> {
        if !(1..=50).contains(&self.actors) {
            return Err(Error::setting(
                "actors",
                format!("must be between 1 and 50, got {}", self.actors),
            ));
        }
        if !(1..=200).contains(&self.raters) {
            return Err(Error::setting(
                "raters",
                format!("must be between 1 and 200, got {}", self.raters),
            ));
        }
        script::passages(self.sentences).map(|_| ())
    }
}

/// One take of the manifest; paths relative to the corpus folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TakeEntry {
    pub id: String,
    pub actor: String,
    /// Which passage the take reads (takes of one sentence by several actors
    /// or emotions share it); empty where unknown.
    #[serde(default)]
    pub sentence: String,
    #[serde(default)]
    pub text: String,
    /// The intended emotion; `neutral` (`None`) for neutral speech.
    #[serde(with = "crate::emotion::label_serde")]
    pub emotion: crate::emotion::Label,
    pub file: String,
    pub alignment: String,
    /// Latent truth, which only the generator knows: for tests and evaluations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latent: Option<String>,
}

/// `corpus.json`. What only the generator knows (its name, seed and actors,
/// the latent truth) is absent from an imported corpus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub version: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generator: Option<String>,
    pub synthetic: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    pub fps: f64,
    /// A built-in layout's name, or a layout file in the folder.
    pub layout: String,
    /// Viewer ratings (`participant,clip,emotion,expressiveness`), where collected.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ratings: Option<String>,
    #[serde(default)]
    pub raters: usize,
    /// The virtual actors (generated corpora only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actors: Vec<Actor>,
    /// Where the corpus came from (an import's sources), for the record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    pub takes: Vec<TakeEntry>,
    /// Each actor's neutral take, where there is one.
    #[serde(default)]
    pub neutral: Vec<NeutralEntry>,
    /// `xxh3-HASH` of each file (by its path in the folder), checked when
    /// the file is read: a damaged take is refused, never used.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub checksums: BTreeMap<String, String>,
}

/// An actor's neutral take: speech without emotion, which expressions are
/// read against (`facepem train --features plus`). Paths relative to the
/// corpus folder; `frames` limits it to frames `[a, b)` of the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NeutralEntry {
    pub id: String,
    pub actor: String,
    pub file: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<[usize; 2]>,
}

/// What the generator's actors say in their neutral takes (Harvard 1.1).
pub const NEUTRAL_TEXT: &str = "The birch canoe slid on the smooth planks.";

/// A corpus folder on disk.
#[derive(Debug, Clone)]
pub struct Corpus {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

/// Intended levels of one actor's takes of one emotion: an evenly spaced
/// ladder from weak (0.2) to full (1.0), shuffled over the passages, so every
/// actor shows every emotion from weak to full (as CREMA-D's LO/MD/HI design).
fn level_ladder(seed: u64, actor: usize, emotion: Emotion, n: usize) -> Vec<f64> {
    let mut rng = rng::stream(seed, &[rng::tag::LADDER, actor as u64, emotion as u64]);
    let mut levels = Vec::with_capacity(n);
    for i in 0..n {
        // A single passage still varies in level between actors and emotions.
        let base = if n == 1 {
            rng.random_range(0.2..1.0)
        } else {
            0.2 + 0.8 * i as f64 / (n - 1) as f64
        };
        levels.push((base + rng.random_range(-0.04..0.04)).clamp(0.12, 1.0));
    }
    for i in (1..n).rev() {
        levels.swap(i, rng.random_range(0..=i));
    }
    levels
}

/// One take in five blends in a weaker second emotion, the common blends of
/// negative affect (angry with sadness, sad with anger, happy with either), so
/// that some takes read as another emotion or as none: the within-label
/// variation Eq. 8 exploits.
fn sample_intent(emotion: Emotion, level: f64, rng: &mut rand_chacha::ChaCha8Rng) -> Intent {
    let secondary = (rng.random::<f64>() < 0.2).then(|| {
        let other = match emotion {
            Emotion::Angry => Emotion::Sad,
            Emotion::Sad => Emotion::Angry,
            Emotion::Happy => [Emotion::Angry, Emotion::Sad][rng.random_range(0..2)],
        };
        (other, level * rng.random_range(0.3..0.6))
    });
    Intent {
        emotion: Some(emotion),
        level,
        secondary,
    }
}

/// Reports progress as (done, total).
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Generates a corpus into `out` (which must not hold one yet). Files are
/// written into a temporary folder beside it and renamed into place at the end.
pub fn generate(config: &CorpusConfig, out: &Path, progress: Progress) -> Result<Corpus> {
    config.check()?;
    if out.join("corpus.json").exists() {
        return Err(Error::invalid(format!(
            "{} already holds a corpus; remove it or choose another folder",
            out.display()
        )));
    }
    let tmp = temporary_beside(out)?;
    let manifest = write_corpus(config, tmp.path(), progress)?;
    commit_folder(tmp, out)?;
    Ok(Corpus {
        dir: out.to_path_buf(),
        manifest,
    })
}

/// A temporary folder beside `out`, removed unless committed.
fn temporary_beside(out: &Path) -> Result<crate::output::Temporary> {
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = out
        .file_name()
        .ok_or_else(|| Error::invalid(format!("{}: not a folder name", out.display())))?;
    // Unique per call: threads of one process must not share a temporary folder.
    static CALLS: AtomicUsize = AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    Ok(crate::output::Temporary::new(parent.join(format!(
        ".{}.tmp-{}-{call}",
        name.to_string_lossy(),
        std::process::id()
    ))))
}

/// Renames a finished temporary folder to `out` (an empty folder there is replaced).
fn commit_folder(tmp: crate::output::Temporary, out: &Path) -> Result<()> {
    if out.exists() {
        std::fs::remove_dir(out).map_err(|e| Error::Io {
            path: out.to_path_buf(),
            source: e,
        })?;
    }
    tmp.commit(out)
}

/// A take as the generator makes it, with its manifest entry (paths as a
/// corpus folder would hold them) and how visible each emotion is in it.
pub struct Rendered {
    /// Its place in the manifest of `config` (every passage kept).
    pub index: usize,
    pub entry: TakeEntry,
    pub generated: take_gen::GeneratedTake,
    pub expressed: EmotionScores,
}

/// Generates every take of `config` whose passage `keep` accepts, in
/// parallel, handing each to `sink` as it is made; the results come back in
/// manifest order. The same take is generated whichever others are kept.
pub fn render_each<R: Send>(
    config: &CorpusConfig,
    keep: &(dyn Fn(&script::Passage) -> bool + Sync),
    sink: &(dyn Fn(Rendered) -> Result<R> + Sync),
    progress: Progress,
) -> Result<Vec<R>> {
    config.check()?;
    let actors: Vec<Actor> = (0..config.actors)
        .map(|i| Actor::new(config.seed, i))
        .collect();
    let passages = script::passages(config.sentences)?;
    let jobs: Vec<(usize, usize, usize, Emotion)> = (0..actors.len())
        .flat_map(|a| (0..passages.len()).flat_map(move |s| Emotion::ALL.map(|e| (a, s, e))))
        .enumerate()
        .map(|(k, (a, s, e))| (k, a, s, e))
        .filter(|&(_, _, s, _)| keep(&passages[s]))
        .collect();
    let ladders: Vec<[Vec<f64>; 3]> = (0..actors.len())
        .map(|a| Emotion::ALL.map(|e| level_ladder(config.seed, a, e, passages.len())))
        .collect();
    let done = AtomicUsize::new(0);
    jobs.par_iter()
        .map(|&(k, a, s, e)| {
            let level = ladders[a][e as usize][s];
            let r = render_take(config, &actors[a], &passages[s], e, level, k)?;
            let out = sink(r);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, jobs.len());
            out
        })
        .collect()
}

/// Each actor's neutral take (no emotion, [`NEUTRAL_TEXT`]), in actor order.
pub fn render_neutral(
    config: &CorpusConfig,
) -> Result<Vec<(NeutralEntry, take_gen::GeneratedTake)>> {
    config.check()?;
    let passage = script::Passage {
        id: "neutral".into(),
        text: NEUTRAL_TEXT.into(),
    };
    let jobs = config.actors * script::passages(config.sentences)?.len() * Emotion::ALL.len();
    (0..config.actors)
        .into_par_iter()
        .map(|a| {
            let actor = Actor::new(config.seed, a);
            // Random streams after every emotional take's, so those stay as they were.
            let mut rng = rng::stream(config.seed, &[rng::tag::TAKE, (jobs + a) as u64]);
            let id = format!("{}-neutral", actor.id);
            let req = take_gen::TakeRequest {
                id: id.clone(),
                actor: &actor,
                passage: &passage,
                intent: Intent {
                    emotion: None,
                    level: 0.0,
                    secondary: None,
                },
                capture: config.capture,
            };
            let generated = take_gen::generate_take(&req, &mut rng)?;
            let entry = NeutralEntry {
                id: id.clone(),
                actor: actor.id.clone(),
                file: format!("takes/{id}.c3d"),
                alignment: Some(format!("takes/{id}.TextGrid")),
                frames: None,
            };
            Ok((entry, generated))
        })
        .collect()
}

fn write_corpus(config: &CorpusConfig, dir: &Path, progress: Progress) -> Result<Manifest> {
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |e| Error::Io {
            path: p.clone(),
            source: e,
        }
    };
    for sub in ["takes", "latent"] {
        std::fs::create_dir_all(dir.join(sub)).map_err(io(&dir.join(sub)))?;
    }
    let results: Vec<(TakeEntry, EmotionScores)> =
        render_each(config, &|_| true, &|r| write_take(dir, r), progress)?;
    let neutral = render_neutral(config)?;
    for (e, g) in &neutral {
        write_files(
            dir,
            &e.id,
            &e.file,
            e.alignment.as_deref(),
            &format!("latent/{}.json", e.id),
            g,
        )?;
    }
    let panel = raters::Panel::new(config.seed, config.raters);
    let rated_neutral = neutral
        .iter()
        .filter(|_| config.rate_neutral)
        .map(|(e, g)| (e.id.as_str(), g.visible));
    let ratings: Vec<Rating> = results
        .iter()
        .map(|(t, x)| (t.id.as_str(), *x))
        .chain(rated_neutral)
        .enumerate()
        .flat_map(|(k, (id, x))| panel.rate(id, k, x))
        .collect();
    let mut csv = Vec::new();
    write_ratings(&ratings, &mut csv).map_err(io(&dir.join("ratings.csv")))?;
    std::fs::write(dir.join("ratings.csv"), csv).map_err(io(&dir.join("ratings.csv")))?;
    let manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        version: 1,
        generator: Some(format!(
            "facepem virtual actors v{GENERATOR_VERSION} (synthetic)"
        )),
        synthetic: true,
        seed: Some(config.seed),
        fps: take_gen::FPS,
        layout: "facepem-103".into(),
        ratings: Some("ratings.csv".into()),
        source: None,
        raters: config.raters,
        actors: (0..config.actors)
            .map(|i| Actor::new(config.seed, i))
            .collect(),
        takes: results.into_iter().map(|(t, _)| t).collect(),
        neutral: neutral.into_iter().map(|(e, _)| e).collect(),
        checksums: BTreeMap::new(),
    };
    let mut manifest = manifest;
    manifest.checksums = checksums_of(dir, &manifest)?;
    let json = serde_json::to_vec_pretty(&manifest).map_err(|e| Error::Internal(e.to_string()))?;
    std::fs::write(dir.join("corpus.json"), json).map_err(io(&dir.join("corpus.json")))?;
    Ok(manifest)
}

/// The checksum of every file the manifest names.
fn checksums_of(dir: &Path, m: &Manifest) -> Result<BTreeMap<String, String>> {
    let files = m
        .takes
        .iter()
        .flat_map(|t| [Some(&t.file), Some(&t.alignment), t.latent.as_ref()])
        .flatten()
        .chain(
            m.neutral
                .iter()
                .flat_map(|n| std::iter::once(&n.file).chain(n.alignment.as_ref())),
        )
        .chain(m.ratings.as_ref())
        .chain(m.layout.ends_with(".json").then_some(&m.layout));
    files
        .map(|rel| {
            let p = dir.join(rel);
            let bytes = std::fs::read(&p).map_err(|e| Error::io(&p, e))?;
            Ok((rel.clone(), checksum(&bytes)))
        })
        .collect()
}

fn checksum(bytes: &[u8]) -> String {
    format!("xxh3-{:016x}", xxhash_rust::xxh3::xxh3_64(bytes))
}

/// Generates one take (job `k` of the corpus).
fn render_take(
    config: &CorpusConfig,
    actor: &Actor,
    passage: &script::Passage,
    emotion: Emotion,
    level: f64,
    k: usize,
) -> Result<Rendered> {
    let mut rng = rng::stream(config.seed, &[rng::tag::TAKE, k as u64]);
    let id = format!("{}-{}-{}", actor.id, passage.id, emotion.name());
    let intent = sample_intent(emotion, level, &mut rng);
    let req = take_gen::TakeRequest {
        id: id.clone(),
        actor,
        passage,
        intent,
        capture: config.capture,
    };
    let generated = take_gen::generate_take(&req, &mut rng)?;
    let entry = TakeEntry {
        id: id.clone(),
        actor: actor.id.clone(),
        sentence: passage.id.clone(),
        text: passage.text.clone(),
        emotion: Some(emotion),
        file: format!("takes/{id}.c3d"),
        alignment: format!("takes/{id}.TextGrid"),
        latent: Some(format!("latent/{id}.json")),
    };
    Ok(Rendered {
        index: k,
        expressed: generated.visible,
        entry,
        generated,
    })
}

/// Writes one take's C3D, TextGrid and latent files.
fn write_take(dir: &Path, r: Rendered) -> Result<(TakeEntry, EmotionScores)> {
    let e = &r.entry;
    let latent = e
        .latent
        .as_deref()
        .expect("generated takes have a latent file");
    write_files(
        dir,
        &e.id,
        &e.file,
        Some(&e.alignment),
        latent,
        &r.generated,
    )?;
    Ok((r.entry, r.expressed))
}

fn write_files(
    dir: &Path,
    id: &str,
    file: &str,
    alignment_file: Option<&str>,
    latent_file: &str,
    g: &take_gen::GeneratedTake,
) -> Result<()> {
    let mut c3d = Vec::new();
    // A generated take that cannot be written is a bug, not bad input.
    let internal = |e: Error| Error::Internal(e.to_string());
    TakeFormat::C3d
        .write(&g.take, id, &WriteOptions::default(), &mut c3d)
        .map_err(internal)?;
    let latent = serde_json::to_vec(&g.latent).map_err(|e| Error::Internal(e.to_string()))?;
    let mut files = vec![(file, c3d), (latent_file, latent)];
    if let Some(a) = alignment_file {
        let mut grid = Vec::new();
        let alignment = g
            .take
            .alignment
            .as_ref()
            .expect("generated takes are aligned");
        AlignmentFormat::TextGrid
            .write(alignment, &AlignmentOptions::default(), &mut grid)
            .map_err(internal)?;
        files.push((a, grid));
    }
    for (rel, bytes) in files {
        let p = dir.join(rel);
        std::fs::write(&p, bytes).map_err(|e| Error::Io { path: p, source: e })?;
    }
    Ok(())
}

impl Corpus {
    /// Opens a corpus folder (its `corpus.json`).
    pub fn load(dir: &Path) -> Result<Corpus> {
        let mut manifest: Manifest =
            crate::error::read_versioned_json(&dir.join("corpus.json"), MANIFEST_FORMAT, 1)?;
        // Marker placement is not stored: it follows from the seed, as at generation.
        if let Some(seed) = manifest.seed {
            for (i, a) in manifest.actors.iter_mut().enumerate() {
                a.placement = Actor::new(seed, i).placement;
            }
        }
        Ok(Corpus {
            dir: dir.to_path_buf(),
            manifest,
        })
    }

    /// A file of the folder, checked against the manifest's checksum.
    fn read(&self, rel: &str, limit: u64) -> Result<(PathBuf, Vec<u8>)> {
        let path = self.dir.join(rel);
        let bytes = crate::input::read_limited(&path, limit)?;
        if let Some(want) = self.manifest.checksums.get(rel) {
            if checksum(&bytes) != *want {
                return Err(Error::Parse {
                    path,
                    pos: "file".into(),
                    msg: format!(
                        "damaged: its content does not match the checksum in {} (regenerate or restore the corpus)",
                        self.dir.join("corpus.json").display()
                    ),
                });
            }
        }
        Ok((path, bytes))
    }

    /// A take file of the folder, checked.
    fn read_take(&self, rel: &str) -> Result<Take> {
        let (path, bytes) = self.read(rel, crate::input::MAX_TAKE_BYTES)?;
        let format = crate::mocap::format_for(&path, None)?;
        format
            .parse(&bytes, &ReadOptions::default())
            .map_err(|e| e.in_file(&path))
    }

    /// Attaches an alignment file of the folder, checked.
    fn attach(&self, take: &mut Take, rel: &str) -> Result<()> {
        let (path, bytes) = self.read(rel, crate::input::MAX_DATA_BYTES)?;
        let format = AlignmentFormat::from_path(&path)
            .ok_or_else(|| Error::invalid(format!("{}: not an alignment file", path.display())))?;
        let a = format
            .parse(&bytes, &AlignmentOptions::default())
            .map_err(|e| e.in_file(&path))?;
        take.attach_alignment(a)
            .map_err(|m| Error::invalid(format!("{}: {m}", path.display())))
    }

    /// A take with its alignment attached.
    pub fn take(&self, entry: &TakeEntry) -> Result<Take> {
        let mut take = self.read_take(&entry.file)?;
        self.attach(&mut take, &entry.alignment)?;
        Ok(take)
    }

    /// The neutral take of `actor` (its `frames`, alignment attached), if the corpus has one.
    pub fn neutral(&self, actor: &str) -> Result<Option<Take>> {
        let Some(e) = self.manifest.neutral.iter().find(|n| n.actor == actor) else {
            return Ok(None);
        };
        let mut take = self.read_take(&e.file)?;
        if let Some(a) = &e.alignment {
            self.attach(&mut take, a)?;
        }
        if let Some([a, b]) = e.frames {
            if !(a < b && b <= take.n_frames()) {
                return Err(Error::invalid(format!(
                    "{}: neutral frames {a}..{b} lie outside its {} frames",
                    self.dir.join(&e.file).display(),
                    take.n_frames()
                )));
            }
            take = take.slice_frames(a..b);
        }
        Ok(Some(take))
    }

    /// The layout of the corpus's takes: a built-in one, or the folder's layout file.
    pub fn layout(&self) -> Result<MarkerLayout> {
        if let Ok(l) = MarkerLayout::builtin(&self.manifest.layout) {
            return Ok(l.clone());
        }
        let (path, bytes) = self.read(&self.manifest.layout, crate::input::MAX_DATA_BYTES)?;
        MarkerLayout::from_bytes(&bytes).map_err(|msg| Error::Parse {
            path,
            pos: "file".into(),
            msg,
        })
    }

    /// The ids of the corpus's actors, in the order they first appear.
    pub fn actor_ids(&self) -> Vec<String> {
        let mut ids: Vec<String> = Vec::new();
        for t in &self.manifest.takes {
            if !ids.contains(&t.actor) {
                ids.push(t.actor.clone());
            }
        }
        ids
    }

    /// The latent truth of a take (tests and evaluations only): generated
    /// corpora have it, recorded ones do not.
    pub fn latent(&self, entry: &TakeEntry) -> Result<Latent> {
        let rel = entry.latent.as_deref().ok_or_else(|| {
            Error::invalid(format!(
                "take {} has no latent truth: only generated corpora do",
                entry.id
            ))
        })?;
        let (path, bytes) = self.read(rel, crate::input::MAX_DATA_BYTES)?;
        let latent: Latent = serde_json::from_slice(&bytes).map_err(|e| Error::Parse {
            path: path.clone(),
            pos: "file".into(),
            msg: e.to_string(),
        })?;
        check_format(&latent.format, latent.version, take_gen::LATENT_FORMAT, 1).map_err(
            |msg| Error::Parse {
                path,
                pos: "file".into(),
                msg,
            },
        )?;
        Ok(latent)
    }

    /// The viewer ratings of the corpus's takes (Eq. 1 turns them into POVs).
    pub fn ratings(&self) -> Result<Vec<Rating>> {
        let rel = self.manifest.ratings.as_deref().ok_or_else(|| {
            Error::invalid(format!(
                "{} has no viewer ratings, and FacePEM learns from them: collect ratings of the takes \
                 (`participant,clip,emotion,expressiveness`, from a rating study) and add them with \
                 `facepem corpus import ... --ratings RATINGS.csv`; synthesis with `--emotion-cost label` needs none",
                self.dir.display()
            ))
        })?;
        let (path, bytes) = self.read(rel, crate::input::MAX_DATA_BYTES)?;
        parse_ratings(&bytes).map_err(|e| e.in_file(&path))
    }
}

/// A deterministic random stream for other stages (splits, CV), keyed like the corpus's.
pub fn rng_stream(seed: u64, tag: u64) -> rand_chacha::ChaCha8Rng {
    rng::stream(seed, &[0xFACE, tag])
}
