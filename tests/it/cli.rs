//! The commands end to end, as a user runs them.

use crate::common::{facepem, path_str, stderr, stdout, write};
use facepem::emotion::{Emotion, EmotionScores};
use std::sync::OnceLock;

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_str(&stdout(o)).unwrap_or_else(|e| panic!("{e}: {}", stdout(o)))
}

/// `facepem preprocess --out DIR --json` on the embedded default, run once.
fn preprocessed() -> &'static (tempfile::TempDir, serde_json::Value) {
    static P: OnceLock<(tempfile::TempDir, serde_json::Value)> = OnceLock::new();
    P.get_or_init(|| {
        let dir = crate::common::static_tempdir();
        let o = facepem(&[
            "preprocess",
            "--out",
            path_str(&dir.path().join("pp")),
            "--json",
        ]);
        assert!(stderr(&o).contains("synthetic"), "{}", stderr(&o));
        let v = json(&o);
        (dir, v)
    })
}

#[test]
fn preprocess_runs_on_the_embedded_corpus_and_reports_json() {
    let (dir, reports) = preprocessed();
    let out = dir.path().join("pp");
    let reports = reports.as_array().unwrap();
    assert_eq!(reports.len(), 72);
    for r in reports {
        assert_eq!(r["synthetic"], true);
        assert_eq!(r["alignment"]["reference_actor"], "actor1");
        let name = r["take"].as_str().unwrap();
        for ext in ["c3d", "TextGrid", "report.json"] {
            assert!(out.join(format!("{name}.{ext}")).is_file(), "{name}.{ext}");
        }
        let scale = r["alignment"]["transform"]["scale"].as_f64().unwrap();
        assert_eq!(
            r["actor"] == "actor1",
            scale == 1.0,
            "{name}: scale {scale}"
        );
    }
}

#[test]
fn convert_and_info_report_json() {
    let (dir, _) = preprocessed();
    let input = dir.path().join("pp/actor1-s01-happy.c3d");
    for ext in ["json", "trc", "csv"] {
        let out = dir.path().join(format!("x.{ext}"));
        let v = json(&facepem(&[
            "convert",
            path_str(&input),
            path_str(&out),
            "--json",
        ]));
        assert_eq!(v["markers"], 103);
        let info = json(&facepem(&["info", path_str(&out), "--json"]));
        assert_eq!(info["layout"], "facepem-103");
        assert_eq!(info["frames"], v["frames"]);
    }
    let lab = write(
        dir.path(),
        "a.lab",
        "0 1000000 sil\n1000000 2500000 hh\n2500000 4000000 ay1\n",
    );
    let grid = dir.path().join("a.TextGrid");
    assert!(
        facepem(&["convert", path_str(&lab), path_str(&grid)])
            .status
            .success()
    );
    let info = json(&facepem(&["info", path_str(&grid), "--json"]));
    assert_eq!(info["phonemes"], serde_json::json!(["SIL", "HH", "AY"]));
}

#[test]
fn corpus_generate_stats_and_pov() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("c");
    let args = [
        "corpus",
        "generate",
        "--out",
        path_str(&c),
        "--actors",
        "2",
        "--sentences",
        "2",
        "--raters",
        "10",
        "--json",
    ];
    let v = json(&facepem(&args));
    assert_eq!(v["takes"], 12);
    // A folder that holds a corpus is never overwritten.
    let again = facepem(&args);
    assert_eq!(again.status.code(), Some(2));
    assert!(stderr(&again).contains("already holds a corpus"));
    let s = json(&facepem(&["corpus", "stats", path_str(&c), "--json"]));
    for key in [
        "takes",
        "actors",
        "emotions",
        "fps",
        "markers",
        "duration_s",
        "raters",
        "synthetic",
    ] {
        assert!(s.get(key).is_some(), "stats lack {key}");
    }
    assert_eq!(
        (
            s["takes"].as_u64(),
            s["actors"].as_u64(),
            s["raters"].as_u64()
        ),
        (Some(12), Some(2), Some(10))
    );
    assert_eq!(
        (
            s["fps"].as_f64(),
            s["markers"].as_u64(),
            s["synthetic"].as_bool()
        ),
        (Some(120.0), Some(103), Some(true))
    );
    let spread = |e: &str| {
        s["per_emotion"][e]["mouth_corner_spread_mm"]
            .as_f64()
            .unwrap()
    };
    assert!(spread("happy") > spread("sad"));
    let pov = json(&facepem(&[
        "pov",
        path_str(&c.join("ratings.csv")),
        "--json",
    ]));
    let pov = pov.as_array().unwrap();
    assert_eq!(pov.len(), 12);
    for p in pov {
        let clip = p["clip"].as_str().unwrap();
        let total: f64 = ["happy", "angry", "sad", "na"]
            .iter()
            .map(|k| p["pov"][k].as_f64().unwrap())
            .sum();
        assert!(
            (1.0..=10.0).contains(&total),
            "{clip}: components sum to {total}"
        );
    }
}

#[test]
fn bad_ratings_files_are_refused_with_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let header = "participant,clip,emotion,expressiveness\n";
    for (name, text, needle) in [
        (
            "cols.csv",
            "who,clip,emotion,expressiveness\n".to_string(),
            "no 'participant' column",
        ),
        (
            "emo.csv",
            format!("{header}p1,c1,surprised,5\n"),
            "line 2: emotion 'surprised'",
        ),
        (
            "scale.csv",
            format!("{header}p1,c1,happy,11\n"),
            "line 2: expressiveness '11'",
        ),
        (
            "twice.csv",
            format!("{header}p1,c1,happy,5\np1,c1,sad,4\n"),
            "line 3: participant 'p1' rates clip 'c1' twice",
        ),
    ] {
        let p = write(dir.path(), name, text);
        let o = facepem(&["pov", path_str(&p)]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        assert!(
            stderr(&o).contains(needle) && stderr(&o).contains(name),
            "{name}: {}",
            stderr(&o)
        );
    }
}

