//! C3D interoperability with an independent implementation: the PyPI `c3d` package.
//! Skipped (with the reason printed) only where python3 is absent.

use crate::common::small_take;
use facepem::mocap::{PointStorage, ReadOptions, WriteOptions, read_take, write_take};
use std::process::Command;

/// Runs a Python snippet; `None` (after printing why) when python3 is absent.
fn python(script: &str) -> Option<String> {
    let out = match Command::new("python3").arg("-c").arg(script).output() {
        Ok(o) => o,
        Err(_) => {
            crate::common::skip("c3d interop: python3 is not installed");
            return None;
        }
    };
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "python failed (install the test requirements: pip install -r tests/requirements.txt):\n{err}"
    );
    Some(String::from_utf8(out.stdout).unwrap())
}

const READ_WITH_PYC3D: &str = r#"
import json, warnings
warnings.simplefilter("ignore")
import c3d
r = c3d.Reader(open(PATH, "rb"))
frames = [[[float(v) for v in p[:4]] for p in pts] for _, pts, _ in r.read_frames()]
print(json.dumps({"rate": float(r.point_rate), "labels": [l.strip() for l in r.point_labels], "frames": frames}))
"#;

#[test]
fn files_written_by_facepem_open_in_pyc3d_unless_python_is_missing() {
    let take = small_take(0.25, 4);
    let dir = tempfile::tempdir().unwrap();
    for (name, storage, tol) in [
        ("f.c3d", PointStorage::Float, 1e-4),
        ("i.c3d", PointStorage::Integer(0.01), 0.0051),
    ] {
        let path = dir.path().join(name);
        write_take(
            &path,
            &take,
            None,
            &WriteOptions {
                c3d_storage: storage,
            },
        )
        .unwrap();
        let script = READ_WITH_PYC3D.replace("PATH", &format!("{:?}", path.to_str().unwrap()));
        let Some(out) = python(&script) else { return };
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["rate"].as_f64(), Some(120.0));
        let labels: Vec<&str> = v["labels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|l| l.as_str().unwrap())
            .collect();
        assert_eq!(labels, take.labels());
        let frames = v["frames"].as_array().unwrap();
        assert_eq!(frames.len(), take.n_frames());
        for (f, frame) in frames.iter().enumerate() {
            for (j, p) in frame.as_array().unwrap().iter().enumerate() {
                let p: Vec<f64> = p
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                assert_eq!(
                    p[3] < 0.0,
                    !take.is_valid(f, j),
                    "{name} validity at frame {f} marker {j}"
                );
                if take.is_valid(f, j) {
                    let q = take.point(f, j);
                    assert!(
                        (0..3).all(|k| (p[k] - q[k]).abs() <= tol),
                        "{name} frame {f} marker {j}: {p:?} vs {q:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn files_written_by_pyc3d_open_in_facepem_unless_python_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    for (name, scale) in [("pf.c3d", -1.0), ("pi.c3d", 0.05)] {
        let path = dir.path().join(name);
        let script = format!(
            r#"
import warnings; warnings.simplefilter("ignore")
import numpy as np, c3d
w = c3d.Writer(point_rate=250.0, point_scale={scale})
w.set_point_labels(["Nose", "ChinTip", "LipUpper", "LipLower"])
frames = []
for f in range(7):
    pts = np.zeros((4, 5), dtype=np.float32)
    for j in range(4):
        pts[j, :3] = [10.0 * j + 0.25 * f, -3.5 * j + 1.0, 100.0 + f * 0.5]
    if f == 3:
        pts[2, 3] = -1
    frames.append((pts, np.zeros((0, 0))))
w.add_frames(frames)
with open({path:?}, "wb") as h:
    w.write(h)
"#,
            path = path.to_str().unwrap()
        );
        if python(&script).is_none() {
            return;
        }
        let take = read_take(&path, None, &ReadOptions::default()).unwrap();
        assert_eq!(take.fps(), 250.0);
        assert_eq!(take.labels(), ["Nose", "ChinTip", "LipUpper", "LipLower"]);
        assert_eq!(take.n_frames(), 7);
        assert!(!take.is_valid(3, 2) && take.is_valid(3, 1) && take.is_valid(4, 2));
        let tol = if scale < 0.0 { 1e-5 } else { 0.025 + 1e-9 };
        for f in 0..7 {
            for j in 0..4 {
                if take.is_valid(f, j) {
                    let want = [
                        10.0 * j as f64 + 0.25 * f as f64,
                        -3.5 * j as f64 + 1.0,
                        100.0 + f as f64 * 0.5,
                    ];
                    let got = take.point(f, j);
                    assert!(
                        (0..3).all(|k| (got[k] - want[k]).abs() <= tol),
                        "{name} f{f} m{j}: {got:?} vs {want:?}"
                    );
                }
            }
        }
    }
}
