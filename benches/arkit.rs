//! ARKit curves (issue 12): the whole solve of a recorded take — head-motion
//! removal, the neutral read in the basis's frame, the bounded least squares
//! of every frame — in frames per second. A corpus take of 8.2 s at 120 Hz
//! (raw: head motion, noise, its gaps filled) against its actor's neutral take.
//!
//! `cargo bench --bench arkit`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use facepem::arkit::{self, ArkitOptions, Basis, Neutral};
use facepem::corpus::{CorpusConfig, generate};

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let corpus = generate(&CorpusConfig::default(), &dir.path().join("c"), &|_, _| {}).unwrap();
    let fill = |mut t: facepem::Take, id: &str| {
        facepem::preprocess::fill_gaps(&mut t, &Default::default(), id).unwrap();
        t
    };
    let e = corpus
        .manifest
        .takes
        .iter()
        .find(|t| t.id == "actor1-s02-happy")
        .unwrap();
    let take = fill(corpus.take(e).unwrap(), &e.id);
    let neutral_take = fill(corpus.neutral("actor1").unwrap().unwrap(), "actor1-neutral");
    let basis = Basis::shipped();
    let neutral = arkit::neutral_for(&take, &neutral_take, basis).unwrap();
    let opts = ArkitOptions {
        basis,
        smoothness: arkit::SMOOTHNESS,
        neutral: Neutral::AtRest(&neutral),
    };
    let mut g = c.benchmark_group("arkit");
    g.throughput(Throughput::Elements(take.n_frames() as u64));
    g.sample_size(20);
    g.bench_function("curves_of_a_take", |b| {
        b.iter(|| arkit::curves(&take, &opts).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
