//! MVNX, the XML export of Xsens MVN (versions 3 and 4): a streaming reader that
//! never holds more than one frame, a writer of version-4 files, and a
//! full-body motion's file ([`body_motion_file`]).
//!
//! Layout: `mvnx > subject > segments, sensors, joints, ..., frames > frame*`.
//! Calibration frames (v3 `npose`/`tpose`, v4 `identity`/`tpose`/`tpose-isb`) come
//! before the `normal` frames; the reader keeps them apart.

mod body_motion;
mod error;
mod full_body;
mod model;
mod reader;
mod tally;
mod writer;

pub use body_motion::{BodyMotion, FOOT_CONTACT_LABELS, body_motion_file, identity_frame};
pub use error::{MvnxError, MvnxErrorKind};
pub use full_body::full_body_header;
pub use model::{
    BodyError, Element, ElementGroup, FrameCounts, FrameType, JointInfo, MvnxFile, MvnxFrame,
    MvnxHeader, PointInfo, SegmentInfo,
};
pub use reader::{MvnxReader, read_mvnx};
pub use tally::FrameTally;
pub use writer::{MvnxWriter, write_mvnx};
