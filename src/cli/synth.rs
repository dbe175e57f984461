//! `facepem synth`, `facepem compare` and `facepem db build`: flags into a
//! [`Job`] and [`SynthConfig`], then the library's search.

use super::AlignmentArgs;
use super::batch::{self, Job, JobInput};
use facepem::audio::Audio;
use facepem::error::{Error, Result};
use facepem::metric::FacePem;
use facepem::mocap;
use facepem::phoneme::formats::read_alignment;
use facepem::phoneme::lexicon::Lexicon;
use facepem::synth::cache::{self, Opened};
use facepem::synth::db::{DbConfig, MotionDb};
use facepem::synth::eq6::Weights;
use facepem::synth::target::{EmotionTrack, KeyShape, Target};
use facepem::synth::{SynthConfig, Synthesis, cost, synthesize};
use facepem::view::{ViewOptions, render_html};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Where the motion comes from.
#[derive(clap::Args)]
pub struct SourceArgs {
    /// Corpus folder (default: the embedded virtual-actor corpus, synthetic).
    #[arg(long)]
    corpus: Option<PathBuf>,
    /// FacePEM model (default: the shipped one).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Motion database file (default: one cached beside the corpus cache);
    /// rebuilt when it was made from another model or corpus.
    #[arg(long, value_name = "DB")]
    db: Option<PathBuf>,
    /// Window each node's FacePEM POV is computed on, seconds.
    #[arg(long, default_value_t = DbConfig::default().window_s)]
    window: f64,
}

/// The model, the corpus and its database.
pub struct Sources {
    pub model: FacePem,
    pub corpus: facepem::corpus::Corpus,
    pub db: MotionDb,
}

impl SourceArgs {
    pub fn open(&self) -> Result<Sources> {
        let model = match &self.model {
            Some(p) => FacePem::load(p)?,
            None => FacePem::shipped()?,
        };
        let config = DbConfig {
            window_s: self.window,
        };
        config.check()?;
        let corpus = super::corpus::open_or_default(self.corpus.as_ref())?;
        let path = self.db.clone().unwrap_or_else(cache::default_path);
        let (db, opened) = cache::open_or_build(&path, &corpus, &model, config, &db_progress)?;
        if let Opened::Built(why) = opened {
            eprintln!(
                "\rfacepem: built the motion database {} ({} nodes) because {why}",
                path.display(),
                db.nodes().len()
            );
        }
        Ok(Sources { model, corpus, db })
    }
}

fn db_progress(done: usize, total: usize) {
    if std::io::stderr().is_terminal() {
        eprint!("\rfacepem: building the motion database: {done}/{total} takes");
    }
}

/// The weights of Eq. 6 and the blend.
#[derive(clap::Args)]
pub struct WeightArgs {
    /// C of Eqs. 7–8: the weight of the emotion cost.
    #[arg(long = "c", default_value_t = Weights::default().emotion)]
    c: f64,
    /// Weight of PhoMtchCost.
    #[arg(long, default_value_t = Weights::default().phoneme)]
    w_phoneme: f64,
    /// Weight of SmoCost, per mm of mismatch at a join.
    #[arg(long, default_value_t = Weights::default().smooth)]
    w_smooth: f64,
    /// Weight of a key shape, per mm of distance.
    #[arg(long, default_value_t = Weights::default().key)]
    w_key: f64,
    /// Seconds weighing velocity mismatch (mm/s) against position (mm) in SmoCost.
    #[arg(long, default_value_t = Weights::default().velocity_s)]
    velocity_time: f64,
    /// Candidate nodes kept per segment.
    #[arg(long, default_value_t = Weights::default().max_candidates)]
    max_candidates: usize,
    /// How far each side of a join its velocity mismatch is absorbed, seconds.
    #[arg(long, default_value_t = SynthConfig::default().blend_s)]
    blend: f64,
    /// How far each side of a join its position offset is spread, seconds.
    #[arg(long, default_value_t = SynthConfig::default().spread_s)]
    spread: f64,
    /// How far a join may move off its segment boundary to where the two nodes match best, seconds.
    #[arg(long, default_value_t = SynthConfig::default().shift_s)]
    shift: f64,
    /// The corpus actor whose face the clip is shown on (default: the actor whose nodes fill most of it).
    #[arg(long, value_name = "ACTOR")]
    face: Option<String>,
}

