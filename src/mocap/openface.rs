//! OpenFace 2.x CSV import onto the `ibug-68` layout.
//!
//! Reads the 3D landmarks `X_0..X_67`, `Y_*`, `Z_*` (mm, camera coordinates),
//! `timestamp` and `success`; frames with `success = 0` become gaps. OpenFace's
//! camera axes point right, down and away from the camera; they are turned into
//! the layouts' right-handed x, y up, z towards the viewer by negating y and z.
//! With several faces, the one with the smallest `face_id` is kept.

use super::{ReadOptions, rate_from_times};
use crate::error::ParseError;
use crate::layout::MarkerLayout;
use crate::take::Take;

const LANDMARKS: usize = 68;

pub fn parse(bytes: &[u8], opts: &ReadOptions) -> Result<Take, ParseError> {
    let mut rdr = ::csv::ReaderBuilder::new()
        .trim(::csv::Trim::All)
        .from_reader(bytes);
    let mut lines = crate::input::Lines::new(bytes);
    let header = rdr
        .headers()
        .map_err(|e| ParseError::at_line(1, e.to_string()))?
        .clone();
    let col = |name: &str| header.iter().position(|h| h == name);
    let need =
        |name: &str| col(name).ok_or_else(|| ParseError::at_line(1, format!("no '{name}' column")));
    if col("X_0").is_none() {
        return Err(ParseError::at_line(
            1,
            "no 3D landmark columns X_0…X_67 (run OpenFace with -3Dfp or without output restrictions)",
        ));
    }
    let (t_col, ok_col) = (need("timestamp")?, need("success")?);
    let face_col = col("face_id");
    let xyz_cols = (0..LANDMARKS)
        .map(|i| {
            Ok([
                need(&format!("X_{i}"))?,
                need(&format!("Y_{i}"))?,
                need(&format!("Z_{i}"))?,
            ])
        })
        .collect::<Result<Vec<_>, ParseError>>()?;
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec?;
        let line = lines.of(rec.position());
        let num = |c: usize, what: &str| {
            let v = rec.get(c).unwrap_or("");
            v.parse::<f64>()
                .map_err(|_| ParseError::at_line(line, format!("{what} '{v}' is not a number")))
        };
        let face = face_col
            .map(|c| num(c, "face_id"))
            .transpose()?
            .unwrap_or(0.0);
        rows.push((
            face,
            num(t_col, "timestamp")?,
            num(ok_col, "success")? != 0.0,
            rec,
            line,
        ));
    }
    let first_face = rows.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
    rows.retain(|r| r.0 == first_face);
    if rows.is_empty() {
        return Err(ParseError::whole("the file has no frames"));
    }
    if !rows.iter().any(|r| r.2) {
        return Err(ParseError::whole(format!(
            "OpenFace tracked no face in any of its {} frames (success is 0 throughout)",
            rows.len()
        )));
    }
    let mut times = Vec::with_capacity(rows.len());
    let (mut positions, mut valid) = (Vec::new(), Vec::new());
    for (_, t, ok, rec, line) in &rows {
        times.push((*t, *line));
        for (i, cols) in xyz_cols.iter().enumerate() {
            let point = if *ok {
                let c = |k: usize| {
                    let v = rec.get(cols[k]).unwrap_or("");
                    v.parse::<f64>().map_err(|_| {
                        ParseError::at_line(
                            *line,
                            format!("landmark {i} coordinate '{v}' is not a number"),
                        )
                    })
                };
                Some([c(0)?, -c(1)?, -c(2)?])
            } else {
                None
            };
            super::trc::push_point(&mut positions, &mut valid, point);
        }
    }
    // OpenFace rounds timestamps to milliseconds: allow 5% or 1.1 ms of jitter, keep 2 decimals.
    let fps = match opts.fps {
        Some(fps) => fps,
        None => {
            // Millisecond timestamps bound the estimate's error by about 1 ms over the take.
            let fps = rate_from_times(&times, 0.05, 0.0011, 2)?;
            let tol = (0.0011 * fps / (times.len() - 1) as f64).max(5e-4);
            super::snap_video_rate(fps, tol)
        }
    };
    let labels = MarkerLayout::ibug_68().names();
    Take::new(fps, labels, positions, valid).map_err(ParseError::whole)
}
