//! `facepem edit TAKE --serve`: the editor page on a local HTTP server (axum).
//!
//! The page holds the operation list and its undo history; every change
//! sends the whole list (`POST /api/ops`), which the server checks and
//! applies (only the new ops when the list extends the last one), and
//! answers with the cue. The page then fetches the edited markers
//! (`GET /api/frames`, little-endian `f32`) and the weights at the current
//! frame (`GET /api/weights?frame=N`) for its sliders. `POST /api/save`
//! writes the take and its list beside it (`OUT.ops.json`), so that
//! `facepem edit TAKE --ops OUT.ops.json --out OUT` reproduces it byte for
//! byte. The server binds to loopback unless told otherwise; the page is
//! self-contained.

use super::ops::{Op, OpList};
use super::{EditReport, Editor};
use crate::error::{Error, Result};
use crate::mocap::{TakeFormat, WriteOptions};
use axum::Router;
use axum::extract::{DefaultBodyLimit, Query, State};
use axum::http::{StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

const TEMPLATE: &str = include_str!("editor.html");
/// The largest operation list the server reads.
const MAX_BODY: usize = 1 << 20;

/// How the editor is served and where it saves.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// `host:port`; port 0 picks a free one.
    pub addr: String,
    /// The edited take's path; the list goes beside it ([`ops_path`]).
    pub out: PathBuf,
    pub format: TakeFormat,
    pub write: WriteOptions,
    /// The edit to start from.
    pub start: OpList,
    /// The page's title.
    pub title: String,
}

/// Where the editor saves the operation list of the take `out`.
pub fn ops_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".ops.json");
    out.with_file_name(name)
}

struct Session {
    base: Editor,
    current: Editor,
    ops: Vec<Op>,
    report: EditReport,
    config: ServeConfig,
    page: String,
}

type Shared = Arc<Mutex<Session>>;

/// Serves the editor until `until` completes (the command line passes a
/// future that never does: its interrupt handler ends the process, as it
/// ends every command); `on_listen` receives the page's address once the
/// server listens.
pub fn serve(
    editor: Editor,
    config: ServeConfig,
    on_listen: impl FnOnce(&str),
    until: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<()> {
    let page = page(&editor, &config.title)?;
    let mut current = editor.clone();
    let report = current.apply_all(&config.start.ops)?;
    let session = Session {
        base: editor,
        current,
        ops: config.start.ops.clone(),
        report,
        config,
        page,
    };
    let addr = session.config.addr.clone();
    crate::http::serve(
        &addr,
        router(Arc::new(Mutex::new(session))),
        on_listen,
        until,
    )
}

fn router(state: Shared) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/api/state", get(state_of))
        .route("/api/ops", post(set_ops))
        .route("/api/frames", get(frames))
        .route("/api/weights", get(weights))
        .route("/api/save", post(save))
        .layer(DefaultBodyLimit::max(MAX_BODY))
        .with_state(state)
}

/// The page: the face, the regions' components and the phonemes.
fn page(editor: &Editor, title: &str) -> Result<String> {
    #[derive(Serialize)]
    struct Region<'a> {
        name: &'a str,
        /// Standard deviation of each component over the training motion.
        sd: Vec<f64>,
    }
    let take = editor.take();
    let face = crate::view::page_data(
        take,
        &crate::view::ViewOptions {
            audio_wav: None,
            title: format!("{title} — facepem editor"),
        },
    )?;
    let regions: Vec<Region> = editor
        .model()
        .regions
        .iter()
        .map(|p| Region {
            name: p.region.name(),
            sd: p.variances.iter().map(|v| v.sqrt()).collect(),
        })
        .collect();
    let extra = serde_json::to_string(&regions).map_err(|e| Error::Internal(e.to_string()))?;
    Ok(crate::view::fill_page(TEMPLATE, &face)
        .replace("/*EDITOR_REGIONS*/null", &extra.replace("</", "<\\/")))
}

fn lock(state: &Shared) -> std::sync::MutexGuard<'_, Session> {
    // A handler that panicked cannot have left the session half-changed:
    // every change is made on a copy and swapped in whole.
    state.lock().unwrap_or_else(|p| p.into_inner())
}

async fn index(State(state): State<Shared>) -> Html<String> {
    Html(lock(&state).page.clone())
}

