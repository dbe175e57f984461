//! `facepem study …`: the user-study kit of Sections 4.1 and 5.3 — export
//! (and merge) the stimuli of a plan, serve the rating page, export the
//! ratings, rehearse with simulated viewers, analyse (Eq. 1, Fig. 11).

use super::print_json;
use super::synth::{SourceArgs, WeightArgs};
use facepem::error::{Error, Result};
use facepem::metric::FacePem;
use facepem::study::analysis::{Analysis, StudyKey, analyze};
use facepem::study::export::{
    ExportOptions, ExportReport, KEY_FILE, Makers, Shard, Study, export, merge,
};
use facepem::study::plan::{Condition, Plan};
use facepem::study::responses::{RESPONSES_FILE, Responses};
use facepem::study::simulate::simulate;
use facepem::study::{Rating, fig11, read_ratings, write_ratings};
use facepem::synth::job::Synthesizer;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(clap::Subcommand)]
pub enum StudyCommand {
    /// Make and render every clip of a study plan as blind stimuli, with each participant's order.
    Export(ExportArgs),
    /// Join the folders `study export --shard K/N` wrote into one study.
    Merge(MergeArgs),
    /// Serve the rating page on loopback; answers go to DIR/responses.sqlite.
    Serve(ServeArgs),
    /// Write the answers as the ratings CSV that `pov`, `train --ratings` and `study analyze` read.
    ExportRatings(ExportRatingsArgs),
    /// Rehearse the study: the corpus's simulated viewers answer through the server, then the analysis.
    Simulate(SimulateArgs),
    /// POV per clip (Eq. 1) and a one-way ANOVA between conditions per application and emotion (Fig. 11).
    Analyze(AnalyzeArgs),
}

