//! Synthesis end to end (Section 5.1): the motion database and its cache,
//! frame counts and joins, Eq. 8 against Eq. 7 on unseen sentences, key
//! shapes and emotion tracks, and the commands.

use crate::common::{facepem, path_str, shared_corpus, stderr, stdout};
use facepem::corpus::Corpus;
use facepem::metric::FacePem;
use facepem::phoneme::lexicon::{Lexicon, harvard_sentences};
use facepem::synth::cache::{self, Opened};
use facepem::synth::cost::{EmotionCost, FacePemCost, LabelCost};
use facepem::synth::db::{DbConfig, MotionDb, build};
use facepem::synth::eq6::Eq6;
use facepem::synth::search::{Costs, viterbi};
use facepem::synth::target::{EmotionTrack, KeyShape, Target};
use facepem::synth::{SynthConfig, Synthesis, face_markers, synthesize};
use facepem::take::Emotion;
use std::sync::OnceLock;

fn model() -> &'static FacePem {
    static M: OnceLock<FacePem> = OnceLock::new();
    M.get_or_init(|| FacePem::shipped().expect("shipped model"))
}

fn db() -> &'static MotionDb {
    static D: OnceLock<MotionDb> = OnceLock::new();
    D.get_or_init(|| {
        let c = shared_corpus();
        let id = cache::identity(c, model(), DbConfig::default()).unwrap();
        build(c, model(), id, &|_, _| {}).expect("build the motion database")
    })
}

/// Sentences of lists 4–6, which the corpus never recorded.
fn unseen() -> Vec<&'static str> {
    let seen: Vec<&str> = shared_corpus()
        .manifest
        .takes
        .iter()
        .map(|t| t.text.as_str())
        .collect();
    let out: Vec<&str> = harvard_sentences()
        .iter()
        .filter(|s| s.id.as_str() >= "H04")
        .map(|s| s.text.as_str())
        .collect();
    assert!(out.iter().all(|s| !seen.iter().any(|t| t.contains(s))));
    out
}

fn text_target(text: &str, e: Emotion) -> Target {
    db().header
        .durations
        .target_from_text(text, Lexicon::cmudict(), EmotionTrack::constant(e))
        .unwrap()
}

fn synth(t: &Target, ec: &dyn EmotionCost) -> Synthesis {
    synthesize(db(), model(), t, ec, &SynthConfig::default()).unwrap()
}

#[test]
fn the_database_has_a_node_per_phoneme_with_its_neighbours_and_a_motion_graph() {
    let db = db();
    let c = shared_corpus();
    let entry = &c.manifest.takes[5];
    let take = c.take(entry).unwrap();
    let t = db.takes().iter().position(|t| t.id == entry.id).unwrap() as u32;
    let nodes: Vec<_> = db.nodes().iter().filter(|n| n.take == t).collect();
    let phones: Vec<_> = facepem::synth::target::contiguous(
        take.alignment.as_ref().unwrap().segments(),
        take.duration(),
    )
    .iter()
    .map(|s| s.phoneme)
    .collect();
    assert_eq!(nodes.iter().map(|n| n.phoneme).collect::<Vec<_>>(), phones);
    for w in nodes.windows(2) {
        assert_eq!(w[0].next, w[1].phoneme);
        assert_eq!(w[1].prev, w[0].phoneme);
        assert_eq!(w[0].end, w[1].start, "nodes tile the take");
    }
    assert_eq!(
        db.graph.edge_count(),
        db.nodes().len() - db.takes().len(),
        "one link between each pair of consecutive nodes of a take"
    );
    // The POV of a node is FacePEM's score of the window around it.
    let n = nodes[nodes.len() / 2];
    let norm = model().normalise(&take, &entry.id).unwrap();
    let centre = (n.start + n.end) as usize / 2;
    let w = model().fps as usize;
    let lo = centre - w / 2;
    let neutral = &db.header.actors[db.actor_index(&entry.actor).unwrap()].neutral;
    let direct = model()
        .score_frames(norm.frames(lo..lo + w), Some(neutral))
        .unwrap();
    for e in 0..3 {
        assert!(
            (direct.pov[e] - n.pov[e]).abs() < 1e-6,
            "{:?} vs {:?}",
            direct.pov,
            n.pov
        );
    }
}

