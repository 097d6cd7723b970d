//! The MVN network stream: exact bytes of every message type (expected bytes
//! written out by hand from the protocol's layout), fragmentation and
//! reassembly, and never a panic on damaged input.

use proptest::prelude::*;
use underfoot_drivers::mvn_stream::{
    AngularItem, Body, CentreOfMass, Datagram, Encoder, EulerItem, Header, JointAngleItem,
    LinearItem, MarkerItem, Message, MessageType, MvnStreamError, QuatItem, Reassembled,
    Reassembler, ScaleInfo, ScalePoint, SegmentKind, TrackerItem,
};

fn hex(s: &str) -> Vec<u8> {
    let s: String = s.split_whitespace().collect();
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

const ONE_TWO_MINUS_HALF: &str = "3f800000 40000000 bf000000";
const IDENTITY: &str = "3f800000 00000000 00000000 00000000";
const TENTHS: &str = "3dcccccd 3e4ccccd 3e99999a"; // 0.1 0.2 0.3
const DEGREES: &str = "42b40000 42340000 c1f00000"; // 90 45 -30
const HALVES: &str = "3f000000 3e800000 3e000000"; // 0.5 0.25 0.125

/// The header of a whole message: sample 7, time code 1000 ms, character 2,
/// 23 body segments, 1 prop, 40 finger segments.
fn header_hex(kind: &str, items: u8, payload: u16) -> String {
    format!(
        "{} 00000007 80 {items:02x} 000003e8 02 17 01 28 0000 {payload:04x}",
        kind.bytes().map(|b| format!("{b:02x}")).collect::<String>()
    )
}

fn header(kind: MessageType) -> Header {
    let mut h = Header::new(kind, 7, 1000);
    h.character = 2;
    h.body_segments = 23;
    h.props = 1;
    h.finger_segments = 40;
    h
}

fn encode_one(body: &Body) -> Vec<u8> {
    let mut out = Vec::new();
    let n = Encoder::new()
        .encode(&header(body.message_type()), body, 60_000, |d| {
            out = d.to_vec()
        })
        .unwrap();
    assert_eq!(n, 1);
    out
}

/// Parses `bytes`, checks the header, and checks that encoding the decoded
/// body gives the same bytes back.
fn round_trip(bytes: &[u8]) -> Body {
    let d = Datagram::parse(bytes).unwrap();
    assert_eq!(d.header.sample_counter, 7);
    assert_eq!(d.header.time_code_ms, 1000);
    assert_eq!(d.header.character, 2);
    assert!(d.header.is_whole());
    let body = d.message().unwrap().to_body();
    assert_eq!(encode_one(&body), bytes);
    body
}

#[test]
fn pose_quaternion_02() {
    let bytes = hex(&format!(
        "{} 00000001 {ONE_TWO_MINUS_HALF} {IDENTITY}",
        header_hex("MXTP02", 1, 32)
    ));
    assert_eq!(bytes.len(), 24 + 32);
    let body = round_trip(&bytes);
    assert_eq!(
        body,
        Body::PoseQuaternion(vec![QuatItem {
            segment_id: 1,
            position_m: [1.0, 2.0, -0.5],
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        }])
    );
}

#[test]
fn a_23_segment_pose_is_760_bytes_and_with_fingers_2040() {
    let items = |n: i32| {
        (1..=n)
            .map(|id| QuatItem {
                segment_id: id,
                position_m: [0.0; 3],
                orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(encode_one(&Body::PoseQuaternion(items(23))).len(), 760);
    assert_eq!(encode_one(&Body::PoseQuaternion(items(63))).len(), 2040);
}

#[test]
fn pose_euler_01() {
    let bytes = hex(&format!(
        "{} 00000005 {ONE_TWO_MINUS_HALF} {DEGREES}",
        header_hex("MXTP01", 1, 28)
    ));
    assert_eq!(
        round_trip(&bytes),
        Body::PoseEuler(vec![EulerItem {
            segment_id: 5,
            position: [1.0, 2.0, -0.5],
            rotation_deg: [90.0, 45.0, -30.0],
        }])
    );
}

#[test]
fn markers_03_and_unity_05() {
    let bytes = hex(&format!(
        "{} 00000101 {TENTHS}",
        header_hex("MXTP03", 1, 16)
    ));
    assert_eq!(
        round_trip(&bytes),
        Body::Markers(vec![MarkerItem {
            point_id: 257,
            position_m: [0.1, 0.2, 0.3],
        }])
    );
    let bytes = hex(&format!(
        "{} 00000001 {ONE_TWO_MINUS_HALF} {IDENTITY}",
        header_hex("MXTP05", 1, 32)
    ));
    assert!(matches!(round_trip(&bytes), Body::Unity(v) if v.len() == 1));
}

#[test]
fn metadata_12() {
    // i32 length 18, then "name:S1\nxmid:1234\n".
    let text = "name:S1\nxmid:1234\n";
    let bytes = hex(&format!(
        "{} 00000012 {}",
        header_hex("MXTP12", 1, 22),
        text.bytes().map(|b| format!("{b:02x}")).collect::<String>()
    ));
    let d = Datagram::parse(&bytes).unwrap();
    let Message::Metadata(m) = d.message().unwrap() else {
        panic!("not metadata")
    };
    assert_eq!(m.get("name"), Some("S1"));
    assert_eq!(m.get("xmid"), Some("1234"));
    assert_eq!(m.get("color"), None);
    round_trip(&bytes);
}

#[test]
fn scale_13() {
    // 1 segment "Pelvis" at (0.1, 0.2, 0.3); 1 point: segment 1, point 2,
    // "pHip", flags 1, at (0.5, 0.25, 0.125).
    let bytes = hex(&format!(
        "{} 00000001 00000006 50656c766973 {TENTHS} 00000001 0001 0002 00000004 70486970 00000001 {HALVES}",
        header_hex("MXTP13", 1, 4 + 4 + 6 + 12 + 4 + 4 + 4 + 4 + 4 + 12)
    ));
    assert_eq!(
        round_trip(&bytes),
        Body::Scale(ScaleInfo {
            segments: vec![("Pelvis".into(), [0.1, 0.2, 0.3])],
            points: vec![ScalePoint {
                segment: 1,
                point: 2,
                name: "pHip".into(),
                flags: 1,
                position_m: [0.5, 0.25, 0.125],
            }],
        })
    );
}

#[test]
fn joint_angles_20() {
    let bytes = hex(&format!(
        "{} 00000102 00000201 {DEGREES}",
        header_hex("MXTP20", 1, 20)
    ));
    assert_eq!(
        round_trip(&bytes),
        Body::JointAngles(vec![JointAngleItem {
            parent_point: 258,
            child_point: 513,
            rotation_deg: [90.0, 45.0, -30.0],
        }])
    );
}

#[test]
fn linear_21_and_angular_22() {
    let bytes = hex(&format!(
        "{} 00000012 {ONE_TWO_MINUS_HALF} {TENTHS} {HALVES}",
        header_hex("MXTP21", 1, 40)
    ));
    assert_eq!(
        round_trip(&bytes),
        Body::LinearKinematics(vec![LinearItem {
            segment_id: 18,
            position_m: [1.0, 2.0, -0.5],
            velocity_m_s: [0.1, 0.2, 0.3],
            acceleration_m_s2: [0.5, 0.25, 0.125],
        }])
    );
    let bytes = hex(&format!(
        "{} 00000016 {IDENTITY} {TENTHS} {HALVES}",
        header_hex("MXTP22", 1, 44)
    ));
    assert_eq!(
        round_trip(&bytes),
        Body::AngularKinematics(vec![AngularItem {
            segment_id: 22,
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            angular_velocity_rad_s: [0.1, 0.2, 0.3],
            angular_acceleration_rad_s2: [0.5, 0.25, 0.125],
        }])
    );
}

#[test]
fn trackers_23_in_both_sizes() {
    let short = hex(&format!(
        "{} 00000001 {IDENTITY} {TENTHS} {HALVES}",
        header_hex("MXTP23", 1, 44)
    ));
    assert_eq!(
        round_trip(&short),
        Body::Trackers(vec![TrackerItem {
            segment_id: 1,
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            free_acceleration_m_s2: [0.1, 0.2, 0.3],
            acceleration_m_s2: None,
            angular_velocity_rad_s: None,
            magnetic_field: [0.5, 0.25, 0.125],
        }])
    );
    let long = hex(&format!(
        "{} 00000001 {IDENTITY} {TENTHS} {ONE_TWO_MINUS_HALF} {DEGREES} {HALVES}",
        header_hex("MXTP23", 1, 68)
    ));
    assert_eq!(
        round_trip(&long),
        Body::Trackers(vec![TrackerItem {
            segment_id: 1,
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            free_acceleration_m_s2: [0.1, 0.2, 0.3],
            acceleration_m_s2: Some([1.0, 2.0, -0.5]),
            angular_velocity_rad_s: Some([90.0, 45.0, -30.0]),
            magnetic_field: [0.5, 0.25, 0.125],
        }])
    );
}

#[test]
fn centre_of_mass_24_in_both_sizes() {
    let short = hex(&format!("{} {TENTHS}", header_hex("MXTP24", 1, 12)));
    assert_eq!(
        round_trip(&short),
        Body::CentreOfMass(CentreOfMass {
            position_m: [0.1, 0.2, 0.3],
            velocity_m_s: None,
            acceleration_m_s2: None,
        })
    );
    let long = hex(&format!(
        "{} {TENTHS} {ONE_TWO_MINUS_HALF} {HALVES}",
        header_hex("MXTP24", 1, 36)
    ));
    assert_eq!(
        round_trip(&long),
        Body::CentreOfMass(CentreOfMass {
            position_m: [0.1, 0.2, 0.3],
            velocity_m_s: Some([1.0, 2.0, -0.5]),
            acceleration_m_s2: Some([0.5, 0.25, 0.125]),
        })
    );
}

#[test]
fn time_code_25() {
    // "00:01:02.345"
    let bytes = hex(&format!(
        "{} 0000000c 30303a30313a30322e333435",
        header_hex("MXTP25", 1, 16)
    ));
    assert_eq!(round_trip(&bytes), Body::TimeCode("00:01:02.345".into()));
}

#[test]
fn items_are_body_props_then_left_then_right_fingers() {
    let h = header(MessageType::PoseQuaternion);
    assert_eq!(h.segment_kind(0), SegmentKind::Body);
    assert_eq!(h.segment_kind(22), SegmentKind::Body);
    assert_eq!(h.segment_kind(23), SegmentKind::Prop);
    assert_eq!(h.segment_kind(24), SegmentKind::LeftFinger);
    assert_eq!(h.segment_kind(43), SegmentKind::LeftFinger);
    assert_eq!(h.segment_kind(44), SegmentKind::RightFinger);
    assert_eq!(h.segment_kind(63), SegmentKind::RightFinger);
    let mut old = h;
    old.body_segments = 0;
    assert_eq!(old.segment_kind(40), SegmentKind::Body);
}

#[test]
fn errors_name_what_is_wrong() {
    assert_eq!(
        Datagram::parse(&[0u8; 10]).unwrap_err(),
        MvnStreamError::Short { len: 10 }
    );
    let good = hex(&format!(
        "{} 00000001 {ONE_TWO_MINUS_HALF} {IDENTITY}",
        header_hex("MXTP02", 1, 32)
    ));
    let mut bad = good.clone();
    bad[4] = b'9';
    assert!(matches!(
        Datagram::parse(&bad),
        Err(MvnStreamError::UnknownType { .. })
    ));
    let e = Datagram::parse(&good[..50]).unwrap_err();
    assert_eq!(
        e,
        MvnStreamError::PayloadSize {
            declared: 32,
            actual: 26
        }
    );
    assert_eq!(
        e.to_string(),
        "payload size at bytes 22..24 says 32 bytes, the datagram carries 26"
    );
    let mut two = good.clone();
    two[11] = 2;
    let e = Datagram::parse(&two).unwrap().message().unwrap_err();
    assert_eq!(
        e.to_string(),
        "message MXTP02: 32 payload bytes are not 2 items of 32 bytes"
    );
}

fn pose(n: i32) -> Body {
    Body::PoseQuaternion(
        (1..=n)
            .map(|id| QuatItem {
                segment_id: id,
                position_m: [id as f32, 0.5, -1.0],
                orientation_wxyz: [0.5, 0.5, -0.5, 0.5],
            })
            .collect(),
    )
}

fn fragments(body: &Body, max_payload: usize) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    Encoder::new()
        .encode(&header(body.message_type()), body, max_payload, |d| {
            out.push(d.to_vec())
        })
        .unwrap();
    out
}

#[test]
fn fragments_split_at_items_and_reassemble_in_any_order() {
    let body = pose(63);
    let parts = fragments(&body, 10 * 32);
    assert_eq!(parts.len(), 7);
    let headers: Vec<Header> = parts.iter().map(|p| Header::parse(p).unwrap()).collect();
    assert_eq!(
        headers
            .iter()
            .map(|h| h.datagram_counter)
            .collect::<Vec<_>>(),
        vec![0, 1, 2, 3, 4, 5, 0x86]
    );
    assert_eq!(
        headers.iter().map(|h| h.item_count).collect::<Vec<_>>(),
        vec![10, 10, 10, 10, 10, 10, 3]
    );
    for order in [
        [0, 1, 2, 3, 4, 5, 6],
        [6, 5, 4, 3, 2, 1, 0],
        [3, 0, 6, 1, 5, 2, 4],
    ] {
        let mut r = Reassembler::new();
        let mut done = None;
        for (k, &i) in order.iter().enumerate() {
            let d = Datagram::parse(&parts[i]).unwrap();
            match r.push(0, &d) {
                Reassembled::Complete(w) => {
                    assert_eq!(k, 6, "complete only with the last fragment");
                    assert_eq!(w.header.item_count, 63);
                    done = Some(w.message().unwrap().to_body());
                }
                Reassembled::Pending => assert!(k < 6),
                Reassembled::DuplicateFragment | Reassembled::Inconsistent => {
                    panic!("no duplicates or contradictions here")
                }
            }
        }
        assert_eq!(done.as_ref(), Some(&body));
        // A repeat of a completed message's fragment is recognised.
        let again = Datagram::parse(&parts[6]).unwrap();
        assert!(matches!(r.push(0, &again), Reassembled::DuplicateFragment));
    }
}

#[test]
fn a_lost_fragment_is_given_up_when_its_slot_is_needed() {
    let mut r = Reassembler::new();
    for sample in 0..20u32 {
        let mut h = header(MessageType::PoseQuaternion);
        h.sample_counter = sample;
        let mut parts = Vec::new();
        Encoder::new()
            .encode(&h, &pose(23), 8 * 32, |d| parts.push(d.to_vec()))
            .unwrap();
        // Sample 3 loses its middle fragment.
        for (k, p) in parts.iter().enumerate() {
            if sample == 3 && k == 1 {
                continue;
            }
            let d = Datagram::parse(p).unwrap();
            let complete = matches!(r.push(0, &d), Reassembled::Complete(_));
            assert_eq!(complete, k == parts.len() - 1 && sample != 3);
        }
    }
    assert_eq!(r.given_up(), 1);
    let first = fragments(&pose(23), 8 * 32).remove(0);
    let d = Datagram::parse(&first).unwrap();
    let _ = r.push(0, &d);
    assert!(matches!(r.push(0, &d), Reassembled::DuplicateFragment));
}

#[test]
fn contradicting_fragments_are_rejected() {
    let parts = fragments(&pose(63), 10 * 32);
    let mut r = Reassembler::new();
    // The last fragment (index 6) first, then one claiming index 9.
    assert!(matches!(
        r.push(0, &Datagram::parse(&parts[6]).unwrap()),
        Reassembled::Pending
    ));
    let mut past = parts[2].clone();
    past[10] = 9;
    assert!(matches!(
        r.push(0, &Datagram::parse(&past).unwrap()),
        Reassembled::Inconsistent
    ));
    // A second "last" fragment at another index.
    let mut r = Reassembler::new();
    let _ = r.push(0, &Datagram::parse(&parts[6]).unwrap());
    let mut second_last = parts[3].clone();
    second_last[10] = 0x83;
    assert!(matches!(
        r.push(0, &Datagram::parse(&second_last).unwrap()),
        Reassembled::Inconsistent
    ));
}

#[test]
fn text_messages_fragment_by_bytes() {
    let body = Body::Metadata(vec![
        ("name".into(), "a long subject name".into()),
        ("xmid".into(), "00B4D3E1".into()),
    ]);
    let parts = fragments(&body, 8);
    assert!(parts.len() > 3);
    let mut r = Reassembler::new();
    let mut got = None;
    for p in parts.iter().rev() {
        if let Reassembled::Complete(w) = r.push(9, &Datagram::parse(p).unwrap()) {
            got = Some(w.message().unwrap().to_body());
        }
    }
    assert_eq!(got, Some(body));
}

fn any_body() -> impl Strategy<Value = Body> {
    let f = || -1.0e3f32..1.0e3;
    let quat =
        (any::<i32>(), [f(), f(), f()], [f(), f(), f(), f()]).prop_map(|(id, p, q)| QuatItem {
            segment_id: id,
            position_m: p,
            orientation_wxyz: q,
        });
    prop_oneof![
        prop::collection::vec(quat, 0..70).prop_map(Body::PoseQuaternion),
        prop::collection::vec(
            (
                any::<i32>(),
                [f(), f(), f()],
                [f(), f(), f(), f()],
                any::<bool>()
            )
                .prop_map(|(id, v, q, long)| TrackerItem {
                    segment_id: id,
                    orientation_wxyz: q,
                    free_acceleration_m_s2: v,
                    acceleration_m_s2: long.then_some(v),
                    angular_velocity_rad_s: long.then_some(v),
                    magnetic_field: v,
                }),
            1..10
        )
        .prop_map(|mut v| {
            // One layout per message: the payload size decides it.
            let long = v[0].acceleration_m_s2.is_some();
            for t in &mut v {
                t.acceleration_m_s2 = long.then_some(t.free_acceleration_m_s2);
                t.angular_velocity_rad_s = long.then_some(t.free_acceleration_m_s2);
            }
            Body::Trackers(v)
        }),
        "[ -~]{0,40}".prop_map(Body::TimeCode),
        ([f(), f(), f()], any::<bool>()).prop_map(|(p, long)| Body::CentreOfMass(CentreOfMass {
            position_m: p,
            velocity_m_s: long.then_some(p),
            acceleration_m_s2: long.then_some(p),
        })),
    ]
}

proptest! {
    #[test]
    fn encode_then_reassemble_gives_the_body_back(body in any_body(), max in 1usize..3000) {
        let parts = fragments(&body, max);
        let mut r = Reassembler::new();
        let mut got = None;
        for p in &parts {
            let d = Datagram::parse(p).unwrap();
            if d.header.is_whole() {
                got = Some(d.message().unwrap().to_body());
            } else if let Reassembled::Complete(w) = r.push(0, &d) {
                got = Some(w.message().unwrap().to_body());
            }
        }
        prop_assert_eq!(got, Some(body));
    }

    #[test]
    fn any_prefix_or_bit_flip_is_an_error_or_a_valid_message(body in any_body(), cut in 0usize..3000, flip in 0usize..30000) {
        let whole = fragments(&body, 60_000).remove(0);
        let prefix = &whole[..cut.min(whole.len())];
        if let Ok(d) = Datagram::parse(prefix) {
            prop_assert_eq!(prefix.len(), whole.len());
            let _ = d.message().map(|m| m.to_body());
        }
        let mut flipped = whole.clone();
        let bit = flip % (flipped.len() * 8);
        flipped[bit / 8] ^= 1 << (bit % 8);
        if let Ok(d) = Datagram::parse(&flipped) {
            let _ = d.message().map(|m| m.to_body());
            let mut r = Reassembler::new();
            let _ = r.push(0, &d);
        }
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200), kind in 0usize..12) {
        let mut b = b"MXTP".to_vec();
        b.extend_from_slice(&MessageType::ALL[kind].name().as_bytes()[4..]);
        b.extend_from_slice(&bytes);
        for candidate in [&bytes[..], &b[..]] {
            if let Ok(d) = Datagram::parse(candidate) {
                let _ = d.message().map(|m| m.to_body());
            }
        }
    }
}
