//! `facepem synth`, `compare`, `db` and batches, as a user runs them.

use super::{text_target, unseen};
use crate::common::{facepem, path_str, stderr, stdout};
use facepem::take::Emotion;

#[test]
fn synth_writes_every_format_with_the_transcripts_length() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("t.TextGrid");
    let t = text_target("The stray cat gave birth to kittens.", Emotion::Sad);
    facepem::phoneme::formats::write_alignment(&grid, &t.alignment().unwrap(), &Default::default())
        .unwrap();
    let mut bytes = Vec::new();
    for ext in ["c3d", "trc", "csv", "json", "html"] {
        let out = dir.path().join(format!("o.{ext}"));
        let o = facepem(&[
            "synth",
            "--transcript",
            path_str(&grid),
            "--emotion",
            "sad",
            "--out",
            path_str(&out),
        ]);
        assert!(o.status.success(), "{ext}: {}", stderr(&o));
        assert!(stdout(&o).contains("synthetic"));
        if ext != "html" {
            let take = facepem::mocap::read_take(&out, None, &Default::default()).unwrap();
            assert!((take.n_frames() as f64 - t.duration() * 120.0).abs() <= 1.0);
            assert_eq!(take.n_markers(), 103);
            if ["c3d", "json"].contains(&ext) {
                // Formats that carry a take's labels say it is synthetic.
                assert!(take.meta.synthetic, "{ext}");
                assert_eq!(take.meta.emotion, Some(Emotion::Sad), "{ext}");
            }
        } else {
            let html = std::fs::read_to_string(&out).unwrap();
            assert!(html.contains("synthetic"));
        }
        bytes.push(std::fs::read(&out).unwrap());
    }
    // Same input, same bytes.
    let again = dir.path().join("again.c3d");
    let o = facepem(&[
        "synth",
        "--transcript",
        path_str(&grid),
        "--emotion",
        "sad",
        "--out",
        path_str(&again),
    ]);
    assert!(o.status.success());
    assert_eq!(std::fs::read(&again).unwrap(), bytes[0]);
}

#[test]
fn synth_reports_json_and_checks_its_audio() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.json");
    let report = dir.path().join("r.json");
    let text = "What joy there is in living.";
    let o = facepem(&[
        "synth",
        "--text",
        text,
        "--emotion",
        "happy",
        "--emotion-cost",
        "label",
        "--out",
        path_str(&out),
        "--report",
        path_str(&report),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let file: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let meta = facepem::mocap::read_take(&out, None, &Default::default())
        .unwrap()
        .meta;
    assert_eq!(meta.text.as_deref(), Some(text));
    assert!(meta.synthetic && meta.emotion == Some(Emotion::Happy));
    assert_eq!(r["segments"], file["segments"]);
    assert_eq!(r["emotion_cost"], "label");
    let seg = &r["segments"][1];
    for k in ["phoneme_match", "constraint", "emotion_cost", "smoothness"] {
        assert!(seg[k].is_number(), "{k}");
    }
    assert!(seg["node"]["take"].is_string() && seg["node"]["frames"].is_array());
    assert!(!r["pov_per_second"].as_array().unwrap().is_empty());
    let (search, pricing) = (&r["timing"]["search_ms"], &r["timing"]["pricing_ms"]);
    let (search, pricing) = (search.as_f64().unwrap(), pricing.as_f64().unwrap());
    // Pricing is part of the search, in milliseconds: thousands of
    // candidates take more than a microsecond.
    assert!(
        1e-3 < pricing && pricing < search,
        "{pricing} of {search} ms"
    );
    let duration = r["duration_s"].as_f64().unwrap();

    // A recording of another length is refused; one of the same length is embedded.
    let wav = dir.path().join("a.wav");
    let html = dir.path().join("o.html");
    let with_audio = |extra_s: f64| {
        let rate = 16000u32;
        let samples = ((duration + extra_s) * rate as f64) as usize;
        crate::common::write_wav(&wav, 1, rate, (0..samples).map(|i| (i % 200) as i16));
        let (w, h) = (path_str(&wav), path_str(&html));
        facepem(&[
            "synth",
            "--text",
            text,
            "--emotion",
            "happy",
            "--audio",
            w,
            "--out",
            h,
        ])
    };
    let o = with_audio(0.2);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("within 50 ms"), "{}", stderr(&o));
    assert!(!html.exists());
    let o = with_audio(0.02);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read_to_string(&html)
            .unwrap()
            .contains("data:audio/wav;base64")
    );
}

