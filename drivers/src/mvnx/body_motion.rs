//! A full-body motion held as flat arrays (what a resampling or a footskate
//! cleanup computes) as an MVNX 4 file: the header of the file it came from,
//! or a full-body one, an `identity` calibration frame of its skeleton, and a
//! normal frame per pose with its foot contacts.

use glam::Quat;

use super::model::{BodyError, Element, FrameType, MvnxFile, MvnxFrame, MvnxHeader};
use crate::body::SEGMENT_COUNT;
use crate::skeleton::Skeleton;

/// MVN's four foot-contact definitions, in the order of [`BodyMotion::foot_contacts`].
pub const FOOT_CONTACT_LABELS: [&str; 4] = [
    "LeftFoot_Heel",
    "LeftFoot_Toe",
    "RightFoot_Heel",
    "RightFoot_Toe",
];

/// A motion of the 23-segment body at a fixed rate, segments in
/// [`crate::Segment::ALL`] order.
#[derive(Clone, Copy, Debug)]
pub struct BodyMotion<'a> {
    pub rate_hz: f64,
    /// The rest offsets the poses are on: the `identity` frame's pose.
    pub skeleton: &'a Skeleton,
    /// Per frame, per segment the global orientation as w, x, y, z: frames x 92.
    pub orientations_wxyz: &'a [f32],
    /// Per frame, per segment the global position, metres: frames x 69.
    pub positions_m: &'a [f32],
    /// Per frame, heel and toe of the left foot then the right
    /// ([`FOOT_CONTACT_LABELS`]); `None` writes no `footContacts`.
    pub foot_contacts: Option<&'a [[bool; 4]]>,
}

impl BodyMotion<'_> {
    pub fn frames(&self) -> usize {
        self.positions_m.len() / (SEGMENT_COUNT * 3)
    }

    fn check(&self) -> Result<usize, BodyError> {
        let frames = self.frames();
        let length = |what, found, width| {
            if found == frames * width {
                Ok(())
            } else {
                Err(BodyError::Length {
                    what,
                    found,
                    expected: frames * width,
                    frames,
                })
            }
        };
        length("positions", self.positions_m.len(), SEGMENT_COUNT * 3)?;
        length(
            "orientations",
            self.orientations_wxyz.len(),
            SEGMENT_COUNT * 4,
        )?;
        if let Some(c) = self.foot_contacts {
            length("foot contacts", c.len(), 1)?;
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(BodyError::Rate(self.rate_hz));
        }
        Ok(frames)
    }
}

/// `motion` as an MVNX 4 file laid out as `header` says: its segments in
/// its order (the full body, 23 segments), its labels, points and comment;
/// its version becomes 4 and its frame rate the motion's, and with foot
/// contacts its contact definitions become MVN's four. Frame `k` is at
/// `floor(k * 1000 / rate)` ms, as MVN writes `time`.
pub fn body_motion_file(
    mut header: MvnxHeader,
    motion: &BodyMotion,
) -> Result<MvnxFile, BodyError> {
    let frames = motion.check()?;
    if header.segments.len() != SEGMENT_COUNT {
        return Err(BodyError::SegmentCount {
            found: header.segments.len(),
        });
    }
    let columns = header.body_columns()?;
    header.version = 4;
    header.frame_rate_hz = motion.rate_hz;
    header.frame_counts.segments = SEGMENT_COUNT;
    if motion.foot_contacts.is_some() {
        header.foot_contacts = FOOT_CONTACT_LABELS.map(String::from).to_vec();
    }
    let frames = (0..frames)
        .map(|k| {
            let time_ms = (k as f64 * 1000.0 / motion.rate_hz).floor();
            let mut f = MvnxFrame::new(FrameType::Normal, time_ms, k as i64);
            let q = &motion.orientations_wxyz[k * SEGMENT_COUNT * 4..][..SEGMENT_COUNT * 4];
            let p = &motion.positions_m[k * SEGMENT_COUNT * 3..][..SEGMENT_COUNT * 3];
            f.set(Element::Orientation, placed(&columns, 4, q));
            f.set(Element::Position, placed(&columns, 3, p));
            if let Some(c) = motion.foot_contacts {
                let c = c[k].iter().map(|&c| f32::from(u8::from(c))).collect();
                f.set(Element::FootContacts, c);
            }
            f
        })
        .collect();
    Ok(MvnxFile {
        calibration: vec![identity_frame(motion.skeleton, &columns)],
        header,
        frames,
    })
}

