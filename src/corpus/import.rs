//! Bring your own corpus: recorded takes, their phoneme alignments, an
//! emotion label per take and (optionally) viewer ratings, in any marker
//! layout, checked and written as a corpus folder of the project's own form
//! (takes as C3D, alignments as TextGrid, the layout beside them), which
//! every command that reads the built-in corpus reads unchanged.
//!
//! Every problem of the input is collected and reported at once
//! ([`Error::Problems`]), each with its file and line, and nothing is written
//! unless there are none.
//!
//! ```no_run
//! use facepem::corpus::import::{ImportSpec, Labels, expand_glob, import};
//! use std::path::Path;
//! # fn main() -> facepem::Result<()> {
//! let spec = ImportSpec {
//!     takes: expand_glob("mocap/*.c3d")?,
//!     alignments: expand_glob("mfa/*.TextGrid")?,
//!     labels: Labels::File("labels.csv".into()),
//!     ratings: Some("ratings.csv".into()),
//!     layout: Some(facepem::layout::MarkerLayout::load(Path::new("lab-layout.json"))?),
//!     alignment: Default::default(),
//! };
//! let (corpus, report) = import(&spec, Path::new("lab-corpus"))?;
//! println!("{} takes of {} actors", report.takes, corpus.actor_ids().len());
//! # Ok(()) }
//! ```

use super::{Corpus, MANIFEST_FORMAT, Manifest, NeutralEntry, TakeEntry, checksums_of};
use crate::emotion::Emotion;
use crate::error::{Error, Result};
use crate::layout::MarkerLayout;
use crate::mocap::{ReadOptions, TakeFormat, WriteOptions};
use crate::phoneme::formats::{AlignmentFormat, AlignmentOptions};
use crate::study::{parse_ratings, write_ratings};
use crate::take::Take;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// What to import. Takes and alignments pair by file stem.
#[derive(Debug, Clone)]
pub struct ImportSpec {
    pub takes: Vec<PathBuf>,
    pub alignments: Vec<PathBuf>,
    /// Each take's actor and intended emotion.
    pub labels: Labels,
    /// `participant,clip,emotion,expressiveness`, clips named by take.
    pub ratings: Option<PathBuf>,
    /// The takes' layout; `None`: the built-in layout whose markers they have.
    pub layout: Option<MarkerLayout>,
    /// The alignment reader's options (the TextGrid tier).
    pub alignment: AlignmentOptions,
}

/// Where the takes' labels come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Labels {
    /// A CSV `take,actor,emotion[,sentence,text]`. The emotion `neutral`
    /// marks neutral speech: an actor's one neutral take beside emotional
    /// ones is its neutral reference; other neutral takes join the corpus
    /// as neutral speech (a corpus of one neutral speaker, such as GRID, is
    /// all of them).
    File(PathBuf),
    /// Every take spoken by one actor with one label (`None`: neutral).
    All {
        actor: String,
        emotion: crate::emotion::Label,
    },
}

impl Labels {
    /// What problems of the labels name as their file.
    fn path(&self) -> PathBuf {
        match self {
            Labels::File(p) => p.clone(),
            Labels::All { .. } => PathBuf::from("(labels)"),
        }
    }

    fn describe(&self) -> String {
        match self {
            Labels::File(p) => format!("labels {}", p.display()),
            Labels::All { actor, emotion } => format!(
                "every take {} by {actor}",
                crate::emotion::label_name(*emotion)
            ),
        }
    }
}

/// What an import did.
#[derive(Debug, Clone, Serialize)]
pub struct ImportReport {
    pub dir: PathBuf,
    pub takes: usize,
    pub neutral: usize,
    pub actors: Vec<String>,
    pub per_emotion: BTreeMap<String, usize>,
    pub layout: String,
    pub markers: usize,
    pub fps: f64,
    /// Takes are converted to C3D (markers in layout order) and alignments
    /// to TextGrid; the originals are not referenced.
    pub converted: String,
    pub ratings: Option<usize>,
    /// Facts a user should know (no head markers, no ratings).
    pub notes: Vec<String>,
}

