//! Synthesis (Section 5.1): the search alone for utterances of 2.5 to 20 s,
//! exact (the default) and a 48-candidate beam, on the default database and
//! on its takes repeated ten times, one thread (the database's join space is
//! built once, before, as a loaded database keeps it); a 10 s utterance searched, blended and written as C3D,
//! and the whole synthesis (search, blend, FacePEM score of the result);
//! writing a synthesised 10 s clip as CSV;
//! saving, loading and building the database.
//!
//! `cargo bench --bench synth`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use facepem::corpus::{CorpusConfig, generate};
use facepem::metric::FacePem;
use facepem::mocap::{TakeFormat, WriteOptions};
use facepem::phoneme::lexicon::{Lexicon, harvard_sentences};
use facepem::synth::cost::FacePemCost;
use facepem::synth::db::{DbConfig, DbHeader, MotionDb, build};
use facepem::synth::eq6::{Eq6, Weights};
use facepem::synth::target::{EmotionTrack, Target};
use facepem::synth::{CheckedSynthConfig, assemble, cache, face_markers, search_path, synthesize};
use facepem::take::Emotion;
use std::hint::black_box;

/// Unseen sentences (lists 4–6) until the utterance lasts `seconds`.
fn target(db: &MotionDb, seconds: f64) -> Target {
    let mut text = String::new();
    for s in harvard_sentences()
        .iter()
        .filter(|s| s.id.as_str() >= "H04")
    {
        text.push_str(&s.text);
        text.push(' ');
        let t = db.header.durations.target_from_text(
            &text,
            Lexicon::cmudict(),
            EmotionTrack::constant(Emotion::Sad),
        );
        if t.as_ref().is_ok_and(|t| t.duration() >= seconds) {
            return t.unwrap();
        }
    }
    panic!("not enough text for {seconds} s");
}

/// The database with every take repeated `times` times.
fn repeated(db: &MotionDb, times: usize) -> MotionDb {
    let h = &db.header;
    let mut header = DbHeader {
        takes: Vec::new(),
        nodes: Vec::new(),
        ..h.clone()
    };
    let (mut lrc, mut markers) = (Vec::new(), Vec::new());
    for r in 0..times {
        for (t, take) in h.takes.iter().enumerate() {
            let mut take = take.clone();
            take.id = format!("{}-copy{r}", take.id);
            header.takes.push(take);
            lrc.extend_from_slice(db.take_lrc(t as u32));
            markers.extend_from_slice(db.take_markers(t as u32));
        }
        header.nodes.extend(h.nodes.iter().map(|n| {
            let mut n = *n;
            n.take += (r * h.takes.len()) as u32;
            n
        }));
    }
    MotionDb::from_parts(header, lrc, markers).unwrap()
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let corpus = generate(&CorpusConfig::default(), &dir.path().join("c"), &|_, _| {}).unwrap();
    let model = FacePem::shipped().unwrap();
    let id = cache::identity(&corpus, &model, DbConfig::default()).unwrap();
    let db = build(&corpus, &model, id.clone(), &|_, _| {}).unwrap();
    let big = repeated(&db, 10);
    let config = CheckedSynthConfig::default();
    let ec = FacePemCost {
        c: config.weights.emotion,
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let face = face_markers(&model);

    let mut g = c.benchmark_group("synth_search_one_thread");
    let beam = Weights {
        max_candidates: Some(48),
        ..config.weights
    };
    for seconds in [2.5, 5.0, 10.0, 20.0] {
        let t = target(&db, seconds);
        for (name, d, w) in [
            ("exact_default_db", &db, config.weights),
            ("beam48_default_db", &db, beam),
            ("exact_db_x10_copies", &big, config.weights),
            ("beam48_db_x10_copies", &big, beam),
        ] {
            let eq6 = Eq6::new(d, &t, &ec, w, face);
            let s = search_path(&eq6).unwrap();
            eprintln!(
                "{name} {seconds} s: {} segments, cost {:.9}, {} pairs, {:.2}% of them evaluated in full",
                t.segments.len(),
                s.cost,
                s.report.pairs,
                100.0 * s.report.pairs_evaluated as f64 / s.report.pairs.max(1) as f64
            );
            g.bench_with_input(BenchmarkId::new(name, seconds), &t, |b, t| {
                one.install(|| {
                    b.iter(|| {
                        let eq6 = Eq6::new(d, t, &ec, w, face);
                        black_box(search_path(&eq6).unwrap())
                    })
                })
            });
        }
    }
    g.finish();

    let mut g = c.benchmark_group("synth_whole");
    let t = target(&db, 10.0);
    g.bench_function("search_blend_write_c3d_10s_one_thread", |b| {
        one.install(|| {
            b.iter(|| {
                let eq6 = Eq6::new(&db, &t, &ec, config.weights, face);
                let path = search_path(&eq6).unwrap().path;
                let (take, _) = assemble(&db, &model, &t.segments, &path, &[], &config).unwrap();
                let mut out = Vec::new();
                TakeFormat::C3d
                    .write(&take, "bench", &WriteOptions::default(), &mut out)
                    .unwrap();
                black_box(out)
            })
        })
    });
    // The clip as the whole command writes it: CSV of every marker, 0.001 mm.
    let clip = synthesize(&db, &model, &t, &ec, &config).unwrap().take;
    g.bench_function("write_csv_10s_one_thread", |b| {
        one.install(|| {
            b.iter(|| {
                let mut out = Vec::new();
                TakeFormat::Csv
                    .write(&clip, "bench", &WriteOptions::default(), &mut out)
                    .unwrap();
                black_box(out)
            })
        })
    });
    g.bench_function("synthesize_10s_one_thread", |b| {
        one.install(|| b.iter(|| black_box(synthesize(&db, &model, &t, &ec, &config).unwrap())))
    });
    g.bench_function("load_db_file", |b| {
        let path = dir.path().join("db.fpdb");
        cache::save(&db, &path).unwrap();
        b.iter(|| black_box(cache::load(&path).unwrap()))
    });
    g.sample_size(10);
    g.bench_function("save_db_file", |b| {
        let path = dir.path().join("saved.fpdb");
        b.iter(|| cache::save(&db, &path).unwrap())
    });
    g.bench_function("build_db_default_corpus", |b| {
        b.iter(|| black_box(build(&corpus, &model, id.clone(), &|_, _| {}).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
