//! The Xsens MVN network stream (MVN Analyze/Animate's Network Streamer):
//! zero-copy datagram views for every message type, fragment reassembly, an
//! encoder, and (feature `live`) UDP and TCP receivers.
//!
//! Wire facts: a 24-byte big-endian header ("MXTP" + two type digits, sample
//! counter, fragment counter, item count, time code in ms, character ID,
//! segment/prop/finger counts, payload size), then the items. Positions in
//! metres, quaternions w, x, y, z, Z up (type 02); see `items` for each layout.

mod encode;
mod error;
mod header;
mod items;
mod message;
mod reassembly;
#[cfg(feature = "live")]
mod receiver;

pub use encode::{Encoder, MAX_PAYLOAD};
pub use error::MvnStreamError;
pub use header::{HEADER_LEN, Header, MessageType, SegmentKind};
pub use items::{
    AngularItem, CentreOfMass, EulerItem, Item, JointAngleItem, LinearItem, MarkerItem, QuatItem,
    TrackerItem,
};
pub use message::{
    Body, Datagram, Items, Message, Metadata, MvnPacket, PoseRecord, ScaleInfo, ScalePoint,
    ScaleView,
};
pub use reassembly::{Reassembled, Reassembler};
#[cfg(feature = "live")]
pub use receiver::{MvnReceiver, Transport};

/// The MVN Network Streamer's default port.
pub const DEFAULT_PORT: u16 = 9763;