/// The files a shell-style pattern names (`takes/*.c3d`), sorted; a pattern
/// without wildcards names one file.
pub fn expand_glob(pattern: &str) -> Result<Vec<PathBuf>> {
    let paths = glob::glob(pattern)
        .map_err(|e| Error::invalid(format!("pattern '{pattern}': {e}")))?
        .filter_map(|p| p.ok())
        .filter(|p| p.is_file());
    let mut out: Vec<PathBuf> = paths.collect();
    out.sort();
    if out.is_empty() {
        return Err(Error::invalid(format!("pattern '{pattern}' names no file")));
    }
    Ok(out)
}

/// One line of the label file.
#[derive(Debug, Clone)]
struct Label {
    line: usize,
    take: String,
    actor: String,
    emotion: Option<Emotion>,
    sentence: String,
    text: String,
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Reads the label file, adding a problem per bad line.
fn read_labels(path: &Path, problems: &mut Vec<Error>) -> Vec<Label> {
    let at = |line: usize, msg: String| Error::Parse {
        path: path.to_path_buf(),
        pos: format!("line {line}"),
        msg,
    };
    let bytes = match crate::input::read_limited(path, crate::input::MAX_DATA_BYTES) {
        Ok(b) => b,
        Err(e) => {
            problems.push(e);
            return Vec::new();
        }
    };
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(bytes.as_slice());
    let mut lines = crate::input::Lines::new(&bytes);
    let header = match rdr.headers() {
        Ok(h) => h.clone(),
        Err(e) => {
            problems.push(at(1, e.to_string()));
            return Vec::new();
        }
    };
    let col = |name: &str| header.iter().position(|h| h == name);
    let (Some(t), Some(a), Some(e)) = (col("take"), col("actor"), col("emotion")) else {
        problems.push(at(
            1,
            "expected the columns take,actor,emotion[,sentence,text]".into(),
        ));
        return Vec::new();
    };
    let (s, x) = (col("sentence"), col("text"));
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = match rec {
            Ok(r) => r,
            Err(err) => {
                problems.push(at(
                    err.position().map_or(0, |p| p.line() as usize),
                    err.to_string(),
                ));
                continue;
            }
        };
        let line = lines.of(rec.position());
        let field = |i: Option<usize>| i.and_then(|i| rec.get(i)).unwrap_or("").to_string();
        let emotion = field(Some(e));
        let emotion = match emotion.to_ascii_lowercase().as_str() {
            "neutral" => None,
            other => match Emotion::parse(other) {
                Some(e) => Some(e),
                None => {
                    problems.push(at(
                        line,
                        format!("emotion '{emotion}' is not happy, angry, sad or neutral"),
                    ));
                    continue;
                }
            },
        };
        let (take, actor) = (field(Some(t)), field(Some(a)));
        if take.is_empty() || actor.is_empty() {
            problems.push(at(line, "take and actor must not be empty".into()));
            continue;
        }
        // A take may be named by its file name or its stem.
        let take = stem(Path::new(&take));
        out.push(Label {
            line,
            take,
            actor,
            emotion,
            sentence: field(s),
            text: field(x),
        });
    }
    out
}

/// A take read and checked.
struct Checked {
    take: Take,
    label: Label,
    /// Its alignment held words only (phones placed by CMUdict).
    words_only: bool,
}

/// What the checks need of a take that was read: it is read again when it
/// is written, so that the takes are never all in memory.
struct Probe {
    label: Label,
    words_only: bool,
    fps: f64,
    markers: Vec<String>,
}

/// A take that passed, with its markers' order in the layout.
struct Bound {
    probe: Probe,
    order: Vec<usize>,
}