#[test]
fn the_database_is_byte_identical_on_one_thread() {
    let c = shared_corpus();
    let id = cache::identity(c, model(), DbConfig::default()).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let one = pool.install(|| build(c, model(), id, &|_, _| {}).unwrap());
    assert!(cache::to_bytes(&one).unwrap() == cache::to_bytes(db()).unwrap());
}

#[test]
fn the_search_over_real_costs_equals_brute_force() {
    let target = text_target("Mend the coat.", Emotion::Sad);
    let config = facepem::synth::eq6::Weights {
        max_candidates: 3,
        ..Default::default()
    };
    let ec = FacePemCost { c: 2.0 };
    let eq6 = Eq6::new(db(), &target, &ec, config, face_markers(model()));
    let n = target.segments.len().min(6);
    let cands: Vec<Vec<usize>> = (0..n)
        .map(|i| eq6.candidates(i).into_iter().map(|x| x as usize).collect())
        .collect();
    let (path, cost) = viterbi(&cands, &eq6).unwrap();
    let mut best = f64::INFINITY;
    let mut idx = vec![0usize; n];
    loop {
        let p: Vec<usize> = (0..n).map(|i| cands[i][idx[i]]).collect();
        let c: f64 = (0..n)
            .map(|i| {
                eq6.unary(i, p[i])
                    + if i > 0 {
                        eq6.pair(i, p[i - 1], p[i])
                    } else {
                        0.0
                    }
            })
            .sum();
        best = best.min(c);
        let mut i = 0;
        while i < n && idx[i] + 1 == cands[i].len() {
            idx[i] = 0;
            i += 1;
        }
        if i == n {
            break;
        }
        idx[i] += 1;
    }
    assert!(
        (cost - best).abs() < 1e-9,
        "viterbi {cost} vs brute force {best}"
    );
    assert_eq!(path.len(), n);
}

/// RMS over the face markers (mm per marker) of the first and second
/// differences at lag `l` frames around frame `f`: lag 1 sees frame-to-frame
/// jumps, a longer lag sees a jump spread over a blend without the capture
/// jitter. `x(g)` is frame `g`'s face markers (`3F` values).
fn motion_stats<'a>(x: &dyn Fn(usize) -> &'a [f64], f: usize, l: usize) -> (f64, f64) {
    let (a, b, c) = (x(f - l), x(f), x(f + l));
    let m = (b.len() / 3) as f64;
    let (mut v, mut acc) = (0.0, 0.0);
    for j in 0..b.len() {
        v += (c[j] - b[j]).powi(2);
        acc += (c[j] - 2.0 * b[j] + a[j]).powi(2);
    }
    ((v / m).sqrt(), (acc / m).sqrt())
}

fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q) as usize]
}

/// The face markers of every frame of database take `t`, frame-major.
fn face_frames(db: &MotionDb, t: u32) -> Vec<f64> {
    let w = 3 * db.face_len();
    let frames = db.takes()[t as usize].frames;
    let mut out = vec![0.0; frames * w];
    for (f, row) in out.chunks_exact_mut(w).enumerate() {
        db.face_frame(t, f, row);
    }
    out
}

