use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use quick_xml::XmlVersion;
use quick_xml::events::{BytesStart, Event};
use quick_xml::reader::Reader;

use super::error::{MvnxError, MvnxErrorKind};
use super::model::{Element, FrameType, MvnxFile, MvnxFrame, MvnxHeader};

mod header;

/// Streaming MVNX reader. [`MvnxReader::open`] parses the header and the
/// calibration frames; iterating yields the `normal` frames one at a time, so a
/// file of any size is read in memory bounded by one frame.
pub struct MvnxReader<R: BufRead> {
    xml: Reader<R>,
    buf: Vec<u8>,
    file: String,
    header: MvnxHeader,
    calibration: Vec<MvnxFrame>,
    /// The first normal frame, read while looking for the end of the calibration frames.
    pending: Option<MvnxFrame>,
    finished: bool,
}

/// Reads a whole file into memory.
pub fn read_mvnx(path: impl AsRef<Path>) -> Result<MvnxFile, MvnxError> {
    let mut reader = MvnxReader::open(path)?;
    let mut frames = Vec::new();
    for frame in &mut reader {
        frames.push(frame?);
    }
    let (header, calibration) = reader.into_parts();
    Ok(MvnxFile {
        header,
        calibration,
        frames,
    })
}

impl MvnxReader<BufReader<File>> {
    pub fn open(path: impl AsRef<Path>) -> Result<Self, MvnxError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let file = File::open(path).map_err(|e| MvnxError {
            file: name.clone(),
            offset: 0,
            kind: e.into(),
        })?;
        MvnxReader::new(BufReader::with_capacity(1 << 16, file), name)
    }
}

impl<R: BufRead> MvnxReader<R> {
    /// Reads from any buffered source; `file` names it in errors.
    pub fn new(source: R, file: impl Into<String>) -> Result<Self, MvnxError> {
        // No `trim_text`: it would also trim the text around entity references
        // (`a &lt; b` -> `a<b`). Whitespace between elements is skipped instead.
        let xml = Reader::from_reader(source);
        let mut reader = MvnxReader {
            xml,
            buf: Vec::with_capacity(1 << 14),
            file: file.into(),
            header: MvnxHeader::default(),
            calibration: Vec::new(),
            pending: None,
            finished: false,
        };
        reader.read_header()?;
        // Calibration frames precede the normal ones: read up to the first normal frame.
        while let Some(frame) = reader.read_frame()? {
            if frame.frame_type.is_calibration() {
                reader.calibration.push(frame);
            } else {
                reader.pending = Some(frame);
                break;
            }
        }
        Ok(reader)
    }

    pub fn header(&self) -> &MvnxHeader {
        &self.header
    }

    /// Calibration frames seen so far (all of them once iteration has ended; MVN
    /// writes them first, so in practice all of them right after `open`).
    pub fn calibration(&self) -> &[MvnxFrame] {
        &self.calibration
    }

    /// The first normal frame without consuming it.
    pub fn peek(&self) -> Option<&MvnxFrame> {
        self.pending.as_ref()
    }

    pub fn into_parts(self) -> (MvnxHeader, Vec<MvnxFrame>) {
        (self.header, self.calibration)
    }

    /// Byte offset of the reader in the source.
    pub fn position(&self) -> u64 {
        self.xml.buffer_position()
    }

    fn err(&self, offset: u64, kind: MvnxErrorKind) -> MvnxError {
        MvnxError {
            file: self.file.clone(),
            offset,
            kind,
        }
    }

