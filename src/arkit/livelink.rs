//! The Live Link Face CSV layout: `Timecode`, `BlendShapeCount`, the 52
//! blendshapes (capitalised: `EyeBlinkLeft`, …), then head and eye rotations
//! (`HeadYaw`, `HeadPitch`, `HeadRoll`, `LeftEyeYaw`, …, `RightEyeRoll`).

use super::{Curves, NAMES};
use std::fmt::Write;

/// The timecode's frame rate: `HH:MM:SS:FF.fff` counts frames at 60 Hz, the
/// fraction placing each of a faster clip's frames between them.
pub const LIVE_LINK_FPS: u64 = 60;

const ROTATIONS: [&str; 9] = [
    "HeadYaw",
    "HeadPitch",
    "HeadRoll",
    "LeftEyeYaw",
    "LeftEyePitch",
    "LeftEyeRoll",
    "RightEyeYaw",
    "RightEyePitch",
    "RightEyeRoll",
];

/// The curves as a Live Link Face CSV file (eyes' rotations 0: markers on
/// the skin do not see the gaze).
pub fn to_live_link_csv(c: &Curves) -> String {
    let mut out = String::from("Timecode,BlendShapeCount");
    for n in NAMES {
        let mut ch = n.chars();
        let first = ch.next().map(|c| c.to_ascii_uppercase());
        out.push(',');
        out.extend(first);
        out.push_str(ch.as_str());
    }
    for r in ROTATIONS {
        let _ = write!(out, ",{r}");
    }
    out.push('\n');
    for (f, (w, h)) in c.weights.iter().zip(&c.head).enumerate() {
        let _ = write!(
            out,
            "{},{}",
            timecode(f, c.fps),
            NAMES.len() + ROTATIONS.len()
        );
        for x in w.iter().chain(h).chain(&[0.0; 6]) {
            let _ = write!(out, ",{:.6}", if *x == 0.0 { 0.0 } else { *x });
        }
        out.push('\n');
    }
    out
}

/// Frame `f` at `fps` as `HH:MM:SS:FF.fff` (frames at [`LIVE_LINK_FPS`]).
fn timecode(f: usize, fps: f64) -> String {
    // Thousandths of a 60 Hz frame, rounded once so the fields never disagree.
    let milli = (f as f64 * LIVE_LINK_FPS as f64 / fps * 1000.0).round() as u64;
    let (frames, frac) = (milli / 1000, milli % 1000);
    let secs = frames / LIVE_LINK_FPS;
    format!(
        "{:02}:{:02}:{:02}:{:02}.{frac:03}",
        secs / 3600,
        secs / 60 % 60,
        secs % 60,
        frames % LIVE_LINK_FPS
    )
}

#[cfg(test)]
mod tests {
    use super::timecode;

    #[test]
    fn timecodes_count_60_hz_frames_with_the_fraction_between() {
        assert_eq!(timecode(0, 120.0), "00:00:00:00.000");
        assert_eq!(timecode(1, 120.0), "00:00:00:00.500");
        assert_eq!(timecode(121, 120.0), "00:00:01:00.500");
        assert_eq!(
            timecode(7 * 3600 * 120 + 61 * 120 + 3, 120.0),
            "07:01:01:01.500"
        );
        assert_eq!(timecode(2, 30.0), "00:00:00:04.000");
    }
}