#[test]
fn clips_have_the_transcript_length_and_joins_no_rougher_than_the_corpus() {
    let db = db();
    let w = 3 * db.face_len();
    let face = &db.header.face;
    for lag in [1, 6] {
        let (mut cv, mut ca) = (Vec::new(), Vec::new());
        // The same measure at the corpus's own phoneme boundaries, where speech moves fastest.
        for t in 0..db.takes().len() as u32 {
            let all = face_frames(db, t);
            let x = |g: usize| &all[g * w..(g + 1) * w];
            let n = all.len() / w;
            for node in db.nodes().iter().filter(|n| n.take == t) {
                let b = node.start as usize;
                for f in b.saturating_sub(lag + 2).max(lag)..(b + 2).min(n - lag) {
                    let (v, a) = motion_stats(&x, f, lag);
                    cv.push(v);
                    ca.push(a);
                }
            }
        }
        let (v99, a99) = (percentile(cv, 0.99), percentile(ca, 0.99));
        let (mut sv, mut sa) = (Vec::new(), Vec::new());
        for (i, text) in unseen().iter().take(6).enumerate() {
            let e = Emotion::ALL[i % 3];
            let target = text_target(text, e);
            for ec in [
                &LabelCost { c: 2.0 } as &dyn EmotionCost,
                &FacePemCost { c: 2.0 },
            ] {
                let s = synth(&target, ec);
                let expected = target.duration() * db.header.fps;
                assert!((s.take.n_frames() as f64 - expected).abs() <= 1.0);
                let n = s.take.n_frames();
                let frames: Vec<f64> = (0..n)
                    .flat_map(|f| {
                        let take = &s.take;
                        face.iter().flat_map(move |&j| take.point(f, j))
                    })
                    .collect();
                let x = |g: usize| &frames[g * w..(g + 1) * w];
                for (j, seg) in target.segments.iter().enumerate().skip(1) {
                    if db.successor(s.path[j - 1]) == s.path[j] {
                        continue;
                    }
                    let b = (seg.start * db.header.fps).round() as usize;
                    for f in b.saturating_sub(lag + 2).max(lag)..(b + 2).min(n - lag) {
                        let (v, a) = motion_stats(&x, f, lag);
                        sv.push(v);
                        sa.push(a);
                    }
                }
            }
        }
        let joins = sv.len();
        let (s99, t99) = (percentile(sv, 0.99), percentile(sa, 0.99));
        eprintln!(
            "lag {lag}: {joins} frames at joins; p99 position step {s99:.3} vs corpus p99 {v99:.3}, p99 velocity step {t99:.3} vs p99 {a99:.3} (mm)"
        );
        assert!(joins > 100, "the clips do join different takes");
        assert!(
            s99 <= v99,
            "lag {lag}: position steps at joins {s99} > corpus p99 {v99}"
        );
        assert!(
            t99 <= a99,
            "lag {lag}: velocity steps at joins {t99} > corpus p99 {a99}"
        );
    }
}

/// Mean latent intended intensity of `e` over the chosen nodes (test only).
fn latent_intensity(corpus: &Corpus, s: &Synthesis, e: Emotion) -> f64 {
    let db = db();
    let total: f64 = s
        .path
        .iter()
        .map(|&n| {
            let node = &db.nodes()[n as usize];
            let id = &db.takes()[node.take as usize].id;
            let entry = corpus.manifest.takes.iter().find(|t| &t.id == id).unwrap();
            let latent = corpus.latent(entry).unwrap();
            latent.mean(e, node.start as usize..node.end as usize)
        })
        .sum();
    total / s.path.len() as f64
}

#[test]
fn the_facepem_cost_beats_the_label_cost_on_unseen_sentences() {
    let corpus = shared_corpus();
    let sentences = unseen();
    assert!(sentences.len() >= 20);
    let (mut score_wins, mut latent_wins, mut n) = (0, 0, 0);
    let (mut score_diff, mut latent_diff) = (0.0, 0.0);
    for e in Emotion::ALL {
        for text in &sentences[..20] {
            let t = text_target(text, e);
            let l = synth(&t, &LabelCost { c: 2.0 });
            let f = synth(&t, &FacePemCost { c: 2.0 });
            let (ls, fs) = (l.report.target_score, f.report.target_score);
            let (li, fi) = (
                latent_intensity(corpus, &l, e),
                latent_intensity(corpus, &f, e),
            );
            n += 1;
            score_wins += usize::from(fs > ls);
            latent_wins += usize::from(fi > li);
            score_diff += fs - ls;
            latent_diff += fi - li;
        }
    }
    eprintln!(
        "Eq. 8 vs Eq. 7 over {n}: target FacePEM score higher in {score_wins} (mean +{:.2}); latent intensity higher in {latent_wins} (mean +{:.3})",
        score_diff / n as f64,
        latent_diff / n as f64
    );
    assert!(score_wins * 3 >= n * 2, "score wins {score_wins}/{n}");
    assert!(latent_wins * 3 >= n * 2, "latent wins {latent_wins}/{n}");
}

