//! `facepem corpus generate|stats`

use super::print_json;
use facepem::corpus::{self, Capture, Corpus, CorpusConfig, stats};
use facepem::error::{Error, Result};
use facepem::study::povs;
use facepem::take::Emotion;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(clap::Subcommand)]
pub enum CorpusCommand {
    /// Generate a virtual-actor corpus (synthetic takes, alignments, ratings).
    Generate(GenerateArgs),
    /// Summarise a corpus folder (default: the embedded corpus).
    Stats(StatsArgs),
    /// Import recorded takes, alignments, labels and ratings as a corpus folder.
    Import(ImportArgs),
}

#[derive(clap::Args)]
pub struct ImportArgs {
    /// The takes (C3D, TRC, CSV, JSON, OpenFace CSV): a pattern, quoted, such as 'takes/*.c3d'.
    #[arg(long)]
    takes: String,
    /// Their phoneme alignments (TextGrid, .lab, .PHN, JSON), paired with takes by file stem.
    #[arg(long)]
    alignments: String,
    /// CSV with the columns take,actor,emotion[,sentence,text]; emotion happy, angry, sad or neutral.
    #[arg(long, required_unless_present = "actor", conflicts_with_all = ["actor", "emotion"])]
    labels: Option<PathBuf>,
    /// Instead of --labels: every take is spoken by this actor…
    #[arg(long, requires = "emotion")]
    actor: Option<String>,
    /// …with this emotion (happy, angry, sad or neutral).
    #[arg(long, requires = "actor")]
    emotion: Option<String>,
    /// Viewer ratings: participant,clip,emotion,expressiveness (clips named by take).
    #[arg(long)]
    ratings: Option<PathBuf>,
    /// The takes' marker layout: a built-in name or a layout file (default: the built-in one they match).
    #[arg(long)]
    layout: Option<String>,
    /// TextGrid tier holding the phones (every grid must have it); default
    /// `phones`, and a grid of words only has its phones placed by CMUdict.
    #[arg(long)]
    tier: Option<String>,
    /// Output folder (must not hold a corpus yet).
    #[arg(long)]
    out: PathBuf,
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct GenerateArgs {
    /// Output folder (must not hold a corpus yet).
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value_t = 4)]
    actors: usize,
    /// Passages per actor, each read happy, angry and sad (1–10).
    #[arg(long, default_value_t = 6)]
    sentences: usize,
    /// Simulated viewers rating every take.
    #[arg(long, default_value_t = 30)]
    raters: usize,
    /// Leave out marker noise and dropouts.
    #[arg(long)]
    clean: bool,
    /// Rate the actors' neutral takes too.
    #[arg(long)]
    rate_neutral: bool,
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct StatsArgs {
    /// Corpus folder (with corpus.json); default: the embedded corpus.
    dir: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

pub fn run(c: CorpusCommand) -> Result<()> {
    match c {
        CorpusCommand::Generate(a) => generate(a),
        CorpusCommand::Stats(a) => stats_cmd(a),
        CorpusCommand::Import(a) => import(a),
    }
}

fn import(a: ImportArgs) -> Result<()> {
    use facepem::corpus::import::Labels;
    use facepem::corpus::import::{ImportSpec, expand_glob};
    // A grid without the phone tier is a problem, not a guess: only a grid
    // of words only (and no --tier) has its phones placed.
    let alignment = facepem::phoneme::formats::AlignmentOptions {
        tier: a.tier,
        ..Default::default()
    };
    let labels = match (a.labels, a.actor, a.emotion) {
        (Some(p), _, _) => Labels::File(p),
        (None, Some(actor), Some(e)) => Labels::All {
            actor,
            emotion: facepem::emotion::parse_label(&e).ok_or_else(|| {
                Error::setting(
                    "emotion",
                    format!("'{e}' is not happy, angry, sad or neutral"),
                )
            })?,
        },
        _ => {
            return Err(Error::invalid(
                "give --labels FILE, or --actor and --emotion",
            ));
        }
    };
    let spec = ImportSpec {
        takes: expand_glob(&a.takes)?,
        alignments: expand_glob(&a.alignments)?,
        labels,
        ratings: a.ratings,
        layout: a
            .layout
            .as_deref()
            .map(facepem::layout::MarkerLayout::resolve)
            .transpose()?,
        alignment,
    };
    let spinner = super::progress::spinner("checking and importing takes".into());
    let (_, report) = facepem::corpus::import::import(&spec, &a.out)?;
    spinner.finish_and_clear();
    if a.json {
        return print_json(&report);
    }
    let emotions: Vec<String> = report
        .per_emotion
        .iter()
        .map(|(e, n)| format!("{n} {e}"))
        .collect();
    println!(
        "{}: {} takes ({}) and {} neutral references of {} actors, layout {} ({} markers) at {} fps; {}",
        report.dir.display(),
        report.takes,
        emotions.join(", "),
        report.neutral,
        report.actors.len(),
        report.layout,
        report.markers,
        report.fps,
        report.converted
    );
    match report.ratings {
        Some(n) => println!("  {n} ratings"),
        None => println!("  no ratings"),
    }
    for n in &report.notes {
        println!("  note: {n}");
    }
    Ok(())
}

fn generate(a: GenerateArgs) -> Result<()> {
    let config = CorpusConfig {
        seed: a.seed,
        actors: a.actors,
        sentences: a.sentences,
        raters: a.raters,
        capture: Capture {
            noise: !a.clean,
            dropouts: !a.clean,
        },
        rate_neutral: a.rate_neutral,
    };
    config.check()?;
    let start = std::time::Instant::now();
    let bar = super::progress::bar("generating takes", 0);
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let c = corpus::generate(&config, &a.out, &progress)?;
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    if a.json {
        return print_json(&serde_json::json!({
            "dir": c.dir, "takes": c.manifest.takes.len(), "seconds": secs, "synthetic": true
        }));
    }
    println!(
        "wrote {} synthetic takes to {} in {secs:.1} s",
        c.manifest.takes.len(),
        c.dir.display()
    );
    Ok(())
}

pub fn open_or_default(dir: Option<&PathBuf>) -> Result<Corpus> {
    match dir {
        Some(d) => Corpus::load(d),
        None => default_corpus(),
    }
}

/// The embedded default corpus, saying so when it is generated on first use.
pub fn default_corpus() -> Result<Corpus> {
    corpus::default_corpus_with(&|dir| {
        eprintln!(
            "facepem: no corpus given: generating the default virtual-actor corpus (synthetic) into {}",
            dir.display()
        )
    })
}

#[derive(Serialize)]
struct Range {
    min: f64,
    max: f64,
}

#[derive(Serialize, Default)]
struct EmotionSummary {
    takes: usize,
    mouth_corner_spread_mm: f64,
    articulation_speed_mm_s: f64,
    jaw_opening_mm: f64,
    lip_aperture_mm: f64,
    blinks_per_min: f64,
    head_rotation_deg: f64,
    /// Mean POV component of the intended emotion (Eq. 1).
    pov_intended: f64,
    /// Share of takes whose largest POV component is the intended emotion.
    pov_intended_largest: f64,
}

#[derive(Serialize)]
struct Stats {
    takes: usize,
    actors: usize,
    emotions: Vec<Emotion>,
    fps: f64,
    markers: usize,
    duration_s: Range,
    raters: usize,
    synthetic: bool,
    per_emotion: BTreeMap<Emotion, EmotionSummary>,
    face_width_mm: BTreeMap<String, f64>,
    /// Plurality recognition of the intended emotion by intended level,
    /// beside CREMA-D's face-only figures (where the corpus has latent truth).
    recognition: Option<RecognitionTable>,
    neutral_takes: usize,
}

#[derive(Serialize)]
struct RecognitionTable {
    corpus: facepem::study::Recognition,
    crema_d_face_only: facepem::study::Recognition,
}

fn stats_cmd(a: StatsArgs) -> Result<()> {
    let c = open_or_default(a.dir.as_ref())?;
    if c.manifest.layout != "facepem-103" {
        return Err(Error::invalid(format!(
            "{}: corpus stats measures the anatomy of the facepem-103 layout (mouth corners, jaw, lids, head band), and this corpus is in '{}'",
            c.dir.display(),
            c.manifest.layout
        )));
    }
    let ratings = c.ratings()?;
    let pov: BTreeMap<String, _> = povs(&ratings).into_iter().collect();
    let mut per: BTreeMap<Emotion, EmotionSummary> = BTreeMap::new();
    let mut widths: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let (mut dmin, mut dmax, mut markers) = (f64::INFINITY, 0.0f64, 0);
    for e in &c.manifest.takes {
        let take = c.take(e)?;
        markers = take.n_markers();
        // Neutral speech has no intended emotion to summarise under.
        let Some(emotion) = e.emotion else { continue };
        dmin = dmin.min(take.duration());
        dmax = dmax.max(take.duration());
        let m = stats::measure(&take);
        let s = per.entry(emotion).or_default();
        s.takes += 1;
        s.mouth_corner_spread_mm += m.mouth_corner_spread_mm;
        s.articulation_speed_mm_s += m.articulation_speed_mm_s;
        s.jaw_opening_mm += m.jaw_opening_mm;
        s.lip_aperture_mm += m.lip_aperture_mm;
        s.blinks_per_min += m.blinks_per_min;
        s.head_rotation_deg += m.head_rotation_deg;
        let p = pov
            .get(&e.id)
            .ok_or_else(|| Error::invalid(format!("take {} has no ratings", e.id)))?;
        s.pov_intended += p.get(emotion);
        s.pov_intended_largest += (p.dominant() == Some(emotion)) as u8 as f64;
        let w = widths.entry(e.actor.clone()).or_default();
        w.0 += m.face_width_mm;
        w.1 += 1;
    }
    for s in per.values_mut() {
        let n = s.takes as f64;
        for x in [
            &mut s.mouth_corner_spread_mm,
            &mut s.articulation_speed_mm_s,
            &mut s.jaw_opening_mm,
            &mut s.lip_aperture_mm,
            &mut s.blinks_per_min,
            &mut s.head_rotation_deg,
            &mut s.pov_intended,
            &mut s.pov_intended_largest,
        ] {
            *x /= n;
        }
    }
    let clips: Option<Vec<(String, Emotion, f64)>> = c
        .manifest
        .takes
        .iter()
        .filter_map(|e| Some((e, e.emotion?)))
        .map(|(e, emotion)| Some((e.id.clone(), emotion, c.latent(e).ok()?.intent.level)))
        .collect();
    let recognition = clips.map(|clips| RecognitionTable {
        corpus: facepem::study::recognition(&ratings, &clips),
        crema_d_face_only: facepem::study::CREMA_D_FACE,
    });
    let raters = ratings
        .iter()
        .map(|r| r.participant.as_str())
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let stats = Stats {
        takes: c.manifest.takes.len(),
        actors: c.actor_ids().len(),
        emotions: per.keys().copied().collect(),
        fps: c.manifest.fps,
        markers,
        duration_s: Range {
            min: dmin,
            max: dmax,
        },
        raters,
        synthetic: c.manifest.synthetic,
        per_emotion: per,
        face_width_mm: widths
            .into_iter()
            .map(|(a, (s, n))| (a, s / n as f64))
            .collect(),
        recognition,
        neutral_takes: c.manifest.neutral.len(),
    };
    if a.json {
        return print_json(&stats);
    }
    println!(
        "{}: {} takes ({} actors, {} raters){}, {:.1}–{:.1} s at {} fps",
        c.dir.display(),
        stats.takes,
        stats.actors,
        stats.raters,
        if stats.synthetic { ", synthetic" } else { "" },
        dmin,
        dmax,
        stats.fps
    );
    for (e, s) in &stats.per_emotion {
        println!(
            "  {e:>5}: corners {:.1} mm, articulation {:.1} mm/s, blinks {:.1}/min, head {:.2}°, POV {:.2} (largest in {:.0}%)",
            s.mouth_corner_spread_mm,
            s.articulation_speed_mm_s,
            s.blinks_per_min,
            s.head_rotation_deg,
            s.pov_intended,
            100.0 * s.pov_intended_largest
        );
    }
    if let Some(r) = &stats.recognition {
        println!(
            "  recognised by plurality (low / medium / high / all), CREMA-D face-only in brackets:"
        );
        for (k, e) in Emotion::ALL.iter().enumerate() {
            let cell = |x: &facepem::study::Recognition| {
                let v = x.by_level[k];
                format!(
                    "{:.0} / {:.0} / {:.0} / {:.0}%",
                    100.0 * v[0],
                    100.0 * v[1],
                    100.0 * v[2],
                    100.0 * x.all[k]
                )
            };
            println!(
                "  {e:>5}: {} ({})",
                cell(&r.corpus),
                cell(&r.crema_d_face_only)
            );
        }
    }
    if stats.neutral_takes > 0 {
        println!("  {} neutral takes (one per actor)", stats.neutral_takes);
    }
    Ok(())
}
