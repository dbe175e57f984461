//! Real speech: GRID speaker 1 (`../shared/data/grid-s1`, Cooke et al. 2006,
//! CC BY 4.0; MediaPipe landmarks tracked from its video), read in place and
//! never copied. A corpus of 62 of its clips (the first 60 of `clips.txt`,
//! and pbio7a, whose video is damaged: 72 of 75 frames untracked) is
//! imported through the user's door; every 6th is held out, synthesised
//! from the other clips and compared with its recording. Skipped, with a
//! message, where the folder is absent.

use crate::common::{facepem, path_str, shared_data, skip, stderr};
use facepem::corpus::Corpus;
use facepem::corpus::import::{ImportSpec, Labels, import};
use facepem::eval::recorded::{RecordedConfig, RecordedReport, evaluate_recorded};
use facepem::mocap::ReadOptions;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn data() -> Option<PathBuf> {
    let dir = shared_data("grid-s1");
    dir.join("clips.txt").is_file().then_some(dir)
}

fn clips(dir: &Path) -> Vec<String> {
    let all = std::fs::read_to_string(dir.join("clips.txt")).unwrap();
    let mut ids: Vec<String> = all.split_whitespace().take(60).map(String::from).collect();
    ids.push("pbio7a".into());
    ids.sort();
    ids
}

struct Grid {
    dir: PathBuf,
    _tmp: tempfile::TempDir,
    corpus: Corpus,
    /// The training share as a corpus of its own, for the CLI.
    train: PathBuf,
    report: RecordedReport,
}

fn spec(dir: &Path, ids: &[String]) -> ImportSpec {
    ImportSpec {
        takes: ids
            .iter()
            .map(|c| dir.join(format!("takes/{c}.c3d")))
            .collect(),
        alignments: ids
            .iter()
            .map(|c| dir.join(format!("align/{c}.TextGrid")))
            .collect(),
        labels: Labels::All {
            actor: "s1".into(),
            emotion: None,
        },
        ratings: None,
        layout: None,
        alignment: Default::default(),
    }
}

fn grid() -> Option<&'static Grid> {
    static GRID: OnceLock<Option<Grid>> = OnceLock::new();
    GRID.get_or_init(|| {
        let dir = data()?;
        let tmp = crate::common::static_tempdir();
        let ids = clips(&dir);
        let (corpus, _) = import(&spec(&dir, &ids), &tmp.path().join("grid")).unwrap();
        let train_ids: Vec<String> = ids
            .iter()
            .enumerate()
            .filter(|(i, _)| i % 6 != 5)
            .map(|(_, c)| c.clone())
            .collect();
        let train = tmp.path().join("train");
        import(&spec(&dir, &train_ids), &train).unwrap();
        let (report, _) =
            evaluate_recorded(&corpus, None, &RecordedConfig::default(), &|_, _| {}).unwrap();
        Some(Grid {
            dir,
            _tmp: tmp,
            corpus,
            train,
            report,
        })
    })
    .as_ref()
}

macro_rules! grid_or_skip {
    () => {
        match grid() {
            Some(g) => g,
            None => {
                skip("real speech: ../shared/data/grid-s1 is absent");
                return;
            }
        }
    };
}

#[test]
fn grid_clips_import_as_neutral_speech_with_their_untracked_frames() {
    let g = grid_or_skip!();
    let m = &g.corpus.manifest;
    assert_eq!(m.layout, "mediapipe-169", "the built-in layout is detected");
    assert_eq!(m.takes.len(), 61);
    assert!(m.neutral.is_empty() && m.ratings.is_none());
    assert!(
        m.takes
            .iter()
            .all(|t| t.emotion.is_none() && t.actor == "s1")
    );
    // The text is spelled from the word grid: bbaf2n is "bin blue at f two now".
    let first = &m.takes[0];
    assert_eq!(
        (first.id.as_str(), first.text.as_str()),
        ("bbaf2n", "bin blue at f two now")
    );
    // The clips the tracker lost stay in, with their tracked frames.
    for id in ["bbizzn", "pbio7a"] {
        assert!(m.takes.iter().any(|t| t.id == id), "{id} imported");
    }
}

/// The GRID `.align` file, read here on its own: `start end word` in 1/25000 s.
fn align_words(path: &Path) -> Vec<(f64, f64, String)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f.len() == 3).then(|| {
                (
                    f[0].parse::<f64>().unwrap() / 25_000.0,
                    f[1].parse::<f64>().unwrap() / 25_000.0,
                    f[2].to_string(),
                )
            })
        })
        .collect()
}

