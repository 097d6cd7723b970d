//! Reading everything before `<frames>`: the file's and the subject's attributes,
//! then the segments with their points, the sensors, the joints with their
//! connectors, the ergonomic joints and the foot contacts, in one pass.

use std::io::BufRead;

use glam::Vec3;
use quick_xml::events::Event;

use super::{MvnxReader, owned_start, parse_floats};
use crate::mvnx::error::{Counted, MvnxError, MvnxErrorKind};
use crate::mvnx::model::{JointInfo, PointInfo, SegmentInfo};

/// A start (or empty) tag of the header, owned so that the reader can go on.
struct Tag {
    /// Byte offset of the tag, for errors.
    offset: u64,
    name: String,
    attrs: Vec<(String, String)>,
    /// `<name/>`: no children, no end tag.
    empty: bool,
}

impl Tag {
    /// An attribute's value; an empty attribute says nothing, so it reads as absent.
    fn attr(&self, key: &str) -> Option<String> {
        self.attrs
            .iter()
            .find(|(k, v)| k == key && !v.is_empty())
            .map(|(_, v)| v.clone())
    }
}

/// The elements open while the header is read, and the items under construction.
#[derive(Default)]
struct HeaderState {
    /// Element names from the root down to the current one, for context.
    stack: Vec<String>,
    segment: Option<SegmentInfo>,
    point_label: Option<String>,
    joint: Option<JointInfo>,
}

/// What reading a start tag did.
enum Step {
    /// The element stays open (unless empty): its children follow.
    Opened,
    /// Its text and its end tag were read with it.
    Consumed,
    /// `<frames>`: the header is over.
    Frames,
}

impl<R: BufRead> MvnxReader<R> {
    /// Reads up to and including `<frames>`, filling `self.header`.
    pub(super) fn read_header(&mut self) -> Result<(), MvnxError> {
        let mut state = HeaderState::default();
        loop {
            let offset = self.xml.buffer_position();
            let ((name, attrs), empty) = match self.next_event()? {
                Event::Start(e) => (owned_start(&e), false),
                Event::Empty(e) => (owned_start(&e), true),
                Event::End(_) => {
                    self.close_header_element(&mut state, offset)?;
                    continue;
                }
                Event::Eof => {
                    let inside = state.stack.last().cloned().unwrap_or_else(|| "mvnx".into());
                    return Err(self.err(offset, MvnxErrorKind::Truncated(inside)));
                }
                _ => continue,
            };
            if state.stack.is_empty() && name != "mvnx" {
                return Err(self.err(offset, MvnxErrorKind::NotMvnx(name)));
            }
            let tag = Tag {
                offset,
                name,
                attrs,
                empty,
            };
            match self.open_header_element(&mut state, &tag)? {
                Step::Opened if !tag.empty => state.stack.push(tag.name),
                Step::Opened | Step::Consumed => {}
                Step::Frames => return Ok(()),
            }
        }
    }

    /// An end tag: a finished segment or joint joins the header.
    fn close_header_element(
        &mut self,
        state: &mut HeaderState,
        offset: u64,
    ) -> Result<(), MvnxError> {
        let name = state.stack.pop().unwrap_or_default();
        match name.as_str() {
            "segment" => {
                if let Some(s) = state.segment.take() {
                    self.header.segments.push(s);
                }
            }
            "joint" => {
                if let Some(j) = state.joint.take() {
                    self.header.joints.push(j);
                }
            }
            "point" => state.point_label = None,
            "mvnx" => return Err(self.err(offset, MvnxErrorKind::NoFrames)),
            _ => {}
        }
        Ok(())
    }

    /// A start tag: the element's attributes (and, for text elements, its text).
    fn open_header_element(
        &mut self,
        state: &mut HeaderState,
        tag: &Tag,
    ) -> Result<Step, MvnxError> {
        match tag.name.as_str() {
            "mvnx" => {
                self.header.version = self
                    .tag_attr(tag, "version", "an integer version")?
                    .unwrap_or(0)
            }
            "mvn" => {
                self.header.mvn_version = tag.attr("version");
                self.header.mvn_build = tag.attr("build");
            }
            "comment" if !tag.empty => {
                self.read_comment(state)?;
                return Ok(Step::Consumed);
            }
            "subject" => self.read_subject(tag)?,
            "segment" => self.open_segment(state, tag)?,
            "point" => state.point_label = tag.attr("label"),
            "pos_s" | "pos_b" if !tag.empty => {
                self.read_point_position(state, tag)?;
                return Ok(Step::Consumed);
            }
            "sensor" => self
                .header
                .sensors
                .push(tag.attr("label").unwrap_or_default()),
            "joint" => {
                let j = JointInfo {
                    label: tag.attr("label").unwrap_or_default(),
                    connector1: String::new(),
                    connector2: String::new(),
                };
                if tag.empty {
                    self.header.joints.push(j);
                } else {
                    state.joint = Some(j);
                }
            }
            "connector1" | "connector2" if !tag.empty => {
                self.read_connector(state, tag)?;
                return Ok(Step::Consumed);
            }
            "ergonomicJointAngle" => self
                .header
                .ergonomic_joints
                .push(tag.attr("label").unwrap_or_default()),
            "contactDefinition" => self
                .header
                .foot_contacts
                .push(tag.attr("label").unwrap_or_default()),
            "frames" => {
                self.read_frame_counts(tag)?;
                return Ok(Step::Frames);
            }
            _ => {}
        }
        Ok(Step::Opened)
    }

