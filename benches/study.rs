//! The user-study kit (Section 5.3): the export of the paper's study — 30
//! clips (20 synthesised with the two emotion costs, 10 edited with and
//! without the cue), 20 participants (`tests/data/paper-study/plan.json`) —
//! on every core, the database already built.
//!
//! `cargo bench --bench study`

use criterion::{Criterion, criterion_group, criterion_main};
use facepem::corpus::{CorpusConfig, generate};
use facepem::metric::FacePem;
use facepem::study::export::{Makers, export};
use facepem::study::plan::Plan;
use facepem::synth::cache;
use facepem::synth::db::{DbConfig, build};
use facepem::synth::job::Synthesizer;
use std::sync::Arc;

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let corpus = generate(&CorpusConfig::default(), &dir.path().join("c"), &|_, _| {}).unwrap();
    let model = FacePem::shipped().unwrap();
    let id = cache::identity(&corpus, &model, DbConfig::default()).unwrap();
    let db = build(&corpus, &model, id, &|_, _| {}).unwrap();
    let synth = Synthesizer {
        db: &db,
        model: &model,
        config: Default::default(),
        alignment: Default::default(),
    };
    let makers = Makers {
        synth: Some(&synth),
        model: Arc::new(model.clone()),
    };
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/paper-study/plan.json");
    let mut plan = Plan::load(&path).unwrap();
    plan.resolve_corpus(&corpus).unwrap();
    assert_eq!(plan.clips().len(), 30);

    let mut g = c.benchmark_group("study");
    g.sample_size(10);
    let mut n = 0;
    g.bench_function("export_the_papers_study_30_clips_20_participants", |b| {
        b.iter(|| {
            n += 1;
            let out = dir.path().join(format!("study{n}"));
            export(&plan, &makers, &out, &Default::default(), &|_, _| {}).unwrap();
            std::fs::remove_dir_all(&out).unwrap();
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
