//! One synthesis job, from what to say to the files written, for every
//! front end: `facepem synth`, `compare`, batches ([`super::batch`]) and
//! study exports all go through a [`Synthesizer`].
//!
//! ```
//! use facepem::synth::job::KeySpec;
//! let k: KeySpec = "0.6:smile.c3d:240".parse().unwrap();
//! assert_eq!((k.time, k.file.to_str().unwrap(), k.frame), (0.6, "smile.c3d", 240));
//! assert_eq!("1.5:C:/takes/a.c3d".parse::<KeySpec>().unwrap().frame, 0);
//! assert!("soon:a.c3d".parse::<KeySpec>().is_err());
//! ```

use super::cost::CostRule;
use super::db::MotionDb;
use super::target::{EmotionTrack, KeyShape, Target};
use super::{CheckedSynthConfig, Synthesis, synthesize};
use crate::audio::Audio;
use crate::clip::{ClipFormat, ClipOptions};
use crate::error::{Error, Result};
use crate::metric::FacePem;
use crate::output::{Outputs, check_writable, file_identity};
use crate::phoneme::formats::{AlignmentOptions, read_alignment};
use crate::phoneme::lexicon::Lexicon;
use std::path::{Path, PathBuf};

/// What to say: a phoneme transcript, or text to time with the duration model.
#[derive(Debug, Clone, PartialEq)]
pub enum Say {
    Transcript(PathBuf),
    Text(String),
}

/// A key shape asked for: at `time` seconds, the face of frame `frame` of a take file.
#[derive(Debug, Clone, PartialEq)]
pub struct KeySpec {
    pub time: f64,
    pub file: PathBuf,
    pub frame: usize,
}

impl std::str::FromStr for KeySpec {
    type Err = Error;

    /// `TIME:FILE[:FRAME]` (FRAME 0 when absent).
    fn from_str(spec: &str) -> Result<KeySpec> {
        let bad = || {
            Error::setting(
                "key_shape",
                format!("'{spec}': expected TIME:FILE or TIME:FILE:FRAME"),
            )
        };
        let (time, rest) = spec.split_once(':').ok_or_else(bad)?;
        let time: f64 = time.trim().parse().map_err(|_| bad())?;
        let (file, frame) = match rest.rsplit_once(':') {
            Some((f, n)) => match n.trim().parse::<usize>() {
                Ok(n) => (f, n),
                Err(_) => (rest, 0),
            },
            None => (rest, 0),
        };
        if file.is_empty() {
            return Err(bad());
        }
        Ok(KeySpec {
            time,
            file: PathBuf::from(file),
            frame,
        })
    }
}

/// What to say and how, whatever the output.
#[derive(Debug, Clone, PartialEq)]
pub struct JobInput {
    pub say: Say,
    pub emotion: EmotionTrack,
    /// A recording of the utterance: checked against its length, played by the viewer.
    pub audio: Option<PathBuf>,
    pub key_shapes: Vec<KeySpec>,
}

impl JobInput {
    /// The same input with its relative paths taken from `base` (a jobs file's folder).
    pub fn relative_to(mut self, base: &Path) -> JobInput {
        if let Say::Transcript(p) = &mut self.say {
            *p = base.join(&*p);
        }
        self.audio = self.audio.map(|a| base.join(a));
        for k in &mut self.key_shapes {
            k.file = base.join(&k.file);
        }
        self
    }
}

/// One synthesis: its input, emotion cost and the files it writes, checked
/// when made ([`SynthJob::new`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SynthJob {
    input: JobInput,
    cost: CostRule,
    out: PathBuf,
    format: ClipFormat,
    report: Option<PathBuf>,
}

impl SynthJob {
    /// A job, once its clip's format is known, the folders of its outputs
    /// exist, and the clip and report are two files.
    pub fn new(
        input: JobInput,
        cost: CostRule,
        out: PathBuf,
        report: Option<PathBuf>,
    ) -> Result<SynthJob> {
        check_writable("out", &out)?;
        let format = ClipFormat::from_path(&out).ok_or_else(|| {
            Error::setting(
                "out",
                format!("{}: expected {}", out.display(), crate::clip::EXTENSIONS),
            )
        })?;
        if let Some(r) = &report {
            check_writable("report", r)?;
            if file_identity(r) == file_identity(&out) {
                return Err(Error::setting(
                    "report",
                    format!("and out are the same file ({})", r.display()),
                ));
            }
        }
        Ok(SynthJob {
            input,
            cost,
            out,
            format,
            report,
        })
    }

    pub fn input(&self) -> &JobInput {
        &self.input
    }

    pub fn cost(&self) -> CostRule {
        self.cost
    }

    pub fn out(&self) -> &Path {
        &self.out
    }

