//! The editor page in headless Chromium, driven over the DevTools protocol
//! (`headless_chrome`) against the real server on loopback: move a slider,
//! see the POV bars change, ask for more happiness, undo, redo, save — and the
//! saved list reproduces the saved take through `facepem edit --ops`.

use super::cli::files;
use crate::common::{path_str, stderr};
use headless_chrome::protocol::cdp::Page::CaptureScreenshotFormatOption;
use headless_chrome::{Browser, LaunchOptions, Tab, browser::tab::point::Point};
use std::ffi::OsStr;
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The editor server for one take; stopped (SIGTERM) on drop.
pub(crate) struct Server {
    pub(crate) child: Child,
    pub(crate) url: String,
    /// Kept open: a closed pipe would kill the server at its next line.
    _stderr: BufReader<std::process::ChildStderr>,
}

impl Server {
    pub(crate) fn start(args: &[&str]) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_facepem"))
            .args(args)
            .env("FACEPEM_CACHE", crate::common::test_cache())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start the editor");
        let mut err = BufReader::new(child.stderr.take().unwrap());
        let mut line = String::new();
        err.read_line(&mut line).unwrap();
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("http://"))
            .unwrap_or_else(|| panic!("the editor did not say where it listens: {line}"))
            .to_string();
        Server {
            child,
            url,
            _stderr: err,
        }
    }

    /// Stops the server as a shell would; it exits as a shell expects.
    pub(crate) fn stop(mut self) {
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let status = self.child.wait().unwrap();
        assert_eq!(
            status.code(),
            Some(128 + libc::SIGTERM),
            "the editor exited with {status} on SIGTERM"
        );
    }

    /// A raw HTTP request: the status code and body.
    pub(crate) fn request(&self, method: &str, path: &str, body: &str) -> (u16, String) {
        let host = self.url.trim_start_matches("http://").trim_end_matches('/');
        let mut s = std::net::TcpStream::connect(host).unwrap();
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        )
        .unwrap();
        let mut resp = String::new();
        s.read_to_string(&mut resp).unwrap();
        let code = resp.split_whitespace().nth(1).unwrap().parse().unwrap();
        (
            code,
            resp.split("\r\n\r\n").nth(1).unwrap_or("").to_string(),
        )
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
    }
}

pub(crate) fn browser() -> Option<Browser> {
    let path = ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .into_iter()
        .find(|p| std::path::Path::new(p).exists());
    let Some(path) = path else {
        crate::common::skip("editor page: Chromium is not installed (apt-get install chromium)");
        return None;
    };
    let args: Vec<&OsStr> = [
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-quic",
    ]
    .iter()
    .map(OsStr::new)
    .collect();
    let opts = LaunchOptions::default_builder()
        .path(Some(path.into()))
        .sandbox(false)
        .headless(true)
        .window_size(Some((1100, 820)))
        .idle_browser_timeout(Duration::from_secs(120))
        .args(args)
        .build()
        .unwrap();
    // A loaded machine can miss the launch's 30 s wait: try again.
    let mut last = None;
    for _ in 0..3 {
        match Browser::new(opts.clone()) {
            Ok(b) => return Some(b),
            Err(e) => last = Some(e),
        }
    }
    panic!("could not launch Chromium: {last:?}")
}

pub(crate) fn eval(tab: &Tab, js: &str) -> serde_json::Value {
    tab.evaluate(js, false)
        .unwrap()
        .value
        .unwrap_or(serde_json::Value::Null)
}