#[test]
fn synth_refuses_bad_input_with_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.c3d");
    let o_str = path_str(&out);
    for (args, needle) in [
        (
            vec!["--text", "We will zorblex.", "--emotion", "sad"],
            "zorblex",
        ),
        (
            vec!["--text", "Hello.", "--emotion", "bored"],
            "--emotion 'bored'",
        ),
        (
            vec!["--text", "Hello.", "--emotion", "2:sad,1:happy"],
            "increase",
        ),
        (
            vec!["--text", "Hello.", "--emotion", "sad", "--c=-1"],
            "--c",
        ),
        (
            vec![
                "--text",
                "Hello.",
                "--emotion",
                "sad",
                "--max-candidates",
                "0",
            ],
            "--max-candidates",
        ),
        (
            vec!["--transcript", "/nonexistent.TextGrid", "--emotion", "sad"],
            "nonexistent",
        ),
        (
            vec!["--text", "Hello.", "--emotion", "sad", "--key-shape", "x"],
            "--key-shape",
        ),
    ] {
        let mut a = vec!["synth"];
        a.extend(&args);
        a.extend(["--out", o_str]);
        let o = facepem(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert_eq!(stderr(&o).trim().lines().count(), 1, "{}", stderr(&o));
        assert!(!out.exists());
    }
    let o = facepem(&[
        "synth",
        "--text",
        "Hello.",
        "--emotion",
        "sad",
        "--out",
        "x.wav",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn compare_writes_both_clips_and_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ab");
    let o = facepem(&[
        "compare",
        "--text",
        "The meal was cooked before the bell rang.",
        "--emotion",
        "angry",
        "--out",
        path_str(&out),
        "--format",
        "c3d",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s, file);
    for side in ["label", "facepem"] {
        assert!(s[side]["target_score"].is_number());
        assert!(s[side]["pov"]["angry"].is_number());
        assert!(out.join(format!("{side}.c3d")).is_file());
        let r: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out.join(format!("{side}.report.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(r["emotion_cost"], side);
        assert_eq!(r["target_score"], s[side]["target_score"]);
    }
    // The summary's counts, recomputed from the two reports' chosen nodes.
    let nodes = |side: &str| -> Vec<serde_json::Value> {
        let r: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out.join(format!("{side}.report.json"))).unwrap(),
        )
        .unwrap();
        r["segments"]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| g["node"]["index"].clone())
            .collect()
    };
    let (label, facepem) = (nodes("label"), nodes("facepem"));
    let differing = label.iter().zip(&facepem).filter(|(a, b)| a != b).count() as u64;
    assert_eq!(s["nodes_total"].as_u64().unwrap(), label.len() as u64);
    assert_eq!(s["nodes_differing"].as_u64().unwrap(), differing);
    assert!(differing > 0, "the two costs chose the same nodes");
}

#[test]
fn a_batch_runs_in_shards_with_ndjson_progress_and_the_same_bytes_on_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let jobs: Vec<serde_json::Value> = unseen()[..5]
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let e = ["happy", "angry", "sad"][i % 3];
            serde_json::json!({"text": t, "emotion": e,
                "out": format!("out/{i}.c3d"), "report": format!("out/{i}.json")})
        })
        .collect();
    let file = dir.path().join("jobs.json");
    std::fs::create_dir_all(dir.path().join("out")).unwrap();
    std::fs::write(
        &file,
        serde_json::json!({"format": "facepem-synth-jobs", "version": 1, "jobs": jobs}).to_string(),
    )
    .unwrap();
    let run = |threads: &str, shard: Option<&str>| {
        let mut a = vec![
            "synth",
            "--batch",
            path_str(&file),
            "--progress",
            "json",
            "--json",
        ];
        if let Some(s) = shard {
            a.extend(["--shard", s]);
        }
        std::process::Command::new(env!("CARGO_BIN_EXE_facepem"))
            .args(&a)
            .env("FACEPEM_CACHE", crate::common::test_cache())
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap()
    };
    let o = run("2", Some("2/2"));
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = stderr(&o)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2, "jobs 2 and 4: {}", stderr(&o));
    assert_eq!(lines.last().unwrap()["done"], 2);
    assert!(dir.path().join("out/1.c3d").is_file() && !dir.path().join("out/0.c3d").exists());
    let o = run("2", None);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["jobs"], 5);
    assert_eq!(s["failed"], 0);
    let two: Vec<Vec<u8>> = (0..5)
        .map(|i| std::fs::read(dir.path().join(format!("out/{i}.c3d"))).unwrap())
        .collect();
    assert!(run("1", None).status.success());
    for (i, b) in two.iter().enumerate() {
        assert_eq!(
            &std::fs::read(dir.path().join(format!("out/{i}.c3d"))).unwrap(),
            b
        );
    }
    // Every job is checked first: a bad one is named and none runs.
    let write_jobs = |jobs: serde_json::Value| {
        std::fs::write(
            &file,
            serde_json::json!({"format": "facepem-synth-jobs", "version": 1, "jobs": jobs})
                .to_string(),
        )
        .unwrap()
    };
    write_jobs(serde_json::json!([
        {"text": "Mend the coat.", "emotion": "sad", "out": "out/ok.c3d"},
        {"text": "Mend the zorblex.", "emotion": "sad", "out": "out/bad.c3d"},
        {"text": "Mend the coat.", "emotion": "joy", "out": "out/bad2.c3d"}]));
    let o = run("2", None);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains("job 2") && err.contains("zorblex"), "{err}");
    assert!(err.contains("job 3") && err.contains("'joy'"), "{err}");
    assert!(!dir.path().join("out/ok.c3d").exists());
    // Two jobs writing one file would race.
    write_jobs(serde_json::json!([
        {"text": "Mend the coat.", "emotion": "sad", "out": "out/same.c3d"},
        {"text": "Mend the coat.", "emotion": "angry", "out": "out/x.c3d", "report": "out/same.c3d"}]));
    let o = run("2", None);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("jobs 1 and 2 both write"),
        "{}",
        stderr(&o)
    );
    // Key-shape files are found beside the jobs file, wherever the command runs.
    let key = dir.path().join("key.json");
    facepem::mocap::write_take(
        &key,
        &crate::common::small_take(0.5, 0),
        None,
        &Default::default(),
    )
    .unwrap();
    write_jobs(serde_json::json!([
        {"text": "Mend the coat.", "emotion": "sad", "out": "out/k.c3d", "key_shapes": ["0.2:key.json:3"]}]));
    let o = run("1", None);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = facepem(&["synth", "--batch", path_str(&file), "--shard", "3/2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--shard"));
}

