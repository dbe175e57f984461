//! WAV audio via `hound`: sample rate, duration and samples mixed to mono.

use crate::error::{ParseError, Result};
use std::path::Path;

/// Audio mixed to mono, samples in [-1, 1].
#[derive(Debug, Clone)]
pub struct Audio {
    pub sample_rate: u32,
    /// Channels in the file before mixing.
    pub channels: u16,
    pub samples: Vec<f32>,
}

impl Audio {
    /// Reads a PCM (8–32 bit integer) or 32-bit float WAV file.
    pub fn read(path: &Path) -> Result<Audio> {
        let bytes = crate::input::read_limited(path, crate::input::MAX_TAKE_BYTES)?;
        Audio::parse(&bytes).map_err(|e| e.in_file(path))
    }

    /// Reads WAV bytes.
    pub fn parse(bytes: &[u8]) -> std::result::Result<Audio, ParseError> {
        let bad = |pos: String, e: hound::Error| ParseError {
            pos,
            msg: format!("not a readable WAV file: {e}"),
        };
        let mut reader = hound::WavReader::new(std::io::Cursor::new(bytes))
            .map_err(|e| bad("header".into(), e))?;
        let spec = reader.spec();
        if spec.channels == 0 || spec.sample_rate == 0 {
            return Err(ParseError {
                pos: "header".into(),
                msg: "WAV header has no channels or a zero sample rate".into(),
            });
        }
        let promised = reader.len() as usize;
        // A sample that cannot be read is named, with how many the header promised.
        let at = |i: usize, e| {
            bad(
                format!("sample {}", i + 1),
                match e {
                    hound::Error::IoError(_) => hound::Error::FormatError(
                        "the data chunk ends before the samples its header promises",
                    ),
                    e => e,
                },
            )
        };
        let mut interleaved: Vec<f32> = Vec::with_capacity(promised.min(1 << 28));
        match spec.sample_format {
            hound::SampleFormat::Float => {
                for (i, x) in reader.samples::<f32>().enumerate() {
                    interleaved.push(x.map_err(|e| at(i, e))?);
                }
            }
            hound::SampleFormat::Int => {
                let full_scale = (1i64 << (spec.bits_per_sample.clamp(1, 32) - 1)) as f32;
                for (i, x) in reader.samples::<i32>().enumerate() {
                    interleaved.push(x.map_err(|e| at(i, e))? as f32 / full_scale);
                }
            }
        }
        let ch = spec.channels as usize;
        let samples = interleaved
            .chunks_exact(ch)
            .map(|c| c.iter().sum::<f32>() / ch as f32)
            .collect();
        Ok(Audio {
            sample_rate: spec.sample_rate,
            channels: spec.channels,
            samples,
        })
    }

    /// Duration in seconds.
    pub fn duration(&self) -> f64 {
        self.samples.len() as f64 / self.sample_rate as f64
    }
}