#[test]
fn word_timings_become_phones_placed_inside_each_word() {
    let Some(dir) = data() else {
        skip("real speech: ../shared/data/grid-s1 is absent");
        return;
    };
    let a = facepem::phoneme::formats::read_alignment(
        &dir.join("align/bbaf2n.TextGrid"),
        &Default::default(),
    )
    .unwrap();
    let words = align_words(&dir.join("align/bbaf2n.align"));
    // Worked by hand: "bin" = B IH1 N, Klatt's inherent 70, 80 × 1.25 (primary
    // stress), 60 ms: B takes 70/230 of the word, IH 100/230, N the rest.
    let (s, e, w) = &words[1];
    assert_eq!(w, "bin");
    let segs = a.segments();
    let at = |t: f64| {
        segs.iter()
            .position(|x| (x.start - t).abs() < 1e-6)
            .unwrap()
    };
    let b = at(*s);
    let names: Vec<&str> = segs[b..b + 3].iter().map(|x| x.phoneme.symbol()).collect();
    assert_eq!(names, ["B", "IH", "N"]);
    let d = e - s;
    assert!((segs[b].end - (s + d * 70.0 / 230.0)).abs() < 1e-6);
    assert!((segs[b + 1].end - (s + d * 170.0 / 230.0)).abs() < 1e-6);
    assert!((segs[b + 2].end - e).abs() < 1e-6);
    // Pauses stay silence, and the grid ends where the words do.
    assert!(segs[0].phoneme.is_silence());
    assert!((a.end() - words.last().unwrap().1).abs() < 1e-6);
}

/// Inner-lip aperture MP013–MP014 of every frame of a take file, as read.
fn raw_aperture(path: &Path) -> (Vec<f64>, Vec<bool>) {
    let t = facepem::mocap::read_take(path, None, &ReadOptions::default()).unwrap();
    let (u, l) = (
        t.marker_index("MP013").unwrap(),
        t.marker_index("MP014").unwrap(),
    );
    (0..t.n_frames())
        .map(|f| {
            let (a, b) = (t.point(f, u), t.point(f, l));
            let d = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
            (d, t.is_valid(f, u) && t.is_valid(f, l))
        })
        .unzip()
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    sxy / (sxx * syy).sqrt()
}