async fn state_of(State(state): State<Shared>) -> Response {
    #[derive(Serialize)]
    struct Now<'a> {
        ops: &'a [Op],
        report: &'a EditReport,
    }
    let s = lock(&state);
    json(&Now {
        ops: &s.ops,
        report: &s.report,
    })
}

fn bad(msg: impl std::fmt::Display) -> Response {
    #[derive(Serialize)]
    struct Problem {
        error: String,
    }
    (
        StatusCode::BAD_REQUEST,
        axum::Json(Problem {
            error: msg.to_string(),
        }),
    )
        .into_response()
}

fn json<T: Serialize>(value: &T) -> Response {
    axum::Json(value).into_response()
}

async fn set_ops(State(state): State<Shared>, body: axum::body::Bytes) -> Response {
    let mut s = lock(&state);
    let base = s
        .config
        .out
        .parent()
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let list = match OpList::from_json(&body, "the operation list") {
        Ok(l) => l,
        Err(e) => return bad(e),
    };
    let ops: Vec<Op> = list.ops.iter().map(|o| o.resolved(&base)).collect();
    // Only the new ops when the list extends the last one (an edit); from
    // the start otherwise (undo, redo, a change of an earlier op).
    let extends = ops.len() >= s.ops.len() && ops[..s.ops.len()] == s.ops[..];
    let (mut editor, done) = if extends {
        (s.current.clone(), s.ops.len())
    } else {
        (s.base.clone(), 0)
    };
    let mut report = if extends {
        s.report.clone()
    } else {
        match editor.pov() {
            Ok(before) => EditReport {
                before,
                steps: vec![],
                pov: before,
            },
            Err(e) => return bad(e),
        }
    };
    for (i, op) in ops.iter().enumerate().skip(done) {
        match editor.apply(op) {
            Ok(step) => report.steps.push(step),
            Err(e) => return bad(format!("op {} ({}): {e}", i + 1, op.name())),
        }
    }
    report.pov = report.steps.last().map_or(report.before, |st| st.pov);
    (s.current, s.ops, s.report) = (editor, ops, report);
    json(&s.report)
}

async fn frames(State(state): State<Shared>) -> Response {
    let take = lock(&state).current.edited_take();
    (
        [(header::CONTENT_TYPE, "application/octet-stream")],
        crate::view::f32_bytes(take.positions()),
    )
        .into_response()
}

#[derive(Deserialize)]
struct FrameQuery {
    frame: usize,
}

async fn weights(State(state): State<Shared>, Query(q): Query<FrameQuery>) -> Response {
    let s = lock(&state);
    let ed = &s.current;
    if q.frame >= ed.n_frames() {
        return bad(format!(
            "frame {} is outside the take (frames 0 to {})",
            q.frame,
            ed.n_frames()
        ));
    }
    let w: Vec<&[f64]> = (0..ed.model().regions.len())
        .map(|r| ed.weights(r, q.frame))
        .collect();
    json(&w)
}

async fn save(State(state): State<Shared>) -> Response {
    #[derive(Serialize)]
    struct Saved {
        take: PathBuf,
        ops: PathBuf,
    }
    let s = lock(&state);
    let c = &s.config;
    let ops = ops_path(&c.out);
    let list = OpList::new(s.ops.iter().map(|o| relative_to(o, &c.out)).collect());
    let written = list.to_json().and_then(|bytes| {
        crate::mocap::write_take(&c.out, &s.current.edited_take(), Some(c.format), &c.write)?;
        crate::output::write_bytes_atomic(&ops, &bytes)
    });
    match written {
        Ok(()) => json(&Saved {
            take: c.out.clone(),
            ops,
        }),
        Err(e) => (StatusCode::INTERNAL_SERVER_ERROR, format!("saving: {e}")).into_response(),
    }
}

/// An op with paths inside the save folder written relative to it, so that
/// the saved list reads the same files from wherever it is applied.
fn relative_to(op: &Op, out: &Path) -> Op {
    let mut op = op.clone();
    let base = out.parent().unwrap_or(Path::new("."));
    if let Op::Copy {
        from,
        alignment,
        neutral,
        ..
    } = &mut op
    {
        let rel = |p: &mut PathBuf| {
            if let Ok(r) = p.strip_prefix(base) {
                *p = r.to_path_buf();
            }
        };
        rel(from);
        alignment.iter_mut().for_each(rel);
        neutral.iter_mut().for_each(rel);
    }
    op
}