    pub fn report(&self) -> Option<&Path> {
        self.report.as_deref()
    }

    /// Every file the job writes.
    pub fn outputs(&self) -> impl Iterator<Item = &Path> {
        std::iter::once(self.out.as_path()).chain(self.report.as_deref())
    }
}

/// A job's target and audio, read and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedJob {
    pub target: Target,
    /// A WAV as long as the utterance.
    pub audio: Option<PathBuf>,
}

/// Everything a synthesis needs besides its job: the database, the model,
/// the checked options, how transcripts are read.
pub struct Synthesizer<'a> {
    pub db: &'a MotionDb,
    pub model: &'a FacePem,
    pub config: CheckedSynthConfig,
    pub alignment: AlignmentOptions,
}

/// The side of a comparison (Eq. 7 against Eq. 8) for one emotion cost.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CompareSide {
    pub target_score: f64,
    pub pov: crate::emotion::EmotionScores,
    pub total_cost: f64,
    pub clip: PathBuf,
    pub report: PathBuf,
}

/// `compare`'s `summary.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CompareSummary {
    pub synthetic: bool,
    pub target_emotion: crate::take::Emotion,
    pub label: CompareSide,
    pub facepem: CompareSide,
    pub nodes_differing: usize,
    pub nodes_total: usize,
}

/// Audio may differ from the transcript's length by this much, seconds.
const AUDIO_TOLERANCE_S: f64 = 0.05;

impl Synthesizer<'_> {
    /// The target of an input: its transcript or text, emotion and key shapes.
    pub fn target(&self, input: &JobInput) -> Result<Target> {
        let mut target = match &input.say {
            Say::Transcript(p) => {
                Target::from_alignment(&read_alignment(p, &self.alignment)?, input.emotion.clone())?
            }
            Say::Text(t) => self.db.header.durations.target_from_text(
                t,
                Lexicon::cmudict(),
                input.emotion.clone(),
            )?,
        };
        for k in &input.key_shapes {
            let take = crate::mocap::read_take(&k.file, None, &Default::default())?;
            let source = k.file.display().to_string();
            target.keys.push(KeyShape::from_take(
                self.model, &take, k.frame, k.time, &source,
            )?);
        }
        Ok(target)
    }

    /// Reads and checks everything an input needs, before anything is written.
    pub fn prepare(&self, input: &JobInput) -> Result<PreparedJob> {
        let target = self.target(input)?;
        target.check()?;
        if let Some(p) = &input.audio {
            let audio = Audio::read(p)?;
            if (audio.duration() - target.duration()).abs() > AUDIO_TOLERANCE_S {
                return Err(Error::invalid(format!(
                    "{}: the audio lasts {:.3} s but the transcript {:.3} s (they must agree within 50 ms)",
                    p.display(),
                    audio.duration(),
                    target.duration()
                )));
            }
        }
        Ok(PreparedJob {
            target,
            audio: input.audio.clone(),
        })
    }

    /// The search and blend of a prepared job with an emotion cost.
    pub fn synthesize(&self, p: &PreparedJob, cost: CostRule) -> Result<Synthesis> {
        let ec = cost.with_c(self.config.weights.emotion);
        synthesize(self.db, self.model, &p.target, ec.as_ref(), &self.config)
    }

    /// Writes a job's clip (and report), each atomically.
    /// Writes the clip and its report: both or, on any failure, neither.
    pub fn write(&self, job: &SynthJob, p: &PreparedJob, syn: &Synthesis) -> Result<()> {
        let mut outputs = Outputs::new();
        add_synthesis(&mut outputs, job.out(), job.format, job.report(), p, syn)?;
        outputs.commit()
    }

    /// Prepares, synthesises and writes one job.
    pub fn run(&self, job: &SynthJob) -> Result<Synthesis> {
        let p = self.prepare(&job.input)?;
        let syn = self.synthesize(&p, job.cost)?;
        self.write(job, &p, &syn)?;
        Ok(syn)
    }

    /// Synthesises `input` with both emotion costs (A/B) into `dir`:
    /// `label.EXT`, `facepem.EXT`, both reports and `summary.json`.
    pub fn compare(
        &self,
        input: &JobInput,
        dir: &Path,
        format: ClipFormat,
    ) -> Result<CompareSummary> {
        let prepared = self.prepare(input)?;
        // Both searches first: a failure leaves neither clip behind.
        let rules = [CostRule::Label, CostRule::Facepem];
        let syns = rules
            .iter()
            .map(|&r| self.synthesize(&prepared, r))
            .collect::<Result<Vec<_>>>()?;
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let result = write_compare(dir, format, &prepared, &syns);
        if result.is_err() && created {
            let _ = std::fs::remove_dir_all(dir);
        }
        result
    }
}

