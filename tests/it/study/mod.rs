//! The user-study kit (Sections 4.1 and 5.3): the export of a plan's stimuli
//! and counterbalanced orders, the rating server and its page, the rehearsal
//! with simulated viewers, and the analysis of Fig. 11.

mod analysis;
mod page;
mod serve;

use crate::common::{facepem, path_str, stderr, stdout, write};
use crate::edit::cli::files;
use facepem::study::analysis::StudyKey;
use facepem::study::export::Study;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

pub(crate) const PARTICIPANTS: usize = 50;

/// A plan of one short synthesised line in two emotions × two costs and
/// one edited take (recorded vs. more sad): six clips, 50 participants.
fn plan(dir: &Path) -> PathBuf {
    let (take, _, neutral) = files("actor2-s03-sad");
    write(
        dir,
        "more-sad.json",
        r#"{"format": "facepem-edit-ops", "version": 1, "ops": [{"op": "emotion", "emotion": "sad", "amount": 2}]}"#,
    );
    let plan = serde_json::json!({
        "format": "facepem-study-plan", "version": 1, "seed": 3, "participants": PARTICIPANTS,
        "items": [
            {"application": "synthesis", "text": "Hello there.", "emotions": ["happy", "angry"],
             "conditions": ["label", "facepem"]},
            {"application": "editing", "take": take, "neutral": neutral, "emotions": ["sad"],
             "conditions": ["recorded", {"name": "cued", "ops": "more-sad.json"}]}
        ]
    });
    write(dir, "plan.json", plan.to_string())
}

fn export(plan: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "study",
        "export",
        "--plan",
        path_str(plan),
        "--out",
        path_str(out),
    ];
    args.extend(extra);
    facepem(&args)
}

/// The plan's export, made once; tests work on copies ([`fresh_study`]).
fn exported() -> &'static (tempfile::TempDir, PathBuf) {
    static S: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    S.get_or_init(|| {
        let dir = crate::common::static_tempdir();
        let plan = plan(dir.path());
        let out = dir.path().join("study");
        let o = export(&plan, &out, &[]);
        assert!(o.status.success(), "{}", stderr(&o));
        (dir, out)
    })
}

/// A copy of the exported study in a new folder, for a test to answer in.
pub(crate) fn fresh_study() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let to = dir.path().join("study");
    copy_dir(&exported().1, &to);
    (dir, to)
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// Every file of a folder (relative path → bytes).
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// The two folders hold the same files, byte for byte.
fn same_tree(a: &BTreeMap<String, Vec<u8>>, b: &BTreeMap<String, Vec<u8>>, what: &str) {
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "{what}"
    );
    for (name, bytes) in a {
        assert!(bytes == &b[name], "{what}: {name} differs");
    }
}

