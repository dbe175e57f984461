//! FacePEM (Section 4): built on the default corpus, it meets the issue's
//! bars, round-trips through its file, and reads emotion in new takes.

use crate::common::{facepem, path_str, shared_corpus, stderr, stdout};
use facepem::corpus::actor::Actor;
use facepem::corpus::script;
use facepem::corpus::take_gen::{Capture, Intent, TakeRequest, generate_take};
use facepem::metric::FacePem;
use facepem::metric::train::{TrainConfig, TrainReport, train};
use facepem::take::Emotion;
use rand::SeedableRng;
use std::sync::OnceLock;

fn trained() -> &'static (FacePem, TrainReport) {
    static M: OnceLock<(FacePem, TrainReport)> = OnceLock::new();
    M.get_or_init(|| {
        let c = shared_corpus();
        train(c, &c.ratings().unwrap(), &TrainConfig::default()).unwrap()
    })
}

#[test]
fn the_default_split_meets_the_papers_error_and_90_percent_accuracy() {
    let (_, r) = trained();
    assert_eq!(r.features, facepem::metric::features::Features::Plus);
    assert_eq!((r.split.train, r.split.test), (54, 18));
    // A few components per region, as the paper's 4, 8, 3, 3, 4, 5.
    assert!(
        r.regions.iter().all(|g| (2..=8).contains(&g.dims)),
        "{:?}",
        r.regions
    );
    let chosen = r.errors.of(r.chosen);
    // Measured 0.950 (the SVR); 10% margin. The paper's SVR: 1.337.
    assert!(
        chosen <= 1.05,
        "chosen {} error {chosen:.3} (measured 0.950)",
        r.chosen
    );
    // Chosen on the training takes, by cross-validation, not on the held-out ones.
    let cv = &r.cv_errors;
    let best = cv.linear.min(cv.pls).min(cv.rbf).min(cv.svr);
    assert_eq!(cv.of(r.chosen), best, "{cv:?}");
    // Measured 17 of 18 (94%).
    assert!(
        r.heldout_accuracy >= 0.9,
        "held-out accuracy {:.2}",
        r.heldout_accuracy
    );
    let both = &r.errors_by_closeness;
    assert!(
        both["log_likelihood"].svr.is_finite() && both["isotropic"].svr.is_finite(),
        "both closeness forms are reported"
    );
    assert!(
        r.neutral
            .values()
            .all(|n| *n == facepem::metric::train::NeutralSource::NeutralTake)
    );
}

#[test]
fn every_actor_is_read_when_held_out() {
    let c = shared_corpus();
    let folds =
        facepem::metric::train::leave_actor_out(c, &c.ratings().unwrap(), &TrainConfig::default())
            .unwrap();
    let acc: Vec<f64> = folds.iter().map(|f| f.accuracy).collect();
    let mean = acc.iter().sum::<f64>() / acc.len() as f64;
    eprintln!("leave-actor-out accuracy {acc:.2?}, mean {mean:.2}");
    assert!(mean >= 0.85 && acc.iter().all(|&a| a >= 0.75), "{acc:?}");
}

#[test]
fn the_shipped_model_reads_actors_it_has_never_seen_from_their_neutral_takes() {
    let dir = tempfile::tempdir().unwrap();
    let config = facepem::corpus::CorpusConfig {
        seed: 99,
        sentences: 2,
        ..Default::default()
    };
    let c = facepem::corpus::generate(&config, &dir.path().join("new"), &|_, _| {}).unwrap();
    let model = FacePem::shipped().unwrap();
    let (mut with, mut without) = (0, 0);
    for e in &c.manifest.takes {
        let take = c.take(e).unwrap();
        let neutral = c.neutral(&e.actor).unwrap().unwrap();
        with += usize::from(
            model
                .score_take(&take, Some(&neutral), &e.id)
                .unwrap()
                .emotion
                == e.emotion.unwrap(),
        );
        without += usize::from(
            model.score_take(&take, None, &e.id).unwrap().emotion == e.emotion.unwrap(),
        );
    }
    let n = c.manifest.takes.len() as f64;
    eprintln!(
        "new actors: {:.0}% read as intended with their neutral takes, {:.0}% without",
        100.0 * with as f64 / n,
        100.0 * without as f64 / n
    );
    assert!(with as f64 >= 0.85 * n, "{with} of {n}");
    assert!(
        without < with,
        "the neutral take is what makes the difference"
    );
}

