//! Synthesis (Section 5.1) through the library: the motion database and its
//! cache, frame counts and joins, Eq. 8 against Eq. 7 on unseen sentences,
//! key shapes and emotion tracks; the search and costs in `search`, the
//! commands in `cli`.

mod cli;
mod eq6;
mod search;

use crate::common::shared_corpus;
use facepem::corpus::Corpus;
use facepem::metric::FacePem;
use facepem::phoneme::lexicon::{Lexicon, harvard_sentences};
use facepem::synth::cache::{self, Opened};
use facepem::synth::cost::{EmotionCost, FacePemCost, LabelCost};
use facepem::synth::db::{DbConfig, MotionDb, NodeId, build};
use facepem::synth::eq6::{Eq6, Weights};
use facepem::synth::search::{Costs, viterbi};
use facepem::synth::target::{EmotionTrack, KeyShape, Target};
use facepem::synth::{
    CheckedSynthConfig, SynthConfig, Synthesis, face_markers, path_cost, search_path, synthesize,
};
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
    synthesize(db(), model(), t, ec, &CheckedSynthConfig::default()).unwrap()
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
    // The POV of a node is FacePEM's score of the one-second window around
    // it, clamped to the take at its first and last nodes.
    let norm = model().normalise(&take, &entry.id).unwrap();
    let w = model().fps as usize;
    let frames = norm.n_frames();
    let neutral = &db.header.actors[db.actor_index(&entry.actor).unwrap()].neutral;
    for (n, lo) in [
        (nodes[nodes.len() / 2], None),
        (nodes[0], Some(0)),
        (nodes[nodes.len() - 1], Some(frames - w)),
    ] {
        let centre = (n.start + n.end) as usize / 2;
        let lo = lo.unwrap_or_else(|| centre - w / 2);
        assert!(lo + w <= frames);
        let direct = model()
            .score_frames(norm.frames(lo..lo + w), Some(neutral))
            .unwrap();
        for e in Emotion::ALL {
            assert!(
                (direct.pov[e] - n.pov[e]).abs() < 1e-6,
                "node at {}: {:?} vs {:?}",
                n.start,
                direct.pov,
                n.pov
            );
        }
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
        max_candidates: Some(3),
        ..Default::default()
    };
    let ec = FacePemCost { c: 2.0 };
    let eq6 = Eq6::new(db(), &target, &ec, config, face_markers(model()));
    let n = target.segments.len().min(6);
    let cands: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            eq6.candidates(i, 3)
                .into_iter()
                .map(NodeId::index)
                .collect()
        })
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

/// A random utterance: 8–40 phonemes of the inventory (silence among them),
/// 30–250 ms each, and one or two emotions.
fn random_target(rng: &mut impl rand::Rng) -> Target {
    use rand::RngExt;
    let phonemes: Vec<_> = facepem::phoneme::inventory().phonemes().collect();
    let (mut t, mut segments) = (0.0, Vec::new());
    for _ in 0..rng.random_range(8..40) {
        let d = rng.random_range(0.03..0.25);
        let phoneme = phonemes[rng.random_range(0..phonemes.len())];
        segments.push(facepem::phoneme::Segment {
            phoneme,
            start: t,
            end: t + d,
        });
        t += d;
    }
    let e = [Emotion::Happy, Emotion::Angry, Emotion::Sad];
    let track = format!(
        "0:{},{:.3}:{}",
        e[rng.random_range(0..3)],
        t * rng.random_range(0.2..0.8),
        e[rng.random_range(0..3)]
    );
    Target {
        segments,
        emotion: EmotionTrack::parse(&track).unwrap(),
        keys: Vec::new(),
        text: None,
    }
}

/// A clip is kept to 0.001 mm (`CLIP_STEPS_PER_MM`): each coordinate is
/// the double nearest a decimal of three places, and the third place is
/// used (a coarser grid would leave it zero).
#[test]
fn a_clips_positions_are_kept_to_a_thousandth_of_a_millimetre() {
    let s = synth(
        &text_target(unseen()[0], Emotion::Happy),
        &FacePemCost { c: 2.0 },
    );
    let xs = s.take.positions();
    assert!(xs.len() > 10_000, "{} values", xs.len());
    let off = xs
        .iter()
        .filter(|&&x| (x * 1000.0).round() / 1000.0 != x)
        .count();
    assert_eq!(off, 0, "{off} values off the 0.001 mm grid");
    let third = xs
        .iter()
        .filter(|&&x| (x * 1000.0).round() as i64 % 10 != 0)
        .count() as f64
        / xs.len() as f64;
    // Measured 0.905; a uniform last digit is nonzero 90% of the time.
    assert!(third > 0.8, "{third} of the values use the third decimal");
}

