//! `facepem study simulate DIR`: a rehearsal of a study without people.
//!
//! The rating server is started on a free loopback port and the corpus's
//! simulated viewers ([`crate::corpus::raters::Panel`]) take part through
//! its HTTP endpoints, as the page does: each asks for their session,
//! fetches every clip of their order, plays it and answers. A viewer reacts
//! to what the clip's markers show ([`Sight`]: the face's displacement from
//! the recognised actor's neutral face along each emotion's prototype) —
//! never to the key, the condition or FacePEM's reading, which would make
//! the rehearsal circular. It tests the machinery and the statistics, not
//! the paper's hypothesis.

use super::Rating;
use super::export::Study;
use super::serve::serve;
use crate::corpus::raters::Panel;
use crate::corpus::sight::Sight;
use crate::emotion::EmotionScores;
use crate::error::{Error, Result};
use crate::take::Take;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What a rehearsal says of itself in its report.
pub const REHEARSAL_NOTE: &str = "a rehearsal: simulated viewers answered (the corpus's rater model, reacting to the motion each clip shows, never to its condition or FacePEM's reading); it tests the study's machinery and statistics, not the paper's hypothesis";

/// How a rehearsal went.
#[derive(Debug, Clone, Serialize)]
pub struct Rehearsal {
    pub participants: usize,
    /// Answers the server acknowledged in this run.
    pub answers: usize,
    /// The actor each clip's face was recognised as, by blind id.
    pub recognised: std::collections::BTreeMap<String, String>,
    pub note: &'static str,
}

/// Runs the first `participants` participants of the study in `dir` (all
/// when `None`) through the server. `normalise` brings a stimulus's markers
/// into the frame `sight`'s neutral faces are in.
pub fn simulate(
    dir: &Path,
    sight: &Sight,
    normalise: &(dyn Fn(&Take, &str) -> Result<Take> + Sync),
    participants: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Rehearsal> {
    let study = Study::load(dir)?;
    let n = participants.unwrap_or(study.participants.len());
    if n == 0 || n > study.participants.len() {
        return Err(Error::setting(
            "participants",
            format!(
                "1 to {} (the study's participants), not {n}",
                study.participants.len()
            ),
        ));
    }
    let (url_tx, url_rx) = std::sync::mpsc::channel::<String>();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let dir_owned = dir.to_path_buf();
    let server = std::thread::spawn(move || {
        serve(
            &dir_owned,
            "127.0.0.1:0",
            |url| {
                let _ = url_tx.send(url.to_string());
            },
            async move {
                let _ = stop_rx.await;
            },
        )
    });
    let Ok(url) = url_rx.recv() else {
        // The server ended before listening: its error says why.
        return Err(server
            .join()
            .map_err(|_| Error::Internal("the study server panicked".into()))?
            .err()
            .unwrap_or_else(|| Error::Internal("the study server did not start".into())));
    };
    let run = Run {
        url: url.trim_end_matches('/').to_string(),
        study: &study,
        sight,
        normalise,
        panel: Panel::new(study.seed, n),
        seen: Mutex::new(HashMap::new()),
        answers: AtomicUsize::new(0),
        done: AtomicUsize::new(0),
        agent: ureq::Agent::new_with_defaults(),
    };
    let next = AtomicUsize::new(0);
    let workers = n.min(8);
    let result: Result<()> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                s.spawn(|| -> Result<()> {
                    loop {
                        let p = next.fetch_add(1, Ordering::SeqCst);
                        if p >= n {
                            return Ok(());
                        }
                        run.participant(p)?;
                        progress(run.done.fetch_add(1, Ordering::SeqCst) + 1, n);
                    }
                })
            })
            .collect();
        handles.into_iter().try_for_each(|h| {
            h.join()
                .unwrap_or_else(|_| Err(Error::Internal("a viewer panicked".into())))
        })
    });
    let _ = stop_tx.send(());
    server
        .join()
        .map_err(|_| Error::Internal("the study server panicked".into()))??;
    result?;
    let recognised = run
        .seen
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .map(|(clip, (actor, _))| (clip, actor))
        .collect();
    Ok(Rehearsal {
        participants: n,
        answers: run.answers.into_inner(),
        recognised,
        note: REHEARSAL_NOTE,
    })
}

struct Run<'a> {
    url: String,
    study: &'a Study,
    sight: &'a Sight,
    normalise: &'a (dyn Fn(&Take, &str) -> Result<Take> + Sync),
    panel: Panel,
    /// What each clip shows, worked out once.
    seen: Mutex<HashMap<String, (String, EmotionScores)>>,
    answers: AtomicUsize,
    done: AtomicUsize,
    agent: ureq::Agent,
}

