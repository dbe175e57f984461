//! The answers of a study's participants, in SQLite (`DIR/responses.sqlite`).
//!
//! Every play and answer is committed before the server acknowledges it, in
//! WAL mode with `synchronous=FULL`: an acknowledged answer survives the
//! server being killed, and the machine losing power. One answer per
//! participant and clip (the primary key): a repeated request is recognised,
//! not stored twice; a different answer to a clip already answered is refused.

use super::export::Study;
use super::{Perceived, Rating};
use crate::error::{Error, Result};
use rusqlite::{Connection, OptionalExtension, params};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const RESPONSES_FILE: &str = "responses.sqlite";
/// How often a participant may play a clip (Section 4.1: "at most three times").
pub const MAX_PLAYS: u32 = 3;
const SCHEMA_FORMAT: &str = "facepem-study-responses";
const SCHEMA_VERSION: i64 = 1;

/// The open store.
pub struct Responses {
    conn: Connection,
    path: PathBuf,
}

/// One stored answer with what the server knows of how it was given.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Answer {
    pub participant: String,
    pub clip: String,
    pub emotion: Perceived,
    pub expressiveness: u8,
    /// Times the clip had been played when it was answered.
    pub plays: u32,
    /// From the first play to the answer, milliseconds (server clock).
    pub response_ms: i64,
    /// When the answer was stored, milliseconds since 1970 (UTC).
    pub answered_unix_ms: i64,
}

/// What became of an answer sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stored {
    New,
    /// The same answer was stored before (a retried request).
    Repeated,
    /// A different answer to this clip is stored: answers are final.
    Conflict,
    /// The clip was never played.
    NotPlayed,
}

/// A participant's progress.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Progress {
    pub answered: Vec<String>,
    pub plays: BTreeMap<String, u32>,
}

impl Responses {
    /// Opens (creating) the store of the study in `dir`.
    pub fn open(dir: &Path, study: &Study) -> Result<Responses> {
        let path = dir.join(RESPONSES_FILE);
        let conn = Connection::open(&path).map_err(|e| sql(&path, e))?;
        let r = Responses { conn, path };
        r.setup(&study.plan)?;
        Ok(r)
    }

    /// Opens an existing store read-only (for the export and the analysis).
    pub fn open_existing(dir: &Path, study: &Study) -> Result<Responses> {
        let path = dir.join(RESPONSES_FILE);
        if !path.is_file() {
            return Err(Error::invalid(format!(
                "{}: no responses yet (run facepem study serve or simulate)",
                path.display()
            )));
        }
        Responses::open(dir, study)
    }