#[test]
fn an_emotion_track_switches_the_emotion_the_label_search_looks_for() {
    let text = "The ship was torn apart on the sharp reef. The wide road shimmered in the hot sun.";
    let mut t = text_target(text, Emotion::Happy);
    let half = t.duration() / 2.0;
    t.emotion = EmotionTrack::parse(&format!("0:happy,{half}:sad")).unwrap();
    let s = synth(&t, &LabelCost { c: 10.0 });
    for (seg, &node) in t.segments.iter().zip(&s.path) {
        let want = if 0.5 * (seg.start + seg.end) < half {
            Emotion::Happy
        } else {
            Emotion::Sad
        };
        assert_eq!(db().label(node), want, "at {:.2} s", seg.start);
    }
}

#[test]
fn a_key_shape_pulls_the_face_towards_it() {
    let c = shared_corpus();
    let mut t = text_target("Hop over the fence and plunge in.", Emotion::Angry);
    // A segment in the middle of the line, and the middle frame of an angry
    // take's node of the same phoneme, asked for at the segment's centre.
    let i = t.segments.len() / 2;
    let seg = t.segments[i];
    let time = 0.5 * (seg.start + seg.end);
    let (n, entry) = db()
        .nodes()
        .iter()
        .filter(|n| n.phoneme == seg.phoneme && n.end - n.start >= 6)
        .find_map(|n| {
            let id = &db().takes()[n.take as usize].id;
            let e = c
                .manifest
                .takes
                .iter()
                .find(|e| &e.id == id && e.emotion == Emotion::Happy)?;
            Some((*n, e))
        })
        .expect("a happy node of the phoneme");
    let take = c.take(entry).unwrap();
    let frame = (n.start + n.end) as usize / 2;
    let key = KeyShape::from_take(model(), &take, frame, time, &entry.id).unwrap();
    // Distance as the key is specified: displacement from the clip's neutral
    // face, over the frames the key averages.
    let dist = |s: &Synthesis| {
        let f = (time * db().header.fps).round() as usize;
        let h = facepem::synth::KEY_HALF_WIDTH;
        let face = db().actor_index(&s.report.face).unwrap();
        let mut mean = vec![0.0; db().dims()];
        let mut lrc = vec![0.0; db().dims()];
        for g in f - h..=f + h {
            facepem::regions::project_all(&model().regions, s.take.frame(g), &mut lrc);
            mean.iter_mut()
                .zip(&lrc)
                .for_each(|(m, x)| *m += x / (2 * h + 1) as f64);
        }
        mean.iter()
            .zip(&db().header.actors[face].rest_lrc)
            .map(|(a, r)| a - r)
            .zip(&key.lrc)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let free = synth(&t, &FacePemCost { c: 2.0 });
    t.keys.push(key.clone());
    let config = SynthConfig {
        weights: facepem::synth::eq6::Weights {
            key: 20.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let keyed = synthesize(db(), model(), &t, &FacePemCost { c: 2.0 }, &config).unwrap();
    // The search takes a node that close to the key, and the blend shows it as recorded there.
    eprintln!(
        "key distance: {:.2} keyed, {:.2} free",
        dist(&keyed),
        dist(&free)
    );
    assert!(
        dist(&keyed) < 0.3 * dist(&free),
        "{} vs {}",
        dist(&keyed),
        dist(&free)
    );
}

#[test]
fn a_stale_or_damaged_database_is_detected_and_rebuilt() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.fpdb");
    let c = shared_corpus();
    let cfg = DbConfig::default();
    let open = |m: &FacePem| {
        cache::open_or_build(&path, c, m, cfg, &|_, _| {})
            .unwrap()
            .1
    };
    assert!(matches!(open(model()), Opened::Built(_)));
    assert_eq!(open(model()), Opened::Cached);
    let loaded = cache::load(&path).unwrap();
    assert_eq!(loaded.nodes(), db().nodes(), "the file round-trips");
    assert_eq!(loaded.take_lrc(3), db().take_lrc(3));
    assert_eq!(face_frames(&loaded, 3), face_frames(db(), 3));
    assert_eq!(loaded.header.actors, db().header.actors);

    let mut other = model().clone();
    other.scaler.mean[0] += 0.5;
    match open(&other) {
        Opened::Built(why) => assert!(why.contains("another model"), "{why}"),
        o => panic!("a database of another model was used: {o:?}"),
    }
    assert_eq!(
        cache::load(&path).unwrap().header.identity.model,
        cache::model_identity(&other).unwrap(),
        "rewritten for the new model"
    );
    // Another build option.
    let wider = DbConfig { window_s: 2.0 };
    let (_, o) = cache::open_or_build(&path, c, &other, wider, &|_, _| {}).unwrap();
    assert!(
        matches!(o, Opened::Built(ref w) if w.contains("options")),
        "{o:?}"
    );
    // Truncated.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 7]).unwrap();
    let e = cache::load(&path).err().unwrap().to_string();
    assert!(e.contains("cut short"), "{e}");
    assert!(matches!(open(model()), Opened::Built(ref w) if w.contains("could not be read")));
    // Not a database at all.
    std::fs::write(&path, b"{\"format\": \"facepem-model\"}\n").unwrap();
    let e = cache::load(&path).err().unwrap().to_string();
    assert!(e.contains("not a facepem motion database"), "{e}");
    // The corpus changed on disk.
    let copy = dir.path().join("corpus");
    copy_dir(&c.dir, &copy);
    let c2 = Corpus::load(&copy).unwrap();
    let (_, o) = cache::open_or_build(&path, &c2, model(), cfg, &|_, _| {}).unwrap();
    assert!(matches!(o, Opened::Built(_)));
    let (_, o) = cache::open_or_build(&path, &c2, model(), cfg, &|_, _| {}).unwrap();
    assert_eq!(o, Opened::Cached);
    let take = copy.join(&c2.manifest.takes[0].file);
    let f = std::fs::File::options().append(true).open(&take).unwrap();
    f.set_modified(std::time::SystemTime::now() + std::time::Duration::from_secs(5))
        .unwrap();
    let (_, o) = cache::open_or_build(&path, &c2, model(), cfg, &|_, _| {}).unwrap();
    assert!(
        matches!(o, Opened::Built(ref w) if w.contains("corpus")),
        "{o:?}"
    );
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &p);
        } else {
            std::fs::copy(e.path(), &p).unwrap();
        }
    }
}

