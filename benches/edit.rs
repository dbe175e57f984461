//! Editing (Section 5.2): the live cue after an edit — the OMV and the
//! regression on a 10 s take (the corpus's longest, 11.3 s: 1 353 frames, 103 markers) with only the edited
//! region's LDS terms recomputed — against reading the whole take afresh, and
//! an `emotion` op (the search for the move that raises a POV component).
//! One thread: the editor uses no other.
//!
//! `cargo bench --bench edit`

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use facepem::corpus::{CorpusConfig, generate};
use facepem::edit::Editor;
use facepem::edit::ops::{Op, Propagate};
use facepem::emotion::Emotion;
use facepem::metric::FacePem;
use std::hint::black_box;
use std::sync::Arc;

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let corpus = generate(&CorpusConfig::default(), &dir.path().join("c"), &|_, _| {}).unwrap();
    let model = Arc::new(FacePem::shipped().unwrap());
    // The longest take: 11.3 s.
    let (entry, take) = corpus
        .manifest
        .takes
        .iter()
        .map(|e| (e, corpus.take(e).unwrap()))
        .max_by(|a, b| a.1.n_frames().cmp(&b.1.n_frames()))
        .unwrap();
    let neutral = corpus.neutral(&entry.actor).unwrap().unwrap();
    let mut editor = Editor::new(model.clone(), take.clone(), Some(&neutral), &entry.id).unwrap();
    assert!(take.duration() >= 10.0, "a 10 s take");
    let normalised = model.normalise(&take, &entry.id).unwrap();
    let face = model.neutral_face_of(&neutral, "neutral").unwrap();

    let mut g = c.benchmark_group("edit");
    let mut sign = 1.0;
    g.bench_function("cue_after_a_mouth_edit_10s", |b| {
        b.iter(|| {
            sign = -sign; // keeps the take where it was, edit after edit
            let op = Op::Weight {
                region: "mouth".into(),
                component: 0,
                delta: Some(sign),
                value: None,
                frame: 600,
                falloff: Some(0.3),
                propagate: Propagate::Falloff,
                frames: None,
                ease: None,
            };
            black_box(editor.apply(&op).unwrap().pov)
        })
    });
    g.bench_function("read_the_whole_take_afresh_10s", |b| {
        b.iter(|| {
            black_box(
                model
                    .score_frames(normalised.positions(), Some(&face))
                    .unwrap(),
            )
        })
    });
    g.sample_size(20);
    g.bench_function("emotion_op_happy_plus_1_10s", |b| {
        let op = Op::Emotion {
            emotion: Emotion::Happy,
            amount: 1.0,
            frames: None,
            ease: None,
        };
        b.iter_batched(
            || editor.clone(),
            |mut e| black_box(e.apply(&op).unwrap()),
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
