//! `facepem eval`: the synthesis against ground truth.

use super::synth::{SourceArgs, WeightArgs};
use facepem::error::Result;
use facepem::eval::recorded::{RecordedConfig, RecordedReport, evaluate_recorded};
use facepem::eval::truth::Truth;
use facepem::eval::{EvalConfig, EvalReport, evaluate};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct EvalArgs {
    /// Held-out takes of the corpus's actors (a corpus folder) to compare
    /// with; default: the generator's takes of the passages the
    /// virtual-actor corpus left out.
    #[arg(long, value_name = "DIR")]
    truth: Option<PathBuf>,
    /// Write SVG plots of the inner-lip aperture over time for a few clips here.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    #[command(flatten)]
    weights: WeightArgs,
    #[command(flatten)]
    sources: SourceArgs,
    /// On a recorded corpus (not the generator's): hold out every N-th clip
    /// (manifest order), build from the rest, compare with the recordings.
    #[arg(long, value_name = "N", default_value_t = RecordedConfig::default().every)]
    hold_out_every: usize,
    /// Print the figures as JSON on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(a: EvalArgs) -> Result<()> {
    if let (Some(dir), None) = (&a.sources.corpus, &a.truth) {
        let corpus = facepem::corpus::Corpus::load(dir)?;
        if !corpus.manifest.synthetic {
            return run_recorded(&a, &corpus);
        }
    }
    let config = EvalConfig {
        synth: a.weights.config()?,
        ..EvalConfig::default()
    };
    let s = a.sources.open()?;
    let truth = match &a.truth {
        Some(dir) => Truth::from_corpus(&facepem::corpus::Corpus::load(dir)?)?,
        None => Truth::held_out(&s.corpus)?,
    };
    let spin = super::progress::spinner(format!(
        "evaluating on {} held-out takes ({})",
        truth.takes, truth.source
    ));
    let (report, series) = evaluate(&s.db, &s.model, &s.corpus, &truth, &config)?;
    spin.finish_and_clear();
    if write_plots(&a, &series)? {
        return super::print_json(&report);
    }
    print_table(&report);
    Ok(())
}

/// Writes the `--plot` files; whether the figures go out as JSON.
fn write_plots(a: &EvalArgs, series: &[facepem::eval::ApertureSeries]) -> Result<bool> {
    if let Some(dir) = &a.plot {
        for p in facepem::eval::plot::apertures(series, dir)? {
            eprintln!("facepem: wrote {}", p.display());
        }
    }
    Ok(a.json)
}

/// Held-out clips of a recorded corpus against their recordings.
fn run_recorded(a: &EvalArgs, corpus: &facepem::corpus::Corpus) -> Result<()> {
    let config = RecordedConfig {
        synth: a.weights.config()?,
        every: a.hold_out_every,
        ..RecordedConfig::default()
    };
    let model = a
        .sources
        .model
        .as_deref()
        .map(facepem::metric::FacePem::load)
        .transpose()?;
    let bar = super::progress::bar("building the motion database of the training clips", 0);
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let (report, series) = evaluate_recorded(corpus, model.as_ref(), &config, &progress)?;
    bar.finish_and_clear();
    if write_plots(a, &series)? {
        return super::print_json(&report);
    }
    print_recorded(&report);
    Ok(())
}

fn print_recorded(r: &RecordedReport) {
    println!(
        "{}: {} held-out clips against their recordings, built from {} ({})",
        r.corpus, r.test_clips, r.train_clips, r.split
    );
    println!(
        "resting aperture {:.2} mm; /p b m/ met when the aperture comes within {:.2} mm (3x) within 3 frames",
        r.rest_aperture_mm, r.bilabial_threshold_mm
    );
    println!(
        "{:<18} {:>7} {:>10} {:>7} {:>16}",
        "method", "corr", "RMSE mm", "LVE mm", "/p b m/ met"
    );
    for m in &r.methods {
        println!(
            "{:<18} {:>7.3} {:>10.2} {:>7.2} {:>7.1}% of {}",
            m.name,
            m.aperture_correlation,
            m.aperture_rmse_mm,
            m.lve_mm,
            100.0 * m.bilabial_rate,
            m.bilabials
        );
    }
}

fn print_table(r: &EvalReport) {
    println!(
        "{} held-out clips{}: {}",
        r.clips,
        if r.synthetic { " (synthetic)" } else { "" },
        r.truth
    );
    println!(
        "{:<18} {:>7} {:>9} {:>7} {:>14} {:>10} {:>8} {:>7} {:>7}",
        "method",
        "LVE mm",
        "apert.RMSE",
        "corr",
        "P/B/M closed",
        "open-vowel",
        "crossed",
        "FacePEM",
        "latent"
    );
    for m in &r.methods {
        println!(
            "{:<18} {:>7.2} {:>9.2} {:>7.3} {:>7.1}% of {:<4} {:>8.2}mm {:>7.1}% {:>7.2} {:>7}",
            m.name,
            m.lve_mm,
            m.aperture_rmse_mm,
            m.aperture_correlation,
            100.0 * m.bilabial.rate,
            m.bilabial.segments,
            m.open_vowel_aperture_mm,
            100.0 * m.crossed_frames,
            m.target_score,
            m.latent_intensity.map_or("-".into(), |l| format!("{l:.3}"))
        );
    }
    let c = &r.eq8_vs_eq7;
    println!(
        "Eq. 8 vs Eq. 7: latent intensity higher in {} of {}, FacePEM score higher in {} of {}",
        c.latent_higher.map_or("-".into(), |n| n.to_string()),
        c.clips,
        c.score_higher,
        c.clips
    );
    let t = &r.text;
    println!(
        "--text, unseen passages: P/B/M closed {:.1}% of {} (happy {:.1}%, angry {:.1}%, sad {:.1}%)",
        100.0 * t.bilabial.rate,
        t.bilabial.segments,
        100.0 * t.bilabial_by_emotion[0].rate,
        100.0 * t.bilabial_by_emotion[1].rate,
        100.0 * t.bilabial_by_emotion[2].rate
    );
    for b in &r.breakdown {
        println!(
            "{:<8} LVE at joins {:.2} mm ({:.0}% of frames), inside nodes {:.2} mm, about each clip's own mean pose {:.2} mm; time warp |ln d| {:.3}; {:.0}% of segments continue their take",
            b.method,
            b.lve_join_mm,
            100.0 * b.join_frames,
            b.lve_within_mm,
            b.lve_centred_mm,
            b.time_warp,
            100.0 * b.continued
        );
    }
    let j = &r.joins;
    println!(
        "joins ({}), lags 1 / 6 frames, p99 (worst) vs the corpus's phoneme boundaries' p99: step {:.2} / {:.2} ({:.2} / {:.2}) vs {:.2} / {:.2} mm; bend {:.2} / {:.2} ({:.2} / {:.2}) vs {:.2} / {:.2} mm",
        j.joins,
        j.p99_step_mm[0],
        j.p99_step_mm[1],
        j.worst_step_mm[0],
        j.worst_step_mm[1],
        j.corpus_p99_step_mm[0],
        j.corpus_p99_step_mm[1],
        j.p99_bend_mm[0],
        j.p99_bend_mm[1],
        j.worst_bend_mm[0],
        j.worst_bend_mm[1],
        j.corpus_p99_bend_mm[0],
        j.corpus_p99_bend_mm[1]
    );
}