#[test]
fn db_build_reports_and_reuses_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d.fpdb");
    let o = facepem(&["db", "build", "--out", path_str(&out), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["synthetic"], true);
    assert!(s["nodes"].as_u64().unwrap() > 1000);
    assert!(stderr(&o).contains("built the motion database"));
    let o = facepem(&["db", "build", "--out", path_str(&out), "--json"]);
    assert!(o.status.success());
    assert!(!stderr(&o).contains("built"), "{}", stderr(&o));
}

#[test]
fn synth_refuses_overlong_lines_late_key_shapes_and_unwritable_reports_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.c3d");
    let long = dir.path().join("long.json");
    let seg = facepem::phoneme::Segment {
        phoneme: facepem::phoneme::Phoneme::parse("AA").unwrap(),
        start: 0.0,
        end: 1e8,
    };
    let a = facepem::phoneme::Alignment::new(vec![seg]).unwrap();
    facepem::phoneme::formats::write_alignment(&long, &a, &Default::default()).unwrap();
    let key = dir.path().join("key.json");
    let take = crate::common::small_take(0.5, 0);
    facepem::mocap::write_take(&key, &take, None, &Default::default()).unwrap();
    let key_spec = format!("99:{}", path_str(&key));
    for (args, needle) in [
        (vec!["--transcript", path_str(&long)], "at most"),
        (
            vec!["--text", "Hello.", "--key-shape", &key_spec],
            "outside the utterance",
        ),
        (
            vec!["--text", "Hello.", "--report", "/nonexistent/r.json"],
            "does not exist",
        ),
    ] {
        let mut a = vec!["synth", "--emotion", "sad", "--out", path_str(&out)];
        a.extend(&args);
        let o = facepem(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!out.exists(), "{args:?} left its clip");
    }
}

#[test]
fn a_model_with_a_zero_lds_step_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/models/facepem.json");
    let mut m = facepem::metric::FacePem::load(std::path::Path::new(shipped)).unwrap();
    m.lds.iter_mut().for_each(|l| l.step = 0);
    let p = dir.path().join("m0.json");
    std::fs::write(&p, m.to_json().unwrap()).unwrap();
    let db = dir.path().join("d.fpdb");
    let o = facepem(&[
        "db",
        "build",
        "--model",
        path_str(&p),
        "--out",
        path_str(&db),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("malformed model"), "{}", stderr(&o));
}

#[test]
fn outputs_that_are_one_file_or_a_folder_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let same = dir.path().join("same.json");
    let o = facepem(&[
        "synth",
        "--text",
        "Mend the coat.",
        "--emotion",
        "sad",
        "--out",
        path_str(&same),
        "--report",
        path_str(&same),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("the same file"), "{}", stderr(&o));
    let folder = dir.path().join("r.json");
    std::fs::create_dir(&folder).unwrap();
    let clip = dir.path().join("clip.csv");
    let o = facepem(&[
        "synth",
        "--text",
        "Mend the coat.",
        "--emotion",
        "sad",
        "--out",
        path_str(&clip),
        "--report",
        path_str(&folder),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--report") && stderr(&o).contains("is a folder"));
    assert!(!clip.exists());
    // One file spelled two ways in a batch.
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let jobs = dir.path().join("jobs.json");
    std::fs::write(
        &jobs,
        serde_json::json!({"format": "facepem-synth-jobs", "version": 1, "jobs": [
            {"text": "Mend the coat.", "emotion": "sad", "out": "a.csv"},
            {"text": "Mend the coat.", "emotion": "happy", "out": "sub/../a.csv"}]})
        .to_string(),
    )
    .unwrap();
    let o = facepem(&["synth", "--batch", path_str(&jobs)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("jobs 1 and 2 both write"),
        "{}",
        stderr(&o)
    );
}