    fn tag_attr<T: std::str::FromStr>(
        &self,
        tag: &Tag,
        key: &'static str,
        expected: &'static str,
    ) -> Result<Option<T>, MvnxError> {
        self.parse_attr(tag.offset, &tag.name, &tag.attrs, key, expected)
    }

    /// The file's `<comment>`, or the subject's when inside `<subject>`.
    fn read_comment(&mut self, state: &HeaderState) -> Result<(), MvnxError> {
        let text = self.read_text("comment")?;
        let text = (!text.is_empty()).then_some(text);
        if state.stack.last().map(String::as_str) == Some("subject") {
            self.header.subject_comment = text;
        } else {
            self.header.comment = text;
        }
        Ok(())
    }

    /// `<subject>`'s attributes: label, frame rate, declared segment count, recording.
    fn read_subject(&mut self, tag: &Tag) -> Result<(), MvnxError> {
        self.header.subject_label = tag.attr("label");
        self.header.frame_rate_hz = self
            .tag_attr(tag, "frameRate", "a frame rate in Hz")?
            .unwrap_or(0.0);
        self.header.frame_counts.segments = self
            .tag_attr(tag, "segmentCount", "a segment count")?
            .unwrap_or(0);
        self.header.rec_date = tag.attr("recDate");
        self.header.rec_date_ms =
            self.tag_attr(tag, "recDateMSecsSinceEpoch", "Unix milliseconds")?;
        self.header.original_filename = tag.attr("originalFilename");
        self.header.configuration = tag.attr("configuration");
        self.header.user_scenario = tag.attr("userScenario");
        Ok(())
    }

    /// A `<segment>`: complete when empty, else filled with its points until its end tag.
    fn open_segment(&mut self, state: &mut HeaderState, tag: &Tag) -> Result<(), MvnxError> {
        let id = self.tag_attr(tag, "id", "a segment ID")?.unwrap_or(0);
        let s = SegmentInfo {
            label: tag.attr("label").unwrap_or_default(),
            id,
            points: Vec::new(),
        };
        if tag.empty {
            self.header.segments.push(s);
        } else {
            state.segment = Some(s);
        }
        Ok(())
    }

    /// A point's `pos_s` (v3) or `pos_b` (v4): three numbers, metres.
    fn read_point_position(&mut self, state: &mut HeaderState, tag: &Tag) -> Result<(), MvnxError> {
        let text = self.read_text(&tag.name)?;
        let values = parse_floats(&text).map_err(|token| {
            self.err(
                tag.offset,
                MvnxErrorKind::NotNumber {
                    element: tag.name.clone(),
                    token,
                },
            )
        })?;
        if values.len() != 3 {
            return Err(self.err(
                tag.offset,
                MvnxErrorKind::Count {
                    frame: 0,
                    element: tag.name.clone(),
                    found: values.len(),
                    expected: 3,
                    what: Counted::Fixed,
                },
            ));
        }
        if let Some(s) = state.segment.as_mut() {
            s.points.push(PointInfo {
                label: state.point_label.clone().unwrap_or_default(),
                position_m: Vec3::from_slice(&values),
            });
        }
        Ok(())
    }

    /// A joint's `connector1` (parent side) or `connector2` (child side) text.
    fn read_connector(&mut self, state: &mut HeaderState, tag: &Tag) -> Result<(), MvnxError> {
        let text = self.read_text(&tag.name)?;
        if let Some(j) = state.joint.as_mut() {
            if tag.name == "connector1" {
                j.connector1 = text;
            } else {
                j.connector2 = text;
            }
        }
        Ok(())
    }

    /// `<frames>`'s counts; without them, the subject's and the header lists' are trusted.
    fn read_frame_counts(&mut self, tag: &Tag) -> Result<(), MvnxError> {
        let count = |key: &'static str| self.tag_attr::<usize>(tag, key, "a count");
        let (segments, sensors, joints) = (
            count("segmentCount")?,
            count("sensorCount")?,
            count("jointCount")?,
        );
        let declared = self.header.frame_counts.segments;
        let counts = &mut self.header.frame_counts;
        counts.segments = segments.unwrap_or(if declared > 0 {
            declared
        } else {
            self.header.segments.len()
        });
        counts.sensors = sensors.unwrap_or(self.header.sensors.len());
        counts.joints = joints.unwrap_or(self.header.joints.len());
        if tag.empty {
            self.finished = true;
        }
        Ok(())
    }
}