#[derive(Deserialize)]
struct Session {
    order: Vec<String>,
    answered: Vec<String>,
}

/// The stimulus fields a viewer reads.
#[derive(Deserialize)]
struct Stimulus {
    fps: f64,
    frames: usize,
    markers: Vec<String>,
    positions: String,
    valid: String,
}

impl Run<'_> {
    fn post(&self, path: &str, body: serde_json::Value) -> Result<Vec<u8>> {
        let url = format!("{}{path}", self.url);
        let bytes = serde_json::to_vec(&body).map_err(|e| Error::Internal(e.to_string()))?;
        let mut r = self
            .agent
            .post(&url)
            .header("Content-Type", "application/json")
            .send(&bytes[..])
            .map_err(|e| Error::Internal(format!("POST {url}: {e}")))?;
        r.body_mut()
            .read_to_vec()
            .map_err(|e| Error::Internal(format!("POST {url}: {e}")))
    }

    fn get(&self, path: &str) -> Result<Vec<u8>> {
        let url = format!("{}{path}", self.url);
        let mut r = self
            .agent
            .get(&url)
            .call()
            .map_err(|e| Error::Internal(format!("GET {url}: {e}")))?;
        r.body_mut()
            .with_config()
            .limit(crate::input::MAX_DATA_BYTES)
            .read_to_vec()
            .map_err(|e| Error::Internal(format!("GET {url}: {e}")))
    }

    fn participant(&self, p: usize) -> Result<()> {
        let code = &self.study.participants[p].code;
        let session: Session =
            parse(&self.post("/api/session", serde_json::json!({ "code": code }))?)?;
        for clip in session
            .order
            .iter()
            .filter(|c| !session.answered.contains(c))
        {
            let x = self.what_it_shows(clip, code)?;
            self.post(
                "/api/play",
                serde_json::json!({ "code": code, "clip": clip }),
            )?;
            let index = self.study.clips.iter().position(|c| c == clip).unwrap_or(0);
            let r: Rating = self
                .panel
                .rate_by(p, clip, index, x)
                .ok_or_else(|| Error::Internal(format!("no viewer {p}")))?;
            self.post(
                "/api/answer",
                serde_json::json!({ "code": code, "clip": clip,
                    "emotion": r.emotion.name(), "expressiveness": r.expressiveness }),
            )?;
            self.answers.fetch_add(1, Ordering::SeqCst);
        }
        Ok(())
    }

    /// Fetches a clip as the page does and sees what its motion shows.
    fn what_it_shows(&self, clip: &str, code: &str) -> Result<EmotionScores> {
        let bytes = self.get(&format!("/api/stimulus/{clip}?code={code}"))?;
        if let Some((_, x)) = self.lock().get(clip) {
            return Ok(*x);
        }
        let s: Stimulus = parse(&bytes)?;
        let take = stimulus_take(&s).map_err(|m| Error::Internal(format!("clip {clip}: {m}")))?;
        let take = (self.normalise)(&take, clip)?;
        let (actor, x) = self.sight.visible(&take).ok_or_else(|| {
            Error::invalid("the corpus has no neutral takes to know its actors by")
        })?;
        self.lock().insert(clip.to_string(), (actor.to_string(), x));
        Ok(x)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<String, (String, EmotionScores)>> {
        self.seen.lock().unwrap_or_else(|e| e.into_inner())
    }
}

fn parse<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T> {
    serde_json::from_slice(bytes).map_err(|e| Error::Internal(format!("the server's reply: {e}")))
}

/// The take a stimulus shows (its markers as the page draws them).
fn stimulus_take(s: &Stimulus) -> std::result::Result<Take, String> {
    use base64::Engine;
    let b64 = base64::engine::general_purpose::STANDARD;
    let pos = b64.decode(&s.positions).map_err(|e| e.to_string())?;
    let valid = b64.decode(&s.valid).map_err(|e| e.to_string())?;
    let m = s.markers.len();
    if pos.len() != s.frames * m * 12 || valid.len() != s.frames * m {
        return Err("positions or validity of the wrong length".into());
    }
    let positions = pos
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
        .collect();
    let valid = valid.iter().map(|&v| v != 0).collect();
    Take::new(s.fps, s.markers.clone(), positions, valid).map_err(|e| e.to_string())
}