    fn setup(&self, plan: &str) -> Result<()> {
        let e = |e| sql(&self.path, e);
        let mode: String = self
            .conn
            .query_row("PRAGMA journal_mode=WAL", [], |r| r.get(0))
            .map_err(e)?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(Error::Internal(format!(
                "{}: SQLite refused WAL mode ({mode})",
                self.path.display()
            )));
        }
        self.conn
            .execute_batch(
                "PRAGMA synchronous=FULL;
                 PRAGMA busy_timeout=5000;
                 CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
                 CREATE TABLE IF NOT EXISTS plays (
                   participant TEXT NOT NULL, clip TEXT NOT NULL,
                   count INTEGER NOT NULL, first_unix_ms INTEGER NOT NULL,
                   PRIMARY KEY (participant, clip));
                 CREATE TABLE IF NOT EXISTS answers (
                   participant TEXT NOT NULL, clip TEXT NOT NULL,
                   emotion TEXT NOT NULL, expressiveness INTEGER NOT NULL,
                   plays INTEGER NOT NULL, response_ms INTEGER NOT NULL,
                   answered_unix_ms INTEGER NOT NULL,
                   PRIMARY KEY (participant, clip));",
            )
            .map_err(e)?;
        let meta = |k: &str| -> Result<Option<String>> {
            self.conn
                .query_row("SELECT value FROM meta WHERE key = ?1", [k], |r| r.get(0))
                .optional()
                .map_err(e)
        };
        match (meta("format")?, meta("plan")?) {
            (None, _) => {
                self.conn
                    .execute_batch(&format!(
                        "INSERT INTO meta VALUES ('format', '{SCHEMA_FORMAT}'), ('version', '{SCHEMA_VERSION}'), ('plan', '{plan}');"
                    ))
                    .map_err(e)?;
            }
            (Some(f), p) => {
                let version = meta("version")?.unwrap_or_default();
                if f != SCHEMA_FORMAT || version != SCHEMA_VERSION.to_string() {
                    return Err(Error::invalid(format!(
                        "{}: expected '{SCHEMA_FORMAT}' version {SCHEMA_VERSION}, found '{f}' version {version}",
                        self.path.display()
                    )));
                }
                if p.as_deref() != Some(plan) {
                    return Err(Error::invalid(format!(
                        "{}: these responses are to another export (plan {}), not this study's (plan {plan})",
                        self.path.display(),
                        p.unwrap_or_default()
                    )));
                }
            }
        }
        Ok(())
    }

    /// Counts a play, unless the clip was played [`MAX_PLAYS`] times or
    /// answered already; returns the count after it, or `None` if refused.
    pub fn play(&mut self, participant: &str, clip: &str, now_ms: i64) -> Result<Option<u32>> {
        let path = self.path.clone();
        let e = |e| sql(&path, e);
        let tx = self.conn.transaction().map_err(e)?;
        let answered: bool = tx
            .query_row(
                "SELECT COUNT(*) FROM answers WHERE participant = ?1 AND clip = ?2",
                params![participant, clip],
                |r| r.get::<_, i64>(0),
            )
            .map_err(e)?
            > 0;
        let count: u32 = tx
            .query_row(
                "SELECT count FROM plays WHERE participant = ?1 AND clip = ?2",
                params![participant, clip],
                |r| r.get(0),
            )
            .optional()
            .map_err(e)?
            .unwrap_or(0);
        if answered || count >= MAX_PLAYS {
            return Ok(None);
        }
        tx.execute(
            "INSERT INTO plays VALUES (?1, ?2, 1, ?3)
             ON CONFLICT (participant, clip) DO UPDATE SET count = count + 1",
            params![participant, clip, now_ms],
        )
        .map_err(e)?;
        tx.commit().map_err(e)?;
        Ok(Some(count + 1))
    }

    /// Stores an answer (committed when this returns [`Stored::New`]).
    pub fn answer(
        &mut self,
        participant: &str,
        clip: &str,
        emotion: Perceived,
        expressiveness: u8,
        now_ms: i64,
    ) -> Result<Stored> {
        let path = self.path.clone();
        let e = |e| sql(&path, e);
        let tx = self.conn.transaction().map_err(e)?;
        let before: Option<(String, u8)> = tx
            .query_row(
                "SELECT emotion, expressiveness FROM answers WHERE participant = ?1 AND clip = ?2",
                params![participant, clip],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()
            .map_err(e)?;
        if let Some((em, ex)) = before {
            let same = em == emotion.name() && ex == expressiveness;
            return Ok(if same {
                Stored::Repeated
            } else {
                Stored::Conflict
            });
        }
        let played: Option<(u32, i64)> = tx
            .query_row(
                "SELECT count, first_unix_ms FROM plays WHERE participant = ?1 AND clip = ?2",
                params![participant, clip],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()
            .map_err(e)?;
        let Some((plays, first)) = played else {
            return Ok(Stored::NotPlayed);
        };
        tx.execute(
            "INSERT INTO answers VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
            params![
                participant,
                clip,
                emotion.name(),
                expressiveness,
                plays,
                (now_ms - first).max(0),
                now_ms
            ],
        )
        .map_err(e)?;
        tx.commit().map_err(e)?;
        Ok(Stored::New)
    }

    /// What `participant` has answered and played.
    pub fn progress(&self, participant: &str) -> Result<Progress> {
        let e = |e| sql(&self.path, e);
        let mut q = self
            .conn
            .prepare("SELECT clip FROM answers WHERE participant = ?1 ORDER BY clip")
            .map_err(e)?;
        let answered = q
            .query_map([participant], |r| r.get(0))
            .map_err(e)?
            .collect::<rusqlite::Result<Vec<String>>>()
            .map_err(e)?;
        let mut q = self
            .conn
            .prepare("SELECT clip, count FROM plays WHERE participant = ?1 ORDER BY clip")
            .map_err(e)?;
        let plays = q
            .query_map([participant], |r| Ok((r.get(0)?, r.get(1)?)))
            .map_err(e)?
            .collect::<rusqlite::Result<BTreeMap<String, u32>>>()
            .map_err(e)?;
        Ok(Progress { answered, plays })
    }

    /// Every answer, by participant and clip.
    pub fn answers(&self) -> Result<Vec<Answer>> {
        let e = |e| sql(&self.path, e);
        let mut q = self
            .conn
            .prepare(
                "SELECT participant, clip, emotion, expressiveness, plays, response_ms, answered_unix_ms
                 FROM answers ORDER BY participant, clip",
            )
            .map_err(e)?;
        let rows = q
            .query_map([], |r| {
                let emotion: String = r.get(2)?;
                Ok((
                    Answer {
                        participant: r.get(0)?,
                        clip: r.get(1)?,
                        emotion: Perceived::Na,
                        expressiveness: r.get(3)?,
                        plays: r.get(4)?,
                        response_ms: r.get(5)?,
                        answered_unix_ms: r.get(6)?,
                    },
                    emotion,
                ))
            })
            .map_err(e)?
            .collect::<rusqlite::Result<Vec<_>>>()
            .map_err(e)?;
        rows.into_iter()
            .map(|(mut a, em)| {
                a.emotion = Perceived::parse(&em).ok_or_else(|| {
                    Error::invalid(format!("{}: stored emotion '{em}'", self.path.display()))
                })?;
                Ok(a)
            })
            .collect()
    }

    /// The answers as ratings (what `facepem pov`, `train --ratings` and `study analyze` read).
    pub fn ratings(&self) -> Result<Vec<Rating>> {
        Ok(self
            .answers()?
            .into_iter()
            .map(|a| Rating {
                participant: a.participant,
                clip: a.clip,
                emotion: a.emotion,
                expressiveness: a.expressiveness,
            })
            .collect())
    }
}

fn sql(path: &Path, e: rusqlite::Error) -> Error {
    Error::Internal(format!("{}: {e}", path.display()))
}

/// Milliseconds since 1970 on this machine's clock.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}