/// Writes both sides of an A/B and its summary into `dir`, all or nothing.
fn write_compare(
    dir: &Path,
    format: ClipFormat,
    prepared: &PreparedJob,
    syns: &[Synthesis],
) -> Result<CompareSummary> {
    let mut outputs = Outputs::new();
    let mut sides = Vec::new();
    for (rule, syn) in [CostRule::Label, CostRule::Facepem].iter().zip(syns) {
        let clip = dir.join(format!("{}.{}", rule.name(), format.name()));
        let report = dir.join(format!("{}.report.json", rule.name()));
        add_synthesis(&mut outputs, &clip, format, Some(&report), prepared, syn)?;
        // Both sides were scored: the FacePEM side's search needed a rated model.
        let unrated = || Error::invalid(crate::metric::regress::UNRATED);
        sides.push(CompareSide {
            target_score: syn.report.target_score.ok_or_else(unrated)?,
            pov: syn.report.pov.ok_or_else(unrated)?,
            total_cost: syn.report.total_cost,
            clip,
            report,
        });
    }
    let facepem = sides.pop().expect("two sides");
    let label = sides.pop().expect("two sides");
    let summary = CompareSummary {
        synthetic: true,
        target_emotion: syns[0].report.target_emotion,
        nodes_differing: syns[0]
            .path
            .iter()
            .zip(&syns[1].path)
            .filter(|(a, b)| a != b)
            .count(),
        nodes_total: syns[0].path.len(),
        label,
        facepem,
    };
    outputs.add(&dir.join("summary.json"), &json_bytes(&summary)?)?;
    outputs.commit()?;
    Ok(summary)
}

/// Adds a clip and its report to `outputs`.
fn add_synthesis(
    outputs: &mut Outputs,
    out: &Path,
    format: ClipFormat,
    report: Option<&Path>,
    p: &PreparedJob,
    syn: &Synthesis,
) -> Result<()> {
    // Only the formats that play audio read it; the file was checked in `prepare`.
    let audio_wav = match &p.audio {
        Some(a) if format.plays_audio() => Some(std::fs::read(a).map_err(|e| Error::io(a, e))?),
        _ => None,
    };
    let opts = ClipOptions {
        audio_wav,
        title: format!(
            "facepem synth ({} cost, synthetic): {}",
            syn.report.emotion_cost,
            syn.report.text.as_deref().unwrap_or("")
        ),
        neutral: Some(syn.neutral.clone()),
        ..ClipOptions::default()
    };
    let name = out.file_name().and_then(|n| n.to_str()).unwrap_or("take");
    let clip = format
        .to_bytes(&syn.take, name, &opts)
        .map_err(|e| match e {
            Error::Invalid(m) => Error::invalid(format!("{}: {m}", out.display())),
            e => e,
        })?;
    outputs.add(out, &clip)?;
    if let (Some(a), true) = (&p.audio, format.audio_beside()) {
        let wav = std::fs::read(a).map_err(|e| Error::io(a, e))?;
        outputs.add(&out.with_extension("wav"), &wav)?;
    }
    if let Some(r) = report {
        outputs.add(r, &json_bytes(&syn.report)?)?;
    }
    Ok(())
}

fn json_bytes<T: serde::Serialize>(value: &T) -> Result<Vec<u8>> {
    let mut v = serde_json::to_vec_pretty(value).map_err(|e| Error::Internal(e.to_string()))?;
    v.push(b'\n');
    Ok(v)
}

/// Writes pretty JSON (and a newline), atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    crate::output::write_bytes_atomic(path, &json_bytes(value)?)
}

#[cfg(test)]
mod tests {
    use super::KeySpec;
    use std::path::PathBuf;

    fn key(time: f64, file: &str, frame: usize) -> KeySpec {
        KeySpec {
            time,
            file: PathBuf::from(file),
            frame,
        }
    }

    #[test]
    fn key_specs_parse_time_file_and_optional_frame() {
        let cases = [
            ("0.5:a.c3d:3", key(0.5, "a.c3d", 3)),
            ("1.5:take.c3d", key(1.5, "take.c3d", 0)),
            // A colon inside the path stays in the path; only a trailing number is a frame.
            ("2:C:\\takes\\k.c3d", key(2.0, "C:\\takes\\k.c3d", 0)),
            ("0:dir:x.json:12", key(0.0, "dir:x.json", 12)),
        ];
        for (spec, want) in cases {
            assert_eq!(spec.parse::<KeySpec>().unwrap(), want, "{spec}");
        }
        for bad in ["x", "a.c3d", "one:a.c3d", "1:", "1::4", ""] {
            let e = bad.parse::<KeySpec>().unwrap_err().to_string();
            assert!(e.starts_with("key_shape '"), "{bad}: {e}");
        }
    }
}