    fn next_event(&mut self) -> Result<Event<'_>, MvnxError> {
        self.buf.clear();
        let offset = self.xml.buffer_position();
        match self.xml.read_event_into(&mut self.buf) {
            Ok(ev) => Ok(ev),
            Err(e) => Err(MvnxError {
                file: self.file.clone(),
                offset: self.xml.error_position().max(offset),
                kind: MvnxErrorKind::Xml(e.to_string()),
            }),
        }
    }

    fn parse_attr<T: std::str::FromStr>(
        &self,
        offset: u64,
        element: &str,
        attrs: &[(String, String)],
        key: &'static str,
        expected: &'static str,
    ) -> Result<Option<T>, MvnxError> {
        match attrs.iter().find(|(k, _)| k == key) {
            None => Ok(None),
            Some((_, v)) => v.trim().parse::<T>().map(Some).map_err(|_| {
                self.err(
                    offset,
                    MvnxErrorKind::Attribute {
                        element: element.into(),
                        attribute: key,
                        expected,
                        found: v.clone(),
                    },
                )
            }),
        }
    }

    /// Text content up to the end of `element`, entities resolved.
    fn read_text(&mut self, element: &str) -> Result<String, MvnxError> {
        let mut text = String::new();
        loop {
            let offset = self.xml.buffer_position();
            match self.next_event()? {
                Event::Text(t) => text.push_str(&t.xml_content(XmlVersion::Implicit1_0)),
                Event::CData(t) => text.push_str(&t),
                Event::GeneralRef(r) => {
                    if let Ok(Some(c)) = r.resolve_char_ref() {
                        text.push(c);
                    } else if let Some(s) = quick_xml::escape::resolve_predefined_entity(&r) {
                        text.push_str(s);
                    }
                }
                Event::End(_) => return Ok(text.trim().to_string()),
                Event::Eof => {
                    return Err(self.err(offset, MvnxErrorKind::Truncated(element.to_string())));
                }
                _ => {}
            }
        }
    }

    /// The next frame of any type, or `None` after `</frames>`.
    fn read_frame(&mut self) -> Result<Option<MvnxFrame>, MvnxError> {
        if self.finished {
            return Ok(None);
        }
        loop {
            let offset = self.xml.buffer_position();
            match self.next_event()? {
                Event::Start(e) if e.name().as_ref() == "frame" => {
                    let (name, attrs) = owned_start(&e);
                    let frame = self.frame_attributes(offset, &name, &attrs)?;
                    return self.frame_body(frame).map(Some);
                }
                Event::Empty(e) if e.name().as_ref() == "frame" => {
                    let (name, attrs) = owned_start(&e);
                    return self.frame_attributes(offset, &name, &attrs).map(Some);
                }
                Event::End(e) if e.name().as_ref() == "frames" => {
                    self.finished = true;
                    self.read_trailer()?;
                    return Ok(None);
                }
                Event::Eof => {
                    return Err(self.err(offset, MvnxErrorKind::Truncated("frames".into())));
                }
                _ => {}
            }
        }
    }

    /// After `</frames>`: the rest must close properly, or the file was cut.
    fn read_trailer(&mut self) -> Result<(), MvnxError> {
        loop {
            let offset = self.xml.buffer_position();
            match self.next_event()? {
                Event::End(e) if e.name().as_ref() == "mvnx" => return Ok(()),
                Event::Start(e) | Event::Empty(e) if e.name().as_ref() == "securityCode" => {
                    let (_, attrs) = owned_start(&e);
                    self.header.security_code = attrs
                        .into_iter()
                        .find(|(k, v)| k == "code" && !v.is_empty())
                        .map(|(_, v)| v);
                }
                Event::Eof => {
                    return Err(self.err(offset, MvnxErrorKind::Truncated("subject".into())));
                }
                _ => {}
            }
        }
    }

    fn frame_attributes(
        &self,
        offset: u64,
        name: &str,
        attrs: &[(String, String)],
    ) -> Result<MvnxFrame, MvnxError> {
        let frame_type = attrs
            .iter()
            .find(|(k, _)| k == "type")
            .map(|(_, v)| FrameType::parse(v))
            .unwrap_or(FrameType::Normal);
        let time_ms = self
            .parse_attr(offset, name, attrs, "time", "milliseconds")?
            .unwrap_or(0.0);
        let index = self
            .parse_attr(offset, name, attrs, "index", "an integer frame index")?
            .unwrap_or(0);
        let mut frame = MvnxFrame::new(frame_type, time_ms, index);
        frame.tc = attrs
            .iter()
            .find(|(k, _)| k == "tc")
            .map(|(_, v)| v.clone());
        frame.ms = self.parse_attr(offset, name, attrs, "ms", "Unix milliseconds")?;
        Ok(frame)
    }

    fn frame_body(&mut self, mut frame: MvnxFrame) -> Result<MvnxFrame, MvnxError> {
        loop {
            let offset = self.xml.buffer_position();
            let (tag, empty) = match self.next_event()? {
                Event::Start(e) => (e.name().as_ref().to_string(), false),
                Event::Empty(e) => (e.name().as_ref().to_string(), true),
                Event::End(_) => return Ok(frame),
                Event::Eof => {
                    let inside = format!("frame index=\"{}\"", frame.index);
                    return Err(self.err(offset, MvnxErrorKind::Truncated(inside)));
                }
                _ => continue,
            };
            let Some(element) = Element::from_tag(&tag) else {
                let text = if empty {
                    String::new()
                } else {
                    self.read_text(&tag)?
                };
                frame.unknown.push((tag, text));
                continue;
            };
            let mut values = Vec::new();
            if !empty {
                loop {
                    let text_offset = self.xml.buffer_position();
                    match self.next_event()? {
                        Event::Text(t) => {
                            let parsed = parse_floats_into(t.as_bytes(), &mut values);
                            if let Err(token) = parsed {
                                return Err(self.err(
                                    text_offset,
                                    MvnxErrorKind::NotNumber {
                                        element: tag,
                                        token,
                                    },
                                ));
                            }
                        }
                        Event::End(_) => break,
                        Event::Eof => {
                            return Err(self.err(text_offset, MvnxErrorKind::Truncated(tag)));
                        }
                        _ => {}
                    }
                }
            }
            if let Err((expected, what)) = self.header.check_count(element, values.len()) {
                let found = values.len();
                let kind = MvnxErrorKind::Count {
                    frame: frame.index,
                    element: tag,
                    found,
                    expected,
                    what,
                };
                return Err(self.err(offset, kind));
            }
            if frame.get(element).is_some() {
                let kind = MvnxErrorKind::Duplicate {
                    frame: frame.index,
                    element: tag,
                };
                return Err(self.err(offset, kind));
            }
            frame.set(element, values);
        }
    }
}