#[test]
fn an_export_is_the_same_bytes_on_one_or_two_threads_and_from_merged_shards() {
    let (_, whole) = exported();
    let dir = tempfile::tempdir().unwrap();
    let plan = plan(dir.path());
    let run = |out: &Path, threads: &str, extra: &[&str]| {
        let mut args = vec![
            "study",
            "export",
            "--plan",
            path_str(&plan),
            "--out",
            path_str(out),
        ];
        args.extend(extra);
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_facepem"))
            .args(&args)
            .env("FACEPEM_CACHE", crate::common::test_cache())
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        stdout(&o)
    };
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    let clips = ["--clips", "glb,arkit"];
    run(&one, "1", &clips);
    run(&two, "2", &clips);
    let want = tree(&two);
    same_tree(&tree(&one), &want, "one thread against two");
    assert_eq!(
        want.len(),
        2 + 6 + 12,
        "study.json, key.json, six stimuli, each clip as .glb and .arkit.csv"
    );
    assert_eq!(tree(whole).len() + 12, want.len());
    // The clips are as blind as the stimuli: no emotion, text or actor.
    let study: serde_json::Value =
        serde_json::from_slice(&std::fs::read(two.join("study.json")).unwrap()).unwrap();
    for id in study["clips"].as_array().unwrap() {
        let id = id.as_str().unwrap();
        let glb = two.join("clips").join(format!("{id}.glb"));
        let bytes = std::fs::read(&glb).unwrap();
        // The GLB's JSON chunk: its length at byte 12, the text from byte 20.
        let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        let gltf: serde_json::Value = serde_json::from_slice(&bytes[20..20 + len]).unwrap();
        let extras = &gltf["nodes"][0]["extras"];
        assert!(extras["emotion"].is_null(), "{id}.glb: {extras}");
        let json = gltf.to_string();
        for secret in ["happy", "angry", "sad", "Hello there", "actor2"] {
            assert!(!json.contains(secret), "{id}.glb names {secret}: {extras}");
        }
        let csv =
            std::fs::read_to_string(two.join("clips").join(format!("{id}.arkit.csv"))).unwrap();
        assert!(
            csv.starts_with("Timecode,BlendShapeCount,EyeBlinkLeft"),
            "{id}"
        );
        if crate::gltf::validator().is_some() {
            let (errors, _, msgs) = crate::gltf::validate(&glb);
            assert_eq!(errors, 0, "{id}.glb: {msgs}");
        }
    }

    let shards: Vec<PathBuf> = (1..=2).map(|k| dir.path().join(format!("s{k}"))).collect();
    for (k, s) in shards.iter().enumerate() {
        let shard = format!("{}/2", k + 1);
        let said = run(s, "2", &["--shard", &shard, "--clips", "glb,arkit"]);
        assert!(said.contains("3 of 6 clips (shard"), "{said}");
        assert_eq!(tree(s).len(), 2 + 3 + 6);
    }
    let merged = dir.path().join("merged");
    let mut args = vec!["study", "merge"];
    args.extend(shards.iter().rev().map(|s| path_str(s)));
    args.extend(["--out", path_str(&merged)]);
    let o = facepem(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    same_tree(
        &tree(&merged),
        &want,
        "merged shards against the whole export",
    );

    // One shard twice, or one missing, is refused; nothing is written.
    let again = dir.path().join("again");
    let o = facepem(&[
        "study",
        "merge",
        path_str(&shards[0]),
        path_str(&shards[0]),
        "--out",
        path_str(&again),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("needs shards 1/2 to 2/2"),
        "{}",
        stderr(&o)
    );
    assert!(!again.exists());
}

#[test]
fn stimuli_are_blind_and_each_group_is_counterbalanced_by_a_latin_square() {
    let (_, dir) = exported();
    let study = Study::load(dir).unwrap();
    let key = StudyKey::load(&dir.join("key.json")).unwrap();
    assert_eq!(study.participants.len(), PARTICIPANTS);
    let codes: std::collections::BTreeSet<&str> =
        study.participants.iter().map(|p| p.code.as_str()).collect();
    assert_eq!(codes.len(), PARTICIPANTS, "codes are distinct");
    for c in &key.clips {
        let s =
            std::fs::read_to_string(dir.join("stimuli").join(format!("{}.json", c.clip))).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v["emotion"], serde_json::Value::Null, "{}", c.clip);
        assert_eq!(v["segments"], serde_json::json!([]));
        assert_eq!(v["title"], "");
        assert_eq!(v["synthetic"], false);
        // Beside the markers (names and base64) nothing names the clip's
        // condition or emotion.
        let m = v.as_object_mut().unwrap();
        for k in ["positions", "valid", "markers"] {
            m.remove(k);
        }
        let rest = serde_json::to_string(&v).unwrap().to_lowercase();
        for leak in [
            c.condition.as_str(),
            c.emotion.name(),
            "hello",
            "label",
            "facepem",
        ] {
            assert!(!rest.contains(leak), "{} names '{leak}'", c.clip);
        }
    }
    // Per group (item and emotion: two conditions), half of the participants
    // see each condition first; everyone sees every clip once.
    let group = |c: &str| {
        let k = key.clips.iter().find(|k| k.clip == c).unwrap();
        (k.application.clone(), k.emotion, k.condition.clone())
    };
    let mut first: BTreeMap<(String, String), BTreeMap<String, usize>> = BTreeMap::new();
    for p in &study.participants {
        let mut o = p.order.clone();
        o.sort();
        let mut all = study.clips.clone();
        all.sort();
        assert_eq!(o, all, "{} sees every clip once", p.code);
        let mut seen = std::collections::BTreeSet::new();
        for c in &p.order {
            let (app, e, cond) = group(c);
            if seen.insert((app.clone(), e)) {
                *first
                    .entry((app, e.name().to_string()))
                    .or_default()
                    .entry(cond)
                    .or_default() += 1;
            }
        }
    }
    assert_eq!(first.len(), 3);
    for (g, counts) in &first {
        assert_eq!(counts.len(), 2, "{g:?}: {counts:?}");
        assert!(
            counts.values().all(|&n| n == PARTICIPANTS / 2),
            "{g:?}: {counts:?}"
        );
    }
    // Not the same order for everyone.
    let orders: std::collections::BTreeSet<&Vec<String>> =
        study.participants.iter().map(|p| &p.order).collect();
    assert!(orders.len() > 10, "{} distinct orders", orders.len());
}

#[test]
fn a_bad_plan_or_an_existing_folder_is_one_line_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            r#"{"format": "facepem-study-plan", "version": 2}"#,
            "version 2 is not supported",
        ),
        (
            r#"{"format": "facepem-study-plan", "version": 1, "seed": 1, "participants": 4, "items": [{"application": "synthesis", "text": "Hi.", "emotions": ["happy"], "conditions": ["lable"]}]}"#,
            "unknown condition 'lable'",
        ),
        (
            r#"{"format": "facepem-study-plan", "version": 1, "seed": 1, "participants": 0, "items": []}"#,
            "participants must be 1 to",
        ),
        (
            r#"{"format": "facepem-study-plan", "version": 1, "seed": 1, "participants": 2, "items": [{"application": "editing", "emotions": ["sad"], "conditions": ["recorded"]}]}"#,
            "need a \"take\"",
        ),
    ];
    for (i, (plan, says)) in cases.iter().enumerate() {
        let p = write(dir.path(), &format!("p{i}.json"), plan);
        let out = dir.path().join(format!("s{i}"));
        let o = export(&p, &out, &[]);
        assert_eq!(o.status.code(), Some(2), "{plan}: {}", stderr(&o));
        assert_eq!(stderr(&o).lines().count(), 1, "{}", stderr(&o));
        assert!(stderr(&o).contains(says), "{}", stderr(&o));
        assert!(!out.exists());
    }
    let o = export(&plan(dir.path()), &exported().1, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("already exists"), "{}", stderr(&o));
}