#[test]
fn the_model_round_trips_through_its_file_with_identical_predictions() {
    let (model, _) = trained();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.json");
    std::fs::write(&path, model.to_json().unwrap()).unwrap();
    let back = FacePem::load(&path).unwrap();
    assert_eq!(&back, model);
    let c = shared_corpus();
    for e in c.manifest.takes.iter().take(3) {
        let take = c.take(e).unwrap();
        assert_eq!(
            model.score_take(&take, None, &e.id).unwrap(),
            back.score_take(&take, None, &e.id).unwrap()
        );
    }
}

/// A new take, at full intensity, of corpus actor `actor` reading a passage
/// the corpus never used. (Actors outside the corpus are not read reliably:
/// see `facepem train --split leave-actor-out`.)
fn fresh_take(actor: usize, emotion: Emotion) -> facepem::take::Take {
    let actor = Actor::new(1, actor);
    let passage = &script::passages(8).unwrap()[7];
    let req = TakeRequest {
        id: "fresh".into(),
        actor: &actor,
        passage,
        intent: Intent {
            emotion: Some(emotion),
            level: 1.0,
            secondary: None,
        },
        capture: Capture {
            noise: true,
            dropouts: true,
        },
    };
    generate_take(&req, &mut rand_chacha::ChaCha8Rng::seed_from_u64(5))
        .unwrap()
        .take
}

#[test]
fn new_takes_score_as_the_emotion_they_were_generated_with() {
    let (model, _) = trained();
    let mut misses = vec![];
    for actor in 0..4 {
        for emotion in Emotion::ALL {
            let neutral = shared_corpus()
                .neutral(&format!("actor{}", actor + 1))
                .unwrap();
            let s = model
                .score_take(&fresh_take(actor, emotion), neutral.as_ref(), "fresh")
                .unwrap();
            if s.emotion != emotion {
                misses.push(format!("actor{} {emotion} scored {:?}", actor + 1, s.pov));
            }
        }
    }
    assert!(
        misses.len() <= 1,
        "{} of 12 misread: {misses:?}",
        misses.len()
    );
}

#[test]
fn scoring_a_held_out_take_reproduces_its_training_path_prediction() {
    let (model, report) = trained();
    let c = shared_corpus();
    for h in report.heldout.iter().take(4) {
        let e = c.manifest.takes.iter().find(|e| e.id == h.take).unwrap();
        let neutral = c.neutral(&e.actor).unwrap();
        let s = model
            .score_take(&c.take(e).unwrap(), neutral.as_ref(), &e.id)
            .unwrap();
        for k in Emotion::ALL {
            assert!(
                (s.pov[k] - h.predicted[k]).abs() < 1e-9,
                "{}: score {:?} vs report {:?}",
                h.take,
                s.pov,
                h.predicted
            );
        }
    }
}

#[test]
fn closeness_is_finite_for_motions_from_a_tenth_of_a_second_to_a_minute() {
    let (model, _) = trained();
    let c = shared_corpus();
    let mut frames = Vec::new();
    for e in &c.manifest.takes {
        frames.extend_from_slice(
            model
                .normalise(&c.take(e).unwrap(), &e.id)
                .unwrap()
                .positions(),
        );
        if frames.len() >= 60 * 120 * 103 * 3 {
            break;
        }
    }
    for seconds in [0.1, 1.0, 10.0, 60.0] {
        let n = (seconds * 120.0) as usize * 103 * 3;
        let omv = model.features_of(&frames[..n], None).unwrap();
        assert!(omv.iter().all(|v| v.is_finite()), "{seconds} s: {omv:?}");
        assert!(
            model
                .score_frames(&frames[..n], None)
                .unwrap()
                .pov
                .to_array()
                .iter()
                .all(|v| v.is_finite())
        );
    }
}

