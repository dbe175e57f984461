//! `facepem edit --ops`: the identity, the issue's example list, bad input.

use crate::common::{facepem, path_str, shared_corpus, stderr, stdout, write};
use std::path::{Path, PathBuf};

/// A corpus take's file, alignment and neutral take.
pub(crate) fn files(id: &str) -> (PathBuf, PathBuf, PathBuf) {
    let c = shared_corpus();
    let e = c.manifest.takes.iter().find(|t| t.id == id).unwrap();
    let n = c
        .manifest
        .neutral
        .iter()
        .find(|n| n.actor == e.actor)
        .unwrap();
    (
        c.dir.join(&e.file),
        c.dir.join(&e.alignment),
        c.dir.join(&n.file),
    )
}

/// `facepem edit TAKE --ops OPS --out OUT [--neutral N --alignment A] EXTRA…`
pub(crate) fn edit(
    take: &Path,
    ops: &Path,
    out: &Path,
    read_with: Option<(&Path, &Path)>,
    extra: &[&str],
) -> std::process::Output {
    let mut args = vec![
        "edit",
        path_str(take),
        "--ops",
        path_str(ops),
        "--out",
        path_str(out),
    ];
    if let Some((neutral, align)) = read_with {
        args.extend([
            "--neutral",
            path_str(neutral),
            "--alignment",
            path_str(align),
        ]);
    }
    args.extend(extra);
    facepem(&args)
}