#[test]
fn text_with_words_missing_from_the_lexicon_names_them() {
    let e = db()
        .header
        .durations
        .target_from_text(
            "We will zorblex the qwxz.",
            Lexicon::cmudict(),
            EmotionTrack::constant(Emotion::Sad),
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("zorblex") && e.contains("qwxz"), "{e}");
}

#[test]
fn sad_speech_is_timed_slower_than_angry_speech() {
    let sad = text_target("Mend the coat before you go out.", Emotion::Sad);
    let angry = text_target("Mend the coat before you go out.", Emotion::Angry);
    assert_eq!(sad.segments.len(), angry.segments.len());
    assert!(
        sad.duration() > angry.duration(),
        "{} vs {}",
        sad.duration(),
        angry.duration()
    );
}

// ---- the commands ----

#[test]
fn synth_writes_every_format_with_the_transcripts_length() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("t.TextGrid");
    let t = text_target("The stray cat gave birth to kittens.", Emotion::Sad);
    facepem::phoneme::formats::write_alignment(&grid, &t.alignment().unwrap(), &Default::default())
        .unwrap();
    let mut bytes = Vec::new();
    for ext in ["c3d", "trc", "csv", "json", "html"] {
        let out = dir.path().join(format!("o.{ext}"));
        let o = facepem(&[
            "synth",
            "--transcript",
            path_str(&grid),
            "--emotion",
            "sad",
            "--out",
            path_str(&out),
        ]);
        assert!(o.status.success(), "{ext}: {}", stderr(&o));
        assert!(stdout(&o).contains("synthetic"));
        if ext != "html" {
            let take = facepem::mocap::read_take(&out, None, &Default::default()).unwrap();
            assert!((take.n_frames() as f64 - t.duration() * 120.0).abs() <= 1.0);
            assert_eq!(take.n_markers(), 103);
        } else {
            let html = std::fs::read_to_string(&out).unwrap();
            assert!(html.contains("synthetic"));
        }
        bytes.push(std::fs::read(&out).unwrap());
    }
    // Same input, same bytes.
    let again = dir.path().join("again.c3d");
    let o = facepem(&[
        "synth",
        "--transcript",
        path_str(&grid),
        "--emotion",
        "sad",
        "--out",
        path_str(&again),
    ]);
    assert!(o.status.success());
    assert_eq!(std::fs::read(&again).unwrap(), bytes[0]);
}

