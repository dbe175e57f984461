//! TRC: the tab-separated marker format of Motion Analysis and OpenSim.
//!
//! Five header lines (file type; the names and values of DataRate,
//! CameraRate, NumFrames, NumMarkers, Units, …; marker names; X1 Y1 Z1 …),
//! then one row per frame: `Frame#`, `Time`, x y z per marker. Missing samples
//! are empty fields. Coordinates are written in Rust's shortest exact form,
//! so a round trip is lossless.

use crate::error::ParseError;
use crate::take::Take;
use std::io::Write;

pub fn parse(text: &str) -> Result<Take, ParseError> {
    let lines: Vec<&str> = text.lines().collect();
    if lines.len() < 5 || !lines[0].starts_with("PathFileType") {
        return Err(ParseError::at_line(
            1,
            "not a TRC file (expected 'PathFileType' and four more header lines)",
        ));
    }
    let names: Vec<&str> = lines[1].split('\t').map(str::trim).collect();
    let values: Vec<&str> = lines[2].split('\t').map(str::trim).collect();
    let field = |key: &str| {
        names
            .iter()
            .position(|n| n.eq_ignore_ascii_case(key))
            .and_then(|i| values.get(i).copied())
            .ok_or_else(|| ParseError::at_line(2, format!("header has no {key}")))
    };
    let number = |key: &str| {
        let v = field(key)?;
        v.parse::<f64>()
            .map_err(|_| ParseError::at_line(3, format!("{key} '{v}' is not a number")))
    };
    let rate = number("DataRate")?;
    let n_frames = number("NumFrames")?;
    let n_markers = number("NumMarkers")?;
    let units = match field("Units")?.to_ascii_lowercase().as_str() {
        "mm" => 1.0,
        "cm" => 10.0,
        "m" => 1000.0,
        u => {
            return Err(ParseError::at_line(
                3,
                format!("Units '{u}' is not mm, cm or m"),
            ));
        }
    };
    let labels: Vec<String> = lines[3]
        .split('\t')
        .skip(2)
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    if labels.len() as f64 != n_markers {
        return Err(ParseError::at_line(
            4,
            format!(
                "NumMarkers is {n_markers} but {} marker names follow",
                labels.len()
            ),
        ));
    }
    let m = labels.len();
    let mut positions = Vec::new();
    let mut valid = Vec::new();
    let mut frames = 0usize;
    let mut first_time: Option<f64> = None;
    for (i, line) in lines.iter().enumerate().skip(5) {
        if line.trim().is_empty() {
            continue;
        }
        let mut fields: Vec<&str> = line.split('\t').collect();
        // Exporters often end rows with a tab: trailing empty fields mean nothing.
        while fields.len() > 2 + 3 * m && fields.last().is_some_and(|f| f.trim().is_empty()) {
            fields.pop();
        }
        if fields.len() > 2 + 3 * m {
            return Err(ParseError::at_line(
                i + 1,
                format!(
                    "{} fields, more than Frame#, Time and {m} markers",
                    fields.len()
                ),
            ));
        }
        if let Some(t) = fields.get(1).map(|t| t.trim()).filter(|t| !t.is_empty()) {
            let t: f64 = t
                .parse()
                .map_err(|_| ParseError::at_line(i + 1, format!("Time '{t}' is not a number")))?;
            // The frames are DataRate apart: a Time column that says otherwise
            // (running backwards, skipping) means the rows are not what they seem.
            let t0 = *first_time.get_or_insert(t);
            let expected = t0 + frames as f64 / rate;
            if (t - expected).abs().is_nan() || (t - expected).abs() > 0.5 / rate {
                return Err(ParseError::at_line(
                    i + 1,
                    format!(
                        "Time {t} s does not follow the DataRate of {rate} frames/s (expected {expected:.6} s)"
                    ),
                ));
            }
        }
        for (j, label) in labels.iter().enumerate() {
            let xyz = super::parse_xyz(&fields, 2 + 3 * j, i + 1, label)?;
            push_point(
                &mut positions,
                &mut valid,
                xyz.map(|p| p.map(|c| c * units)),
            );
        }
        frames += 1;
    }
    if frames as f64 != n_frames {
        return Err(ParseError::at_line(
            3,
            format!("NumFrames is {n_frames} but the file has {frames} frame rows"),
        ));
    }
    Take::new(rate, labels, positions, valid).map_err(ParseError::whole)
}

pub(crate) fn push_point(positions: &mut Vec<f64>, valid: &mut Vec<bool>, p: Option<[f64; 3]>) {
    positions.extend(p.unwrap_or([0.0; 3]));
    valid.push(p.is_some());
}

pub fn write(take: &Take, name: &str, w: &mut dyn Write) -> Result<(), String> {
    if let Some(l) = take
        .labels()
        .iter()
        .find(|l| l.contains(['\t', '\n', '\r']))
    {
        return Err(format!(
            "marker label '{l}' contains a tab or line break, which TRC columns cannot hold"
        ));
    }
    write_rows(take, name, w).map_err(|e| e.to_string())
}

fn write_rows(take: &Take, name: &str, w: &mut dyn Write) -> std::io::Result<()> {
    let (n, m, fps) = (take.n_frames(), take.n_markers(), take.fps());
    writeln!(w, "PathFileType\t4\t(X/Y/Z)\t{name}")?;
    writeln!(
        w,
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames"
    )?;
    writeln!(w, "{fps}\t{fps}\t{n}\t{m}\tmm\t{fps}\t1\t{n}")?;
    write!(w, "Frame#\tTime")?;
    for l in take.labels() {
        write!(w, "\t{l}\t\t")?;
    }
    write!(w, "\n\t")?;
    for j in 1..=m {
        write!(w, "\tX{j}\tY{j}\tZ{j}")?;
    }
    writeln!(w, "\n")?;
    let mut line = String::new();
    for f in 0..n {
        use std::fmt::Write as _;
        line.clear();
        let _ = write!(line, "{}\t{}", f + 1, f as f64 / fps);
        for j in 0..m {
            super::push_xyz(
                &mut line,
                '\t',
                take.is_valid(f, j).then(|| take.point(f, j)),
            );
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}