#[test]
fn a_take_of_another_layout_is_refused_clearly() {
    let (model, _) = trained();
    let layout = facepem::layout::MarkerLayout::ibug_68();
    let take = facepem::take::Take::new(
        30.0,
        layout.names(),
        vec![1.0; 3 * 68 * 4],
        vec![true; 68 * 4],
    )
    .unwrap();
    let e = model
        .score_take(&take, None, "face68.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("face68.csv") && e.contains("facepem-103"), "{e}");
}

#[test]
fn the_shipped_model_is_what_the_documented_command_produces() {
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/facepem.json");
    let bytes = std::fs::read(&shipped).expect("models/facepem.json is shipped");
    let (model, _) = trained();
    assert!(
        bytes == model.to_json().unwrap(),
        "models/facepem.json is stale: regenerate it with `cargo run --release -- train --out models/facepem.json`"
    );
}

#[test]
fn score_command_reports_json() {
    let c = shared_corpus();
    let take = c.dir.join(&c.manifest.takes[0].file);
    let model = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/facepem.json");
    let o = facepem(&[
        "score",
        path_str(&take),
        "--model",
        path_str(&model),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let s = &v[0];
    for k in ["take", "pov", "emotion", "scale", "regions"] {
        assert!(s.get(k).is_some(), "score lacks {k}");
    }
    assert_eq!(s["regions"].as_object().unwrap().len(), 6);
    assert!(["happy", "angry", "sad"].contains(&s["emotion"].as_str().unwrap()));
}

#[test]
fn motion_based_segmentation_agrees_with_the_layout_regions() {
    let c = shared_corpus();
    let data = facepem::metric::train::prepare(c, Some(&c.ratings().unwrap())).unwrap();
    let all: Vec<usize> = (0..data.takes.len()).collect();
    let layout = facepem::layout::MarkerLayout::default_103();
    let (normalised, _, _) = facepem::metric::train::normalise_all(layout, &data, &all).unwrap();
    let in_memory = |threshold| {
        facepem::segment::segment(layout, &all, |i| Ok(&normalised[i]), threshold).unwrap()
    };
    let s = in_memory(0.3);
    // Read from the corpus's files a chunk at a time: the same sums, the same segments.
    let streamed = facepem::segment::segment_corpus(c, 0.3).unwrap();
    assert_eq!(
        serde_json::to_string(&streamed).unwrap(),
        serde_json::to_string(&s).unwrap()
    );
    assert!(
        s.rand_index > 0.7 && s.purity > 0.65,
        "Rand index {:.3}, purity {:.3}",
        s.rand_index,
        s.purity
    );
    let biggest = s.segments.iter().max_by_key(|g| g.markers.len()).unwrap();
    assert!(
        biggest.majority_region == "mouth" && biggest.markers.len() >= 20,
        "the jaw, lips and cheeks move together: {} markers, mostly {}",
        biggest.markers.len(),
        biggest.majority_region
    );
    // A looser threshold merges everything: the figure depends on it.
    assert!(in_memory(0.9).segments.len() < s.segments.len());
}

#[test]
fn fig8_is_written_as_three_svg_panels() {
    let (_, report) = trained();
    let dir = tempfile::tempdir().unwrap();
    let files = facepem::metric::plot::fig8(report, dir.path()).unwrap();
    assert_eq!(files.len(), 3);
    for f in files {
        let svg = std::fs::read_to_string(&f).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<polyline") && svg.contains("held-out take"),
            "{}",
            f.display()
        );
    }
}

#[test]
fn damaged_model_files_and_other_frame_rates_are_refused() {
    let (model, _) = trained();
    let dir = tempfile::tempdir().unwrap();
    // Under a valid checksum (a tool rewrote it): the shapes are still checked.
    let mut broken = model.clone();
    broken.lds[3].noise.pop();
    let path = dir.path().join("broken.json");
    std::fs::write(&path, broken.to_json().unwrap()).unwrap();
    let e = FacePem::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("broken.json") && e.contains("malformed model"),
        "{e}"
    );
    let take = shared_corpus()
        .take(&shared_corpus().manifest.takes[0])
        .unwrap();
    let slow = facepem::take::Take::new(
        30.0,
        take.labels().to_vec(),
        take.positions().to_vec(),
        take.validity().to_vec(),
    )
    .unwrap();
    let e = model
        .score_take(&slow, None, "slow.c3d")
        .unwrap_err()
        .to_string();
    assert!(e.contains("30 fps") && e.contains("120 fps"), "{e}");
}

/// The training promises checked from outside: the held-out takes do not
/// reach the reference face, the neutral faces (also where an actor has no
/// neutral take), the region PCA, the LDSs, the scaler or the regressor
/// (chosen by cross-validation on the training takes). A held-out take is
/// moved 3 mm and half its frames dropped; only its own held-out prediction
/// may change. The first run reads the takes from their files as each pass
/// needs them, the second from memory.
#[test]
fn a_held_out_take_changes_nothing_the_model_learns() {
    use facepem::metric::train::{holdout_split, prepare, train_on};
    let c = shared_corpus();
    let config = TrainConfig::default();
    let mut data = prepare(c, Some(&c.ratings().unwrap())).unwrap();
    let (train, test) = holdout_split(&data, &config);
    let layout = facepem::layout::MarkerLayout::builtin(&c.manifest.layout).unwrap();
    let source = ("test".to_string(), true);
    let i = test[0];
    // Its actor has no neutral take: the fallback (the mean of the actor's
    // takes) must use the training takes alone.
    data.neutral.remove(&data.actors[i].clone());
    let (before, r0) = train_on(layout, &source, &data, &train, &test, &config).unwrap();
    let t = data.takes.get(i).unwrap().into_owned();
    assert_eq!(t, c.take(&c.manifest.takes[i]).unwrap());
    let keep = t.n_frames() / 2;
    let moved: Vec<f64> = t.positions()[..keep * 3 * t.n_markers()]
        .chunks_exact(3)
        .flat_map(|p| [p[0] + 3.0, p[1], p[2]])
        .collect();
    let mut perturbed = facepem::take::Take::new(
        t.fps(),
        t.labels().to_vec(),
        moved,
        t.validity()[..keep * t.n_markers()].to_vec(),
    )
    .unwrap();
    perturbed.meta = t.meta.clone();
    perturbed.alignment = None;
    data.takes.loaded().unwrap()[i] = perturbed;
    let (after, r1) = train_on(layout, &source, &data, &train, &test, &config).unwrap();
    assert_eq!(before.reference_face, after.reference_face);
    assert_eq!(before.neutral_face, after.neutral_face);
    assert_eq!(before.regions, after.regions);
    assert_eq!(before.lds, after.lds);
    assert_eq!(before.statics, after.statics);
    assert_eq!(before.scaler, after.scaler);
    assert_eq!(before.regressor, after.regressor);
    assert_eq!(r0.chosen, r1.chosen);
    let cv = |r: &TrainReport| {
        [
            r.cv_errors.linear,
            r.cv_errors.pls,
            r.cv_errors.rbf,
            r.cv_errors.svr,
        ]
    };
    assert_eq!(cv(&r0), cv(&r1));
    // The perturbation is real: the take's own held-out reading moves.
    let p = |r: &TrainReport| {
        r.heldout
            .iter()
            .find(|h| h.take == data.ids[i])
            .unwrap()
            .predicted
    };
    assert_ne!(p(&r0), p(&r1));
}

#[test]
fn the_training_report_agrees_with_its_model_and_its_own_predictions() {
    use facepem::metric::regress::eq5_error;
    let (model, r) = trained();
    let c = shared_corpus();
    let rated: Vec<[f64; 3]> = r.heldout.iter().map(|h| h.rated.to_array()).collect();
    for name in ["linear", "pls", "rbf", "svr"] {
        let p: Vec<[f64; 3]> = r.heldout_by_regressor[name]
            .iter()
            .map(|p| p.to_array())
            .collect();
        assert_eq!(p.len(), rated.len());
        assert!(
            p.iter().flatten().all(|v| (0.0..=10.0).contains(v)),
            "{name}: clamped to the scale"
        );
        let e = eq5_error(&rated, &p);
        assert!(
            (r.errors.of(name) - e).abs() < 1e-12,
            "{name}: reported {} vs Eq. 5 {e}",
            r.errors.of(name)
        );
        assert_eq!(
            r.hyperparameters[name].cv_error,
            r.cv_errors.of(name),
            "{name}"
        );
    }
    assert_eq!(
        r.errors_by_closeness["log_likelihood"].svr, r.errors.svr,
        "the configured closeness is the report's"
    );
    assert_ne!(
        r.errors_by_closeness["isotropic"].svr, r.errors.svr,
        "the other closeness is fitted on its own"
    );
    // The chosen regressor is the model's, and its predictions are the report's.
    assert_eq!(model.regressor.name(), r.chosen);
    let chosen = &r.heldout_by_regressor[r.chosen];
    assert!(r.heldout.iter().zip(chosen).all(|(h, p)| h.predicted == *p));
    let hits = r
        .heldout
        .iter()
        .filter(|h| h.predicted.strongest().0 == h.rated.strongest().0)
        .count();
    assert_eq!(r.heldout_accuracy, hits as f64 / r.heldout.len() as f64);
    // Held-out takes: the split's, none of them trained on, their labels the corpus's.
    let p = &model.provenance;
    assert_eq!(
        (p.train_takes.len(), p.test_takes.len()),
        (r.split.train, r.split.test)
    );
    assert_eq!(
        p.train_takes.len() + p.test_takes.len(),
        c.manifest.takes.len()
    );
    assert!(p.test_takes.iter().all(|t| !p.train_takes.contains(t)));
    let ids: Vec<&String> = r.heldout.iter().map(|h| &h.take).collect();
    assert_eq!(ids, p.test_takes.iter().collect::<Vec<_>>());
    for h in &r.heldout {
        let e = c.manifest.takes.iter().find(|e| e.id == h.take).unwrap();
        assert_eq!(h.emotion, e.emotion, "{}", h.take);
    }
    // The region report is the model's PCA.
    assert_eq!(r.regions.len(), model.regions.len());
    for (g, pca) in r.regions.iter().zip(&model.regions) {
        assert_eq!(
            (g.name.as_str(), g.dims, g.variance),
            (pca.region.name(), pca.dims(), pca.retained())
        );
    }
    assert_eq!(
        model.lds.len(),
        3 * model.regions.len(),
        "one LDS per emotion and region"
    );
    for (k, l) in model.lds.iter().enumerate() {
        let pca = &model.regions[k % model.regions.len()];
        assert_eq!((l.dim, l.order, l.step), (pca.dims(), 2, 4), "LDS {k}");
    }
}

#[test]
fn training_settings_are_checked_at_their_bounds() {
    let ok = |f: &dyn Fn(&mut TrainConfig)| {
        let mut c = TrainConfig::default();
        f(&mut c);
        c.check().is_ok()
    };
    assert!(ok(&|_| ()));
    let folds = [1, 2, 20, 21].map(|k| ok(&move |c| c.cv_folds = k));
    let order = [0, 1, 5, 6].map(|k| ok(&move |c| c.order = k));
    let step = [0, 1, 30, 31].map(|k| ok(&move |c| c.step = k));
    assert_eq!([folds, order, step], [[false, true, true, false]; 3]);
    let variance = [0.5, 0.51, 0.999, 1.0, f64::NAN].map(|v| ok(&move |c| c.variance = v));
    assert_eq!(variance, [false, true, true, false, false]);
    let holdout = [0.0, 0.01, 0.89, 0.9, f64::NAN].map(|v| ok(&move |c| c.holdout = v));
    assert_eq!(holdout, [false, true, true, false, false]);
}

/// The per-marker mean over every present frame of `takes`, written out.
fn pooled_mean(takes: &[facepem::take::Take]) -> Vec<[f64; 3]> {
    let n = takes[0].n_markers();
    let mut sum = vec![[0.0; 3]; n];
    let mut count = vec![0.0; n];
    for t in takes {
        for (f, row) in t.positions().chunks_exact(3 * n).enumerate() {
            for (m, p) in row.chunks_exact(3).enumerate() {
                if t.validity()[f * n + m] {
                    (0..3).for_each(|c| sum[m][c] += p[c]);
                    count[m] += 1.0;
                }
            }
        }
    }
    sum.iter()
        .zip(&count)
        .map(|(s, &c)| s.map(|x| x / c))
        .collect()
}

#[test]
fn the_reference_face_is_the_mean_of_the_reference_actors_training_takes() {
    use facepem::metric::train::{holdout_split, normalise_all, prepare};
    use facepem::metric::{normalise_take, stabilise_take};
    let c = shared_corpus();
    let data = prepare(c, None).unwrap();
    let layout = facepem::layout::MarkerLayout::builtin(&c.manifest.layout).unwrap();
    let (train, test) = holdout_split(&data, &TrainConfig::default());
    // The documented rule, by hand: the actor's first training take,
    // stabilised, fixes the pose; the mean of its training takes aligned to
    // that pose is the reference face.
    let by_hand = |actor: &str, train: &[usize]| {
        let own: Vec<usize> = train
            .iter()
            .copied()
            .filter(|&i| data.actors[i] == actor)
            .collect();
        let first = stabilise_take(&data.takes.get(own[0]).unwrap(), layout, "first").unwrap();
        let pose = pooled_mean(std::slice::from_ref(&first));
        let aligned: Vec<_> = own
            .iter()
            .map(|&i| {
                normalise_take(&data.takes.get(i).unwrap(), layout, &pose, &data.ids[i]).unwrap()
            })
            .collect();
        pooled_mean(&aligned)
    };
    let close = |a: &[[f64; 3]], b: &[[f64; 3]]| {
        a.len() == b.len()
            && a.iter()
                .flatten()
                .zip(b.iter().flatten())
                .all(|(x, y)| (x - y).abs() < 1e-9)
    };
    let (takes, reference, actor) = normalise_all(layout, &data, &train).unwrap();
    assert_eq!(actor, data.reference_actor);
    let expected = by_hand(&data.reference_actor, &train);
    assert!(close(&reference, &expected));
    // Every take, held-out ones included, is normalised onto that face.
    for i in [train[0], test[0]] {
        let t =
            normalise_take(&data.takes.get(i).unwrap(), layout, &expected, &data.ids[i]).unwrap();
        assert_eq!(takes[i].validity(), t.validity());
        let (a, b) = (takes[i].positions(), t.positions());
        assert!(!a.is_empty() && a.len() == b.len());
        assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9));
    }
    // The data tells the rule apart from the mean of the other actors' takes.
    let others: Vec<usize> = train
        .iter()
        .copied()
        .filter(|&i| data.actors[i] != data.reference_actor)
        .collect();
    let other = data.actors[others[0]].clone();
    assert!(!close(&expected, &by_hand(&other, &train)));
    // With the reference actor held out, the first training take's actor
    // stands in.
    let (_, reference, actor) = normalise_all(layout, &data, &others).unwrap();
    assert_eq!(actor, other);
    assert!(close(&reference, &by_hand(&other, &others)));
}

