//! `facepem study serve DIR`: the rating page of Section 4.1 on a local HTTP
//! server (axum), its answers in SQLite ([`Responses`]).
//!
//! A participant enters their code; the page asks for their session
//! (`POST /api/session`: their order and what they answered and played),
//! fetches each clip in turn (`GET /api/stimulus/ID?code=CODE`, only the
//! clips of their own order), counts each play with the server
//! (`POST /api/play`, at most three) and sends the answer (`POST
//! /api/answer`: emotion happy, angry, sad or na, expressiveness 1–10), which
//! is committed before the reply. Reloading resumes at the first clip not
//! answered. The server reads only `study.json` and `stimuli/`: the key,
//! the plan and the responses of others are never served. Every input is
//! checked here, whatever the page sends.

use super::Perceived;
use super::export::{STIMULI_DIR, Study};
use super::responses::{MAX_PLAYS, Responses, Stored, now_ms};
use crate::error::{Error, Result};
use axum::Router;
use axum::extract::{DefaultBodyLimit, Path as UrlPath, Query, State};
use axum::http::{StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

const TEMPLATE: &str = include_str!("study.html");
const MAX_BODY: usize = 4096;

struct Server {
    study: Study,
    /// Each participant's clips, for checking what they may fetch and answer.
    allowed: Vec<HashSet<String>>,
    stimuli: PathBuf,
    responses: Mutex<Responses>,
    page: String,
}

type Shared = Arc<Server>;

/// Serves the study in `dir` on `addr` (`host:port`, port 0 for a free one)
/// until `until` completes; `on_listen` receives the page's address.
pub fn serve(
    dir: &Path,
    addr: &str,
    on_listen: impl FnOnce(&str),
    until: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<()> {
    let study = Study::load(dir)?;
    if study.shard.is_some() {
        return Err(Error::invalid(format!(
            "{}: one shard of an export; join them with facepem study merge first",
            dir.display()
        )));
    }
    let responses = Responses::open(dir, &study)?;
    let allowed = study
        .participants
        .iter()
        .map(|p| p.order.iter().cloned().collect())
        .collect();
    let server = Arc::new(Server {
        allowed,
        stimuli: dir.join(STIMULI_DIR),
        responses: Mutex::new(responses),
        page: crate::view::fill_page(TEMPLATE, &format!("{{\"maxPlays\": {MAX_PLAYS}}}")),
        study,
    });
    crate::http::serve(addr, router(server), on_listen, until)
}

fn router(state: Shared) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/api/session", post(session))
        .route("/api/stimulus/{clip}", get(stimulus))
        .route("/api/play", post(play))
        .route("/api/answer", post(answer))
        .layer(DefaultBodyLimit::max(MAX_BODY))
        .with_state(state)
}

fn fail(status: StatusCode, msg: impl Into<String>) -> Response {
    let body = serde_json::json!({ "error": msg.into() });
    (status, axum::Json(body)).into_response()
}

fn internal(e: Error) -> Response {
    fail(StatusCode::INTERNAL_SERVER_ERROR, e.to_string())
}

impl Server {
    /// The participant with this code, or the reply refusing it.
    fn who(&self, code: &str) -> std::result::Result<usize, Response> {
        self.study
            .participants
            .iter()
            .position(|p| p.code == code.trim().to_ascii_uppercase())
            .ok_or_else(|| fail(StatusCode::FORBIDDEN, "unknown participant code"))
    }

    /// The participant and a clip of their own order.
    fn who_and_clip(&self, code: &str, clip: &str) -> std::result::Result<usize, Response> {
        let p = self.who(code)?;
        match self.allowed[p].contains(clip) {
            true => Ok(p),
            false => Err(fail(StatusCode::NOT_FOUND, "no such clip in your session")),
        }
    }

    fn responses(&self) -> std::sync::MutexGuard<'_, Responses> {
        self.responses.lock().unwrap_or_else(|e| e.into_inner())
    }
}

async fn index(State(s): State<Shared>) -> Html<String> {
    Html(s.page.clone())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CodeBody {
    code: String,
}

#[derive(Serialize)]
struct SessionReply<'a> {
    code: &'a str,
    order: &'a [String],
    answered: Vec<String>,
    plays: std::collections::BTreeMap<String, u32>,
    max_plays: u32,
}

