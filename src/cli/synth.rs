//! `facepem synth`, `facepem compare` and `facepem db build`: flags into a
//! [`SynthJob`] and a checked [`SynthConfig`], then the library's
//! [`Synthesizer`].

use super::AlignmentArgs;
use super::batch::ProgressMode;
use facepem::clip::ClipFormat;
use facepem::error::{Error, Result};
use facepem::metric::FacePem;
use facepem::synth::batch::{Shard, read_jobs};
use facepem::synth::cache::{self, Opened};
use facepem::synth::cost::CostRule;
use facepem::synth::db::{DbConfig, MotionDb};
use facepem::synth::eq6::Weights;
use facepem::synth::job::{JobInput, KeySpec, Say, SynthJob, Synthesizer};
use facepem::synth::target::EmotionTrack;
use facepem::synth::{CheckedSynthConfig, SynthConfig};
use std::path::PathBuf;

/// Where the motion comes from.
#[derive(clap::Args)]
pub struct SourceArgs {
    /// Corpus folder (default: the embedded virtual-actor corpus, synthetic).
    #[arg(long)]
    pub corpus: Option<PathBuf>,
    /// FacePEM model (default: the shipped one).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Motion database file (default: one in the cache, one per recorded corpus);
    /// rebuilt when it was made from another model or corpus.
    #[arg(long, value_name = "DB")]
    db: Option<PathBuf>,
    /// Replace the --db file even when it is not a motion database.
    #[arg(long)]
    force: bool,
    /// Window each node's FacePEM POV is computed on, seconds.
    #[arg(long, default_value_t = DbConfig::default().window_s)]
    window: f64,
}

/// The model, the corpus and its database.
pub struct Sources {
    pub model: FacePem,
    pub corpus: facepem::corpus::Corpus,
    pub db: MotionDb,
    /// The database's file.
    pub path: PathBuf,
}

impl SourceArgs {
    /// The model alone (`--model`, else the shipped one), for work without a database.
    pub fn model_only(&self) -> Result<FacePem> {
        match &self.model {
            Some(p) => FacePem::load(p),
            None => FacePem::shipped(),
        }
    }

    pub fn open(&self) -> Result<Sources> {
        let config = DbConfig {
            window_s: self.window,
        };
        config.check()?;
        let corpus = super::corpus::open_or_default(self.corpus.as_ref())?;
        let path = match &self.db {
            Some(p) => p.clone(),
            None => {
                let root = facepem::corpus::cache_root();
                std::fs::create_dir_all(&root).map_err(|e| facepem::Error::io(&root, e))?;
                cache::default_path_for(&corpus)
            }
        };
        cache::check_target(&path, self.force)?;
        let model = match &self.model {
            Some(p) => FacePem::load(p)?,
            None => {
                let (model, choice) = facepem::synth::cache::model_for(&corpus)?;
                if choice == facepem::metric::train::ModelChoice::Basis {
                    eprintln!(
                        "facepem: note: {} has no viewer ratings: FacePEM's motion basis was fitted on its takes, and only --emotion-cost label runs",
                        corpus.dir.display()
                    );
                }
                model
            }
        };
        let bar = super::progress::bar("building the motion database", 0);
        let progress = |done: usize, total: usize| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        };
        let (db, opened) =
            cache::open_or_build(&path, &corpus, &model, config, self.force, &progress)?;
        bar.finish_and_clear();
        if let Opened::Built(why) = opened {
            eprintln!(
                "facepem: built the motion database {} ({} nodes) because {why}",
                path.display(),
                db.nodes().len()
            );
        }
        Ok(Sources {
            model,
            corpus,
            db,
            path,
        })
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
    /// Search a beam of this many candidates per segment instead of the exact
    /// optimum over all of them (faster on huge corpora, not certified).
    #[arg(long, value_name = "K")]
    max_candidates: Option<usize>,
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
    pub fn config(&self) -> Result<CheckedSynthConfig> {
        SynthConfig {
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
        }
        .check()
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
    emotion: Option<EmotionTrack>,
    /// A WAV recording of the utterance: checked against its length and played in .html output.
    #[arg(long, value_name = "WAV")]
    audio: Option<PathBuf>,
    /// A key shape: at TIME seconds, the face of FRAME (default 0) of a take file.
    #[arg(long, value_name = "TIME:FILE[:FRAME]")]
    key_shape: Vec<KeySpec>,
    #[command(flatten)]
    alignment_args: AlignmentArgs,
}

impl InputArgs {
    fn job_input(&self) -> Result<JobInput> {
        let emotion = self
            .emotion
            .clone()
            .ok_or_else(|| Error::invalid("--emotion is required (happy, angry or sad)"))?;
        let say = match (&self.transcript, &self.text) {
            (Some(p), None) => Say::Transcript(p.clone()),
            (None, Some(t)) => Say::Text(t.clone()),
            _ => return Err(Error::invalid("give --transcript FILE or --text \"...\"")),
        };
        Ok(JobInput {
            say,
            emotion,
            audio: self.audio.clone(),
            key_shapes: self.key_shape.clone(),
        })
    }
}

/// The library's synthesiser over opened sources.
fn synthesizer<'a>(
    s: &'a Sources,
    config: CheckedSynthConfig,
    alignment: &AlignmentArgs,
) -> Result<Synthesizer<'a>> {
    Ok(Synthesizer {
        db: &s.db,
        model: &s.model,
        config,
        alignment: alignment.options()?,
    })
}