#[test]
fn a_held_out_sentence_synthesised_from_the_rest_follows_its_recording() {
    let g = grid_or_skip!();
    // The split holds out i % 6 == 5: the 6th clip is the first held out.
    let held = &g.corpus.manifest.takes[5].id;
    let truth = g.dir.join(format!("takes/{held}.c3d"));
    let grid = g.dir.join(format!("align/{held}.TextGrid"));
    let out = g._tmp.path().join(format!("{held}.c3d"));
    let o = facepem(&[
        "synth",
        "--corpus",
        path_str(&g.train),
        "--transcript",
        path_str(&grid),
        "--emotion",
        "happy",
        "--emotion-cost",
        "label",
        "--c",
        "0",
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (synth, _) = raw_aperture(&out);
    let (real, tracked) = raw_aperture(&truth);
    let frames: Vec<usize> = (0..real.len().min(synth.len()))
        .filter(|&f| tracked[f])
        .collect();
    let x: Vec<f64> = frames.iter().map(|&f| synth[f]).collect();
    let y: Vec<f64> = frames.iter().map(|&f| real[f]).collect();
    let r = pearson(&x, &y);
    // The library's figure for the same clip, recomputed here from the files
    // (distances are kept by the normalisation up to one scale).
    let reported = g
        .report
        .per_clip
        .iter()
        .find(|c| &c.clip == held && c.method == "synthesis")
        .unwrap();
    assert!(
        (reported.aperture_correlation - r).abs() < 2e-3,
        "{held}: eval says {:.3}, recomputed {r:.3}",
        reported.aperture_correlation
    );
    // Measured 0.819 on this clip; a synthesis that ignored the lips would be near 0.
    assert!(r > 0.7, "{held}: aperture correlation {r:.3}");
}

#[test]
fn held_out_figures_beat_viseme_keyframes_and_the_bilabial_condition_holds() {
    let g = grid_or_skip!();
    let r = &g.report;
    assert_eq!((r.train_clips, r.test_clips), (51, 10));
    let by = |n: &str| r.methods.iter().find(|m| m.name == n).unwrap();
    let (rec, syn, vis, near) = (
        by("recording"),
        by("synthesis"),
        by("viseme_keyframes"),
        by("nearest_clip"),
    );
    assert_eq!(rec.aperture_correlation, 1.0);
    assert!(
        syn.aperture_correlation > vis.aperture_correlation + 0.05,
        "{syn:?} {vis:?}"
    );
    assert!(syn.lve_mm < near.lve_mm, "{syn:?} {near:?}");
    assert!(syn.bilabial_rate >= 0.9, "{syn:?}");
    // The rest aperture and the bilabial condition, recomputed from the files:
    // the lips in the silence before and after the words of the training clips.
    let mut silent = Vec::new();
    for (i, t) in g.corpus.manifest.takes.iter().enumerate() {
        if i % 6 == 5 {
            continue;
        }
        let (a, tracked) = raw_aperture(&g.dir.join(format!("takes/{}.c3d", t.id)));
        let words = align_words(&g.dir.join(format!("align/{}.align", t.id)));
        for (s, e, w) in [words.first().unwrap(), words.last().unwrap()] {
            if w != "sil" {
                continue;
            }
            let (lo, hi) = (
                (s * 25.0).round() as usize,
                ((e * 25.0).round() as usize).min(a.len()),
            );
            silent.extend((lo..hi).filter(|&f| tracked[f]).map(|f| a[f]));
        }
    }
    silent.sort_by(f64::total_cmp);
    let median = silent[silent.len() / 2];
    assert!(
        (r.rest_aperture_mm - median).abs() < 0.05 * median,
        "rest aperture {} mm, recomputed {median} mm",
        r.rest_aperture_mm
    );
    // The recording's own /p b m/, from its word onsets: words starting with
    // b, p or m ("bin", "place", "blue", "by", "please") meet it.
    let mut met = (0, 0);
    for (i, t) in g.corpus.manifest.takes.iter().enumerate() {
        if i % 6 != 5 {
            continue;
        }
        let (a, tracked) = raw_aperture(&g.dir.join(format!("takes/{}.c3d", t.id)));
        for (s, _, w) in align_words(&g.dir.join(format!("align/{}.align", t.id))) {
            if !(w.starts_with('b') || w.starts_with('p') || w.starts_with('m')) || w == "sp" {
                continue;
            }
            let f = (s * 25.0).round() as usize;
            let near: Vec<f64> = (f.saturating_sub(3)..(f + 4).min(a.len()))
                .filter(|&k| tracked[k])
                .map(|k| a[k])
                .collect();
            if near.is_empty() {
                continue;
            }
            met.1 += 1;
            met.0 += usize::from(near.iter().any(|&x| x <= 3.0 * median));
        }
    }
    assert!(met.0 as f64 >= 0.9 * met.1 as f64, "{met:?}");
    assert!(rec.bilabial_rate >= 0.9, "{rec:?}");
}

/// `facepem synth` from `corpus` of `text`, label cost (or `cost`), into `out`.
fn synth_text(corpus: &Path, text: &str, cost: &str, out: &Path) -> std::process::Output {
    facepem(&[
        "synth",
        "--corpus",
        path_str(corpus),
        "--text",
        text,
        "--emotion",
        "happy",
        "--emotion-cost",
        cost,
        "--out",
        path_str(out),
    ])
}

#[test]
fn a_grid_corpus_synthesises_text_and_says_so_when_a_word_is_unknown() {
    let g = grid_or_skip!();
    let out = g._tmp.path().join("text.c3d");
    let o = synth_text(&g.train, "place red by g nine soon", "label", &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let t = facepem::mocap::read_take(&out, None, &ReadOptions::default()).unwrap();
    assert_eq!(t.n_markers(), 169);
    assert!(t.duration() > 1.0);
    // The unrated corpus's motion basis is cached, and a damaged cache file
    // is refitted, not trusted.
    let basis: Vec<PathBuf> = std::fs::read_dir(crate::common::test_cache())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("basis-")
        })
        .collect();
    assert!(!basis.is_empty(), "no basis cached");
    for b in &basis {
        std::fs::write(b, b"{damaged").unwrap();
    }
    let again = synth_text(&g.train, "place red by g nine soon", "label", &out);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(
        basis
            .iter()
            .any(|b| facepem::metric::FacePem::load(b).is_ok())
    );
    // A recorded corpus has its own database file in the cache: the default
    // corpus's work in between does not make it rebuild.
    let default = facepem(&[
        "synth",
        "--text",
        "bin blue",
        "--emotion",
        "sad",
        "--out",
        path_str(&out),
    ]);
    assert!(default.status.success(), "{}", stderr(&default));
    let warm = synth_text(&g.train, "bin blue", "label", &out);
    assert!(warm.status.success(), "{}", stderr(&warm));
    assert!(
        !stderr(&warm).contains("built the motion database"),
        "{}",
        stderr(&warm)
    );
    // An unknown word, and Eq. 8 on an unrated corpus: refused as bad input.
    let o = synth_text(&g.train, "place red by qxzzy", "label", &out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("qxzzy"), "{}", stderr(&o));
    let o = synth_text(&g.train, "place red by g", "facepem", &out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}