#[test]
fn eq1_divides_by_all_participants_and_ratings_round_trip_through_csv() {
    use facepem::study::{Perceived, Rating, povs, read_ratings, write_ratings};
    let r = |p: &str, c: &str, e, x| Rating {
        participant: p.into(),
        clip: c.into(),
        emotion: e,
        expressiveness: x,
    };
    // p3 never rated "a, b": it counts as choosing nothing (N = 3).
    let ratings = vec![
        r("p1", "a, b", Perceived::Happy, 9),
        r("p2", "a, b", Perceived::Happy, 6),
        r("p3", "c", Perceived::Sad, 3),
    ];
    let pov = povs(&ratings);
    assert_eq!(pov[0].0, "a, b");
    assert!(
        (pov[0].1.get(Emotion::Happy) - 5.0).abs() < 1e-12 && pov[0].1.get(Emotion::Sad) == 0.0
    );
    assert!((pov[1].1.get(Emotion::Sad) - 1.0).abs() < 1e-12);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.csv");
    let mut bytes = Vec::new();
    write_ratings(&ratings, &mut bytes).unwrap();
    std::fs::write(&path, bytes).unwrap();
    assert_eq!(read_ratings(&path).unwrap(), ratings);
    let tie = facepem::study::Pov {
        emotions: EmotionScores::from_array([2.0, 2.0, 0.0]),
        na: 1.0,
    };
    assert_eq!(tie.dominant(), None);
    let pov = |h, a, s| facepem::study::Pov {
        emotions: EmotionScores::from_array([h, a, s]),
        na: 0.0,
    };
    for (p, want) in [
        (pov(2.0, 1.0, 0.0), Some(Emotion::Happy)),
        (pov(0.0, 3.0, 1.0), Some(Emotion::Angry)),
        (pov(0.5, 0.0, 0.6), Some(Emotion::Sad)),
        (pov(1.0, 4.0, 4.0), None),
        (pov(0.0, 0.0, 0.0), None),
        // No component positive: nothing was seen, even if one is largest.
        (pov(0.0, -1.0, -2.0), None),
    ] {
        assert_eq!(p.dominant(), want, "{p:?}");
    }
}

#[test]
fn train_with_leave_actor_out_and_plots_then_segment_on_a_small_corpus() {
    let dir = tempfile::tempdir().unwrap();
    let corpus = crate::common::generate_corpus(dir.path(), 3, 2);
    let (model, plots) = (dir.path().join("m.json"), dir.path().join("fig8"));
    std::fs::create_dir(&plots).unwrap();
    let o = facepem(&[
        "train",
        "--corpus",
        path_str(&corpus),
        "--out",
        path_str(&model),
        "--split",
        "leave-actor-out",
        "--plot",
        path_str(&plots),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let folds = r["leave_actor_out"].as_array().unwrap();
    let actors: Vec<&str> = folds.iter().map(|f| f["actor"].as_str().unwrap()).collect();
    assert_eq!(actors, ["actor1", "actor2", "actor3"]);
    for f in folds {
        // Each fold tests the actor's 6 takes, and reports a real accuracy.
        assert_eq!(f["test"], 6, "{f}");
        let a = f["accuracy"].as_f64().unwrap();
        assert!((a * 6.0 - (a * 6.0).round()).abs() < 1e-9, "{a} is not k/6");
    }
    assert_eq!(
        r["other_features"]["leave_actor_out"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    let svgs = std::fs::read_dir(&plots).unwrap().count();
    assert_eq!(svgs, 3, "one Fig. 8 panel per emotion");
    // The model written is one the other commands read.
    let m = facepem::metric::FacePem::load(&model).unwrap();
    assert_eq!(
        m.provenance.train_takes.len() + m.provenance.test_takes.len(),
        18
    );
    let o = facepem(&["segment", "--corpus", path_str(&corpus), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let segments = s["segments"].as_array().unwrap();
    let markers: usize = segments
        .iter()
        .map(|g| g["markers"].as_array().unwrap().len())
        .sum();
    assert_eq!(markers, 95, "every face marker in exactly one segment");
    assert!((0.0..=1.0).contains(&s["rand_index"].as_f64().unwrap()));
    let o = facepem(&[
        "segment",
        "--corpus",
        path_str(&corpus),
        "--threshold",
        "2.5",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn the_cache_falls_back_to_xdg_cache_home_then_home() {
    let dir = tempfile::tempdir().unwrap();
    let run = |env: &[(&str, &std::path::Path)]| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_facepem"));
        c.args(["db", "verify"])
            .env_remove("FACEPEM_CACHE")
            .env_remove("XDG_CACHE_HOME");
        for (k, v) in env {
            c.env(k, v);
        }
        let o = c.output().unwrap();
        assert_eq!(o.status.code(), Some(2), "no database there yet");
        stderr(&o)
    };
    let xdg = dir.path().join("xdg");
    let home = dir.path().join("home");
    let e = run(&[("XDG_CACHE_HOME", &xdg), ("HOME", &home)]);
    assert!(
        e.contains(&format!("{}/facepem/motion-db.fpdb", xdg.display())),
        "{e}"
    );
    let e = run(&[("HOME", &home)]);
    assert!(
        e.contains(&format!("{}/.cache/facepem/motion-db.fpdb", home.display())),
        "{e}"
    );
    let e = run(&[("FACEPEM_CACHE", &dir.path().join("own")), ("HOME", &home)]);
    assert!(
        e.contains(&format!("{}/own/motion-db.fpdb", dir.path().display())),
        "{e}"
    );
}
