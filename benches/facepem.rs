//! FacePEM (FacePEM+ features, the default): scoring throughput (frames per
//! second, 103 markers, one thread) and training time on the default corpus
//! including the grid searches.
//!
//! `cargo bench --bench facepem`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use facepem::corpus::{CorpusConfig, generate};
use facepem::metric::FacePem;
use facepem::metric::train::{TrainConfig, train};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let corpus = generate(&CorpusConfig::default(), &dir.path().join("c"), &|_, _| {}).unwrap();
    let ratings = corpus.ratings().unwrap();
    let model: FacePem = train(&corpus, &ratings, &TrainConfig::default()).unwrap().0;
    let entry = &corpus.manifest.takes[0];
    let take = model
        .normalise(&corpus.take(entry).unwrap(), &entry.id)
        .unwrap();
    let frames = take.n_frames() as u64;
    let neutral = model
        .neutral_face_of(&corpus.neutral(&entry.actor).unwrap().unwrap(), "neutral")
        .unwrap();

    let mut g = c.benchmark_group("facepem");
    g.throughput(Throughput::Elements(frames));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    g.bench_function("features_one_thread", |b| {
        one.install(|| b.iter(|| black_box(model.features_of(take.positions(), Some(&neutral)))))
    });
    g.bench_function("score_frames_one_thread", |b| {
        one.install(|| {
            b.iter(|| {
                black_box(
                    model
                        .score_frames(take.positions(), Some(&neutral))
                        .unwrap(),
                )
            })
        })
    });
    g.finish();

    let mut g = c.benchmark_group("facepem_training");
    g.sample_size(10);
    g.bench_function("train_default_corpus", |b| {
        b.iter(|| black_box(train(&corpus, &ratings, &TrainConfig::default()).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