impl<R: BufRead> Iterator for MvnxReader<R> {
    type Item = Result<MvnxFrame, MvnxError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(frame) = self.pending.take() {
            return Some(Ok(frame));
        }
        loop {
            match self.read_frame() {
                Ok(Some(frame)) if frame.frame_type.is_calibration() => {
                    self.calibration.push(frame)
                }
                Ok(Some(frame)) => return Some(Ok(frame)),
                Ok(None) => return None,
                Err(e) => {
                    // Stop after an error: the XML state is unknown.
                    self.finished = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

fn owned_start(e: &BytesStart<'_>) -> (String, Vec<(String, String)>) {
    let name = e.local_name().as_ref().to_string();
    let attrs = e
        .attributes()
        .flatten()
        .map(|a| {
            let value = a
                .normalized_value(XmlVersion::Implicit1_0)
                .map(|v| v.into_owned())
                .unwrap_or_else(|_| a.value.to_string());
            (a.key.local_name().as_ref().to_string(), value)
        })
        .collect();
    (name, attrs)
}

fn parse_floats(text: &str) -> Result<Vec<f32>, String> {
    let mut out = Vec::new();
    parse_floats_into(text.as_bytes(), &mut out)?;
    Ok(out)
}

/// Appends the whitespace-separated floats of `bytes`; on failure returns the
/// offending token.
pub(crate) fn parse_floats_into(bytes: &[u8], out: &mut Vec<f32>) -> Result<(), String> {
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_whitespace() {
            i += 1;
            continue;
        }
        let end = bytes[i..]
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .map_or(bytes.len(), |p| i + p);
        let token = &bytes[i..end];
        match fast_float2::parse::<f32, _>(token) {
            Ok(v) => out.push(v),
            Err(_) => return Err(String::from_utf8_lossy(token).into_owned()),
        }
        i = end;
    }
    Ok(())
}