#[test]
fn synth_reports_json_and_checks_its_audio() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.json");
    let report = dir.path().join("r.json");
    let text = "What joy there is in living.";
    let o = facepem(&[
        "synth",
        "--text",
        text,
        "--emotion",
        "happy",
        "--emotion-cost",
        "label",
        "--out",
        path_str(&out),
        "--report",
        path_str(&report),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let file: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(r["segments"], file["segments"]);
    assert_eq!(r["emotion_cost"], "label");
    let seg = &r["segments"][1];
    for k in ["phoneme_match", "constraint", "emotion_cost", "smoothness"] {
        assert!(seg[k].is_number(), "{k}");
    }
    assert!(seg["node"]["take"].is_string() && seg["node"]["frames"].is_array());
    assert!(!r["pov_per_second"].as_array().unwrap().is_empty());
    assert!(r["timing"]["search_ms"].as_f64().unwrap() > 0.0);
    let duration = r["duration_s"].as_f64().unwrap();

    // A recording of another length is refused; one of the same length is embedded.
    let wav = dir.path().join("a.wav");
    let html = dir.path().join("o.html");
    let with_audio = |extra_s: f64| {
        let rate = 16000u32;
        let samples = ((duration + extra_s) * rate as f64) as usize;
        crate::common::write_wav(&wav, 1, rate, (0..samples).map(|i| (i % 200) as i16));
        let (w, h) = (path_str(&wav), path_str(&html));
        facepem(&[
            "synth",
            "--text",
            text,
            "--emotion",
            "happy",
            "--audio",
            w,
            "--out",
            h,
        ])
    };
    let o = with_audio(0.2);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("within 50 ms"), "{}", stderr(&o));
    assert!(!html.exists());
    let o = with_audio(0.02);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read_to_string(&html)
            .unwrap()
            .contains("data:audio/wav;base64")
    );
}