/// FacePEM+ reads each take against its actor's neutral face, moved onto the
/// reference actor's: the mouth's PCA mean is the mean of
/// `x − neutral(actor) + neutral(reference)` over the training frames,
/// computed here by hand from the normalised takes.
#[test]
fn facepem_plus_fits_its_regions_on_motion_moved_onto_the_reference_neutral_face() {
    use facepem::metric::normalise_take;
    use facepem::metric::train::{holdout_split, normalise_all, prepare, train_on};
    let c = shared_corpus();
    let data = prepare(c, Some(&c.ratings().unwrap())).unwrap();
    let layout = facepem::layout::MarkerLayout::builtin(&c.manifest.layout).unwrap();
    let config = TrainConfig::default();
    assert_eq!(config.features, facepem::metric::features::Features::Plus);
    let (train, test) = holdout_split(&data, &config);
    let source = ("test".to_string(), true);
    let (model, _) = train_on(layout, &source, &data, &train, &test, &config).unwrap();
    let (takes, reference, _) = normalise_all(layout, &data, &train).unwrap();
    let neutral = |a: &str| {
        let t = normalise_take(&data.neutral[a], layout, &reference, a).unwrap();
        pooled_mean(std::slice::from_ref(&t))
    };
    let onto = neutral(&data.reference_actor);
    let faces: std::collections::BTreeMap<&String, Vec<[f64; 3]>> =
        data.actors.iter().map(|a| (a, neutral(a))).collect();
    let mouth = model
        .regions
        .iter()
        .find(|r| r.region.name() == "mouth")
        .unwrap();
    let mean = |moved: bool| {
        let mut sum = vec![0.0; mouth.mean.len()];
        let mut n = 0.0;
        for &i in &train {
            let face = &faces[&data.actors[i]];
            for f in 0..takes[i].n_frames() {
                for (k, &j) in mouth.markers.iter().enumerate() {
                    let p = takes[i].point(f, j);
                    for a in 0..3 {
                        let shift = if moved { onto[j][a] - face[j][a] } else { 0.0 };
                        sum[3 * k + a] += p[a] + shift;
                    }
                }
                n += 1.0;
            }
        }
        sum.iter().map(|s| s / n).collect::<Vec<f64>>()
    };
    let gap = |a: &[f64]| {
        a.iter()
            .zip(&mouth.mean)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    assert!(gap(&mean(true)) < 1e-9, "{}", gap(&mean(true)));
    // The move matters on this corpus: the actors' mouths differ at rest.
    assert!(gap(&mean(false)) > 0.1, "{}", gap(&mean(false)));
}

#[test]
fn without_a_model_named_the_shipped_one_reads_its_layout_and_a_basis_an_unrated_corpus() {
    use facepem::metric::train::{ModelChoice, fit_basis, model_for};
    let c = shared_corpus();
    let (model, choice) = model_for(c).unwrap();
    assert_eq!(choice, ModelChoice::Shipped);
    assert!(model.to_json().unwrap() == FacePem::shipped().unwrap().to_json().unwrap());
    // Another layout, rated: the shipped model cannot read it.
    let mut other = facepem::corpus::Corpus {
        dir: c.dir.clone(),
        manifest: c.manifest.clone(),
    };
    other.manifest.layout = "ibug-68".into();
    let e = model_for(&other).unwrap_err().to_string();
    assert!(
        e.contains("'ibug-68'") && e.contains("train a model"),
        "{e}"
    );
    // No ratings: a motion basis fitted on the corpus.
    other.manifest.layout = c.manifest.layout.clone();
    other.manifest.ratings = None;
    let (model, choice) = model_for(&other).unwrap();
    assert_eq!(choice, ModelChoice::Basis);
    let basis = fit_basis(&other, &TrainConfig::default()).unwrap();
    assert!(model.to_json().unwrap() == basis.to_json().unwrap());
}

#[test]
fn an_actor_without_a_neutral_take_is_read_against_its_training_takes_or_all_when_held_out() {
    use facepem::metric::train::{NeutralSource, prepare, train_on};
    let c = shared_corpus();
    let mut data = prepare(c, Some(&c.ratings().unwrap())).unwrap();
    let layout = facepem::layout::MarkerLayout::builtin(&c.manifest.layout).unwrap();
    let actor = data.actors.last().unwrap().clone();
    assert_ne!(actor, data.reference_actor);
    data.neutral.remove(&actor);
    let (train, test): (Vec<usize>, Vec<usize>) =
        (0..data.takes.len()).partition(|&i| data.actors[i] != actor);
    let source = ("test".to_string(), true);
    let config = TrainConfig::default();
    let neutral = |train: &[usize], test: &[usize]| {
        let (_, report) = train_on(layout, &source, &data, train, test, &config).unwrap();
        (
            report.neutral[&actor].clone(),
            report.neutral[&data.reference_actor].clone(),
        )
    };
    // Held out entirely: all of its takes stand in.
    assert_eq!(
        neutral(&train, &test),
        (
            NeutralSource::MeanOfTakes(test.len()),
            NeutralSource::NeutralTake
        )
    );
    // One take of it in training: that take alone.
    let train_one: Vec<usize> = train.iter().copied().chain([test[0]]).collect();
    assert_eq!(
        neutral(&train_one, &test[1..]).0,
        NeutralSource::MeanOfTakes(1)
    );
}

#[test]
fn the_lowest_error_wins_and_ties_go_to_the_svr_then_rbf_then_pls() {
    use facepem::metric::train::Errors;
    let lowest = |[linear, pls, rbf, svr]: [f64; 4]| {
        Errors {
            linear,
            pls,
            rbf,
            svr,
        }
        .lowest()
    };
    assert_eq!(lowest([1.0; 4]), 3);
    assert_eq!(lowest([1.0, 1.0, 1.0, 2.0]), 2);
    assert_eq!(lowest([1.0, 1.0, 2.0, 2.0]), 1);
    assert_eq!(lowest([0.5, 1.0, 1.0, 1.0]), 0);
    assert_eq!(lowest([2.0, 1.0, 3.0, 1.5]), 1);
    assert_eq!(lowest([2.0, 3.0, 1.0, 1.5]), 2);
}
