//! glTF 2.0 clips: valid by the Khronos glTF Validator (npm `gltf-validator`,
//! installed by `.ci/run` into `target/npm`), read back by an independent
//! reader (PyPI `pygltflib`) whose evaluation of the morph animation at every
//! frame meets the clip's face markers within 0.1 mm — a synthesised clip
//! (`.glb`, no head motion) and a recorded take with its head motion
//! (`.gltf`) — and the bad input refused.

use crate::common::{facepem, path_str, shared_corpus, stderr};
use facepem::layout::{MarkerLayout, Role};
use facepem::take::Take;
use std::path::{Path, PathBuf};
use std::process::Command;

pub(crate) fn validator() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/npm/node_modules/gltf-validator");
    if p.is_dir() && Command::new("node").arg("--version").output().is_ok() {
        return Some(p);
    }
    crate::common::skip(
        "glTF validator: npm install --prefix target/npm gltf-validator@2.0.0-dev.3.10 (node and npm)",
    );
    None
}

/// The validator's report: (errors, warnings, the first messages).
pub(crate) fn validate(file: &Path) -> (u64, u64, String) {
    let v = validator().unwrap();
    let script = r#"const v = require(process.argv[1]);
const buf = require("fs").readFileSync(process.argv[2]);
v.validateBytes(new Uint8Array(buf), { maxIssues: 20 }).then(r => console.log(JSON.stringify(r.issues)))
 .catch(e => { console.error(e); process.exit(1); });"#;
    let o = Command::new("node")
        .args(["-e", script, path_str(&v), path_str(file)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    (
        r["numErrors"].as_u64().unwrap(),
        r["numWarnings"].as_u64().unwrap(),
        r["messages"].to_string(),
    )
}

/// pygltflib's evaluation of the file against `take`'s face markers.
fn evaluate(file: &Path, take: &Take) -> Option<serde_json::Value> {
    let layout = MarkerLayout::default_103();
    let cols: Vec<usize> = layout
        .markers
        .iter()
        .filter(|m| m.role == Role::Face)
        .map(|m| take.marker_index(&m.name).unwrap())
        .collect();
    let frames: Vec<Vec<[f64; 3]>> = (0..take.n_frames())
        .map(|f| {
            cols.iter()
                .map(|&c| take.point(f, c).map(|x| x / 1000.0))
                .collect()
        })
        .collect();
    let want = file.with_extension("want.json");
    std::fs::write(&want, serde_json::json!({ "frames": frames }).to_string()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/it/gltf_eval.py");
    let o = match Command::new("python3")
        .args([path_str(&script), path_str(file), path_str(&want)])
        .output()
    {
        Ok(o) => o,
        Err(_) => {
            crate::common::skip("glTF read-back: python3 is not installed");
            return None;
        }
    };
    let err = String::from_utf8_lossy(&o.stderr);
    if err.contains("No module named 'pygltflib'") {
        crate::common::skip("glTF read-back: pip install pygltflib (tests/requirements.txt)");
        return None;
    }
    assert!(o.status.success(), "{err}");
    Some(serde_json::from_slice(&o.stdout).unwrap())
}

fn face_names() -> Vec<String> {
    MarkerLayout::default_103()
        .markers
        .iter()
        .filter(|m| m.role == Role::Face)
        .map(|m| m.name.clone())
        .collect()
}

#[test]
fn a_synthesised_glb_is_valid_and_its_morph_animation_is_the_clip_unless_node_or_python_is_missing()
{
    let dir = tempfile::tempdir().unwrap();
    let (glb, json) = (dir.path().join("hello.glb"), dir.path().join("hello.json"));
    for out in [&glb, &json] {
        let o = facepem(&[
            "synth",
            "--text",
            "We will meet again at noon.",
            "--emotion",
            "happy",
            "--out",
            path_str(out),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let take = facepem::mocap::read_take(&json, None, &Default::default()).unwrap();
    if validator().is_some() {
        let (errors, warnings, msgs) = validate(&glb);
        assert_eq!((errors, warnings), (0, 0), "{msgs}");
    }
    let Some(r) = evaluate(&glb, &take) else {
        return;
    };
    assert!(r["max_error_mm"].as_f64().unwrap() <= 0.1, "{r}");
    assert_eq!(r["frames"], take.n_frames());
    assert_eq!(
        r["channels"],
        serde_json::json!(["weights"]),
        "no head motion in a synthesised clip"
    );
    assert_eq!(r["markers"], serde_json::json!(face_names()));
    assert_eq!(r["node"], "hello");
    assert_eq!(r["extras"]["emotion"], "happy");
    assert_eq!(r["extras"]["synthetic"], true);
    let segments = take.alignment.as_ref().unwrap().segments();
    let phonemes = r["extras"]["phonemes"].as_array().unwrap();
    assert_eq!(phonemes.len(), segments.len());
    assert_eq!(phonemes[1][2], segments[1].phoneme.symbol());
    let k = r["targets"].as_u64().unwrap();
    assert!((1..=285).contains(&k), "{k} morph targets");
    assert!(r["triangles"].as_u64().unwrap() > 100);
    eprintln!(
        "synthesised clip: {k} morph targets, max error {} mm",
        r["max_error_mm"]
    );

    // glTF has no audio: the recording goes beside the file.
    let wav = dir.path().join("voice.wav");
    let samples = (take.duration() * 16000.0) as usize;
    crate::common::write_wav(&wav, 1, 16000, (0..samples).map(|i| (i % 300) as i16));
    let voiced = dir.path().join("voiced.glb");
    let o = facepem(&[
        "synth",
        "--text",
        "We will meet again at noon.",
        "--emotion",
        "happy",
        "--audio",
        path_str(&wav),
        "--out",
        path_str(&voiced),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let beside = std::fs::read(dir.path().join("voiced.wav")).unwrap();
    assert!(
        beside == std::fs::read(&wav).unwrap(),
        "the WAV beside the clip"
    );
    assert!(voiced.is_file());
}

#[test]
fn a_recorded_take_keeps_its_head_motion_in_gltf_unless_node_or_python_is_missing() {
    let c = shared_corpus();
    let e = c
        .manifest
        .takes
        .iter()
        .find(|t| t.id == "actor3-s02-angry")
        .unwrap();
    let mut take = c.take(e).unwrap();
    facepem::preprocess::fill_gaps(&mut take, &Default::default(), &e.id).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let c3d = dir.path().join("take.c3d");
    facepem::mocap::write_take(&c3d, &take, None, &Default::default()).unwrap();
    let take = facepem::mocap::read_take(&c3d, None, &Default::default()).unwrap();
    let gltf = dir.path().join("take.gltf");
    let o = facepem(&["convert", path_str(&c3d), path_str(&gltf)]);
    assert!(o.status.success(), "{}", stderr(&o));
    if validator().is_some() {
        let (errors, warnings, msgs) = validate(&gltf);
        assert_eq!((errors, warnings), (0, 0), "{msgs}");
    }
    let Some(r) = evaluate(&gltf, &take) else {
        return;
    };
    assert!(r["max_error_mm"].as_f64().unwrap() <= 0.1, "{r}");
    assert_eq!(
        r["channels"],
        serde_json::json!(["weights", "rotation", "translation"])
    );
    eprintln!(
        "recorded take: {} morph targets, max error {} mm",
        r["targets"], r["max_error_mm"]
    );
}

#[test]
fn a_take_with_gaps_or_an_unknown_extension_is_one_line_and_exit_2() {
    let c = shared_corpus();
    let e = c
        .manifest
        .takes
        .iter()
        .find(|t| t.id == "actor2-s03-sad")
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gaps.glb");
    let o = facepem(&["convert", path_str(&c.dir.join(&e.file)), path_str(&out)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(stderr(&o).lines().count(), 1, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("glTF cannot hold a gap"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    let o = facepem(&[
        "synth",
        "--text",
        "Hello.",
        "--emotion",
        "sad",
        "--out",
        path_str(&dir.path().join("x.fbx")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(".glb, .gltf"), "{}", stderr(&o));
}
