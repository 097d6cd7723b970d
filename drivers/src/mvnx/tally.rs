//! One pass over an MVNX file's normal frames keeping only counts: how many
//! frames, over what time, with which elements and how many missing values.

use std::io::BufRead;

use super::error::MvnxError;
use super::model::Element;
use super::reader::MvnxReader;

/// Counts over the normal frames of an MVNX file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FrameTally {
    pub frames: usize,
    /// The first and the last frame's `time`, milliseconds; `None` without frames.
    pub time_span_ms: Option<(f64, f64)>,
    /// The first frame's elements, in file order.
    pub elements: Vec<Element>,
    /// NaN values over every element of every frame: MVN writes NaN where it
    /// had no value.
    pub missing_values: usize,
}

impl<R: BufRead> MvnxReader<R> {
    /// Reads the remaining normal frames, keeping only their [`FrameTally`];
    /// calibration frames met on the way join [`MvnxReader::calibration`].
    pub fn tally(&mut self) -> Result<FrameTally, MvnxError> {
        let mut tally = FrameTally::default();
        for frame in self.by_ref() {
            let frame = frame?;
            if tally.frames == 0 {
                tally.elements = frame.elements.iter().map(|(e, _)| *e).collect();
            }
            tally.frames += 1;
            let first_ms = tally.time_span_ms.map_or(frame.time_ms, |(first, _)| first);
            tally.time_span_ms = Some((first_ms, frame.time_ms));
            tally.missing_values += frame
                .elements
                .iter()
                .flat_map(|(_, v)| v)
                .filter(|v| v.is_nan())
                .count();
        }
        Ok(tally)
    }
}