/// Checks the ratings name known takes, adding a problem per bad line.
fn check_ratings(
    path: &Path,
    known: &BTreeSet<String>,
    problems: &mut Vec<Error>,
) -> Option<Vec<u8>> {
    let bytes = match crate::input::read_limited(path, crate::input::MAX_DATA_BYTES) {
        Ok(b) => b,
        Err(e) => {
            problems.push(e);
            return None;
        }
    };
    let ratings = match parse_ratings(&bytes) {
        Ok(r) => r,
        Err(e) => {
            problems.push(e.in_file(path));
            return None;
        }
    };
    // Line numbers of the clip column, which the parsed ratings do not keep.
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let clip_col = rdr
        .headers()
        .ok()
        .and_then(|h| h.iter().position(|c| c == "clip"))
        .unwrap_or(1);
    let mut lines = crate::input::Lines::new(&bytes);
    for rec in rdr.records().flatten() {
        let clip = rec.get(clip_col).unwrap_or("");
        if !known.contains(clip) {
            problems.push(Error::Parse {
                path: path.to_path_buf(),
                pos: format!("line {}", lines.of(rec.position())),
                msg: format!("clip '{clip}' is not one of the imported takes"),
            });
        }
    }
    // A rating of no take is a problem above, so the import stops before writing.
    let mut csv = Vec::new();
    write_ratings(&ratings, &mut csv).ok()?;
    Some(csv)
}

