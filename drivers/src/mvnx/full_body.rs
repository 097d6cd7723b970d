//! The header of an MVN full-body export: what the simulator writes for its
//! takes and what the recorder's export writes for a recorded MVN stream, so
//! that both give the dataset builder the same file structure.

use glam::Vec3;

use super::body_motion::FOOT_CONTACT_LABELS;
use super::model::{FrameCounts, JointInfo, MvnxHeader, PointInfo, SegmentInfo};
use crate::body::{SEGMENT_COUNT, Segment};
use crate::skeleton::Skeleton;

/// The MVNX 4 header of a full-body take: the 23 segments with their joint
/// points (each segment's own joint at its origin, its children's joints at
/// their rest offsets from `skeleton`, metres in the segment frame), `sensors`
/// (the per-frame sensor element order), the joints between parent and child
/// and MVN's four foot-contact definitions.
///
/// `frame_rate_hz` is 0 and `mvn_version` is unset: the caller knows what
/// wrote the file and at what rate.
pub fn full_body_header(
    skeleton: &Skeleton,
    subject_label: &str,
    comment: &str,
    sensors: &[String],
) -> MvnxHeader {
    let segments = Segment::ALL
        .iter()
        .map(|s| SegmentInfo {
            label: s.label().to_string(),
            id: s.wire_id(),
            points: std::iter::once(PointInfo {
                label: format!("j{}", s.label()),
                position_m: Vec3::ZERO,
            })
            .chain(
                Segment::ALL
                    .iter()
                    .filter(|c| c.parent() == Some(*s))
                    .map(|c| PointInfo {
                        label: format!("j{}", c.label()),
                        position_m: skeleton.offsets_m[c.index()],
                    }),
            )
            .collect(),
        })
        .collect();
    let joints: Vec<JointInfo> = Segment::ALL
        .iter()
        .filter_map(|s| {
            let p = s.parent()?;
            let j = format!("j{}", s.label());
            Some(JointInfo {
                connector1: format!("{}/{j}", p.label()),
                connector2: format!("{}/{j}", s.label()),
                label: j,
            })
        })
        .collect();
    MvnxHeader {
        version: 4,
        comment: Some(comment.to_string()),
        subject_label: Some(subject_label.to_string()),
        segments,
        sensors: sensors.to_vec(),
        frame_counts: FrameCounts {
            segments: SEGMENT_COUNT,
            sensors: sensors.len(),
            joints: joints.len(),
        },
        joints,
        foot_contacts: FOOT_CONTACT_LABELS.map(String::from).to_vec(),
        ..MvnxHeader::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    #[test]
    fn a_full_body_header_has_every_segment_joint_and_sensor() {
        let positions: Vec<Vec3> = (0..SEGMENT_COUNT)
            .map(|i| Vec3::new(0.01 * i as f32, 0.0, 1.0))
            .collect();
        let sk = Skeleton::from_pose(&[Quat::IDENTITY; SEGMENT_COUNT], &positions).unwrap();
        let sensors = vec!["Pelvis".to_string(), "T8".to_string()];
        let h = full_body_header(&sk, "S1", "a take", &sensors);
        assert_eq!(h.segments.len(), SEGMENT_COUNT);
        // Every segment but the pelvis hangs from a joint.
        assert_eq!(h.joints.len(), SEGMENT_COUNT - 1);
        assert_eq!(h.frame_counts.sensors, 2);
        assert!(h.body_columns().is_ok());
        let pelvis = &h.segments[0];
        assert_eq!(pelvis.points[0].position_m, Vec3::ZERO);
        assert_eq!(h.frame_rate_hz, 0.0);
    }
}