/// The `identity` calibration frame of a skeleton: identity orientations,
/// the rest pose's positions, in the file's `columns`.
pub fn identity_frame(skeleton: &Skeleton, columns: &[usize; SEGMENT_COUNT]) -> MvnxFrame {
    let identity = [Quat::IDENTITY; SEGMENT_COUNT];
    let rest = skeleton.forward_kinematics(skeleton.offsets_m[0], &identity);
    let q: Vec<f32> = identity.iter().flat_map(|q| [q.w, q.x, q.y, q.z]).collect();
    let p: Vec<f32> = rest.iter().flat_map(|v| v.to_array()).collect();
    let mut f = MvnxFrame::new(FrameType::Identity, 0.0, -1);
    f.set(Element::Orientation, placed(columns, 4, &q));
    f.set(Element::Position, placed(columns, 3, &p));
    f
}

/// Per-segment values of `width` (in `Segment::ALL` order) laid out in the
/// file's columns.
fn placed(columns: &[usize; SEGMENT_COUNT], width: usize, values: &[f32]) -> Vec<f32> {
    let mut out = vec![0.0; SEGMENT_COUNT * width];
    for (s, &c) in columns.iter().enumerate() {
        out[c * width..(c + 1) * width].copy_from_slice(&values[s * width..(s + 1) * width]);
    }
    out
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::body::Segment;
    use crate::mvnx::{MvnxReader, MvnxWriter, full_body_header};

    fn skeleton() -> Skeleton {
        let rest: Vec<Vec3> = (0..SEGMENT_COUNT)
            .map(|s| Vec3::new(0.01 * s as f32, 0.02 * s as f32, 0.9 - 0.03 * s as f32))
            .collect();
        Skeleton::from_pose(&[Quat::IDENTITY; SEGMENT_COUNT], &rest).unwrap()
    }

    /// Three frames: segment `s` of frame `k` turned `0.1 (k + 1) + 0.01 s`
    /// rad about x, at `(k, s, 0.5) / 10` m; the feet's contacts alternate.
    fn poses() -> (Vec<f32>, Vec<f32>, Vec<[bool; 4]>) {
        let (mut q, mut p) = (Vec::new(), Vec::new());
        for k in 0..3 {
            for s in 0..SEGMENT_COUNT {
                let r = Quat::from_rotation_x(0.1 * (k + 1) as f32 + 0.01 * s as f32);
                q.extend([r.w, r.x, r.y, r.z]);
                p.extend([k as f32 / 10.0, s as f32 / 10.0, 0.05]);
            }
        }
        let c = vec![
            [true, true, false, false],
            [true, false, false, true],
            [false, false, true, true],
        ];
        (q, p, c)
    }

    fn round_trip(file: &MvnxFile) -> MvnxFile {
        let mut w = MvnxWriter::new(Vec::new(), &file.header).unwrap();
        for f in file.calibration.iter().chain(&file.frames) {
            w.write_frame(f).unwrap();
        }
        let bytes = w.finish().unwrap();
        let mut r = MvnxReader::new(&bytes[..], "motion.mvnx").unwrap();
        let frames = (&mut r).collect::<Result<Vec<_>, _>>().unwrap();
        let (header, calibration) = r.into_parts();
        MvnxFile {
            header,
            calibration,
            frames,
        }
    }

    #[test]
    fn a_body_motion_reads_back_as_written_through_the_reader() {
        let sk = skeleton();
        let (q, p, c) = poses();
        let motion = BodyMotion {
            rate_hz: 100.0,
            skeleton: &sk,
            orientations_wxyz: &q,
            positions_m: &p,
            foot_contacts: Some(&c),
        };
        let mut header = full_body_header(&sk, "S1", "cleaned", &[]);
        header.version = 3;
        let file = body_motion_file(header, &motion).unwrap();
        let back = round_trip(&file);
        assert_eq!(back, file);
        assert_eq!(back.header.version, 4);
        assert_eq!(back.header.frame_rate_hz, 100.0);
        assert_eq!(back.header.comment.as_deref(), Some("cleaned"));
        assert_eq!(back.frames.len(), 3);
        let times: Vec<f64> = back.frames.iter().map(|f| f.time_ms).collect();
        assert_eq!(times, [0.0, 10.0, 20.0]);
        // Frame 1, segment 5: turned 0.25 rad about x, at (0.1, 0.5, 0.05) m.
        let s = back.header.motion_sample(&back.frames[1]).unwrap();
        let want = Quat::from_rotation_x(0.25);
        assert!(
            s.orientations[5].abs_diff_eq(want, 1e-7),
            "{}",
            s.orientations[5]
        );
        assert_eq!(s.positions_m[5], Vec3::new(0.1, 0.5, 0.05));
        assert_eq!(
            back.frames[1].foot_contacts(),
            Some(vec![true, false, false, true])
        );
        // The identity frame gives the skeleton back.
        assert_eq!(back.calibration[0].frame_type, FrameType::Identity);
        let again = back.header.skeleton(&back.calibration).unwrap();
        for (a, b) in again.offsets_m.iter().zip(sk.offsets_m.iter()) {
            assert!(a.abs_diff_eq(*b, 1e-6), "{a} against {b}");
        }
    }

    #[test]
    fn a_source_files_segment_order_is_kept() {
        let sk = skeleton();
        let (q, p, _) = poses();
        let motion = BodyMotion {
            rate_hz: 100.0,
            skeleton: &sk,
            orientations_wxyz: &q,
            positions_m: &p,
            foot_contacts: None,
        };
        let mut header = full_body_header(&sk, "S1", "", &[]);
        header.segments.reverse();
        let file = body_motion_file(header, &motion).unwrap();
        // The pelvis is the last column now: frame 0's last position is its.
        let row = file.frames[0].get(Element::Position).unwrap();
        assert_eq!(&row[22 * 3..], &[0.0, 0.0, 0.05]);
        assert_eq!(file.frames[0].get(Element::FootContacts), None);
        let back = round_trip(&file);
        let s = back.header.motion_sample(&back.frames[2]).unwrap();
        let foot = Segment::RightFoot.index();
        assert_eq!(
            s.positions_m[foot],
            Vec3::new(0.2, foot as f32 / 10.0, 0.05)
        );
    }

    #[test]
    fn lengths_that_disagree_and_a_partial_body_are_refused() {
        let sk = skeleton();
        let (q, p, c) = poses();
        let motion = BodyMotion {
            rate_hz: 100.0,
            skeleton: &sk,
            orientations_wxyz: &q[..q.len() - 4],
            positions_m: &p,
            foot_contacts: Some(&c),
        };
        let header = full_body_header(&sk, "S1", "", &[]);
        let e = body_motion_file(header.clone(), &motion).unwrap_err();
        assert_eq!(
            e.to_string(),
            "orientations: 272 values, expected 276 (3 frames)"
        );
        let motion = BodyMotion {
            orientations_wxyz: &q,
            foot_contacts: Some(&c[..2]),
            ..motion
        };
        let e = body_motion_file(header.clone(), &motion).unwrap_err();
        assert_eq!(
            e.to_string(),
            "foot contacts: 2 values, expected 3 (3 frames)"
        );
        let mut partial = header;
        partial.segments.pop();
        let motion = BodyMotion {
            foot_contacts: None,
            ..motion
        };
        let e = body_motion_file(partial, &motion).unwrap_err();
        assert_eq!(
            e.to_string(),
            "a body motion is written as the 23 segments of the full body; the header has 22"
        );
    }
}
