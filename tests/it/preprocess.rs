//! Section 3 preprocessing against known answers.

use facepem::preprocess::{
    GapFill, GapPolicy, PreprocessConfig, Similarity, fill_gaps, fit_horn, fit_rigid, preprocess,
};
use facepem::sample::{SampleSpec, sample_take};
use facepem::take::Take;
use nalgebra::{Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_rigid(rng: &mut ChaCha8Rng, max_deg: f64, max_mm: f64) -> Similarity {
    let a = max_deg.to_radians();
    let mut r = || rng.random_range(-1.0..1.0);
    let rot = Rotation3::from_euler_angles(a * r(), a * r(), a * r());
    let t = Vector3::new(max_mm * r(), max_mm * r(), max_mm * r());
    Similarity {
        scale: 1.0,
        rotation: *rot.matrix(),
        translation: t,
    }
}

fn transformed(take: &Take, per_frame: impl Fn(usize) -> Similarity) -> Take {
    let mut t = take.clone();
    t.map_points(|f, p| per_frame(f).apply(p));
    t
}

fn rms_diff(a: &Take, b: &Take) -> f64 {
    let ss: f64 = a
        .positions()
        .iter()
        .zip(b.positions())
        .map(|(x, y)| (x - y).powi(2))
        .sum();
    (ss / (a.positions().len() / 3) as f64).sqrt()
}

/// A talking face without head motion, noise or gaps.
fn clean_face(seed: u64, seconds: f64) -> Take {
    let spec = SampleSpec {
        seed,
        seconds,
        head_rotation_deg: 0.0,
        head_translation_mm: 0.0,
        ..SampleSpec::default()
    };
    sample_take(&spec).head_fixed
}

#[test]
fn random_rigid_head_motion_is_removed_below_a_hundredth_of_a_mm() {
    let face = clean_face(3, 1.0);
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let motions: Vec<Similarity> = (0..face.n_frames())
        .map(|_| random_rigid(&mut rng, 25.0, 80.0))
        .collect();
    let moved = transformed(&face, |f| motions[f]);
    let out = preprocess(vec![("t".into(), moved)], &PreprocessConfig::default()).unwrap();
    // Every frame is mapped onto the head pose of frame 0.
    let expected = transformed(&face, |_| motions[0]);
    let rms = rms_diff(&out[0].0, &expected);
    assert!(rms < 0.01, "rms {rms} mm");
    assert!(out[0].1.head_motion.rotation_max_deg > 10.0);
}

#[test]
fn an_actor_scaled_rotated_and_translated_is_aligned_back() {
    let face = clean_face(5, 0.5);
    let applied = Similarity {
        scale: 1.137,
        rotation: *Rotation3::from_euler_angles(0.3, -0.2, 0.5).matrix(),
        translation: Vector3::new(40.0, -25.0, 12.5),
    };
    let mut a = face.clone();
    a.meta.actor = Some("ref".into());
    let mut b = transformed(&face, |_| applied);
    b.meta.actor = Some("other".into());
    let config = PreprocessConfig {
        reference_actor: Some("ref".into()),
        ..PreprocessConfig::default()
    };
    let out = preprocess(vec![("b".into(), b), ("a".into(), a)], &config).unwrap();
    let got = &out[0].1.alignment.transform;
    let want = applied.inverse();
    assert!(
        (got.scale - want.scale).abs() < 1e-6,
        "scale {} vs {}",
        got.scale,
        want.scale
    );
    for i in 0..3 {
        assert!((got.translation[i] - want.translation[i]).abs() < 1e-6);
        for j in 0..3 {
            assert!((got.rotation[i][j] - want.rotation[(i, j)]).abs() < 1e-6);
        }
    }
    assert!(
        rms_diff(&out[0].0, &out[1].0) < 1e-6,
        "aligned actor should coincide with the reference"
    );
    assert_eq!(
        out[1].1.alignment.transform.scale, 1.0,
        "the reference actor is left as is"
    );
}

#[test]
fn kabsch_never_returns_a_reflection_and_horn_recovers_scale() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let src: Vec<[f64; 3]> = (0..10)
        .map(|_| [0, 1, 2].map(|_| rng.random_range(-50.0..50.0)))
        .collect();
    let mirrored: Vec<[f64; 3]> = src.iter().map(|p| [-p[0], p[1], p[2]]).collect();
    let t = fit_rigid(&src, &mirrored).unwrap();
    assert!((t.rotation.determinant() - 1.0).abs() < 1e-12);
    let s = random_rigid(&mut rng, 90.0, 100.0);
    let s = Similarity { scale: 0.77, ..s };
    let dst: Vec<[f64; 3]> = src.iter().map(|p| s.apply(*p)).collect();
    let h = fit_horn(&src, &dst).unwrap();
    assert!((h.scale - 0.77).abs() < 1e-12 && (h.rotation - s.rotation).norm() < 1e-12);
    assert!(
        fit_rigid(
            &[[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            &[[0.0; 3]; 3]
        )
        .is_none(),
        "collinear points"
    );
}

#[test]
fn short_gaps_are_filled_smoothly_and_long_ones_refused() {
    let face = clean_face(8, 1.0);
    let j = face.marker_index("LLIP_IN2").unwrap();
    let mut gappy = face.clone();
    (40..50).for_each(|f| gappy.clear_point(f, j));
    let gaps = fill_gaps(&mut gappy, &GapPolicy::default(), "t").unwrap();
    assert_eq!(gaps.len(), 1);
    assert_eq!(
        (gaps[0].start, gaps[0].end, gaps[0].fill),
        (40, 50, GapFill::Cubic)
    );
    let err = (40..50)
        .map(|f| {
            (0..3)
                .map(|k| (gappy.point(f, j)[k] - face.point(f, j)[k]).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(
        err < 0.3,
        "cubic fill error {err} mm on a jaw-driven lip marker"
    );

    let mut long = face.clone();
    (10..60).for_each(|f| long.clear_point(f, j));
    let e = fill_gaps(&mut long.clone(), &GapPolicy::default(), "t.c3d")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("t.c3d") && e.contains("LLIP_IN2") && e.contains("frames 11–60"),
        "{e}"
    );
    let allow = GapPolicy {
        allow_long: true,
        ..GapPolicy::default()
    };
    let gaps = fill_gaps(&mut long, &allow, "t").unwrap();
    assert_eq!(gaps[0].fill, GapFill::Left);
    assert!(!long.is_valid(30, j));
}

#[test]
fn head_motion_in_the_sample_is_real_and_preprocessing_is_deterministic() {
    let spec = SampleSpec {
        noise_mm: 0.2,
        dropouts: 5,
        ..SampleSpec::default()
    };
    let s = sample_take(&spec);
    let run = || {
        preprocess(
            vec![("s".into(), s.take.clone())],
            &PreprocessConfig::default(),
        )
        .unwrap()
    };
    let (a, b) = (run(), run());
    assert_eq!(a[0].0, b[0].0);
    let r = &a[0].1;
    assert!(r.head_motion.rotation_max_deg > 2.0 && r.head_motion.translation_max_mm > 2.0);
    assert!(r.head_motion.head_residual_rms_mm < 1.0);
    assert!((1..=5).contains(&r.gaps.len()), "{} gaps", r.gaps.len());
}

#[test]
fn the_gap_limit_counts_frames_exactly() {
    let face = clean_face(2, 1.0);
    let j = face.marker_index("NOSE_TIP").unwrap();
    let mut t = Take::new(
        100.0,
        face.labels().to_vec(),
        face.positions().to_vec(),
        face.validity().to_vec(),
    )
    .unwrap();
    (30..59).for_each(|f| t.clear_point(f, j)); // 29 frames = 0.29 s at 100 fps
    let policy = GapPolicy {
        max_gap_s: 0.29,
        allow_long: false,
    };
    assert_eq!(fill_gaps(&mut t, &policy, "t").unwrap().len(), 1);
}

/// A take is bound to the closest built-in layout only when it has more
/// than half of that layout's markers; then the error names the missing
/// ones. At exactly half (34 of ibug-68's 68), no layout is guessed.
#[test]
fn a_layout_is_guessed_only_from_more_than_half_of_its_markers() {
    let layout = facepem::layout::MarkerLayout::builtin("ibug-68").unwrap();
    let names = layout.names();
    assert_eq!(names.len(), 68);
    let take_of = |k: usize| {
        let labels: Vec<String> = names[..k].to_vec();
        let positions: Vec<f64> = (0..2 * k * 3).map(|i| i as f64).collect();
        Take::new(120.0, labels, positions, vec![true; 2 * k]).unwrap()
    };
    let message = |k: usize| {
        preprocess(vec![("t".into(), take_of(k))], &PreprocessConfig::default())
            .unwrap_err()
            .to_string()
    };
    let half = message(34);
    assert!(half.contains("match no built-in layout"), "{half}");
    let more = message(35);
    assert!(
        more.contains("33 marker(s) of layout 'ibug-68' are missing"),
        "{more}"
    );
}

/// A reference face from elsewhere (`reference_face_of` a normalised take)
/// aligns an actor onto that take's face; one with too few markers is
/// refused.
#[test]
fn an_actor_is_aligned_onto_a_reference_face_from_another_take() {
    let face = clean_face(5, 0.5);
    let applied = Similarity {
        scale: 0.91,
        rotation: *Rotation3::from_euler_angles(-0.2, 0.4, 0.1).matrix(),
        translation: Vector3::new(-30.0, 15.0, 60.0),
    };
    let mut moved = transformed(&face, |_| applied);
    moved.meta.actor = Some("other".into());
    let layout = facepem::layout::MarkerLayout::detect(face.labels()).expect("a built-in layout");
    let reference = facepem::preprocess::reference_face_of(&face, layout, "ref").unwrap();
    assert_eq!(reference.len(), layout.len());
    let config = PreprocessConfig {
        reference_face: Some(reference.clone()),
        ..PreprocessConfig::default()
    };
    let out = preprocess(vec![("b".into(), moved.clone())], &config).unwrap();
    let rms = rms_diff(&out[0].0, &face);
    assert!(rms < 1e-6, "aligned onto the reference take: rms {rms} mm");
    let got = &out[0].1.alignment.transform;
    assert!(
        (got.scale - 1.0 / applied.scale).abs() < 1e-6,
        "scale {}",
        got.scale
    );
    let short = PreprocessConfig {
        reference_face: Some(reference[..10].to_vec()),
        ..PreprocessConfig::default()
    };
    let e = preprocess(vec![("b".into(), moved)], &short)
        .unwrap_err()
        .to_string();
    assert!(e.contains("fewer markers than the layout"), "{e}");
}