impl WeightArgs {
    pub fn config(&self) -> Result<SynthConfig> {
        let c = SynthConfig {
            weights: Weights {
                phoneme: self.w_phoneme,
                emotion: self.c,
                key: self.w_key,
                smooth: self.w_smooth,
                velocity_s: self.velocity_time,
                max_candidates: self.max_candidates,
            },
            blend_s: self.blend,
            spread_s: self.spread,
            shift_s: self.shift,
            face: self.face.clone(),
        };
        c.check()?;
        Ok(c)
    }
}

/// What to say.
#[derive(clap::Args)]
pub struct InputArgs {
    /// Phoneme transcript (TextGrid, HTK/Festival .lab, TIMIT .PHN, JSON).
    #[arg(long, value_name = "FILE", conflicts_with = "text")]
    transcript: Option<PathBuf>,
    /// Text to say, timed by the duration model fitted on the corpus.
    #[arg(long)]
    text: Option<String>,
    /// Target emotion: happy, angry, sad, or a track such as 0:happy,2.5:sad.
    #[arg(long)]
    emotion: Option<String>,
    /// A WAV recording of the utterance: checked against its length and played in .html output.
    #[arg(long, value_name = "WAV")]
    audio: Option<PathBuf>,
    /// A key shape: at TIME seconds, the face of FRAME (default 0) of a take file.
    #[arg(long, value_name = "TIME:FILE[:FRAME]")]
    key_shape: Vec<String>,
    #[command(flatten)]
    alignment_args: AlignmentArgs,
}

impl InputArgs {
    fn job_input(&self) -> Result<JobInput> {
        let emotion = self
            .emotion
            .clone()
            .ok_or_else(|| Error::invalid("--emotion is required (happy, angry or sad)"))?;
        let what = match (&self.transcript, &self.text) {
            (Some(p), None) => batch::Say::Transcript(p.clone()),
            (None, Some(t)) => batch::Say::Text(t.clone()),
            _ => return Err(Error::invalid("give --transcript FILE or --text \"...\"")),
        };
        Ok(JobInput {
            say: what,
            emotion,
            audio: self.audio.clone(),
            key_shapes: self.key_shape.clone(),
        })
    }
}

#[derive(clap::Args)]
pub struct SynthArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Emotion cost: `facepem` (Eq. 8, FacePEM's POV) or `label` (Eq. 7, the 0/1 label rule).
    #[arg(long, default_value = "facepem", value_parser = cost::NAMES)]
    emotion_cost: String,
    /// Output: .html (viewer), .c3d, .trc, .csv or .json.
    #[arg(long, required_unless_present = "batch")]
    out: Option<PathBuf>,
    /// Write the search report (JSON) here.
    #[arg(long, value_name = "FILE")]
    report: Option<PathBuf>,
    /// Run the jobs of a JSON file (format facepem-synth-jobs) across cores.
    #[arg(long, value_name = "JOBS.json")]
    batch: Option<PathBuf>,
    /// With --batch: run only share K of N (jobs K, K+N, … counting from 1).
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// With --batch: progress on stderr as a bar (on a terminal), NDJSON lines, or none.
    #[arg(long, default_value = "auto", value_parser = ["auto", "bar", "json", "none"])]
    progress: String,
    #[command(flatten)]
    weights: WeightArgs,
    #[command(flatten)]
    sources: SourceArgs,
    /// Print the report (or the batch summary) as JSON on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run_synth(a: SynthArgs) -> Result<()> {
    let config = a.weights.config()?;
    if let Some(jobs) = &a.batch {
        let shard = a.shard.as_deref().map(batch::Shard::parse).transpose()?;
        let progress = batch::ProgressMode::parse(&a.progress);
        let jobs = batch::read_jobs(jobs, &a.emotion_cost)?;
        let s = a.sources.open()?;
        let ctx = Context {
            sources: &s,
            config,
            alignment: &a.input.alignment_args,
        };
        return batch::run(&ctx, jobs, shard, progress, a.json);
    }
    if a.shard.is_some() {
        return Err(Error::invalid("--shard needs --batch"));
    }
    let job = Job {
        input: a.input.job_input()?,
        emotion_cost: a.emotion_cost.clone(),
        out: a
            .out
            .clone()
            .ok_or_else(|| Error::invalid("--out is required"))?,
        report: a.report.clone(),
    };
    job.check_paths()?;
    let s = a.sources.open()?;
    let ctx = Context {
        sources: &s,
        config,
        alignment: &a.input.alignment_args,
    };
    let syn = ctx.run(&job)?;
    if a.json {
        return super::print_json(&syn.report);
    }
    let r = &syn.report;
    println!(
        "wrote {} ({} frames, {:.2} s; synthetic; {} cost): FacePEM {} {:.2} (happy {:.2}, angry {:.2}, sad {:.2}); search {:.1} ms",
        job.out.display(),
        r.frames,
        r.duration_s,
        r.emotion_cost,
        r.target_emotion,
        r.target_score,
        r.pov.happy,
        r.pov.angry,
        r.pov.sad,
        r.timing.search_ms
    );
    Ok(())
}