fn list(ops: &str) -> String {
    format!(r#"{{"format": "facepem-edit-ops", "version": 1, "ops": [{ops}]}}"#)
}

#[test]
fn an_empty_edit_writes_the_take_byte_for_byte_as_convert_does() {
    let dir = tempfile::tempdir().unwrap();
    let (take, _, _) = files("actor2-s01-sad");
    let ops = write(dir.path(), "ops.json", list(""));
    let (ed, cd) = (dir.path().join("edit"), dir.path().join("convert"));
    std::fs::create_dir_all(&ed).unwrap();
    std::fs::create_dir_all(&cd).unwrap();
    for ext in ["c3d", "trc", "json"] {
        // One name in two folders: some formats write their own name.
        let (e, c) = (ed.join(format!("t.{ext}")), cd.join(format!("t.{ext}")));
        let o = edit(&take, &ops, &e, None, &[]);
        assert!(o.status.success(), "{}", stderr(&o));
        let o = facepem(&["convert", path_str(&take), path_str(&c)]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(
            std::fs::read(&e).unwrap() == std::fs::read(&c).unwrap(),
            "{ext} differs"
        );
    }
}

#[test]
fn the_example_list_reports_the_cue_after_each_op_and_facepem_agrees_with_the_last() {
    let dir = tempfile::tempdir().unwrap();
    let (take, align, neutral) = files("actor3-s02-sad");
    let (other, other_align, _) = files("actor3-s02-angry");
    std::fs::copy(&other, dir.path().join("other.c3d")).unwrap();
    std::fs::copy(&other_align, dir.path().join("other.TextGrid")).unwrap();
    let ops = write(
        dir.path(),
        "ops.json",
        list(
            r#"{"op": "emotion", "emotion": "happy", "amount": 2.0},
    {"op": "scale", "region": "mouth", "factor": 1.3, "frames": [120, 360], "ease": 0.1},
    {"op": "weight", "region": "eye", "component": 0, "delta": 1.5, "frame": 200, "falloff": 0.3},
    {"op": "move", "marker": "MOUTH_CORNER_L", "by": [0, 3, 0], "frame": 240, "falloff": 0.2},
    {"op": "copy", "region": "forehead", "from": "other.c3d", "alignment": "other.TextGrid"}"#,
        ),
    );
    let out = dir.path().join("edited.c3d");
    let o = edit(&take, &ops, &out, Some((&neutral, &align)), &["--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let steps = r["steps"].as_array().unwrap();
    let names: Vec<&str> = steps
        .iter()
        .map(|s| s["op"]["op"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["emotion", "scale", "weight", "move", "copy"]);
    let happy = |v: &serde_json::Value| v["happy"].as_f64().unwrap();
    let (before, first) = (happy(&r["before"]), happy(&steps[0]["pov"]));
    assert!((first - before - 2.0).abs() <= 0.5, "{before} -> {first}");
    assert_eq!(r["pov"], steps[4]["pov"]);
    let o = facepem(&[
        "score",
        path_str(&out),
        "--neutral",
        path_str(&neutral),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    for e in ["happy", "angry", "sad"] {
        let (cue, read) = (
            r["pov"][e].as_f64().unwrap(),
            s[0]["pov"][e].as_f64().unwrap(),
        );
        // The forehead copy moves markers next to those the face is aligned
        // on; the cue keeps the original alignment, a fresh read realigns.
        assert!((cue - read).abs() < 0.1, "{e}: cue {cue}, fresh {read}");
    }
    // Applied again: the same bytes.
    let again = dir.path().join("again.c3d");
    let o = edit(&take, &ops, &again, Some((&neutral, &align)), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read(&out).unwrap() == std::fs::read(&again).unwrap(),
        "not the same bytes"
    );
    // Text: one line per op, then the end.
    let text = stdout(&o);
    assert!(
        text.lines()
            .any(|l| l.contains("emotion") && l.contains("aimed at")),
        "{text}"
    );
}

/// Runs an edit expected to fail: one line, exit 2, nothing written.
fn refused(dir: &Path, ops: &str, extra: &[&str], want: &str) {
    let (take, _, _) = files("actor1-s01-happy");
    let ops = write(dir, "bad.json", ops);
    let out = dir.join("out.c3d");
    let o = edit(&take, &ops, &out, None, extra);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains(want), "wanted {want:?} in {err}");
    assert!(!out.exists(), "an output was written");
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(
            name == "bad.json" || name == "other-layout.json",
            "{name} was left behind"
        );
    }
}

#[test]
fn bad_operation_lists_and_models_are_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        (
            list(r#"{"op": "twirl", "region": "mouth"}"#),
            "unknown variant `twirl`",
        ),
        (
            list(r#"{"op": "scale", "region": "mouth", "factor": 2, "frames": [100, 99999]}"#),
            "outside the take",
        ),
        (
            list(r#"{"op": "scale", "region": "ears", "factor": 2}"#),
            "no region ears",
        ),
        (
            list(r#"{"op": "weight", "region": "eye", "component": 40, "delta": 1, "frame": 3}"#),
            "has 6 components",
        ),
        (
            list(r#"{"op": "move", "marker": "HEAD_TOP", "by": [1, 0, 0], "frame": 3}"#),
            "in no facial region",
        ),
        (
            list(r#"{"op": "move", "marker": "NOSE_TIP", "by": [1, 0, 0], "frame": 99999}"#),
            "frame 99999 is outside",
        ),
        (
            list(r#"{"op": "scale", "region": "mouth", "factor": -1}"#),
            "factor must be 0 to 10",
        ),
        (
            list(r#"{"op": "weight", "region": "eye", "component": 0, "frame": 3}"#),
            "exactly one of delta and value",
        ),
        (
            list(r#"{"op": "weight", "region": "eye", "component": 0, "value": 5000, "frame": 3}"#),
            "value must be within 1000",
        ),
        (
            list(r#"{"op": "copy", "region": "mouth", "from": "missing.c3d"}"#),
            "missing.c3d",
        ),
        (
            r#"{"format": "facepem-edit-ops", "version": 7, "ops": []}"#.to_string(),
            "version 7",
        ),
    ];
    for (ops, want) in &cases {
        refused(d, ops, &[], want);
    }
    // A model of another layout.
    let mut m = facepem::metric::FacePem::shipped().unwrap();
    m.layout = "ibug-68".into();
    let model = d.join("other-layout.json");
    std::fs::write(&model, m.to_json().unwrap()).unwrap();
    refused(d, &list(""), &["--model", path_str(&model)], "ibug-68");
}
