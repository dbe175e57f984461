//! The analysis of a study (Section 5.3, Fig. 11): the one-way ANOVA against
//! an independent implementation (scipy's `f_oneway`), Eq. 1 and the
//! per-response scores against a hand computation, and the command.

use crate::common::{facepem, path_str, stderr, stdout, write};
use facepem::study::analysis::{KeyClip, StudyKey, analyze};
use facepem::study::anova::one_way;
use facepem::study::{Perceived, Rating};
use rand::{RngExt, SeedableRng};
use std::process::Command;

#[test]
fn anova_matches_scipy_f_oneway_unless_python_is_missing() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    // Equal and unequal group sizes, 2 to 4 groups, small and large effects,
    // whole-number scores as a study gives them and continuous ones.
    let mut cases: Vec<Vec<Vec<f64>>> = Vec::new();
    for case in 0..12 {
        let k = 2 + case % 3;
        let groups = (0..k)
            .map(|g| {
                let n = 4 + rng.random_range(0..30);
                let shift = (case % 4) as f64 * 0.6 * g as f64;
                (0..n)
                    .map(|_| {
                        let x: f64 = rng.random::<f64>() * 6.0 + shift;
                        if case % 2 == 0 { x.round() } else { x }
                    })
                    .collect()
            })
            .collect();
        cases.push(groups);
    }
    let script = format!(
        "import json\nfrom scipy.stats import f_oneway\ncases = json.loads('{}')\nprint(json.dumps([[float(r.statistic), float(r.pvalue)] for r in (f_oneway(*c) for c in cases)]))",
        serde_json::to_string(&cases).unwrap()
    );
    let out = match Command::new("python3").arg("-c").arg(&script).output() {
        Ok(o) => o,
        Err(_) => return crate::common::skip("anova vs scipy: python3 is not installed"),
    };
    assert!(
        out.status.success(),
        "scipy: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let want: Vec<[f64; 2]> = serde_json::from_slice(&out.stdout).unwrap();
    for (c, [f, p]) in cases.iter().zip(want) {
        let groups: Vec<&[f64]> = c.iter().map(|g| g.as_slice()).collect();
        let a = one_way(&groups).unwrap();
        assert!(
            (a.f - f).abs() <= 1e-9 * f.max(1.0),
            "F {} vs scipy {f}",
            a.f
        );
        assert!((a.p - p).abs() <= 1e-9, "p {} vs scipy {p}", a.p);
        let n: usize = c.iter().map(|g| g.len()).sum();
        assert_eq!(a.df, [c.len() - 1, n - c.len()]);
    }
}

fn clip(id: &str, condition: &str, emotion: facepem::emotion::Emotion) -> KeyClip {
    KeyClip {
        clip: id.into(),
        application: "synthesis".into(),
        condition: condition.into(),
        emotion,
        source: "The old clock stopped at noon.".into(),
    }
}

fn rating(p: &str, clip: &str, emotion: Perceived, x: u8) -> Rating {
    Rating {
        participant: p.into(),
        clip: clip.into(),
        emotion,
        expressiveness: x,
    }
}

fn study() -> (StudyKey, Vec<Rating>) {
    use facepem::emotion::Emotion::Happy;
    let key = StudyKey {
        format: "facepem-study-key".into(),
        version: 1,
        clips: vec![clip("c1", "label", Happy), clip("c2", "facepem", Happy)],
    };
    let r = vec![
        rating("p1", "c1", Perceived::Happy, 4),
        rating("p2", "c1", Perceived::Sad, 7), // not recognised: scores 0
        rating("p3", "c1", Perceived::Happy, 5),
        rating("p1", "c2", Perceived::Happy, 8),
        rating("p2", "c2", Perceived::Happy, 9),
        rating("p3", "c2", Perceived::Na, 3),
    ];
    (key, r)
}