#[test]
fn synth_refuses_bad_input_with_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.c3d");
    let o_str = path_str(&out);
    for (args, needle) in [
        (
            vec!["--text", "We will zorblex.", "--emotion", "sad"],
            "zorblex",
        ),
        (
            vec!["--text", "Hello.", "--emotion", "bored"],
            "--emotion 'bored'",
        ),
        (
            vec!["--text", "Hello.", "--emotion", "2:sad,1:happy"],
            "increase",
        ),
        (
            vec!["--text", "Hello.", "--emotion", "sad", "--c=-1"],
            "--c",
        ),
        (
            vec![
                "--text",
                "Hello.",
                "--emotion",
                "sad",
                "--max-candidates",
                "0",
            ],
            "--max-candidates",
        ),
        (
            vec!["--transcript", "/nonexistent.TextGrid", "--emotion", "sad"],
            "nonexistent",
        ),
        (
            vec!["--text", "Hello.", "--emotion", "sad", "--key-shape", "x"],
            "--key-shape",
        ),
    ] {
        let mut a = vec!["synth"];
        a.extend(&args);
        a.extend(["--out", o_str]);
        let o = facepem(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert_eq!(stderr(&o).trim().lines().count(), 1, "{}", stderr(&o));
        assert!(!out.exists());
    }
    let o = facepem(&[
        "synth",
        "--text",
        "Hello.",
        "--emotion",
        "sad",
        "--out",
        "x.wav",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn compare_writes_both_clips_and_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ab");
    let o = facepem(&[
        "compare",
        "--text",
        "The meal was cooked before the bell rang.",
        "--emotion",
        "angry",
        "--out",
        path_str(&out),
        "--format",
        "c3d",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s, file);
    for side in ["label", "facepem"] {
        assert!(s[side]["target_score"].is_number());
        assert!(s[side]["pov"]["angry"].is_number());
        assert!(out.join(format!("{side}.c3d")).is_file());
        let r: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out.join(format!("{side}.report.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(r["emotion_cost"], side);
        assert_eq!(r["target_score"], s[side]["target_score"]);
    }
    let total = s["nodes_total"].as_u64().unwrap();
    assert!(s["nodes_differing"].as_u64().unwrap() <= total && total > 10);
}

#[test]
fn a_batch_runs_in_shards_with_ndjson_progress_and_the_same_bytes_on_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let jobs: Vec<serde_json::Value> = unseen()[..5]
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let e = ["happy", "angry", "sad"][i % 3];
            serde_json::json!({"text": t, "emotion": e,
                "out": format!("out/{i}.c3d"), "report": format!("out/{i}.json")})
        })
        .collect();
    let file = dir.path().join("jobs.json");
    std::fs::create_dir_all(dir.path().join("out")).unwrap();
    std::fs::write(
        &file,
        serde_json::json!({"format": "facepem-synth-jobs", "version": 1, "jobs": jobs}).to_string(),
    )
    .unwrap();
    let run = |threads: &str, shard: Option<&str>| {
        let mut a = vec![
            "synth",
            "--batch",
            path_str(&file),
            "--progress",
            "json",
            "--json",
        ];
        if let Some(s) = shard {
            a.extend(["--shard", s]);
        }
        std::process::Command::new(env!("CARGO_BIN_EXE_facepem"))
            .args(&a)
            .env("FACEPEM_CACHE", crate::common::test_cache())
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap()
    };
    let o = run("2", Some("2/2"));
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = stderr(&o)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2, "jobs 2 and 4: {}", stderr(&o));
    assert_eq!(lines.last().unwrap()["done"], 2);
    assert!(dir.path().join("out/1.c3d").is_file() && !dir.path().join("out/0.c3d").exists());
    let o = run("2", None);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["jobs"], 5);
    assert_eq!(s["failed"], 0);
    let two: Vec<Vec<u8>> = (0..5)
        .map(|i| std::fs::read(dir.path().join(format!("out/{i}.c3d"))).unwrap())
        .collect();
    assert!(run("1", None).status.success());
    for (i, b) in two.iter().enumerate() {
        assert_eq!(
            &std::fs::read(dir.path().join(format!("out/{i}.c3d"))).unwrap(),
            b
        );
    }
    // Every job is checked first: a bad one is named and none runs.
    let write_jobs = |jobs: serde_json::Value| {
        std::fs::write(
            &file,
            serde_json::json!({"format": "facepem-synth-jobs", "version": 1, "jobs": jobs})
                .to_string(),
        )
        .unwrap()
    };
    write_jobs(serde_json::json!([
        {"text": "Mend the coat.", "emotion": "sad", "out": "out/ok.c3d"},
        {"text": "Mend the zorblex.", "emotion": "sad", "out": "out/bad.c3d"},
        {"text": "Mend the coat.", "emotion": "joy", "out": "out/bad2.c3d"}]));
    let o = run("2", None);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains("job 2") && err.contains("zorblex"), "{err}");
    assert!(err.contains("job 3") && err.contains("'joy'"), "{err}");
    assert!(!dir.path().join("out/ok.c3d").exists());
    // Two jobs writing one file would race.
    write_jobs(serde_json::json!([
        {"text": "Mend the coat.", "emotion": "sad", "out": "out/same.c3d"},
        {"text": "Mend the coat.", "emotion": "angry", "out": "out/x.c3d", "report": "out/same.c3d"}]));
    let o = run("2", None);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("jobs 1 and 2 both write"),
        "{}",
        stderr(&o)
    );
    // Key-shape files are found beside the jobs file, wherever the command runs.
    let key = dir.path().join("key.json");
    facepem::mocap::write_take(
        &key,
        &crate::common::small_take(0.5, 0),
        None,
        &Default::default(),
    )
    .unwrap();
    write_jobs(serde_json::json!([
        {"text": "Mend the coat.", "emotion": "sad", "out": "out/k.c3d", "key_shapes": ["0.2:key.json:3"]}]));
    let o = run("1", None);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = facepem(&["synth", "--batch", path_str(&file), "--shard", "3/2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--shard"));
}

