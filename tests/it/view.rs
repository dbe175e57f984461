//! The HTML viewer: self-contained, and it draws a face in a real browser.

use crate::common::{facepem, path_str, small_take, stderr};
use facepem::layout::MarkerLayout;
use facepem::mocap::{WriteOptions, write_take};
use facepem::take::Take;
use facepem::view::{ViewOptions, render_html};
use std::path::Path;
use std::process::Command;

/// Loads a page in headless Chromium and returns what it reports drawing:
/// (triangles, share of canvas covered). `None` (printed) without Chromium.
fn render_in_chromium(page: &Path) -> Option<(usize, f64)> {
    let browser = ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|b| Command::new(b).arg("--version").output().is_ok());
    let Some(browser) = browser else {
        crate::common::skip("browser check: Chromium is not installed (apt-get install chromium)");
        return None;
    };
    let profile = tempfile::tempdir().unwrap();
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("run chromium");
    let dom = String::from_utf8_lossy(&out.stdout);
    let attr = |name: &str| {
        let key = format!("data-{name}=\"");
        let at = dom.find(&key).unwrap_or_else(|| {
            panic!(
                "page did not report {name}; chromium said: {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
        dom[at + key.len()..].split('"').next().unwrap().to_string()
    };
    Some((
        attr("triangles").parse().unwrap(),
        attr("coverage").parse().unwrap(),
    ))
}

fn check_page(take: &Take, min_triangles: usize) {
    let html = render_html(
        take,
        &ViewOptions {
            audio_wav: None,
            title: "t".into(),
        },
    )
    .unwrap();
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "the page must not load anything"
    );
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("v.html");
    std::fs::write(&page, html).unwrap();
    if let Some((triangles, coverage)) = render_in_chromium(&page) {
        assert!(triangles >= min_triangles, "{triangles} triangles drawn");
        assert!(
            coverage > 0.05,
            "the face covers only {:.1}% of the canvas",
            100.0 * coverage
        );
    }
}

#[test]
fn a_corpus_take_is_drawn_as_a_face_unless_chromium_is_missing() {
    let mut take = small_take(0.5, 3);
    take.alignment = None;
    check_page(&take, 120);
}

#[test]
fn a_68_landmark_take_without_rest_positions_is_drawn_unless_chromium_is_missing() {
    let layout = MarkerLayout::ibug_68();
    // A flat face from the 103 layout's rest positions of similar landmarks is not
    // needed: any plausible 2D spread works, so use a jittered ellipse of points.
    let n = 3;
    let mut pos = Vec::new();
    for f in 0..n {
        for i in 0..68 {
            let a = i as f64 * 2.399963;
            let r = 60.0 * ((i as f64 + 0.5) / 68.0).sqrt();
            pos.extend([r * a.cos(), 1.2 * r * a.sin() + f as f64 * 0.1, 0.0]);
        }
    }
    let take = Take::new(30.0, layout.names(), pos, vec![true; n * 68]).unwrap();
    check_page(&take, 40);
}

#[test]
fn view_command_writes_the_page_with_audio() {
    let dir = tempfile::tempdir().unwrap();
    let take = dir.path().join("t.c3d");
    write_take(&take, &small_take(0.3, 0), None, &WriteOptions::default()).unwrap();
    let wav = dir.path().join("a.wav");
    crate::common::write_wav(
        &wav,
        1,
        8000,
        (0..2400).map(|i| ((i as f64 * 0.1).sin() * 8000.0) as i16),
    );
    let out = dir.path().join("v.html");
    let o = facepem(&[
        "view",
        path_str(&take),
        "--out",
        path_str(&out),
        "--audio",
        path_str(&wav),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(
        html.contains("data:audio/wav;base64,") && html.contains("\"audio\":\"UklGR"),
        "the WAV is embedded"
    );
    let bad = facepem(&[
        "view",
        path_str(&take),
        "--out",
        path_str(&dir.path().join("v.txt")),
    ]);
    assert_eq!(bad.status.code(), Some(2));
}

/// The page's embedded data.
fn page_data(take: &Take) -> serde_json::Value {
    let html = render_html(take, &ViewOptions::default()).unwrap();
    let start = html.find("const D = ").unwrap() + "const D = ".len();
    let end = start + html[start..].find(";\n").unwrap();
    serde_json::from_str(&html[start..end].replace("<\\/", "</")).unwrap()
}

#[test]
fn a_marker_never_seen_does_not_tilt_the_view() {
    let take = small_take(0.3, 0);
    let mut gappy = take.clone();
    let j = gappy.marker_index("CHEEK03_L").unwrap();
    (0..gappy.n_frames()).for_each(|f| gappy.clear_point(f, j));
    let (a, b) = (page_data(&take), page_data(&gappy));
    for k in 0..9 {
        let (x, y) = (
            a["rotation"][k].as_f64().unwrap(),
            b["rotation"][k].as_f64().unwrap(),
        );
        assert!((x - y).abs() < 0.02, "rotation[{k}]: {x} vs {y}");
    }
    let uses = |d: &serde_json::Value| {
        d["triangles"].as_array().unwrap().iter().any(|t| {
            t.as_array()
                .unwrap()
                .iter()
                .any(|v| v.as_u64() == Some(j as u64))
        })
    };
    assert!(
        uses(&a) && !uses(&b),
        "the unseen marker leaves the surface"
    );
}

#[test]
fn unknown_markers_are_shown_square_on() {
    // The 103 rest face with other names, lying in a z-up lab frame.
    let layout = MarkerLayout::default_103();
    let pts: Vec<[f64; 3]> = layout
        .markers
        .iter()
        .filter(|m| m.role == facepem::layout::Role::Face)
        .map(|m| m.rest.unwrap())
        .collect();
    let labels: Vec<String> = (0..pts.len()).map(|i| format!("P{i}")).collect();
    let pos: Vec<f64> = pts.iter().flat_map(|p| [p[0], -p[2], p[1]]).collect();
    let take = Take::new(100.0, labels, pos, vec![true; pts.len()]).unwrap();
    let d = page_data(&take);
    assert!(d["triangles"].as_array().unwrap().len() > 100);
    // The viewing direction (third row of R) is the lab's y axis: the face's front.
    let r2 = [6, 7, 8].map(|k| d["rotation"][k].as_f64().unwrap());
    assert!(r2[1].abs() > 0.9, "view axis {r2:?}");
}