#[test]
fn eq1_and_the_scores_of_fig11_match_a_hand_computation() {
    let (key, ratings) = study();
    let a = analyze(&key, &ratings).unwrap();
    // Eq. 1: S = Σ δ·E / N with N = 3 participants.
    let c1 = a.pov.iter().find(|p| p.clip.clip == "c1").unwrap();
    assert!((c1.pov.emotions.happy - 9.0 / 3.0).abs() < 1e-12);
    assert!((c1.pov.emotions.sad - 7.0 / 3.0).abs() < 1e-12);
    let c2 = a.pov.iter().find(|p| p.clip.clip == "c2").unwrap();
    assert!((c2.pov.emotions.happy - 17.0 / 3.0).abs() < 1e-12 && (c2.pov.na - 1.0).abs() < 1e-12);
    // Scores: label [4, 0, 5] (mean 3), facepem [8, 9, 0] (mean 17/3).
    let c = &a.anova[0];
    assert_eq!(
        (c.application.as_str(), c.emotion),
        ("synthesis", facepem::emotion::Emotion::Happy)
    );
    assert!((c.means["label"] - 3.0).abs() < 1e-12);
    assert!((c.means["facepem"] - 17.0 / 3.0).abs() < 1e-12);
    // By hand: grand mean 13/3; SS_between = 3·(4/3)² · 2 = 32/3;
    // SS_within = (1 + 9 + 4) + (49/9 + 100/9 + 289/9) = 14 + 438/9.
    let ssb = 32.0 / 3.0;
    let ssw = 14.0 + 438.0 / 9.0;
    assert!((c.f - ssb / (ssw / 4.0)).abs() < 1e-12, "{}", c.f);
    assert_eq!(c.df, [1, 4]);
    assert!((c.eta2 - ssb / (ssb + ssw)).abs() < 1e-12);
    // The 95% interval of [4, 0, 5]: t(0.975, 2) = 4.302653 · sd / √3.
    let sd = (((4.0f64 - 3.0).powi(2) + 9.0 + 4.0) / 2.0).sqrt();
    assert!((c.ci95["label"] - 4.302_652_729_7 * sd / 3f64.sqrt()).abs() < 1e-6);
}

#[test]
fn study_analyze_prints_the_table_writes_fig11_and_refuses_a_clip_not_in_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let (key, ratings) = study();
    write(dir.path(), "key.json", serde_json::to_string(&key).unwrap());
    let mut csv = Vec::new();
    facepem::study::write_ratings(&ratings, &mut csv).unwrap();
    write(dir.path(), "ratings.csv", &csv);
    let plots = dir.path().join("plots");
    let o = facepem(&[
        "study",
        "analyze",
        path_str(dir.path()),
        "--json",
        "--plot",
        path_str(&plots),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let row = &v["anova"][0];
    for field in ["application", "emotion", "means", "f", "df", "p", "eta2"] {
        assert!(!row[field].is_null(), "no {field} in {row}");
    }
    assert_eq!(v["pov"].as_array().unwrap().len(), 2);
    let svg = std::fs::read_to_string(plots.join("fig11_synthesis.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("facepem") && svg.contains("label"));
    // A rating of a clip the key does not list.
    let mut bad = ratings.clone();
    bad.push(rating("p4", "c9", Perceived::Happy, 5));
    let mut csv = Vec::new();
    facepem::study::write_ratings(&bad, &mut csv).unwrap();
    let r = write(dir.path(), "bad.csv", &csv);
    let o = facepem(&[
        "study",
        "analyze",
        path_str(dir.path()),
        "--ratings",
        path_str(&r),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(stderr(&o).trim().lines().count(), 1);
    assert!(stderr(&o).contains("clip c9"), "{}", stderr(&o));
}

/// The viewers of a rehearsal read emotion off any clip's markers: on the
/// generator's own takes that reading must agree with what the generator
/// knows each expression added (the evidence the corpus's viewers rate).
#[test]
fn sight_reads_from_the_markers_what_the_generator_knows_it_showed() {
    use facepem::corpus::{CorpusConfig, render_each, render_neutral, sight::Sight};
    let config = CorpusConfig::default();
    let model = facepem::metric::FacePem::shipped().unwrap();
    let neutrals: Vec<(String, facepem::Take)> = render_neutral(&config)
        .unwrap()
        .into_iter()
        .map(|(e, g)| (e.actor.clone(), model.normalise(&g.take, &e.actor).unwrap()))
        .collect();
    let sight = Sight::new(&model.layout().unwrap(), &neutrals);
    let rows = render_each(
        &config,
        &|_| true,
        &|r| {
            let t = model.normalise(&r.generated.take, &r.entry.id)?;
            let (actor, x) = sight.visible(&t).unwrap();
            Ok((r.entry.actor.clone(), actor.to_string(), r.expressed, x))
        },
        &|_, _| {},
    )
    .unwrap();
    // Measured: the actor recognised in 72 of 72 takes; per emotion r = 0.991,
    // 0.996, 0.997 and the ratio of means 0.85, 0.80, 1.45 (sadness read a
    // little strongly: the neutral take's speech is livelier than sad speech).
    let known = rows.iter().filter(|(a, b, _, _)| a == b).count();
    assert_eq!(known, rows.len(), "actors recognised");
    for k in 0..3 {
        let (g, s): (Vec<f64>, Vec<f64>) = rows
            .iter()
            .map(|(_, _, g, x)| (g.to_array()[k], x.to_array()[k]))
            .unzip();
        let r = pearson(&g, &s);
        let ratio: f64 = s.iter().sum::<f64>() / g.iter().sum::<f64>();
        assert!(r >= 0.98, "emotion {k}: r = {r:.3}");
        assert!(
            (0.75..=1.55).contains(&ratio),
            "emotion {k}: ratio {ratio:.3}"
        );
    }
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}