async fn session(State(s): State<Shared>, body: axum::body::Bytes) -> Response {
    let Ok(b) = serde_json::from_slice::<CodeBody>(&body) else {
        return fail(StatusCode::BAD_REQUEST, "expected {\"code\": \"...\"}");
    };
    let p = match s.who(&b.code) {
        Ok(p) => p,
        Err(r) => return r,
    };
    let me = &s.study.participants[p];
    let progress = match s.responses().progress(&me.code) {
        Ok(g) => g,
        Err(e) => return internal(e),
    };
    axum::Json(SessionReply {
        code: &me.code,
        order: &me.order,
        answered: progress.answered,
        plays: progress.plays,
        max_plays: MAX_PLAYS,
    })
    .into_response()
}

#[derive(Deserialize)]
struct CodeQuery {
    code: String,
}

async fn stimulus(
    State(s): State<Shared>,
    UrlPath(clip): UrlPath<String>,
    Query(q): Query<CodeQuery>,
) -> Response {
    if let Err(r) = s.who_and_clip(&q.code, &clip) {
        return r;
    }
    // `clip` is one of the study's own ids (checked above): no path escapes.
    let path = s.stimuli.join(format!("{clip}.json"));
    match std::fs::read(&path) {
        Ok(bytes) => ([(header::CONTENT_TYPE, "application/json")], bytes).into_response(),
        Err(e) => internal(Error::io(&path, e)),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlayBody {
    code: String,
    clip: String,
}

async fn play(State(s): State<Shared>, body: axum::body::Bytes) -> Response {
    let Ok(b) = serde_json::from_slice::<PlayBody>(&body) else {
        return fail(StatusCode::BAD_REQUEST, "expected {\"code\", \"clip\"}");
    };
    let p = match s.who_and_clip(&b.code, &b.clip) {
        Ok(p) => p,
        Err(r) => return r,
    };
    let code = &s.study.participants[p].code;
    match s.responses().play(code, &b.clip, now_ms()) {
        Ok(Some(plays)) => axum::Json(serde_json::json!({ "plays": plays })).into_response(),
        Ok(None) => fail(
            StatusCode::CONFLICT,
            format!("played {MAX_PLAYS} times already, or answered"),
        ),
        Err(e) => internal(e),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AnswerBody {
    code: String,
    clip: String,
    emotion: String,
    expressiveness: i64,
}

async fn answer(State(s): State<Shared>, body: axum::body::Bytes) -> Response {
    let Ok(b) = serde_json::from_slice::<AnswerBody>(&body) else {
        return fail(
            StatusCode::BAD_REQUEST,
            "expected {\"code\", \"clip\", \"emotion\", \"expressiveness\"}",
        );
    };
    let p = match s.who_and_clip(&b.code, &b.clip) {
        Ok(p) => p,
        Err(r) => return r,
    };
    let emotion = match b.emotion.as_str() {
        "happy" => Perceived::Happy,
        "angry" => Perceived::Angry,
        "sad" => Perceived::Sad,
        "na" => Perceived::Na,
        _ => return fail(StatusCode::BAD_REQUEST, "emotion: happy, angry, sad or na"),
    };
    if !(1..=10).contains(&b.expressiveness) {
        return fail(StatusCode::BAD_REQUEST, "expressiveness: 1 to 10");
    }
    let code = &s.study.participants[p].code;
    let stored = s
        .responses()
        .answer(code, &b.clip, emotion, b.expressiveness as u8, now_ms());
    match stored {
        Ok(Stored::New) => axum::Json(serde_json::json!({ "stored": true })).into_response(),
        Ok(Stored::Repeated) => axum::Json(serde_json::json!({ "stored": false })).into_response(),
        Ok(Stored::Conflict) => fail(StatusCode::CONFLICT, "this clip is answered already"),
        Ok(Stored::NotPlayed) => fail(StatusCode::CONFLICT, "play the clip before answering"),
        Err(e) => internal(e),
    }
}