/// Everything a job needs besides its own input.
pub struct Context<'a> {
    pub sources: &'a Sources,
    pub config: SynthConfig,
    pub alignment: &'a AlignmentArgs,
}

impl Context<'_> {
    /// The target of a job's input.
    fn target(&self, input: &JobInput) -> Result<Target> {
        let emotion = EmotionTrack::parse(&input.emotion)?;
        let mut target = match &input.say {
            batch::Say::Transcript(p) => {
                Target::from_alignment(&read_alignment(p, &self.alignment.options()?)?, emotion)?
            }
            batch::Say::Text(t) => {
                self.sources
                    .db
                    .header
                    .durations
                    .target_from_text(t, Lexicon::cmudict(), emotion)?
            }
        };
        for spec in &input.key_shapes {
            target.keys.push(self.key_shape(spec)?);
        }
        Ok(target)
    }

    fn key_shape(&self, spec: &str) -> Result<KeyShape> {
        let (time, file, frame) = KeySpec::parse(spec)?;
        let take = mocap::read_take(&file, None, &Default::default())?;
        let source = file.display().to_string();
        KeyShape::from_take(&self.sources.model, &take, frame, time, &source)
    }

    /// Reads and checks everything a job needs, before anything is written.
    pub fn prepare(&self, job: &Job) -> Result<Prepared> {
        job.check_paths()?;
        let target = self.target(&job.input)?;
        target.check()?;
        let audio = match &job.input.audio {
            Some(p) => Some(checked_audio(p, target.duration())?),
            None => None,
        };
        Ok(Prepared { target, audio })
    }

    /// The search and blend of a prepared job, with its emotion cost.
    pub fn synthesize(&self, p: &Prepared, emotion_cost: &str) -> Result<Synthesis> {
        let ec = cost::by_name(emotion_cost, self.config.weights.emotion)
            .ok_or_else(|| Error::invalid(format!("unknown emotion cost '{emotion_cost}'")))?;
        synthesize(
            &self.sources.db,
            &self.sources.model,
            &p.target,
            ec.as_ref(),
            &self.config,
        )
    }

    /// Writes a job's clip and report.
    pub fn write(&self, job: &Job, p: &Prepared, syn: &Synthesis) -> Result<()> {
        // Only the viewer plays it; the file was checked in `prepare`.
        let audio = match &p.audio {
            Some(a) if is_html(&job.out) => Some(std::fs::read(a).map_err(|e| Error::io(a, e))?),
            _ => None,
        };
        write_clip(&job.out, syn, audio)?;
        if let Some(r) = &job.report {
            write_json(r, &syn.report)?;
        }
        Ok(())
    }

    /// Prepares, synthesises and writes one job.
    pub fn run(&self, job: &Job) -> Result<Synthesis> {
        let p = self.prepare(job)?;
        let syn = self.synthesize(&p, &job.emotion_cost)?;
        self.write(job, &p, &syn)?;
        Ok(syn)
    }
}

/// A job's target and audio, read and checked.
pub struct Prepared {
    pub target: Target,
    /// A WAV of the right length.
    pub audio: Option<PathBuf>,
}

/// `TIME:FILE[:FRAME]` of `--key-shape`.
pub struct KeySpec;