#[derive(clap::Args)]
pub struct SynthArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Emotion cost: `facepem` (Eq. 8, FacePEM's POV) or `label` (Eq. 7, the 0/1 label rule).
    #[arg(long, value_enum, default_value_t = CostRule::Facepem)]
    emotion_cost: CostRule,
    /// Output: .html (viewer), .c3d, .trc, .csv or .json.
    #[arg(long, required_unless_present = "batch")]
    out: Option<PathBuf>,
    /// Write the search report (JSON) here.
    #[arg(long, value_name = "FILE")]
    report: Option<PathBuf>,
    /// Run the jobs of a JSON file (format facepem-synth-jobs) across cores;
    /// each job names its own text or transcript, emotion and outputs.
    #[arg(long, value_name = "JOBS.json", conflicts_with_all = ["text", "transcript", "emotion", "audio", "key_shape", "out", "report"])]
    batch: Option<PathBuf>,
    /// With --batch: run only share K of N (jobs K, K+N, … counting from 1).
    #[arg(long, value_name = "K/N", requires = "batch")]
    shard: Option<Shard>,
    /// With --batch: progress on stderr as a bar (on a terminal), NDJSON lines, or none.
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    progress: ProgressMode,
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
        let jobs = read_jobs(jobs, a.emotion_cost)?;
        let s = a.sources.open()?;
        let synth = synthesizer(&s, config, &a.input.alignment_args)?;
        return super::batch::run(&synth, jobs, a.shard, a.progress, a.json);
    }
    let out = a
        .out
        .clone()
        .ok_or_else(|| Error::invalid("--out is required"))?;
    let job = SynthJob::new(a.input.job_input()?, a.emotion_cost, out, a.report.clone())?;
    let s = a.sources.open()?;
    let syn = synthesizer(&s, config, &a.input.alignment_args)?.run(&job)?;
    if a.json {
        return super::print_json(&syn.report);
    }
    let r = &syn.report;
    let seen = match r.pov {
        Some(p) => format!(
            "FacePEM {} {:.2} (happy {:.2}, angry {:.2}, sad {:.2})",
            r.target_emotion, p[r.target_emotion], p.happy, p.angry, p.sad
        ),
        None => "not scored (no viewer ratings)".into(),
    };
    let search = match (r.search.method, r.search.certified) {
        ("exact", _) => "exact search",
        (_, true) => "beam search (covered every candidate: optimal)",
        _ => "beam search (not certified optimal)",
    };
    println!(
        "wrote {} ({} frames, {:.2} s; synthetic; {} cost): {seen}; {search} {:.1} ms",
        job.out().display(),
        r.frames,
        r.duration_s,
        r.emotion_cost,
        r.timing.search_ms
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct CompareArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Folder for both clips, both reports and summary.json.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Clip format: html, c3d, trc, csv or json.
    #[arg(long, default_value = "html")]
    format: ClipFormat,
    #[command(flatten)]
    weights: WeightArgs,
    #[command(flatten)]
    sources: SourceArgs,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// Synthesises with both emotion costs (A/B) and summarises.
pub fn run_compare(a: CompareArgs) -> Result<()> {
    let config = a.weights.config()?;
    let input = a.input.job_input()?;
    let s = a.sources.open()?;
    let synth = synthesizer(&s, config, &a.input.alignment_args)?;
    let summary = synth.compare(&input, &a.out, a.format)?;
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
    /// Check a database file's checksum and structure without using it.
    Verify(DbVerifyArgs),
}

#[derive(clap::Args)]
pub struct DbVerifyArgs {
    /// Database file (default: the cache's).
    db: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

fn run_db_verify(a: DbVerifyArgs) -> Result<()> {
    let path = a.db.unwrap_or_else(cache::default_path);
    let db = cache::load(&path)?;
    let summary = serde_json::json!({
        "db": path, "ok": true, "version": facepem::synth::db::DB_VERSION,
        "takes": db.takes().len(), "nodes": db.nodes().len(), "identity": db.header.identity,
        "read_in_place": db.reads_in_place(),
    });
    if a.json {
        return super::print_json(&summary);
    }
    println!(
        "{}: intact ({} nodes from {} takes; checksum and structure verified)",
        path.display(),
        db.nodes().len(),
        db.takes().len()
    );
    Ok(())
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
    /// Database file to write (default: the cache's, one per recorded corpus).
    #[arg(long, value_name = "DB")]
    out: Option<PathBuf>,
    /// Replace the --out file even when it is not a motion database.
    #[arg(long)]
    force: bool,
    #[arg(long)]
    json: bool,
}

pub fn run_db(c: DbCommand) -> Result<()> {
    let a = match c {
        DbCommand::Build(a) => a,
        DbCommand::Verify(a) => return run_db_verify(a),
    };
    let sources = SourceArgs {
        corpus: a.corpus,
        model: a.model,
        db: a.out.clone(),
        force: a.force,
        window: a.window,
    }
    .open()?;
    let out = sources.path.clone();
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