/// Waits until the page is idle with `ops` ops in its list.
fn settle(tab: &Tab, ops: usize) {
    let t = Instant::now();
    let js = format!(
        "document.body.dataset.ready === '1' && document.body.dataset.busy === '0' && document.body.dataset.ops === '{ops}'"
    );
    while eval(tab, &js) != serde_json::Value::Bool(true) {
        let status = eval(tab, "document.getElementById('status').textContent");
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the page did not settle at {ops} ops: {status}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The POV the bars show (their full-precision values).
fn pov(tab: &Tab) -> [f64; 3] {
    ["happy", "angry", "sad"].map(|e| {
        eval(
            tab,
            &format!("+document.getElementById('pov-{e}').dataset.value"),
        )
        .as_f64()
        .unwrap()
    })
}

/// Each bar's drawn share of its track, against its POV on the 0–10 scale:
/// what a person sees, not the style the page set.
fn assert_bars_show_the_pov(tab: &Tab) {
    // The bars ease to a new width over 0.15 s.
    std::thread::sleep(Duration::from_millis(400));
    let pov = pov(tab);
    for (k, e) in ["happy", "angry", "sad"].iter().enumerate() {
        let share = eval(
            tab,
            &format!(
                "document.getElementById('fill-{e}').getBoundingClientRect().width / \
                 document.getElementById('fill-{e}').parentElement.getBoundingClientRect().width"
            ),
        )
        .as_f64()
        .unwrap();
        let want = pov[k].clamp(0.0, 10.0) / 10.0;
        // The track is ~250 px wide; 0.02 (5 px) allows for rounding.
        assert!(
            (share - want).abs() < 0.02,
            "{e}: the bar shows {share}, the POV is {}",
            pov[k]
        );
    }
}

fn bar_width(tab: &Tab, e: &str) -> String {
    eval(
        tab,
        &format!("document.getElementById('fill-{e}').style.width"),
    )
    .as_str()
    .unwrap()
    .to_string()
}

#[test]
fn the_editor_page_edits_shows_the_cue_undoes_and_saves_unless_chromium_is_missing() {
    let Some(browser) = browser() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (take, align, neutral) = files("actor2-s05-sad");
    let out = dir.path().join("edited.c3d");
    let server = Server::start(&[
        "edit",
        path_str(&take),
        "--serve",
        "--addr",
        "127.0.0.1:0",
        "--out",
        path_str(&out),
        "--neutral",
        path_str(&neutral),
        "--alignment",
        path_str(&align),
    ]);
    assert!(
        server.url.starts_with("http://127.0.0.1:"),
        "{}",
        server.url
    );

    // Inputs are checked by the server, whatever a page sends.
    let (code, body) = server.request("POST", "/api/ops", r#"{"format": "facepem-edit-ops", "version": 1, "ops": [{"op": "scale", "region": "ears", "factor": 2}]}"#);
    assert_eq!(code, 400, "{body}");
    assert!(body.contains("no region ears"), "{body}");
    let (code, body) = server.request("POST", "/api/ops", "{not json");
    assert_eq!(code, 400, "{body}");
    let (code, _) = server.request("GET", "/api/weights?frame=99999", "");
    assert_eq!(code, 400);

    let tab = browser.new_tab().unwrap();
    tab.navigate_to(&server.url)
        .unwrap()
        .wait_until_navigated()
        .unwrap();
    settle(&tab, 0);
    let triangles = eval(&tab, "D.triangles.length").as_u64().unwrap();
    assert!(triangles > 100, "the face has {triangles} triangles");
    let phonemes = eval(&tab, "D.segments.length").as_u64().unwrap();
    assert!(phonemes > 20, "the timeline has {phonemes} phonemes");
    let p0 = pov(&tab);
    let w0 = bar_width(&tab, "sad");
    assert_bars_show_the_pov(&tab);

    // Scrub to a frame, then drag a mouth slider far to the right: a real click.
    eval(&tab, "seek(400); refreshWeights()");
    std::thread::sleep(Duration::from_millis(200));
    let slider = tab.wait_for_element("#w-mouth-0").unwrap();
    slider.scroll_into_view().unwrap();
    let b = slider.get_box_model().unwrap().content_viewport();
    tab.click_point(Point {
        x: b.x + 0.95 * b.width,
        y: b.y + b.height / 2.0,
    })
    .unwrap();
    settle(&tab, 1);
    let p1 = pov(&tab);
    assert!(
        p0.iter().zip(&p1).any(|(a, b)| (a - b).abs() > 1e-3),
        "the POV did not change: {p0:?} -> {p1:?}"
    );
    let op = eval(&tab, "JSON.stringify(ops[0])");
    assert!(op.as_str().unwrap().contains(r#""frame":400"#), "{op}");

    // More happy: the happy bar grows by about one POV unit.
    tab.wait_for_element("#more-happy")
        .unwrap()
        .click()
        .unwrap();
    settle(&tab, 2);
    let p2 = pov(&tab);
    assert!(p2[0] - p1[0] > 0.5, "more happy: {} -> {}", p1[0], p2[0]);
    assert_ne!(bar_width(&tab, "happy"), "0%");
    assert_bars_show_the_pov(&tab);
    if let Some(dir) = std::env::var_os("FACEPEM_SCREENSHOT_DIR") {
        let png = tab
            .capture_screenshot(CaptureScreenshotFormatOption::Png, None, None, true)
            .unwrap();
        std::fs::write(std::path::Path::new(&dir).join("editor.png"), png).unwrap();
    }

    // Undo twice: back to the take as recorded; redo twice: the edit again.
    tab.wait_for_element("#undo").unwrap().click().unwrap();
    settle(&tab, 1);
    assert_eq!(pov(&tab), p1);
    tab.wait_for_element("#undo").unwrap().click().unwrap();
    settle(&tab, 0);
    assert_eq!(pov(&tab), p0);
    assert_eq!(bar_width(&tab, "sad"), w0);
    tab.wait_for_element("#redo").unwrap().click().unwrap();
    settle(&tab, 1);
    tab.wait_for_element("#redo").unwrap().click().unwrap();
    settle(&tab, 2);
    assert_eq!(pov(&tab), p2);

    // Save: the take and its list; the list reproduces the take exactly.
    tab.wait_for_element("#save").unwrap().click().unwrap();
    let t = Instant::now();
    while eval(&tab, "document.body.dataset.saved || ''")
        == serde_json::Value::String(String::new())
    {
        assert!(t.elapsed() < Duration::from_secs(20), "not saved");
        std::thread::sleep(Duration::from_millis(50));
    }
    let saved_ops = dir.path().join("edited.c3d.ops.json");
    assert!(out.exists() && saved_ops.exists());
    server.stop();
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names.len(), 2, "only the take and its list: {names:?}");
    let again = dir.path().join("again.c3d");
    let o = super::cli::edit(
        &take,
        &saved_ops,
        &again,
        Some((&neutral, &align)),
        &["--json"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read(&out).unwrap() == std::fs::read(&again).unwrap(),
        "the saved list does not reproduce the saved take"
    );
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!((r["pov"]["happy"].as_f64().unwrap() - p2[0]).abs() < 1e-9);
}