impl KeySpec {
    pub fn parse(spec: &str) -> Result<(f64, PathBuf, usize)> {
        let bad = || {
            Error::invalid(format!(
                "--key-shape '{spec}': expected TIME:FILE or TIME:FILE:FRAME"
            ))
        };
        let (time, rest) = spec.split_once(':').ok_or_else(bad)?;
        let time: f64 = time.trim().parse().map_err(|_| bad())?;
        let (file, frame) = match rest.rsplit_once(':') {
            Some((f, n)) if n.trim().parse::<usize>().is_ok() => (f, n.trim().parse().unwrap_or(0)),
            _ => (rest, 0),
        };
        if file.is_empty() {
            return Err(bad());
        }
        Ok((time, PathBuf::from(file), frame))
    }

    pub fn format(time: f64, file: &Path, frame: usize) -> String {
        format!("{time}:{}:{frame}", file.display())
    }
}

/// The WAV, after checking it lasts as long as the transcript (±50 ms).
fn checked_audio(p: &Path, duration: f64) -> Result<PathBuf> {
    let audio = Audio::read(p)?;
    if (audio.duration() - duration).abs() > 0.05 {
        return Err(Error::invalid(format!(
            "{}: the audio lasts {:.3} s but the transcript {:.3} s (they must agree within 50 ms)",
            p.display(),
            audio.duration(),
            duration
        )));
    }
    Ok(p.to_path_buf())
}

fn is_html(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("html"))
}

/// Checks that `flag`'s file can be written: its folder exists and it is
/// not a folder itself.
pub fn check_writable(flag: &str, p: &Path) -> Result<()> {
    let dir = p.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(d) = dir.filter(|d| !d.is_dir()) {
        return Err(Error::invalid(format!(
            "{flag} {}: the folder {} does not exist",
            p.display(),
            d.display()
        )));
    }
    if p.is_dir() {
        return Err(Error::invalid(format!(
            "{flag} {}: is a folder",
            p.display()
        )));
    }
    Ok(())
}

/// The file a path names, however spelled (`a.csv`, `./a.csv`, `sub/../a.csv`),
/// once its folder exists.
pub fn file_identity(p: &Path) -> PathBuf {
    let dir = p
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match (dir.canonicalize(), p.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => p.to_path_buf(),
    }
}

/// Checks an output path's format and folder before any work is done.
pub fn check_out(p: &Path) -> Result<()> {
    check_writable("--out", p)?;
    if is_html(p) {
        return Ok(());
    }
    match mocap::TakeFormat::from_path(p) {
        Some(mocap::TakeFormat::OpenFace) | None => Err(Error::invalid(format!(
            "--out {}: expected .html, .c3d, .trc, .csv or .json",
            p.display()
        ))),
        Some(_) => Ok(()),
    }
}

fn write_clip(out: &Path, syn: &Synthesis, audio_wav: Option<Vec<u8>>) -> Result<()> {
    if is_html(out) {
        let title = format!(
            "facepem synth ({} cost, synthetic): {}",
            syn.report.emotion_cost,
            syn.report.text.as_deref().unwrap_or("")
        );
        let html = render_html(&syn.take, &ViewOptions { audio_wav, title })?;
        return facepem::output::write_bytes_atomic(out, html.as_bytes());
    }
    mocap::write_take(out, &syn.take, None, &Default::default())
}

pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut v = serde_json::to_vec_pretty(value).map_err(|e| Error::Internal(e.to_string()))?;
    v.push(b'\n');
    facepem::output::write_bytes_atomic(path, &v)
}

#[derive(clap::Args)]
pub struct CompareArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Folder for both clips, both reports and summary.json.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Clip format: html, c3d, trc, csv or json.
    #[arg(long, default_value = "html", value_parser = ["html", "c3d", "trc", "csv", "json"])]
    format: String,
    #[command(flatten)]
    weights: WeightArgs,
    #[command(flatten)]
    sources: SourceArgs,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Side {
    target_score: f64,
    pov: facepem::synth::PovOut,
    total_cost: f64,
    clip: PathBuf,
    report: PathBuf,
}