#[derive(clap::Args)]
pub struct ExportArgs {
    /// The plan (`facepem-study-plan` 1).
    #[arg(long)]
    plan: PathBuf,
    /// The study folder to create.
    #[arg(long)]
    out: PathBuf,
    /// Render only share K of N of the clips (K, K+N, … from 1); join with `study merge`.
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    /// Also write every clip, blind, as clips/ID.EXT in these formats
    /// (comma-separated: glb, gltf, arkit, c3d, trc, csv, json, html).
    #[arg(long, value_name = "FORMATS", value_delimiter = ',')]
    clips: Vec<facepem::clip::ClipFormat>,
    #[command(flatten)]
    weights: WeightArgs,
    #[command(flatten)]
    sources: SourceArgs,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct MergeArgs {
    /// The shards' folders.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// The study folder to create.
    #[arg(long)]
    out: PathBuf,
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct ServeArgs {
    dir: PathBuf,
    /// Address to listen on (loopback by default; port 0 picks a free one).
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: String,
}

#[derive(clap::Args)]
pub struct ExportRatingsArgs {
    dir: PathBuf,
    /// The CSV to write (`participant,clip,emotion,expressiveness`).
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
pub struct SimulateArgs {
    dir: PathBuf,
    /// How many of the study's participants take part [default: all].
    #[arg(long)]
    participants: Option<usize>,
    /// Corpus whose actors' neutral takes the viewers know (default: the embedded one).
    #[arg(long)]
    corpus: Option<PathBuf>,
    /// Model whose normalisation the clips are read in (default: the shipped one).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Print the rehearsal and its analysis as JSON on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct AnalyzeArgs {
    /// The study folder: its private `key.json` and its answers.
    dir: PathBuf,
    /// The ratings (`participant,clip,emotion,expressiveness`) [default:
    /// DIR/responses.sqlite if there is one, else DIR/ratings.csv].
    #[arg(long)]
    ratings: Option<PathBuf>,
    /// Write the Fig. 11 plots (SVG) into this folder.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// Print the analysis as JSON on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(c: StudyCommand) -> Result<()> {
    match c {
        StudyCommand::Export(a) => run_export(a),
        StudyCommand::Merge(a) => {
            let r = merge(&a.shards, &a.out)?;
            print_export(&r, a.json)
        }
        StudyCommand::Serve(a) => {
            let listening = |url: &str| {
                eprintln!(
                    "facepem: the study {} is served at {url} (Ctrl-C to stop)",
                    a.dir.display()
                )
            };
            facepem::study::serve::serve(&a.dir, &a.addr, listening, std::future::pending())
        }
        StudyCommand::ExportRatings(a) => {
            let ratings = stored_ratings(&a.dir)?;
            facepem::output::write_atomic(&a.out, |w| {
                write_ratings(&ratings, w).map_err(|e| Error::io(&a.out, e))
            })?;
            println!("wrote {} ratings to {}", ratings.len(), a.out.display());
            Ok(())
        }
        StudyCommand::Simulate(a) => run_simulate(a),
        StudyCommand::Analyze(a) => {
            let ratings = match &a.ratings {
                Some(p) => read_ratings(p)?,
                None if a.dir.join(RESPONSES_FILE).is_file() => stored_ratings(&a.dir)?,
                None => read_ratings(&a.dir.join("ratings.csv"))?,
            };
            let analysis = analyze(&StudyKey::load(&a.dir.join(KEY_FILE))?, &ratings)?;
            let plots = a.plot.as_deref().map(|d| fig11(&analysis, d)).transpose()?;
            if a.json {
                return print_json(&analysis);
            }
            print_analysis(&analysis, ratings.len());
            for p in plots.iter().flatten() {
                println!("wrote {}", p.display());
            }
            Ok(())
        }
    }
}

fn run_export(a: ExportArgs) -> Result<()> {
    let mut plan = Plan::load(&a.plan)?;
    let synthesises = plan
        .items
        .iter()
        .flat_map(|i| &i.conditions)
        .any(|c| matches!(c, Condition::Synth(_)));
    let opts = ExportOptions {
        shard: a.shard,
        clips: a.clips.clone(),
    };
    let bar = super::progress::bar("rendering the study's clips", 0);
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let report = if synthesises || plan.names_corpus_takes() {
        let config = a.weights.config()?;
        let s = a.sources.open()?;
        plan.resolve_corpus(&s.corpus)?;
        let synth = Synthesizer {
            db: &s.db,
            model: &s.model,
            config,
            alignment: Default::default(),
        };
        let makers = Makers {
            synth: Some(&synth),
            model: Arc::new(s.model.clone()),
        };
        export(&plan, &makers, &a.out, &opts, &progress)?
    } else {
        let makers = Makers {
            synth: None,
            model: Arc::new(a.sources.model_only()?),
        };
        export(&plan, &makers, &a.out, &opts, &progress)?
    };
    bar.finish_and_clear();
    print_export(&report, a.json)
}

fn print_export(r: &ExportReport, json: bool) -> Result<()> {
    if json {
        return print_json(r);
    }
    println!(
        "wrote {}: {} of {} clips{}, {} participants (key.json is private: do not give it to participants)",
        r.dir.display(),
        r.rendered,
        r.clips,
        r.shard
            .as_ref()
            .map_or(String::new(), |s| format!(" (shard {s})")),
        r.participants
    );
    Ok(())
}

fn stored_ratings(dir: &Path) -> Result<Vec<Rating>> {
    let study = Study::load(dir)?;
    Responses::open_existing(dir, &study)?.ratings()
}

fn run_simulate(a: SimulateArgs) -> Result<()> {
    let model: FacePem = match &a.model {
        Some(p) => FacePem::load(p)?,
        None => FacePem::shipped()?,
    };
    let corpus = super::corpus::open_or_default(a.corpus.as_ref())?;
    let layout = model.layout()?;
    let mut neutrals = Vec::new();
    for actor in corpus.actor_ids() {
        if let Some(t) = corpus.neutral(&actor)? {
            neutrals.push((actor.clone(), model.normalise(&t, &actor)?));
        }
    }
    let sight = facepem::corpus::sight::Sight::new(&layout, &neutrals);
    let normalise = |t: &facepem::Take, id: &str| model.normalise(t, id);
    let bar = super::progress::bar("simulated participants", 0);
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let rehearsal = simulate(&a.dir, &sight, &normalise, a.participants, &progress)?;
    bar.finish_and_clear();
    let ratings = stored_ratings(&a.dir)?;
    let out = a.dir.join("ratings.csv");
    facepem::output::write_atomic(&out, |w| {
        write_ratings(&ratings, w).map_err(|e| Error::io(&out, e))
    })?;
    let analysis = analyze(&StudyKey::load(&a.dir.join(KEY_FILE))?, &ratings)?;
    if a.json {
        return print_json(&serde_json::json!({ "rehearsal": rehearsal, "analysis": analysis }));
    }
    println!("facepem: {}", rehearsal.note);
    println!(
        "{} simulated participants gave {} answers; wrote {}",
        rehearsal.participants,
        rehearsal.answers,
        out.display()
    );
    print_analysis(&analysis, ratings.len());
    Ok(())
}

fn print_analysis(analysis: &Analysis, ratings: usize) {
    println!(
        "{:<10} {:<6} {:<28} {:>8} {:>8} {:>10} {:>6}",
        "application", "emotion", "mean score per condition", "F", "df", "p", "eta2"
    );
    for c in &analysis.anova {
        let means: Vec<String> = c.means.iter().map(|(k, m)| format!("{k} {m:.2}")).collect();
        println!(
            "{:<10} {:<6} {:<28} {:>8.3} {:>8} {:>10.4} {:>6.3}",
            c.application,
            c.emotion.name(),
            means.join(", "),
            c.f,
            format!("{},{}", c.df[0], c.df[1]),
            c.p,
            c.eta2
        );
    }
    println!("{} clips, {ratings} ratings", analysis.pov.len());
}