#[test]
fn a_rehearsal_answers_through_the_server_reproducibly_and_is_analysed() {
    let runs: Vec<(String, String)> = (0..2)
        .map(|_| {
            let (_keep, dir) = fresh_study();
            let o = facepem(&["study", "simulate", path_str(&dir), "--participants", "12"]);
            assert!(o.status.success(), "{}", stderr(&o));
            let csv = std::fs::read_to_string(dir.join("ratings.csv")).unwrap();
            (stdout(&o), csv)
        })
        .collect();
    let (said, csv) = &runs[0];
    assert_eq!(csv, &runs[1].1, "the same answers on every run");
    assert_eq!(csv.lines().count(), 1 + 12 * 6, "{csv}");
    assert!(said.contains("not the paper's hypothesis"), "{said}");
    assert!(
        said.contains("12 simulated participants gave 72 answers"),
        "{said}"
    );
    // Three comparisons of two conditions, each with 12 answers per condition.
    let table: Vec<&str> = said.lines().filter(|l| l.contains(" 1,22 ")).collect();
    assert_eq!(table.len(), 3, "{said}");
    // A happy line is seen as happy by the simulated viewers whatever the cost.
    let ratings = facepem::study::parse_ratings(csv.as_bytes()).unwrap();
    let key = StudyKey::load(&exported().1.join("key.json")).unwrap();
    let happy: Vec<_> = ratings
        .iter()
        .filter(|r| {
            key.clips
                .iter()
                .any(|k| k.clip == r.clip && k.emotion == facepem::emotion::Emotion::Happy)
        })
        .collect();
    let seen = happy
        .iter()
        .filter(|r| r.emotion == facepem::study::Perceived::Happy)
        .count();
    assert!(seen * 2 > happy.len(), "{seen} of {} happy", happy.len());
}