#[test]
fn db_build_reports_and_reuses_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d.fpdb");
    let o = facepem(&["db", "build", "--out", path_str(&out), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["synthetic"], true);
    assert!(s["nodes"].as_u64().unwrap() > 1000);
    assert!(stderr(&o).contains("built the motion database"));
    let o = facepem(&["db", "build", "--out", path_str(&out), "--json"]);
    assert!(o.status.success());
    assert!(!stderr(&o).contains("built"), "{}", stderr(&o));
}

#[test]
fn synth_refuses_overlong_lines_late_key_shapes_and_unwritable_reports_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.c3d");
    let long = dir.path().join("long.json");
    let seg = facepem::phoneme::Segment {
        phoneme: facepem::phoneme::Phoneme::parse("AA").unwrap(),
        start: 0.0,
        end: 1e8,
    };
    let a = facepem::phoneme::Alignment::new(vec![seg]).unwrap();
    facepem::phoneme::formats::write_alignment(&long, &a, &Default::default()).unwrap();
    let key = dir.path().join("key.json");
    let take = crate::common::small_take(0.5, 0);
    facepem::mocap::write_take(&key, &take, None, &Default::default()).unwrap();
    let key_spec = format!("99:{}", path_str(&key));
    for (args, needle) in [
        (vec!["--transcript", path_str(&long)], "at most"),
        (
            vec!["--text", "Hello.", "--key-shape", &key_spec],
            "outside the utterance",
        ),
        (
            vec!["--text", "Hello.", "--report", "/nonexistent/r.json"],
            "does not exist",
        ),
    ] {
        let mut a = vec!["synth", "--emotion", "sad", "--out", path_str(&out)];
        a.extend(&args);
        let o = facepem(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!out.exists(), "{args:?} left its clip");
    }
}

#[test]
fn a_model_with_a_zero_lds_step_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/models/facepem.json");
    let mut m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(shipped).unwrap()).unwrap();
    for l in m["lds"].as_array_mut().unwrap() {
        l["step"] = 0.into();
    }
    let p = dir.path().join("m0.json");
    std::fs::write(&p, m.to_string()).unwrap();
    let db = dir.path().join("d.fpdb");
    let o = facepem(&[
        "db",
        "build",
        "--model",
        path_str(&p),
        "--out",
        path_str(&db),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("malformed model"), "{}", stderr(&o));
}

#[test]
fn trailing_pauses_do_not_lengthen_text_and_the_rate_follows_the_longest_emotion() {
    let a = text_target("Mend the coat.", Emotion::Sad);
    let b = text_target("Mend the coat, !", Emotion::Sad);
    assert!((a.duration() - b.duration()).abs() < 1e-9);
    let track = EmotionTrack::parse("0:happy,0.01:sad").unwrap();
    let mostly_sad = db()
        .header
        .durations
        .target_from_text("Mend the coat.", Lexicon::cmudict(), track)
        .unwrap();
    assert!((mostly_sad.duration() - a.duration()).abs() < 1e-9);
}

#[test]
fn outputs_that_are_one_file_or_a_folder_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let same = dir.path().join("same.json");
    let o = facepem(&[
        "synth",
        "--text",
        "Mend the coat.",
        "--emotion",
        "sad",
        "--out",
        path_str(&same),
        "--report",
        path_str(&same),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("the same file"), "{}", stderr(&o));
    let folder = dir.path().join("r.json");
    std::fs::create_dir(&folder).unwrap();
    let clip = dir.path().join("clip.csv");
    let o = facepem(&[
        "synth",
        "--text",
        "Mend the coat.",
        "--emotion",
        "sad",
        "--out",
        path_str(&clip),
        "--report",
        path_str(&folder),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--report") && stderr(&o).contains("is a folder"));
    assert!(!clip.exists());
    // One file spelled two ways in a batch.
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let jobs = dir.path().join("jobs.json");
    std::fs::write(
        &jobs,
        serde_json::json!({"format": "facepem-synth-jobs", "version": 1, "jobs": [
            {"text": "Mend the coat.", "emotion": "sad", "out": "a.csv"},
            {"text": "Mend the coat.", "emotion": "happy", "out": "sub/../a.csv"}]})
        .to_string(),
    )
    .unwrap();
    let o = facepem(&["synth", "--batch", path_str(&jobs)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("jobs 1 and 2 both write"),
        "{}",
        stderr(&o)
    );
}