#[derive(Serialize)]
struct Summary {
    synthetic: bool,
    target_emotion: facepem::take::Emotion,
    label: Side,
    facepem: Side,
    nodes_differing: usize,
    nodes_total: usize,
}

/// Synthesises with both emotion costs (A/B) and summarises.
pub fn run_compare(a: CompareArgs) -> Result<()> {
    let config = a.weights.config()?;
    let input = a.input.job_input()?;
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let s = a.sources.open()?;
    let ctx = Context {
        sources: &s,
        config,
        alignment: &a.input.alignment_args,
    };
    let jobs: Vec<Job> = ["label", "facepem"]
        .iter()
        .map(|name| Job {
            input: input.clone(),
            emotion_cost: name.to_string(),
            out: a.out.join(format!("{name}.{}", a.format)),
            report: Some(a.out.join(format!("{name}.report.json"))),
        })
        .collect();
    let prepared = ctx.prepare(&jobs[0])?;
    // Both searches first: a failure leaves neither clip behind.
    let syns = jobs
        .iter()
        .map(|j| ctx.synthesize(&prepared, &j.emotion_cost))
        .collect::<Result<Vec<_>>>()?;
    let mut sides = Vec::new();
    for (job, syn) in jobs.iter().zip(syns) {
        ctx.write(job, &prepared, &syn)?;
        let side = Side {
            target_score: syn.report.target_score,
            pov: syn.report.pov,
            total_cost: syn.report.total_cost,
            clip: job.out.clone(),
            report: job.report.clone().unwrap_or_default(),
        };
        sides.push((syn, side));
    }
    let (f, l) = (sides.pop(), sides.pop());
    let ((ls, label), (fs, facepem)) = (l.expect("two runs"), f.expect("two runs"));
    let summary = Summary {
        synthetic: true,
        target_emotion: ls.report.target_emotion,
        nodes_differing: ls.path.iter().zip(&fs.path).filter(|(a, b)| a != b).count(),
        nodes_total: ls.path.len(),
        label,
        facepem,
    };
    write_json(&a.out.join("summary.json"), &summary)?;
    if a.json {
        return super::print_json(&summary);
    }
    println!(
        "{} (synthetic): FacePEM {} score {:.2} with the label cost, {:.2} with the FacePEM cost; {} of {} nodes differ; clips in {}",
        summary.target_emotion,
        summary.target_emotion,
        summary.label.target_score,
        summary.facepem.target_score,
        summary.nodes_differing,
        summary.nodes_total,
        a.out.display()
    );
    Ok(())
}

#[derive(clap::Subcommand)]
pub enum DbCommand {
    /// Build (or bring up to date) the motion-node database with each node's FacePEM POV.
    Build(DbBuildArgs),
}

#[derive(clap::Args)]
pub struct DbBuildArgs {
    /// Corpus folder (default: the embedded virtual-actor corpus, synthetic).
    #[arg(long)]
    corpus: Option<PathBuf>,
    /// FacePEM model (default: the shipped one).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Window each node's POV is computed on, seconds.
    #[arg(long, default_value_t = DbConfig::default().window_s)]
    window: f64,
    /// Database file to write (default: the cache's).
    #[arg(long, value_name = "DB")]
    out: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

pub fn run_db(c: DbCommand) -> Result<()> {
    let DbCommand::Build(a) = c;
    let out = a.out.clone().unwrap_or_else(cache::default_path);
    let sources = SourceArgs {
        corpus: a.corpus,
        model: a.model,
        db: Some(out.clone()),
        window: a.window,
    }
    .open()?;
    let db = &sources.db;
    let summary = serde_json::json!({
        "out": out,
        "synthetic": db.header.synthetic,
        "takes": db.takes().len(),
        "nodes": db.nodes().len(),
        "graph_edges": db.graph.edge_count(),
        "dims": db.dims(),
        "identity": db.header.identity,
    });
    if a.json {
        return super::print_json(&summary);
    }
    println!(
        "{}: {} nodes from {} takes{} ({} motion-graph links, {} LRC dimensions)",
        out.display(),
        db.nodes().len(),
        db.takes().len(),
        if db.header.synthetic {
            " (synthetic corpus)"
        } else {
            ""
        },
        db.graph.edge_count(),
        db.dims()
    );
    Ok(())
}