#[test]
fn the_papers_study_plan_is_20_synthesised_and_10_edited_clips_for_20_participants() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/paper-study/plan.json");
    let mut plan = facepem::study::plan::Plan::load(&path).unwrap();
    assert_eq!(plan.participants, 20);
    let clips = plan.clips();
    let count = |app: &str| {
        clips
            .iter()
            .filter(|c| plan.items[c.item].application == app)
            .count()
    };
    assert_eq!(
        (clips.len(), count("synthesis"), count("editing")),
        (30, 20, 10)
    );
    assert!(plan.names_corpus_takes());
    plan.resolve_corpus(crate::common::shared_corpus()).unwrap();
    assert!(!plan.names_corpus_takes());
    for it in plan.items.iter().filter(|i| i.take.is_some()) {
        assert!(it.take.as_ref().unwrap().is_file(), "{:?}", it.take);
        let neutral = it.neutral.as_ref().unwrap();
        let actor = it
            .take
            .as_ref()
            .unwrap()
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()[..6]
            .to_string();
        assert!(
            neutral.ends_with(format!("takes/{actor}-neutral.c3d")),
            "{neutral:?}"
        );
    }
    let mut bad = facepem::study::plan::Plan::from_json(
        br#"{"format": "facepem-study-plan", "version": 1, "seed": 1, "participants": 2, "items": [{"application": "editing", "take": "corpus:actor9-s01-sad", "emotions": ["sad"], "conditions": ["recorded"]}]}"#,
        "plan",
    )
    .unwrap();
    let e = bad
        .resolve_corpus(crate::common::shared_corpus())
        .unwrap_err();
    assert!(e.to_string().contains("has no take actor9-s01-sad"), "{e}");
}

#[test]
fn orders_with_groups_of_different_sizes_show_every_clip_once_and_balance_each_group() {
    let groups = vec![vec![0, 1, 2], vec![3, 4], vec![5]];
    let orders = facepem::study::order::orders(9, &groups, 6);
    assert_eq!(orders.len(), 6);
    for o in &orders {
        let mut s = o.clone();
        s.sort();
        assert_eq!(s, (0..6).collect::<Vec<_>>(), "{o:?}");
    }
    // Over any k participants, each condition of a k-group is seen first once.
    for g in &groups {
        for window in orders.chunks(g.len()) {
            let firsts: std::collections::BTreeSet<usize> = window
                .iter()
                .map(|o| *o.iter().find(|c| g.contains(c)).unwrap())
                .collect();
            assert_eq!(firsts.len(), g.len(), "{g:?}: {window:?}");
        }
    }
    // Seeded: the same seed, the same orders; another seed, others.
    assert_eq!(orders, facepem::study::order::orders(9, &groups, 6));
    assert_ne!(orders, facepem::study::order::orders(10, &groups, 6));
}

#[test]
fn a_plan_names_its_applications_and_conditions_within_bounds() {
    let plan = |app: &str, cond: &str| {
        facepem::study::plan::Plan::from_json(
            format!(
                r#"{{"format": "facepem-study-plan", "version": 1, "seed": 1, "participants": 2, "items": [{{"application": "{app}", "take": "t.c3d", "emotions": ["sad"], "conditions": [{cond}]}}]}}"#
            )
            .as_bytes(),
            "plan",
        )
    };
    let long = "a".repeat(64);
    assert!(plan(&long, r#""recorded""#).is_ok());
    for bad in ["", " ", &"a".repeat(65)] {
        let e = plan(bad, r#""recorded""#).unwrap_err().to_string();
        assert!(e.contains("1 to 64 characters"), "'{bad}': {e}");
    }
    assert!(
        plan(
            "editing",
            &format!(r#"{{"name": "{long}", "ops": "o.json"}}"#)
        )
        .is_ok()
    );
    for bad in ["", "has space", &"b".repeat(65), "dots.no"] {
        let e = plan(
            "editing",
            &format!(r#"{{"name": "{bad}", "ops": "o.json"}}"#),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("letters, digits"), "'{bad}': {e}");
    }
}
