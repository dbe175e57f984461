//! facepem CSV: a header `time,NAME_x,NAME_y,NAME_z,…`, then one row per
//! frame; missing samples are empty fields. The frame rate comes from the
//! time column (or `ReadOptions::fps`).

use super::{ReadOptions, rate_from_times};
use crate::error::ParseError;
use crate::take::Take;
use rayon::prelude::*;
use std::io::Write;

pub fn parse(bytes: &[u8], opts: &ReadOptions) -> Result<Take, ParseError> {
    let mut rdr = ::csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(bytes);
    let mut lines = crate::input::Lines::new(bytes);
    let mut records = rdr.records();
    let header = match records.next() {
        Some(r) => r?,
        None => return Err(ParseError::whole("the file is empty")),
    };
    let labels = marker_columns(&header)?;
    let m = labels.len();
    let (mut times, mut positions, mut valid) = (Vec::new(), Vec::new(), Vec::new());
    for rec in records {
        let rec = rec?;
        let line = lines.of(rec.position());
        let fields: Vec<&str> = rec.iter().collect();
        if fields.len() != 1 + 3 * m {
            return Err(ParseError::at_line(
                line,
                format!(
                    "{} fields, expected {} (time and x,y,z of {m} markers)",
                    fields.len(),
                    1 + 3 * m
                ),
            ));
        }
        let t = fields[0].trim();
        times.push((
            t.parse::<f64>()
                .map_err(|_| ParseError::at_line(line, format!("time '{t}' is not a number")))?,
            line,
        ));
        for (j, label) in labels.iter().enumerate() {
            let xyz = super::parse_xyz(&fields, 1 + 3 * j, line, label)?;
            super::trc::push_point(&mut positions, &mut valid, xyz);
        }
    }
    if times.is_empty() {
        return Err(ParseError::at_line(
            2,
            "the file has a header but no frames",
        ));
    }
    let fps = match opts.fps {
        Some(fps) => fps,
        None => rate_from_times(&times, 0.01, 0.0, 6)?,
    };
    Take::new(fps, labels, positions, valid).map_err(ParseError::whole)
}

/// Marker names from `time,A_x,A_y,A_z,…`.
fn marker_columns(header: &::csv::StringRecord) -> Result<Vec<String>, ParseError> {
    let cols: Vec<&str> = header.iter().map(str::trim).collect();
    if cols.first().map(|c| c.to_ascii_lowercase()) != Some("time".into()) {
        return Err(ParseError::at_line(1, "the first column must be 'time'"));
    }
    if (cols.len() - 1) % 3 != 0 || cols.len() == 1 {
        return Err(ParseError::at_line(
            1,
            format!(
                "after 'time', {} columns is not a whole number of x,y,z triples",
                cols.len() - 1
            ),
        ));
    }
    cols[1..]
        .chunks(3)
        .map(|c| {
            let name = c[0].strip_suffix("_x").unwrap_or("");
            if name.is_empty() || c[1] != format!("{name}_y") || c[2] != format!("{name}_z") {
                return Err(ParseError::at_line(
                    1,
                    format!(
                        "expected NAME_x,NAME_y,NAME_z, found {},{},{}",
                        c[0], c[1], c[2]
                    ),
                ));
            }
            Ok(name.to_string())
        })
        .collect()
}

pub fn write(take: &Take, w: &mut dyn Write) -> Result<(), String> {
    if let Some(l) = take
        .labels()
        .iter()
        .find(|l| l.contains([',', '"', '\n', '\r']))
    {
        return Err(format!(
            "marker label '{l}' contains a comma, quote or line break, which CSV columns cannot hold"
        ));
    }
    let io = |e: std::io::Error| e.to_string();
    let mut line = String::from("time");
    for l in take.labels() {
        line.push_str(&format!(",{l}_x,{l}_y,{l}_z"));
    }
    writeln!(w, "{line}").map_err(io)?;
    // Frames are formatted in parallel, in blocks, and written in order.
    const BLOCK: usize = 64;
    let n = take.n_frames();
    let blocks: Vec<String> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let frames = b * BLOCK..n.min((b + 1) * BLOCK);
            // Room for most values ("-123.456"), so the block is not regrown.
            let mut text = String::with_capacity(frames.len() * (12 + 27 * take.n_markers()));
            for f in frames {
                text.push_str(&(f as f64 / take.fps()).to_string());
                for j in 0..take.n_markers() {
                    super::push_xyz(
                        &mut text,
                        ',',
                        take.is_valid(f, j).then(|| take.point(f, j)),
                    );
                }
                text.push('\n');
            }
            text
        })
        .collect();
    blocks
        .iter()
        .try_for_each(|b| w.write_all(b.as_bytes()))
        .map_err(io)
}