#[test]
fn the_exact_search_is_the_unpruned_optimum_on_random_targets() {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
    let face = face_markers(model());
    let (label, facepem) = (LabelCost { c: 2.0 }, FacePemCost { c: 2.0 });
    let mut targets: Vec<Target> = (0..5).map(|_| random_target(&mut rng)).collect();
    targets.push(text_target(unseen()[0], Emotion::Angry));
    let (mut beam_worse, mut bounded, mut discarded) = (0, 0.0, 0.0);
    let timed = |eq6: &Eq6| {
        let t0 = std::time::Instant::now();
        let s = search_path(eq6).unwrap();
        // Pricing is timed inside the call, in milliseconds: hundreds
        // of candidates take more than a microsecond.
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        assert!(
            1e-3 < s.pricing_ms && s.pricing_ms <= ms,
            "{} of {ms} ms",
            s.pricing_ms
        );
        s
    };
    for (k, target) in targets.iter().enumerate() {
        let ec: &dyn EmotionCost = if k % 2 == 0 { &facepem } else { &label };
        let eq6 = Eq6::new(db(), target, ec, Default::default(), face);
        let got = timed(&eq6);
        assert_eq!((got.report.method, got.report.certified), ("exact", true));
        let pools: Vec<Vec<usize>> = (0..target.segments.len())
            .map(|i| eq6.pool(i).into_iter().map(NodeId::index).collect())
            .collect();
        let (_, unpruned) = viterbi(&pools, &eq6).unwrap();
        assert!(
            (got.cost - unpruned).abs() < 1e-9,
            "target {k}: {} vs {unpruned}",
            got.cost
        );
        assert!((path_cost(&eq6, &got.path) - got.cost).abs() < 1e-12);
        assert_eq!(
            got.report.pairs,
            pools
                .windows(2)
                .map(|w| (w[0].len() * w[1].len()) as u64)
                .sum::<u64>()
        );
        bounded += 1.0 - got.report.pairs_evaluated as f64 / got.report.pairs as f64;
        discarded += got.report.candidates_discarded as f64 / got.report.candidates as f64;
        // A narrow beam is no better, and here and there worse: the test can tell.
        let narrow = Eq6::new(
            db(),
            target,
            ec,
            Weights {
                max_candidates: Some(2),
                ..Default::default()
            },
            face,
        );
        let beam = timed(&narrow);
        assert!(!beam.report.certified && beam.report.method == "beam");
        assert!(
            beam.cost >= got.cost - 1e-9,
            "target {k}: beam {} < exact {}",
            beam.cost,
            got.cost
        );
        beam_worse += usize::from(beam.cost > got.cost + 1e-6);
        // A beam's report counts its own trellis: at least k a segment
        // (plus continuations), so at least k² pairs a join.
        let three = Weights {
            max_candidates: Some(3),
            ..Default::default()
        };
        let three = timed(&Eq6::new(db(), target, ec, three, face)).report;
        let n = target.segments.len() as u64;
        assert!(pools.iter().all(|p| p.len() >= 3));
        assert!(three.candidates >= 3 * n && three.pairs >= 9 * (n - 1));
        // Beams are nested: the 2-beam within the 3-beam within the pools.
        let (two, all) = (beam.report, got.report);
        assert!(two.candidates <= three.candidates && three.candidates < all.candidates);
        assert!(two.pairs <= three.pairs && three.pairs < all.pairs);
        assert_eq!(
            (three.pairs_evaluated, three.candidates_discarded),
            (three.pairs, 0)
        );
    }
    assert!(
        beam_worse >= 3,
        "the 2-beam lost the optimum on {beam_worse} of {}",
        targets.len()
    );
    // Measured 0.99 of the pairs decided by a bound alone; the bounds must bite.
    assert!(
        bounded / targets.len() as f64 > 0.9,
        "{}",
        bounded / targets.len() as f64
    );
    // Measured 9% of the candidates discarded by the upper bound alone.
    assert!(
        discarded / targets.len() as f64 > 0.05,
        "{}",
        discarded / targets.len() as f64
    );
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
                    if db.successor(s.path[j - 1]) == Some(s.path[j]) {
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
            let node = db.node(n);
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
            let (ls, fs) = (
                l.report.target_score.unwrap(),
                f.report.target_score.unwrap(),
            );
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
    // Measured 60 of 60 both ways, mean +2.09 points and +0.335 latent
    // intensity: at least 95% of the wins and 75% of the gains.
    assert!(score_wins * 20 >= n * 19, "score wins {score_wins}/{n}");
    assert!(latent_wins * 20 >= n * 19, "latent wins {latent_wins}/{n}");
    assert!(
        score_diff / n as f64 >= 1.5,
        "mean score gain {}",
        score_diff / n as f64
    );
    assert!(
        latent_diff / n as f64 >= 0.25,
        "mean latent gain {}",
        latent_diff / n as f64
    );
}

#[test]
fn an_emotion_track_switches_the_emotion_the_label_search_looks_for() {
    let text = "The ship was torn apart on the sharp reef. The wide road shimmered in the hot sun.";
    let mut t = text_target(text, Emotion::Happy);
    let half = t.duration() / 2.0;
    t.emotion = EmotionTrack::parse(&format!("0:happy,{half}:sad")).unwrap();
    // At the default weight of the emotion term.
    let c = facepem::synth::eq6::Weights::default().emotion;
    let s = synth(&t, &LabelCost { c });
    let mut wrong = 0;
    for (seg, &node) in t.segments.iter().zip(&s.path) {
        let want = if 0.5 * (seg.start + seg.end) < half {
            Emotion::Happy
        } else {
            Emotion::Sad
        };
        if db().label(node) != Some(want) {
            wrong += 1;
            // Only next to the switch may a join favour the other label.
            assert!(
                (seg.start - half).abs() < 0.6,
                "off the track at {:.2} s",
                seg.start
            );
        }
    }
    // Measured: 1 of 54 segments, beside the switch.
    eprintln!(
        "emotion track: {wrong} of {} segments off the track",
        s.path.len()
    );
    assert!(wrong <= 2, "{wrong} segments off the track");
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
                .find(|e| &e.id == id && e.emotion == Some(Emotion::Happy))?;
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
    // At the default key weight.
    let config = SynthConfig::default();
    let keyed = synthesize(
        db(),
        model(),
        &t,
        &FacePemCost { c: 2.0 },
        &config.check().unwrap(),
    )
    .unwrap();
    // The search takes a node that close to the key, and the blend shows it as recorded there.
    eprintln!(
        "key distance: {:.2} keyed, {:.2} free",
        dist(&keyed),
        dist(&free)
    );
    // Measured at the default weight: 6.93 against 20.59 (0.34).
    assert!(
        dist(&keyed) < 0.45 * dist(&free),
        "{} vs {}",
        dist(&keyed),
        dist(&free)
    );
}

#[test]
fn a_pov_window_outside_a_tenth_to_thirty_seconds_is_refused() {
    for (window_s, ok) in [
        (0.1, true),
        (30.0, true),
        (1.0, true),
        (0.099, false),
        (30.01, false),
        (f64::NAN, false),
    ] {
        let got = DbConfig { window_s }.check();
        assert_eq!(got.is_ok(), ok, "{window_s}: {got:?}");
        if let Err(e) = got {
            assert!(e.to_string().contains("window_s"), "{e}");
        }
    }
    let id = cache::identity(shared_corpus(), model(), DbConfig { window_s: 0.05 });
    let e = build(shared_corpus(), model(), id.unwrap(), &|_, _| {})
        .err()
        .expect("refused");
    assert!(e.to_string().contains("0.1 to 30 s"), "{e}");
}

#[test]
fn a_stale_or_damaged_database_is_detected_and_rebuilt() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.fpdb");
    let c = shared_corpus();
    let cfg = DbConfig::default();
    let open = |m: &FacePem| {
        cache::open_or_build(&path, c, m, cfg, false, &|_, _| {})
            .unwrap()
            .1
    };
    assert!(matches!(open(model()), Opened::Built(_)));
    assert!(
        std::fs::read(&path).unwrap() == cache::to_bytes(db()).unwrap(),
        "the file written in place is the database's bytes"
    );
    assert_eq!(open(model()), Opened::Cached);
    let loaded = cache::load(&path).unwrap();
    assert_eq!(loaded.nodes(), db().nodes(), "the file round-trips");
    assert_eq!(loaded.take_lrc(3), db().take_lrc(3));
    assert_eq!(face_frames(&loaded, 3), face_frames(db(), 3));
    assert_eq!(loaded.header.actors, db().header.actors);
    // Read in place, its join space that of the default velocity weight as
    // the database computes it; another weight's is computed.
    assert!(loaded.reads_in_place() && !db().reads_in_place());
    let tau = facepem::synth::eq6::Weights::default().velocity_s;
    let (stored, computed) = (loaded.join_space(tau), db().join_space(tau));
    assert!(stored.space == computed.space && stored.rows() == computed.rows());
    let (other, other_computed) = (loaded.join_space(2.0 * tau), db().join_space(2.0 * tau));
    assert!(other.space == other_computed.space && other.space != stored.space);
    assert!(
        !loaded.reads_in_place(),
        "the held join space is now computed"
    );
    // Cut short, lengthened, or its header unpadded, with its checksum made
    // to match: each refused for what it is.
    let good = cache::to_bytes(db()).unwrap();
    let first = good.iter().position(|&b| b == b'\n').unwrap() + 1;
    let second = first + good[first..].iter().position(|&b| b == b'\n').unwrap();
    let resum = |body: Vec<u8>| {
        let line = format!(
            "{} {} xxh3-{:016x}\n",
            facepem::synth::db::DB_FORMAT,
            facepem::synth::db::DB_VERSION,
            cache::body_checksum(&body)
        );
        cache::parse([line.into_bytes(), body].concat())
    };
    assert!(resum(good[first..].to_vec()).is_ok());
    let refusal = |body: Vec<u8>| resum(body).err().unwrap();
    assert!(refusal(good[first..good.len() - 6].to_vec()).contains("cut short"));
    assert!(refusal([&good[first..], &[0u8; 6][..]].concat()).contains("bytes after"));
    let unpadded = [&good[first..second], b" ", &good[second..]].concat();
    assert!(refusal(unpadded).contains("not padded"));
    // Its join space naming a successor past its nodes (a writer's bug the
    // checksum cannot see).
    let successors: Vec<u8> = stored
        .space
        .successor
        .iter()
        .flat_map(|r| r.to_le_bytes())
        .collect();
    let at = good
        .windows(successors.len())
        .position(|w| w == &successors[..])
        .expect("the successors in the file");
    let mut past = good[first..].to_vec();
    let k = at - first;
    past[k..k + 4].copy_from_slice(&(db().nodes().len() as u32 + 5).to_le_bytes());
    assert!(refusal(past).contains("join states do not match its nodes"));
    // A node ending past its take's frames.
    let n = &db().nodes()[0];
    let record: Vec<u8> = [n.take, n.start, n.end, n.contact.unwrap_or(0)]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let k = first
        + good[first..]
            .windows(16)
            .position(|w| w == &record[..])
            .expect("node 0's record");
    let mut long = good[first..].to_vec();
    let frames = db().header.takes[n.take as usize].frames as u32;
    long[k - first + 8..k - first + 12].copy_from_slice(&(frames + 10).to_le_bytes());
    assert!(refusal(long).contains("node 0 lies outside its take"));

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
    let (_, o) = cache::open_or_build(&path, c, &other, wider, false, &|_, _| {}).unwrap();
    assert!(
        matches!(o, Opened::Built(ref w) if w.contains("options")),
        "{o:?}"
    );
    // Truncated.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 7]).unwrap();
    let e = cache::load(&path).err().unwrap().to_string();
    assert!(e.contains("damaged"), "{e}");
    assert!(matches!(open(model()), Opened::Built(ref w) if w.contains("could not be read")));
    // Not a database at all.
    std::fs::write(&path, b"{\"format\": \"facepem-model\"}\n").unwrap();
    let e = cache::load(&path).err().unwrap().to_string();
    assert!(e.contains("not a facepem motion database"), "{e}");
    // Never overwritten unless told.
    let e = cache::open_or_build(&path, c, model(), cfg, false, &|_, _| {})
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("not a motion database; not overwriting"), "{e}");
    assert!(std::fs::read(&path).unwrap().starts_with(b"{\"format\""));
    // The corpus changed on disk.
    let copy = dir.path().join("corpus");
    copy_dir(&c.dir, &copy);
    let c2 = Corpus::load(&copy).unwrap();
    let (_, o) = cache::open_or_build(&path, &c2, model(), cfg, true, &|_, _| {}).unwrap();
    assert!(matches!(o, Opened::Built(_)));
    let (_, o) = cache::open_or_build(&path, &c2, model(), cfg, false, &|_, _| {}).unwrap();
    assert_eq!(o, Opened::Cached);
    let take = copy.join(&c2.manifest.takes[0].file);
    let f = std::fs::File::options().append(true).open(&take).unwrap();
    f.set_modified(std::time::SystemTime::now() + std::time::Duration::from_secs(5))
        .unwrap();
    let (_, o) = cache::open_or_build(&path, &c2, model(), cfg, false, &|_, _| {}).unwrap();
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