/// Checks everything and writes the corpus folder `out` (which must not hold
/// one). On any problem nothing is written and every problem is returned.
pub fn import(spec: &ImportSpec, out: &Path) -> Result<(Corpus, ImportReport)> {
    if out.join("corpus.json").exists() {
        return Err(Error::invalid(format!(
            "{} already holds a corpus; remove it or choose another folder",
            out.display()
        )));
    }
    let mut problems: Vec<Error> = Vec::new();
    let labels = match &spec.labels {
        Labels::File(path) => read_labels(path, &mut problems),
        Labels::All { actor, emotion } => spec
            .takes
            .iter()
            .map(|t| Label {
                line: 0,
                take: stem(t),
                actor: actor.clone(),
                emotion: *emotion,
                sentence: String::new(),
                text: String::new(),
            })
            .collect(),
    };

    // Pair takes with alignments by stem.
    let mut alignments: BTreeMap<String, &PathBuf> = BTreeMap::new();
    for a in &spec.alignments {
        if let Some(prev) = alignments.insert(stem(a), a) {
            problems.push(Error::invalid(format!(
                "{} and {}: two alignments of one take",
                prev.display(),
                a.display()
            )));
        }
    }
    let mut takes: BTreeMap<String, &PathBuf> = BTreeMap::new();
    for t in &spec.takes {
        if let Some(prev) = takes.insert(stem(t), t) {
            problems.push(Error::invalid(format!(
                "{} and {}: two takes named {}",
                prev.display(),
                t.display(),
                stem(t)
            )));
        }
    }
    if takes.is_empty() {
        problems.push(Error::invalid("no takes to import"));
    }
    for (s, a) in &alignments {
        if !takes.contains_key(s) {
            problems.push(Error::invalid(format!(
                "{}: no take named {s} to align",
                a.display()
            )));
        }
    }
    let mut by_take: BTreeMap<String, Label> = BTreeMap::new();
    for l in labels {
        if !takes.contains_key(&l.take) {
            problems.push(Error::Parse {
                path: spec.labels.path(),
                pos: format!("line {}", l.line),
                msg: format!("take '{}' is not among the takes", l.take),
            });
        } else if let Some(prev) = by_take.get(&l.take) {
            problems.push(Error::Parse {
                path: spec.labels.path(),
                pos: format!("line {}", l.line),
                msg: format!(
                    "take '{}' is labelled again (first on line {})",
                    l.take, prev.line
                ),
            });
        } else {
            by_take.insert(l.take.clone(), l);
        }
    }

    // Read every take and its alignment, in parallel; problems in file order.
    let read_take = |s: &str, label: Option<&Label>| {
        read_one(spec, s, takes[s], alignments.get(s).copied(), label)
    };
    let read: Vec<std::result::Result<Probe, Vec<Error>>> = takes
        .par_iter()
        .map(|(s, _)| {
            read_take(s, by_take.get(s)).map(|c| Probe {
                fps: c.take.fps(),
                markers: c.take.labels().to_vec(),
                label: c.label,
                words_only: c.words_only,
            })
        })
        .collect();
    let mut checked = Vec::new();
    for r in read {
        match r {
            Ok(c) => checked.push(c),
            Err(mut e) => problems.append(&mut e),
        }
    }

    // One layout and one frame rate for all.
    let layout = match (&spec.layout, checked.first()) {
        (Some(l), _) => Some(l.clone()),
        (None, Some(c)) => match MarkerLayout::detect(&c.markers) {
            Some(l) => Some(l.clone()),
            None => {
                problems.push(Error::invalid(format!(
                    "the markers of take {} ({}) are not those of a built-in layout: give --layout (start one with `facepem layout infer`)",
                    c.label.take,
                    c.markers.len()
                )));
                None
            }
        },
        (None, None) => None,
    };
    let fps = checked.first().map_or(0.0, |c| c.fps);
    let mut bound = Vec::new();
    for c in checked {
        if (c.fps - fps).abs() > 1e-6 * fps {
            problems.push(Error::invalid(format!(
                "{}: recorded at {} fps, but {} at {fps} fps (one frame rate for the whole corpus)",
                takes[&c.label.take].display(),
                c.fps,
                bound
                    .first()
                    .map_or("the first take".to_string(), |b: &Bound| b
                        .probe
                        .label
                        .take
                        .clone())
            )));
            continue;
        }
        if let Some(l) = &layout {
            match l.bind(&c.markers) {
                Ok(order) if c.markers.len() == l.len() => bound.push(Bound { probe: c, order }),
                Ok(_) => problems.push(Error::invalid(format!(
                    "{}: {} markers, but layout '{}' has {} (extra: {})",
                    takes[&c.label.take].display(),
                    c.markers.len(),
                    l.name,
                    l.len(),
                    extra_markers(&c.markers, l)
                ))),
                Err(m) => problems.push(Error::invalid(format!(
                    "{}: {m}",
                    takes[&c.label.take].display()
                ))),
            }
        }
    }
    let ratings_csv = match &spec.ratings {
        Some(p) => {
            // Against every take given, so that a take refused above is not reported twice.
            let known: BTreeSet<String> = takes.keys().cloned().collect();
            check_ratings(p, &known, &mut problems)
        }
        None => None,
    };
    if !problems.is_empty() {
        return Err(Error::Problems(problems));
    }
    let layout = layout.expect("a take was read, so the layout is known");
    // Each take read again, in the layout's marker order: as it was checked.
    let bound_take = |b: &Bound| -> Result<Take> {
        let p = &b.probe;
        let take = read_take(&p.label.take, Some(&p.label))
            .map_err(Error::Problems)?
            .take;
        if take.labels() != p.markers || take.fps() != p.fps {
            return Err(Error::invalid(format!(
                "{}: the file changed while it was imported",
                takes[&p.label.take].display()
            )));
        }
        Ok(take.select_markers(&b.order))
    };
    write_folder(spec, out, &layout, fps, &bound, bound_take, ratings_csv)
}

fn extra_markers(markers: &[String], layout: &MarkerLayout) -> String {
    let extra: Vec<&str> = markers
        .iter()
        .filter(|n| layout.index_of(n).is_none())
        .map(|s| s.as_str())
        .collect();
    crate::layout::abbreviate(&extra, 8)
}

