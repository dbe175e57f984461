//! The virtual-actor corpus behaves like the physiology it claims.

use facepem::corpus::articulation::{JAW, table};
use facepem::corpus::stats::{distance_track, measure};
use facepem::corpus::take_gen::{Capture, Intent, TakeRequest, generate_take};
use facepem::corpus::{Corpus, CorpusConfig, actor::Actor, generate, script};
use facepem::preprocess::{PreprocessConfig, fit_rigid, preprocess};
use facepem::take::{Emotion, Take};
use std::collections::BTreeMap;
use std::sync::OnceLock;

/// The default corpus and its takes, loaded once for this test binary.
fn corpus() -> &'static ((), Corpus, Vec<Take>) {
    static C: OnceLock<((), Corpus, Vec<Take>)> = OnceLock::new();
    C.get_or_init(|| {
        let c = crate::common::shared_corpus().clone();
        let takes = c
            .manifest
            .takes
            .iter()
            .map(|e| c.take(e).unwrap())
            .collect();
        ((), c, takes)
    })
}

fn segments<'a>(
    take: &'a Take,
    symbols: &'a [&str],
) -> impl Iterator<Item = (usize, usize, &'a str)> + 'a {
    let fps = take.fps();
    take.alignment
        .as_ref()
        .unwrap()
        .segments()
        .iter()
        .filter(move |s| symbols.contains(&s.phoneme.symbol()))
        .map(move |s| {
            (
                (s.start * fps).ceil() as usize,
                ((s.end * fps).floor() as usize).min(take.n_frames() - 1),
                s.phoneme.symbol(),
            )
        })
}

#[test]
fn lips_close_in_every_bilabial_and_open_in_open_vowels() {
    let (_, c, takes) = corpus();
    let (mut closures, mut opens) = (0, 0);
    for (e, take) in c.manifest.takes.iter().zip(takes) {
        let lips = distance_track(take, "ULIP_IN2", "LLIP_IN2");
        for (a, b, p) in segments(take, &["P", "B", "M"]) {
            let min = lips[a..=b]
                .iter()
                .flatten()
                .copied()
                .fold(f64::INFINITY, f64::min);
            if min.is_finite() {
                assert!(
                    min < 1.0,
                    "{}: {p} at frames {a}-{b}: lips {min:.2} mm apart",
                    e.id
                );
                closures += 1;
            }
        }
        for (a, b, p) in segments(take, &["AA", "AE", "AO", "AW", "AY"]) {
            let max = lips[a..=b].iter().flatten().copied().fold(0.0, f64::max);
            if b > a + 6 && max > 0.0 {
                assert!(
                    max > 3.0,
                    "{}: open vowel {p} at frames {a}-{b}: lips only {max:.2} mm apart",
                    e.id
                );
                opens += 1;
            }
        }
    }
    assert!(
        closures > 300 && opens > 300,
        "{closures} closures, {opens} open vowels checked"
    );
}

#[test]
fn jaw_opening_follows_vowel_openness() {
    let (_, _, takes) = corpus();
    let (mut xs, mut ys) = (vec![], vec![]);
    for take in takes {
        let jaw = distance_track(take, "MENTON", "NASION");
        let closed = jaw.iter().flatten().copied().fold(f64::INFINITY, f64::min);
        let vowels = [
            "AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER", "EY", "IH", "IY", "OW", "OY", "UH",
            "UW",
        ];
        for (a, b, p) in segments(take, &vowels) {
            let vals: Vec<f64> = jaw[a..=b].iter().flatten().map(|d| d - closed).collect();
            if !vals.is_empty() {
                xs.push(table()[facepem::phoneme::Phoneme::parse(p).unwrap().index()].value[JAW]);
                ys.push(vals.iter().sum::<f64>() / vals.len() as f64);
            }
        }
    }
    let r = pearson(&xs, &ys);
    assert!(
        r > 0.6,
        "correlation of jaw opening with vowel openness: {r:.3}"
    );
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let cov: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}

#[test]
fn emotions_shape_the_mouth_and_the_speed_of_articulation() {
    let (_, c, takes) = corpus();
    let mut by: BTreeMap<(String, String), BTreeMap<Emotion, f64>> = BTreeMap::new();
    let mut speed: BTreeMap<Emotion, Vec<f64>> = BTreeMap::new();
    for (e, take) in c.manifest.takes.iter().zip(takes) {
        let m = measure(take);
        by.entry((e.actor.clone(), e.sentence.clone()))
            .or_default()
            .insert(e.emotion.unwrap(), m.mouth_corner_spread_mm);
        speed
            .entry(e.emotion.unwrap())
            .or_default()
            .push(m.articulation_speed_mm_s);
    }
    for ((actor, sentence), spread) in &by {
        assert!(
            spread[&Emotion::Happy] > spread[&Emotion::Sad],
            "{actor} {sentence}: happy corners {:.1} mm, sad {:.1} mm",
            spread[&Emotion::Happy],
            spread[&Emotion::Sad]
        );
    }
    let mean = |e: Emotion| speed[&e].iter().sum::<f64>() / speed[&e].len() as f64;
    let (a, h, s) = (
        mean(Emotion::Angry),
        mean(Emotion::Happy),
        mean(Emotion::Sad),
    );
    assert!(
        a > h && h > s,
        "articulation speed angry {a:.1}, happy {h:.1}, sad {s:.1} mm/s"
    );
}

#[test]
fn viewers_recognise_emotions_as_crema_d_s_face_only_viewers_do() {
    let (_, c, _) = corpus();
    let clips: Vec<(String, Emotion, f64)> = c
        .manifest
        .takes
        .iter()
        .map(|e| {
            (
                e.id.clone(),
                e.emotion.unwrap(),
                c.latent(e).unwrap().intent.level,
            )
        })
        .collect();
    let ours = facepem::study::recognition(&c.ratings().unwrap(), &clips);
    let crema = facepem::study::CREMA_D_FACE;
    for (k, e) in Emotion::ALL.iter().enumerate() {
        for (l, level) in facepem::study::Level::ALL.iter().enumerate() {
            let (a, b) = (ours.by_level[k][l], crema.by_level[k][l]);
            assert!(
                (a - b).abs() <= 0.15,
                "{e} at {level:?}: recognised {:.0}%, CREMA-D face-only {:.0}%",
                100.0 * a,
                100.0 * b
            );
        }
    }
    // Not a copy of the intent: some takes are read as another emotion or none.
    assert!(ours.all.iter().any(|&r| r < 0.9), "{ours:?}");
}

#[test]
fn viewers_answer_what_the_motion_shows_not_what_was_meant() {
    // The same full-intensity intent, on a face that shows it and on one
    // whose expressions do not move (expressivity 0).
    let passage = &script::passages(2).unwrap()[1];
    let panel = facepem::corpus::raters::Panel::new(1, 30);
    let mut answers = Vec::new();
    for expressivity in [1.0, 0.0] {
        let mut actor = Actor::new(11, 2);
        actor.expressivity = expressivity;
        let req = TakeRequest {
            id: "t".into(),
            actor: &actor,
            passage,
            intent: Intent {
                emotion: Some(Emotion::Happy),
                level: 1.0,
                secondary: None,
            },
            capture: Capture {
                noise: true,
                dropouts: false,
            },
        };
        let g = generate_take(&req, &mut rand_chacha::ChaCha8Rng::seed_from_u64(3)).unwrap();
        let ratings = panel.rate("t", 0, g.visible);
        let votes = facepem::study::plurality(&ratings)["t"];
        answers.push((g.visible, votes));
    }
    assert_eq!(
        answers[0].1,
        Some(facepem::study::Perceived::Happy),
        "{answers:?}"
    );
    assert_eq!(
        answers[1].1,
        Some(facepem::study::Perceived::Na),
        "{answers:?}"
    );
    assert!(
        answers[1].0.to_array().iter().all(|x| x.abs() < 0.05),
        "nothing visible: {answers:?}"
    );
}

#[test]
fn every_actor_has_a_short_neutral_take_left_out_of_the_ratings() {
    let (_, c, _) = corpus();
    assert_eq!(c.manifest.neutral.len(), c.manifest.actors.len());
    let rated: std::collections::BTreeSet<String> =
        c.ratings().unwrap().into_iter().map(|r| r.clip).collect();
    for (a, n) in c.manifest.actors.iter().zip(&c.manifest.neutral) {
        assert_eq!(n.actor, a.id);
        assert!(!rated.contains(&n.id), "{} is rated", n.id);
        let take = c.neutral(&a.id).unwrap().expect("a neutral take");
        assert!(take.alignment.is_some());
        assert!(
            (1.5..6.0).contains(&take.duration()),
            "{:.1} s",
            take.duration()
        );
        let latent = c.dir.join(format!("latent/{}.json", n.id));
        let l: facepem::corpus::Latent =
            serde_json::from_slice(&std::fs::read(latent).unwrap()).unwrap();
        assert!(l.intent.emotion.is_none());
        assert!(
            l.happy
                .iter()
                .chain(&l.angry)
                .chain(&l.sad)
                .all(|&x| x == 0.0)
        );
    }
    assert!(c.neutral("nobody").unwrap().is_none());
}

#[test]
fn head_motion_is_there_and_preprocessing_removes_it() {
    let (_, g) = clean_takes()
        .into_iter()
        .find(|(e, _)| *e == Emotion::Angry)
        .unwrap();
    // One rigid transform cannot explain the raw take: the head moves.
    assert!(rigid_residual(&g.take, &g.head_fixed) > 1.0);
    assert!(measure(&g.take).head_rotation_deg > 1.0);
    let out = preprocess(
        vec![("t".into(), g.take.clone())],
        &PreprocessConfig::default(),
    )
    .unwrap();
    let rms = rigid_residual(&out[0].0, &g.head_fixed);
    assert!(
        rms < 0.01,
        "head motion left after preprocessing: {rms} mm RMS"
    );
}

use rand::SeedableRng;

/// RMS residual of the best single rigid transform from `a` onto `b` (all
/// frames, face and head markers; the neck is not rigid with the head).
fn rigid_residual(a: &Take, b: &Take) -> f64 {
    let keep: Vec<usize> = (0..a.n_markers())
        .filter(|&j| !a.labels()[j].starts_with("NECK"))
        .collect();
    let pts = |t: &Take| {
        (0..t.n_frames())
            .flat_map(|f| keep.iter().map(move |&j| (f, j)))
            .map(|(f, j)| t.point(f, j))
            .collect::<Vec<_>>()
    };
    let (pa, pb) = (pts(a), pts(b));
    let t = fit_rigid(&pa, &pb).unwrap();
    facepem::preprocess::rigid::rms_residual(&t, &pa, &pb)
}

#[test]
fn actors_differ_in_size_and_are_aligned_by_preprocessing() {
    let (_, c, _) = corpus();
    let pick = named_takes(|sentence| sentence == "s01");
    let sizes: Vec<f64> = c.manifest.actors.iter().map(|a| a.face_scale).collect();
    let spread = sizes.iter().cloned().fold(0.0, f64::max)
        / sizes.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(spread > 1.03, "actor face scales {sizes:?}");
    let out = preprocess(
        pick,
        &PreprocessConfig {
            reference_actor: Some("actor1".into()),
            ..Default::default()
        },
    )
    .unwrap();
    let a1 = &c.manifest.actors[0];
    for (_, r) in &out {
        let a = c.manifest.actors.iter().find(|a| a.id == r.actor).unwrap();
        // Horn's scale undoes the size difference (proportions and placement add a little).
        let want = a1.face_scale / a.face_scale;
        let got = r.alignment.transform.scale;
        assert!(
            (got / want - 1.0).abs() < 0.04,
            "{}: scale {got:.4}, face-size ratio {want:.4}",
            r.actor
        );
        // What remains is anatomy a similarity cannot change: ±5% proportions, placement.
        assert!(
            r.alignment.rms_residual_mm < 4.0,
            "{}: {} mm left after alignment",
            r.actor,
            r.alignment.rms_residual_mm
        );
    }
}

#[test]
fn same_seed_same_bytes_on_any_thread_count_and_new_seeds_differ() {
    let small = |seed| CorpusConfig {
        seed,
        actors: 2,
        sentences: 1,
        raters: 5,
        ..CorpusConfig::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    one.install(|| generate(&small(5), &dir.path().join("a"), &|_, _| {}).unwrap());
    generate(&small(5), &dir.path().join("b"), &|_, _| {}).unwrap();
    generate(&small(6), &dir.path().join("c"), &|_, _| {}).unwrap();
    let files = |d: &str| {
        let root = dir.path().join(d);
        let mut out = BTreeMap::new();
        for sub in ["", "takes", "latent"] {
            for f in std::fs::read_dir(root.join(sub))
                .unwrap()
                .flatten()
                .filter(|f| f.path().is_file())
            {
                out.insert(
                    format!("{sub}/{}", f.file_name().to_string_lossy()),
                    std::fs::read(f.path()).unwrap(),
                );
            }
        }
        out
    };
    let (a, b, c) = (files("a"), files("b"), files("c"));
    // 2 actors × 3 emotions × (C3D, TextGrid, latent), a neutral take each, manifest and ratings.
    assert_eq!(a.len(), 2 * 3 * 3 + 2 * 3 + 2);
    assert!(a == b, "same seed must give identical bytes");
    assert!(
        a.iter().filter(|(k, v)| c.get(*k) == Some(v)).count() == 0,
        "a new seed changes every file"
    );
    let (ma, mc) = (
        Corpus::load(&dir.path().join("a")).unwrap(),
        Corpus::load(&dir.path().join("c")).unwrap(),
    );
    assert_ne!(
        ma.manifest.actors[0].face_scale,
        mc.manifest.actors[0].face_scale
    );
}

#[test]
fn every_take_is_labelled_synthetic_and_carries_its_truth() {
    let (_, c, takes) = corpus();
    assert!(c.manifest.synthetic);
    for (e, take) in c.manifest.takes.iter().zip(takes) {
        assert!(take.meta.synthetic && take.meta.emotion == e.emotion);
        assert!(
            (6.0..=20.0).contains(&take.duration()),
            "{}: {:.1} s",
            e.id,
            take.duration()
        );
        let latent = c.latent(e).unwrap();
        let n = latent.happy.len();
        assert_eq!(n, take.n_frames());
        let own = latent.mean(e.emotion.unwrap(), 0..n);
        assert!(
            Emotion::ALL
                .iter()
                .all(|o| Some(*o) == e.emotion || latent.mean(*o, 0..n) < own)
        );
    }
}

#[test]
fn region_pca_of_the_corpus_keeps_95_percent_in_a_few_dimensions() {
    use facepem::layout::{MarkerLayout, Region};
    use facepem::regions::RegionPca;
    let pick = named_takes(|sentence| sentence <= "s02");
    let out = preprocess(pick, &PreprocessConfig::default()).unwrap();
    let layout = MarkerLayout::default_103();
    let mut dims = vec![];
    for region in Region::paper() {
        let frames = out
            .iter()
            .flat_map(|(t, _)| (0..t.n_frames()).map(move |f| t.frame(f)));
        let markers = layout.region_markers(&region);
        let pca = RegionPca::fit(region.clone(), markers.clone(), frames, 0.95).unwrap();
        // The total variance, computed here independently of the PCA.
        let coords: Vec<Vec<f64>> = out
            .iter()
            .flat_map(|(t, _)| (0..t.n_frames()).map(move |f| t.frame(f)))
            .map(|fr| {
                markers
                    .iter()
                    .flat_map(|&j| fr[3 * j..3 * j + 3].to_vec())
                    .collect()
            })
            .collect();
        let n = coords.len() as f64;
        let total: f64 = (0..coords[0].len())
            .map(|k| {
                let mean = coords.iter().map(|c| c[k]).sum::<f64>() / n;
                // The sample variance (n − 1), as a covariance estimate is.
                coords.iter().map(|c| (c[k] - mean).powi(2)).sum::<f64>() / (n - 1.0)
            })
            .sum();
        let kept: f64 = pca.variances.iter().sum();
        assert!(
            (pca.total_variance - total).abs() < 1e-6 * total,
            "{region:?}: {} vs {total}",
            pca.total_variance
        );
        assert!(kept / total > 0.95, "{region:?}: {:.4}", kept / total);
        // The fewest such: one component less would keep less than 95%.
        let fewer = kept - pca.variances.last().unwrap();
        assert!(
            fewer / total <= 0.95,
            "{region:?} keeps a component too many"
        );
        // Fewer than half the region's coordinates: the motion has structure.
        // Near-rigid regions (nose, forehead) are partly marker noise, which needs many.
        let full = 3 * layout.region_markers(&pca.region).len();
        assert!(
            2 * pca.dims() < full,
            "{}: {} of {full} dims",
            region.name(),
            pca.dims()
        );
        dims.push(pca.dims());
    }
    // Measured: forehead 13, eye 10, cheeks 7 and 7, mouth 7, nose 12 (the
    // near-rigid regions need more for their marker noise); ±2 each.
    let measured = [13, 10, 7, 7, 7, 12];
    for (d, m) in dims.iter().zip(measured) {
        assert!(
            d.abs_diff(m) <= 2,
            "region PCA dims {dims:?}, measured {measured:?}"
        );
    }
}

/// (id, take) of the corpus takes whose sentence passes `keep`.
fn named_takes(keep: impl Fn(&str) -> bool) -> Vec<(String, Take)> {
    let (_, c, takes) = corpus();
    c.manifest
        .takes
        .iter()
        .zip(takes)
        .filter(|(e, _)| keep(&e.sentence))
        .map(|(e, t)| (e.id.clone(), t.clone()))
        .collect()
}

/// One clean take per emotion at full level, with its head-fixed motion.
fn clean_takes() -> Vec<(Emotion, facepem::corpus::take_gen::GeneratedTake)> {
    let actor = Actor::new(11, 2);
    let passage = &script::passages(2).unwrap()[1];
    Emotion::ALL
        .into_iter()
        .map(|emotion| {
            let intent = Intent {
                emotion: Some(emotion),
                level: 1.0,
                secondary: None,
            };
            let req = TakeRequest {
                id: "t".into(),
                actor: &actor,
                passage,
                intent,
                capture: Capture {
                    noise: false,
                    dropouts: false,
                },
            };
            (
                emotion,
                generate_take(
                    &req,
                    &mut rand_chacha::ChaCha8Rng::seed_from_u64(emotion as u64),
                )
                .unwrap(),
            )
        })
        .collect()
}

#[test]
fn lips_part_when_a_bilabial_ends_and_the_jaw_stays_nearly_shut_in_it() {
    for (emotion, g) in clean_takes() {
        let take = &g.head_fixed;
        let lips = distance_track(take, "ULIP_IN2", "LLIP_IN2");
        let jaw = distance_track(take, "MENTON", "NASION");
        let rest = jaw.iter().flatten().copied().fold(f64::INFINITY, f64::min);
        let (mut delays, mut jaw_in) = (vec![], vec![]);
        for (a, b, _) in segments(take, &["P", "B", "M"]) {
            jaw_in.push(jaw[(a + b) / 2].unwrap() - rest);
            // Frames from the segment's end until the lips are 1.5 mm apart.
            if let Some(k) = (b..take.n_frames()).find(|&f| lips[f].unwrap() > 1.5) {
                delays.push((k - b) as f64 / take.fps());
            }
        }
        delays.sort_by(f64::total_cmp);
        jaw_in.sort_by(f64::total_cmp);
        let median = |v: &[f64]| v[v.len() / 2];
        assert!(
            median(&delays) < 0.035,
            "{emotion}: lips part {:.0} ms after the bilabial (median)",
            1000.0 * median(&delays)
        );
        assert!(
            median(&jaw_in) < 4.0,
            "{emotion}: jaw {:.1} mm open in bilabials (median)",
            median(&jaw_in)
        );
    }
}

#[test]
fn eyelids_never_cross() {
    for (emotion, g) in clean_takes() {
        let t = &g.head_fixed;
        for side in ["L", "R"] {
            let (up, lo) = (
                t.marker_index(&format!("LID_UP_{side}")).unwrap(),
                t.marker_index(&format!("LID_LO_{side}")).unwrap(),
            );
            let min = (0..t.n_frames())
                .map(|f| t.point(f, up)[1] - t.point(f, lo)[1])
                .fold(f64::INFINITY, f64::min);
            assert!(
                min >= 0.0,
                "{emotion} {side}: upper lid {min:.2} mm below the lower"
            );
        }
    }
}

#[test]
fn actors_come_back_whole_from_the_manifest() {
    let (_, c, _) = corpus();
    for (i, a) in c.manifest.actors.iter().enumerate() {
        assert_eq!(a, &Actor::new(c.manifest.seed.unwrap(), i));
    }
}

/// `study::CREMA_D_FACE`, recomputed from CREMA-D's face-only votes where
/// `../shared/data` is present (ODbL 1.0 / DbCL 1.0; never copied here).
#[test]
fn the_crema_d_figures_are_those_of_its_face_only_votes_unless_shared_data_is_missing() {
    let path = crate::common::shared_data("crema-d/tabulatedVotes.csv");
    if !path.is_file() {
        crate::common::skip(&format!("CREMA-D check: {} is absent", path.display()));
        return;
    }
    let mut rdr = csv::Reader::from_path(&path).unwrap();
    let head = rdr.headers().unwrap().clone();
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let (id, file) = (col(""), col("fileName"));
    let votes = ["H", "A", "S", "N", "D", "F"].map(col);
    let mut cells = [[(0usize, 0usize); 4]; 3];
    for r in rdr.records() {
        let r = r.unwrap();
        if !r[id].starts_with('2') {
            continue; // face-only rows
        }
        let parts: Vec<&str> = r[file].split('_').collect();
        let Some(e) = ["HAP", "ANG", "SAD"].iter().position(|x| *x == parts[2]) else {
            continue;
        };
        let v: Vec<usize> = votes.iter().map(|&c| r[c].parse().unwrap()).collect();
        // Neutral, disgust and fear pooled into N/A, the paper's fourth answer.
        let pooled = [v[0], v[1], v[2], v[3] + v[4] + v[5]];
        let max = *pooled.iter().max().unwrap();
        let hit = pooled[e] == max && pooled.iter().filter(|&&x| x == max).count() == 1;
        let level = ["LO", "MD", "HI"].iter().position(|x| *x == parts[3]);
        for slot in level.into_iter().chain([3]) {
            cells[e][slot].0 += 1;
            cells[e][slot].1 += usize::from(hit);
        }
    }
    let rate = |c: (usize, usize)| c.1 as f64 / c.0 as f64;
    let table = facepem::study::CREMA_D_FACE;
    for (e, row) in cells.iter().enumerate() {
        for (l, &cell) in row[..3].iter().enumerate() {
            assert!((rate(cell) - table.by_level[e][l]).abs() < 0.005, "{e} {l}");
        }
        assert!((rate(row[3]) - table.all[e]).abs() < 0.005, "{e} all");
    }
}
