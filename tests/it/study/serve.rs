//! The rating server on loopback: what it refuses, what it never serves, and
//! a load test — 50 participants answering at once, the server killed with
//! SIGKILL mid-run and restarted, and no acknowledged answer lost.

use super::{PARTICIPANTS, fresh_study};
use crate::common::{facepem, path_str, stderr};
use crate::edit::page::Server;
use facepem::study::export::Study;
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

fn serve(dir: &Path) -> Server {
    Server::start(&["study", "serve", path_str(dir), "--addr", "127.0.0.1:0"])
}

fn post(s: &Server, path: &str, body: serde_json::Value) -> (u16, serde_json::Value) {
    let (code, body) = s.request("POST", path, &body.to_string());
    (
        code,
        serde_json::from_str(&body).unwrap_or(serde_json::Value::Null),
    )
}

#[test]
fn the_server_checks_every_input_and_never_serves_the_key() {
    let (_keep, dir) = fresh_study();
    let study = Study::load(&dir).unwrap();
    let server = serve(&dir);
    assert!(
        server.url.starts_with("http://127.0.0.1:"),
        "{}",
        server.url
    );
    let me = &study.participants[0];
    let clip = &me.order[0];

    for path in [
        "/key.json",
        "/study.json",
        "/responses.sqlite",
        "/stimuli/x.json",
    ] {
        assert_eq!(server.request("GET", path, "").0, 404, "{path}");
    }
    let (code, _) = server.request("GET", &format!("/api/stimulus/{clip}?code=WRONG"), "");
    assert_eq!(code, 403);
    for bad in ["..%2Fkey", "key", "c00000000"] {
        let (code, _) = server.request("GET", &format!("/api/stimulus/{bad}?code={}", me.code), "");
        assert_eq!(code, 404, "{bad}");
    }
    let (code, body) = server.request("GET", &format!("/api/stimulus/{clip}?code={}", me.code), "");
    assert_eq!(code, 200);
    assert!(body.contains("\"positions\""));

    assert_eq!(
        post(&server, "/api/session", serde_json::json!({"code": "NOPE"})).0,
        403
    );
    assert_eq!(server.request("POST", "/api/session", "{not json").0, 400);
    let (code, s) = post(
        &server,
        "/api/session",
        serde_json::json!({"code": me.code.to_lowercase()}),
    );
    assert_eq!(code, 200, "codes are case-blind");
    assert_eq!(s["order"], serde_json::json!(me.order));

    let answer = |emotion: &str, x: i64| {
        post(
            &server,
            "/api/answer",
            serde_json::json!({"code": me.code, "clip": clip, "emotion": emotion, "expressiveness": x}),
        )
    };
    assert_eq!(answer("happy", 5).0, 409, "an answer before any play");
    let play = || {
        post(
            &server,
            "/api/play",
            serde_json::json!({"code": me.code, "clip": clip}),
        )
    };
    for n in 1..=3 {
        let (code, r) = play();
        assert_eq!((code, r["plays"].as_u64()), (200, Some(n)));
    }
    assert_eq!(play().0, 409, "a fourth play");
    assert_eq!(answer("joyful", 5).0, 400);
    assert_eq!(answer("happy", 0).0, 400);
    assert_eq!(answer("happy", 11).0, 400);
    let (code, r) = answer("na", 2);
    assert_eq!((code, r["stored"].as_bool()), (200, Some(true)));
    let (code, r) = answer("na", 2);
    assert_eq!(
        (code, r["stored"].as_bool()),
        (200, Some(false)),
        "a retry is not stored twice"
    );
    assert_eq!(answer("sad", 2).0, 409, "answers are final");

    // Another participant sees only their own progress.
    let (_, other) = post(
        &server,
        "/api/session",
        serde_json::json!({"code": study.participants[1].code}),
    );
    assert_eq!(other["answered"], serde_json::json!([]));
    let (_, mine) = post(
        &server,
        "/api/session",
        serde_json::json!({"code": me.code}),
    );
    assert_eq!(mine["answered"], serde_json::json!([clip]));
    server.stop();

    let out = dir.join("out.csv");
    let o = facepem(&[
        "study",
        "export-ratings",
        path_str(&dir),
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        format!(
            "participant,clip,emotion,expressiveness\n{},{clip},na,2\n",
            me.code
        )
    );
}

/// The answer participant `p` gives to the `i`-th clip of their order.
fn answer_of(p: usize, i: usize) -> (&'static str, i64) {
    (
        ["happy", "angry", "sad", "na"][(p + i) % 4],
        1 + ((3 * p + i) % 10) as i64,
    )
}

/// Runs every participant from where they are until done or the server goes
/// away; returns the (participant, clip) of each acknowledged answer.
/// With `retry`, a failed request is sent again (as a participant clicks
/// again) and failing five times is a test failure; without, the first
/// failure ends the participant (the server is being killed).
fn answer_all(
    url: &str,
    study: &Study,
    acked: &Mutex<BTreeSet<(String, String)>>,
    count: &AtomicUsize,
    retry: bool,
) {
    let agent = ureq::Agent::new_with_defaults();
    let post = |path: &str, body: serde_json::Value| -> Option<serde_json::Value> {
        let mut last = String::new();
        for _ in 0..if retry { 5 } else { 1 } {
            let sent = agent
                .post(&format!("{url}{path}"))
                .header("Content-Type", "application/json")
                .send(body.to_string().as_bytes());
            match sent.and_then(|mut r| r.body_mut().read_to_vec()) {
                Ok(bytes) => return serde_json::from_slice(&bytes).ok(),
                Err(e) => last = e.to_string(),
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert!(!retry, "{path} {body}: {last}");
        None
    };
    std::thread::scope(|s| {
        for (p, who) in study.participants.iter().enumerate() {
            let post = &post;
            s.spawn(move || {
                let Some(session) = post("/api/session", serde_json::json!({"code": who.code})) else { return };
                let done: BTreeSet<String> = serde_json::from_value(session["answered"].clone()).unwrap();
                for (i, clip) in who.order.iter().enumerate().filter(|(_, c)| !done.contains(*c)) {
                    if post("/api/play", serde_json::json!({"code": who.code, "clip": clip})).is_none() {
                        return;
                    }
                    let (e, x) = answer_of(p, i);
                    let body = serde_json::json!({"code": who.code, "clip": clip, "emotion": e, "expressiveness": x});
                    match post("/api/answer", body) {
                        Some(r) if r["stored"].is_boolean() => {
                            acked.lock().unwrap().insert((who.code.clone(), clip.clone()));
                            count.fetch_add(1, Ordering::SeqCst);
                        }
                        _ => return,
                    }
                }
            });
        }
    });
}

fn stored(dir: &Path, study: &Study) -> Vec<facepem::study::responses::Answer> {
    facepem::study::responses::Responses::open_existing(dir, study)
        .unwrap()
        .answers()
        .unwrap()
}

#[test]
fn fifty_participants_at_once_and_a_sigkill_lose_no_acknowledged_answer() {
    let (_keep, dir) = fresh_study();
    let study = Study::load(&dir).unwrap();
    assert_eq!(study.participants.len(), PARTICIPANTS);
    let total = PARTICIPANTS * study.clips.len();
    let acked = Mutex::new(BTreeSet::new());
    let count = AtomicUsize::new(0);

    // Kill the server once about a third of the answers are in.
    let first = serve(&dir);
    let url = first.url.trim_end_matches('/').to_string();
    let pid = first.child.id() as i32;
    std::thread::scope(|s| {
        let answering = s.spawn(|| answer_all(&url, &study, &acked, &count, false));
        // Not forever: a server that refuses every answer ends the answering
        // early (the count below then fails), a stuck one fails here.
        let start = std::time::Instant::now();
        while count.load(Ordering::SeqCst) < total / 3 && !answering.is_finished() {
            assert!(
                start.elapsed() < std::time::Duration::from_secs(120),
                "a third of the answers not in after two minutes"
            );
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        unsafe { libc::kill(pid, libc::SIGKILL) };
    });
    drop(first);
    let before_kill = acked.lock().unwrap().clone();
    assert!(
        before_kill.len() >= total / 3 && before_kill.len() < total,
        "{} acknowledged",
        before_kill.len()
    );
    let kept: BTreeSet<(String, String)> = stored(&dir, &study)
        .into_iter()
        .map(|a| (a.participant, a.clip))
        .collect();
    let lost: Vec<_> = before_kill.difference(&kept).collect();
    assert!(
        lost.is_empty(),
        "acknowledged before SIGKILL but lost: {lost:?}"
    );

    // Restarted, everyone resumes where they were and finishes.
    let second = serve(&dir);
    answer_all(
        second.url.trim_end_matches('/'),
        &study,
        &acked,
        &count,
        true,
    );
    second.stop();
    let all = stored(&dir, &study);
    assert_eq!(all.len(), total, "every answer once");
    for a in &all {
        let p = study
            .participants
            .iter()
            .position(|w| w.code == a.participant)
            .unwrap();
        let i = study.participants[p]
            .order
            .iter()
            .position(|c| *c == a.clip)
            .unwrap();
        let (e, x) = answer_of(p, i);
        assert_eq!((a.emotion.name(), a.expressiveness as i64), (e, x), "{a:?}");
        assert!((1..=3).contains(&a.plays), "{a:?}");
    }
    // The analysis reads the database: 50 answers per condition and comparison.
    let o = facepem(&["study", "analyze", path_str(&dir), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let anova = v["anova"].as_array().unwrap();
    assert_eq!(anova.len(), 3);
    for c in anova {
        let n: Vec<u64> = c["n"]
            .as_object()
            .unwrap()
            .values()
            .map(|x| x.as_u64().unwrap())
            .collect();
        assert_eq!(n, [50, 50], "{c}");
    }
    // An answer committed as the server died may never have been
    // acknowledged (the participant then resumes past it): allowed, and counted.
    let acked = acked.lock().unwrap();
    assert!(
        acked.len() <= total && total - acked.len() <= 2,
        "{} acknowledged",
        acked.len()
    );
    eprintln!(
        "load test: {} of {total} answers acknowledged before SIGKILL, all {} kept after it ({} committed unacknowledged)",
        before_kill.len(),
        kept.len(),
        total - acked.len()
    );
}

#[test]
fn a_response_store_of_another_format_version_or_plan_is_refused() {
    use facepem::study::responses::Responses;
    let (_keep, dir) = fresh_study();
    let study = Study::load(&dir).unwrap();
    drop(Responses::open(&dir, &study).unwrap());
    let db = dir.join("responses.sqlite");
    let set = |key: &str, value: &str| {
        let c = rusqlite::Connection::open(&db).unwrap();
        c.execute("UPDATE meta SET value = ?2 WHERE key = ?1", [key, value])
            .unwrap();
    };
    let refusal = || match Responses::open(&dir, &study) {
        Ok(_) => String::new(),
        Err(e) => e.to_string(),
    };
    // Each field alone is enough to refuse the store.
    set("version", "2");
    let e = refusal();
    assert!(
        e.contains("version 1") && e.contains("found 'facepem-study-responses' version 2"),
        "{e}"
    );
    set("version", "1");
    set("format", "facepem-other");
    let e = refusal();
    assert!(e.contains("found 'facepem-other' version 1"), "{e}");
    set("format", "facepem-study-responses");
    assert_eq!(refusal(), "", "restored, the store opens");
    set("plan", "xxh3-0000000000000000");
    let e = refusal();
    assert!(
        e.contains("another export (plan xxh3-0000000000000000)"),
        "{e}"
    );
}