/// Reads one take with its alignment and label; every problem of it.
fn read_one(
    spec: &ImportSpec,
    id: &str,
    path: &Path,
    alignment: Option<&PathBuf>,
    label: Option<&Label>,
) -> std::result::Result<Checked, Vec<Error>> {
    let mut problems = Vec::new();
    let alignment_path = alignment;
    if label.is_none() {
        problems.push(Error::invalid(format!(
            "{}: take {id} has no line in {}",
            path.display(),
            spec.labels.path().display()
        )));
    }
    let take = crate::mocap::read_take(path, None, &ReadOptions::default());
    let mut words_only = false;
    let alignment = match alignment {
        None => {
            problems.push(Error::invalid(format!(
                "{}: no alignment named {id} among the alignments",
                path.display()
            )));
            None
        }
        Some(a) => match crate::phoneme::formats::read_alignment(a, &spec.alignment) {
            Ok(x) => {
                words_only =
                    spec.alignment.tier.is_none() && crate::phoneme::formats::holds_words_only(a);
                Some((a, x))
            }
            Err(e) => {
                problems.push(e);
                None
            }
        },
    };
    let mut take = match take {
        Ok(t) => t,
        Err(e) => {
            problems.push(e);
            return Err(problems);
        }
    };
    if let Some((a, x)) = alignment {
        if let Err(m) = take.attach_alignment(x) {
            problems.push(Error::invalid(format!("{}: {m}", a.display())));
        }
    }
    match (label, problems.is_empty()) {
        (Some(l), true) => {
            let mut label = l.clone();
            // A word grid spells the take's text.
            if label.text.is_empty() {
                if let (true, Some(a)) = (words_only, alignment_path) {
                    if let Ok(w) = crate::phoneme::words::read_words(a, None) {
                        label.text = crate::phoneme::words::text_of(&w);
                    }
                }
            }
            Ok(Checked {
                take,
                label,
                words_only,
            })
        }
        _ => Err(problems),
    }
}

