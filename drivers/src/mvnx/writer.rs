use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use quick_xml::escape::escape;

use super::model::{MvnxFile, MvnxFrame, MvnxHeader};

/// Writes MVNX version 4, element by element, so a take of any length streams
/// to disk. Readers that index v4 frames after the three calibration frames (as
/// the published Python parsers do) expect `identity`, `tpose` and `tpose-isb`
/// to be written first.
pub struct MvnxWriter<W: Write> {
    out: W,
    header: MvnxHeader,
    line: String,
}

/// Writes a whole file.
pub fn write_mvnx(path: impl AsRef<Path>, file: &MvnxFile) -> io::Result<()> {
    let out = BufWriter::new(File::create(path)?);
    let mut w = MvnxWriter::new(out, &file.header)?;
    for frame in file.calibration.iter().chain(&file.frames) {
        w.write_frame(frame)?;
    }
    w.finish()?.flush()
}

fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg)
}

impl<W: Write> MvnxWriter<W> {
    /// Writes everything up to and including the `<frames>` start tag.
    pub fn new(mut out: W, header: &MvnxHeader) -> io::Result<Self> {
        let h = header;
        writeln!(out, r#"<?xml version="1.0" encoding="UTF-8"?>"#)?;
        writeln!(
            out,
            r#"<mvnx xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xmlns="http://www.xsens.com/mvn/mvnx" xsi:schemaLocation="http://www.xsens.com/mvn/mvnx schema.xsd" version="4">"#
        )?;
        // Every element and attribute MVN writes is written, empty where unknown:
        // published Python parsers index children by position and attributes by name.
        write!(out, "    <mvn")?;
        attr(&mut out, "version", &h.mvn_version)?;
        attr(&mut out, "build", &h.mvn_build)?;
        writeln!(out, "/>")?;
        writeln!(
            out,
            "    <comment>{}</comment>",
            escape(h.comment.as_deref().unwrap_or(""))
        )?;
        write!(out, "    <subject")?;
        attr(&mut out, "label", &h.subject_label)?;
        write!(
            out,
            r#" frameRate="{}" segmentCount="{}""#,
            h.frame_rate_hz, h.frame_counts.segments
        )?;
        attr(&mut out, "recDate", &h.rec_date)?;
        opt_attr(
            &mut out,
            "recDateMSecsSinceEpoch",
            &h.rec_date_ms.map(|v| v.to_string()),
        )?;
        opt_attr(&mut out, "originalFilename", &h.original_filename)?;
        attr(&mut out, "configuration", &h.configuration)?;
        attr(&mut out, "userScenario", &h.user_scenario)?;
        writeln!(out, ">")?;
        writeln!(
            out,
            "        <comment>{}</comment>",
            escape(h.subject_comment.as_deref().unwrap_or(""))
        )?;
        writeln!(out, "        <segments>")?;
        for s in &h.segments {
            writeln!(
                out,
                r#"            <segment label="{}" id="{}">"#,
                escape(s.label.as_str()),
                s.id
            )?;
            writeln!(out, "                <points>")?;
            for p in &s.points {
                let v = p.position_m;
                writeln!(
                    out,
                    r#"                    <point label="{}">"#,
                    escape(p.label.as_str())
                )?;
                writeln!(
                    out,
                    "                        <pos_b>{} {} {}</pos_b>",
                    v.x, v.y, v.z
                )?;
                writeln!(out, "                    </point>")?;
            }
            writeln!(out, "                </points>")?;
            writeln!(out, "            </segment>")?;
        }
        writeln!(out, "        </segments>")?;
        writeln!(out, "        <sensors>")?;
        for s in &h.sensors {
            writeln!(
                out,
                r#"            <sensor label="{}"/>"#,
                escape(s.as_str())
            )?;
        }
        writeln!(out, "        </sensors>")?;
        writeln!(out, "        <joints>")?;
        for j in &h.joints {
            writeln!(
                out,
                r#"            <joint label="{}">"#,
                escape(j.label.as_str())
            )?;
            writeln!(
                out,
                "                <connector1>{}</connector1>",
                escape(j.connector1.as_str())
            )?;
            writeln!(
                out,
                "                <connector2>{}</connector2>",
                escape(j.connector2.as_str())
            )?;
            writeln!(out, "            </joint>")?;
        }
        writeln!(out, "        </joints>")?;
        writeln!(out, "        <ergonomicJointAngles>")?;
        for (i, label) in h.ergonomic_joints.iter().enumerate() {
            writeln!(
                out,
                r#"            <ergonomicJointAngle label="{}" index="{i}"/>"#,
                escape(label.as_str())
            )?;
        }
        writeln!(out, "        </ergonomicJointAngles>")?;
        writeln!(out, "        <footContactDefinition>")?;
        for (i, label) in h.foot_contacts.iter().enumerate() {
            writeln!(
                out,
                r#"            <contactDefinition index="{i}" label="{}"/>"#,
                escape(label.as_str())
            )?;
        }
        writeln!(out, "        </footContactDefinition>")?;
        let c = h.frame_counts;
        writeln!(
            out,
            r#"        <frames segmentCount="{}" sensorCount="{}" jointCount="{}">"#,
            c.segments, c.sensors, c.joints
        )?;
        Ok(MvnxWriter {
            out,
            header: h.clone(),
            line: String::with_capacity(1 << 12),
        })
    }

    /// Writes one frame; refuses elements whose value count disagrees with the header.
    pub fn write_frame(&mut self, frame: &MvnxFrame) -> io::Result<()> {
        use std::fmt::Write as _;
        for (element, values) in &frame.elements {
            if let Err((expected, what)) = self.header.check_count(*element, values.len()) {
                return Err(invalid(format!(
                    "frame {}: <{}> holds {} values, expected {expected} ({what})",
                    frame.index,
                    element.tag(),
                    values.len()
                )));
            }
        }
        let line = &mut self.line;
        line.clear();
        let _ = write!(
            line,
            r#"            <frame time="{}" index="{}""#,
            frame.time_ms, frame.index
        );
        if let Some(tc) = &frame.tc {
            let _ = write!(line, r#" tc="{}""#, escape(tc.as_str()));
        }
        if let Some(ms) = frame.ms {
            let _ = write!(line, r#" ms="{ms}""#);
        }
        let _ = writeln!(line, r#" type="{}">"#, escape(frame.frame_type.as_str()));
        for (element, values) in &frame.elements {
            let tag = element.tag();
            let _ = write!(line, "                <{tag}>");
            for (i, v) in values.iter().enumerate() {
                if i > 0 {
                    line.push(' ');
                }
                let _ = write!(line, "{v}");
            }
            let _ = writeln!(line, "</{tag}>");
        }
        for (tag, text) in &frame.unknown {
            let _ = writeln!(
                line,
                "                <{tag}>{}</{tag}>",
                escape(text.as_str())
            );
        }
        line.push_str("            </frame>\n");
        self.out.write_all(line.as_bytes())
    }

    /// Closes the document and returns the sink.
    pub fn finish(mut self) -> io::Result<W> {
        writeln!(self.out, "        </frames>")?;
        writeln!(self.out, "    </subject>")?;
        writeln!(
            self.out,
            r#"    <securityCode code="{}"/>"#,
            escape(self.header.security_code.as_deref().unwrap_or(""))
        )?;
        writeln!(self.out, "</mvnx>")?;
        Ok(self.out)
    }
}

fn attr(out: &mut impl Write, key: &str, value: &Option<String>) -> io::Result<()> {
    write!(
        out,
        r#" {key}="{}""#,
        escape(value.as_deref().unwrap_or(""))
    )
}

fn opt_attr(out: &mut impl Write, key: &str, value: &Option<String>) -> io::Result<()> {
    match value {
        Some(v) => write!(out, r#" {key}="{}""#, escape(v.as_str())),
        None => Ok(()),
    }
}