/// Writes the checked takes as a corpus folder, atomically: each as `read`
/// gives it, in parallel, a few in memory at a time.
fn write_folder(
    spec: &ImportSpec,
    out: &Path,
    layout: &MarkerLayout,
    fps: f64,
    takes: &[Bound],
    read: impl Fn(&Bound) -> Result<Take> + Sync,
    ratings: Option<Vec<u8>>,
) -> Result<(Corpus, ImportReport)> {
    let tmp = super::temporary_beside(out)?;
    let dir = tmp.path();
    let takes_dir = dir.join("takes");
    std::fs::create_dir_all(&takes_dir).map_err(|e| Error::io(&takes_dir, e))?;
    let internal = |e: Error| Error::Internal(e.to_string());
    let files: Vec<(String, String)> = takes
        .par_iter()
        .map(|b| {
            let id = &b.probe.label.take;
            let take = read(b)?;
            let (file, grid) = (format!("takes/{id}.c3d"), format!("takes/{id}.TextGrid"));
            let mut c3d = Vec::new();
            TakeFormat::C3d
                .write(&take, id, &WriteOptions::default(), &mut c3d)
                .map_err(internal)?;
            let mut tg = Vec::new();
            let a = take.alignment.as_ref().expect("checked takes are aligned");
            AlignmentFormat::TextGrid
                .write(a, &AlignmentOptions::default(), &mut tg)
                .map_err(internal)?;
            for (rel, bytes) in [(&file, c3d), (&grid, tg)] {
                let p = dir.join(rel);
                std::fs::write(&p, bytes).map_err(|e| Error::io(&p, e))?;
            }
            Ok((file, grid))
        })
        .collect::<Result<_>>()?;
    let builtin = MarkerLayout::builtin(&layout.name).is_ok_and(|b| b == layout);
    let layout_ref = if builtin {
        layout.name.clone()
    } else {
        let spec_json = serde_json::to_vec_pretty(&layout.to_spec())
            .map_err(|e| Error::Internal(e.to_string()))?;
        let p = dir.join("layout.json");
        std::fs::write(&p, spec_json).map_err(|e| Error::io(&p, e))?;
        "layout.json".to_string()
    };
    let n_ratings = match &ratings {
        Some(csv) => {
            let p = dir.join("ratings.csv");
            std::fs::write(&p, csv).map_err(|e| Error::io(&p, e))?;
            Some(
                parse_ratings(csv)
                    .map_err(|e| Error::Internal(e.to_string()))?
                    .len(),
            )
        }
        None => None,
    };
    // An actor's neutral reference: its one neutral take beside emotional ones.
    let mut counts: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for b in takes {
        let c = counts.entry(b.probe.label.actor.as_str()).or_default();
        match b.probe.label.emotion {
            Some(_) => c.0 += 1,
            None => c.1 += 1,
        }
    }
    let mut entries = Vec::new();
    let mut neutral = Vec::new();
    for (b, (file, alignment)) in takes.iter().zip(files) {
        let l = &b.probe.label;
        if l.emotion.is_none() && counts[l.actor.as_str()].0 > 0 && counts[l.actor.as_str()].1 == 1
        {
            neutral.push(NeutralEntry {
                id: l.take.clone(),
                actor: l.actor.clone(),
                file,
                alignment: Some(alignment),
                frames: None,
            });
            continue;
        }
        entries.push(TakeEntry {
            id: l.take.clone(),
            actor: l.actor.clone(),
            sentence: l.sentence.clone(),
            text: l.text.clone(),
            emotion: l.emotion,
            file,
            alignment,
            latent: None,
        });
    }
    let mut notes = Vec::new();
    let placed = takes.iter().filter(|b| b.probe.words_only).count();
    if placed > 0 {
        notes.push(format!(
            "{placed} alignments hold words only: their phones were placed inside each word by CMUdict, in proportion to typical phone durations (`facepem align` aligns phones on the audio)"
        ));
    }
    let neutral_speech = entries.iter().filter(|e| e.emotion.is_none()).count();
    if neutral_speech > 0 {
        notes.push(format!(
            "{neutral_speech} takes of neutral speech: synthesis uses them for articulation; the label cost (Eq. 7) never prefers them for an emotion"
        ));
    }
    if !layout.has_head() {
        notes.push(format!(
            "layout '{}' names no head markers: head motion is not removed (faces are aligned on all face markers)",
            layout.name
        ));
    }
    if ratings.is_none() {
        notes.push(
            "no viewer ratings: `facepem train` needs them; `facepem synth --emotion-cost label` does not"
                .into(),
        );
    }
    let mut manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        version: 1,
        generator: None,
        synthetic: false,
        seed: None,
        fps,
        layout: layout_ref,
        ratings: ratings.as_ref().map(|_| "ratings.csv".to_string()),
        raters: 0,
        actors: Vec::new(),
        source: Some(format!(
            "imported: {} takes, {}",
            takes.len(),
            spec.labels.describe()
        )),
        takes: entries,
        neutral,
        checksums: BTreeMap::new(),
    };
    manifest.checksums = checksums_of(dir, &manifest)?;
    let json = serde_json::to_vec_pretty(&manifest).map_err(|e| Error::Internal(e.to_string()))?;
    let p = dir.join("corpus.json");
    std::fs::write(&p, json).map_err(|e| Error::io(&p, e))?;
    super::commit_folder(tmp, out)?;
    let corpus = Corpus::load(out)?;
    let mut per_emotion = BTreeMap::new();
    for t in &corpus.manifest.takes {
        *per_emotion
            .entry(crate::emotion::label_name(t.emotion).to_string())
            .or_insert(0) += 1;
    }
    let report = ImportReport {
        dir: out.to_path_buf(),
        takes: corpus.manifest.takes.len(),
        neutral: corpus.manifest.neutral.len(),
        actors: corpus.actor_ids(),
        per_emotion,
        layout: layout.name.clone(),
        markers: layout.len(),
        fps,
        converted: "takes converted to C3D (markers in layout order), alignments to TextGrid"
            .into(),
        ratings: n_ratings,
        notes,
    };
    Ok((corpus, report))
}
