//! The suit's side of an export: MVN datagrams reassembled into MVNX 4 frames.

use super::*;

/// One pose sample of the suit, with what arrived for it.
pub(super) struct SuitSample {
    pub(super) time_ms: u32,
    /// Host receive time of the pose message, ns since the Unix epoch.
    pub(super) log_ns: u64,
    pub(super) poses: Vec<QuatItem>,
    pub(super) linear: Option<Vec<LinearItem>>,
    pub(super) com: Option<CentreOfMass>,
}

pub(super) struct SuitTake {
    /// By sample counter.
    pub(super) poses: BTreeMap<u32, SuitSample>,
    /// The first scale message's segments: name and rest-pose origin, metres.
    pub(super) scale: Option<Vec<(String, [f32; 3])>>,
    pub(super) malformed: u64,
    pub(super) duplicates: u64,
    /// Per-sample messages (22, 24) whose pose never arrived.
    pub(super) orphans: u64,
}

/// Parses every raw datagram of the suit again and reassembles fragments.
pub(super) fn read_suit(
    device: &RawDevice,
    character: u8,
    path: &Path,
) -> Result<SuitTake, AcqError> {
    let mut take = SuitTake {
        poses: BTreeMap::new(),
        scale: None,
        malformed: 0,
        duplicates: 0,
        orphans: 0,
    };
    let mut linear: BTreeMap<u32, Vec<LinearItem>> = BTreeMap::new();
    let mut com: BTreeMap<u32, CentreOfMass> = BTreeMap::new();
    let mut reassembler = Reassembler::new();
    for m in &device.messages {
        let Ok(d) = Datagram::parse(&m.data) else {
            take.malformed += 1;
            continue;
        };
        if d.header.character != character {
            continue;
        }
        let mut handle = |d: &Datagram<'_>, take: &mut SuitTake| {
            let h = d.header;
            let Ok(msg) = d.message() else {
                take.malformed += 1;
                return;
            };
            match msg {
                Message::PoseQuaternion(items) => {
                    if take.poses.contains_key(&h.sample_counter) {
                        take.duplicates += 1;
                        return;
                    }
                    take.poses.insert(
                        h.sample_counter,
                        SuitSample {
                            time_ms: h.time_code_ms,
                            log_ns: m.log_ns,
                            poses: items.collect(),
                            linear: None,
                            com: None,
                        },
                    );
                }
                Message::LinearKinematics(items) => {
                    linear.entry(h.sample_counter).or_insert(items.collect());
                }
                Message::CentreOfMass(c) => {
                    com.entry(h.sample_counter).or_insert(c);
                }
                Message::Scale(s) if take.scale.is_none() => {
                    take.scale = Some(s.to_owned().segments);
                }
                _ => {}
            }
        };
        if d.header.is_whole() {
            handle(&d, &mut take);
        } else {
            // One sender per raw channel: the source id is constant.
            match reassembler.push(0, &d) {
                Reassembled::Complete(whole) => handle(&whole, &mut take),
                Reassembled::Inconsistent => take.malformed += 1,
                Reassembled::Pending | Reassembled::DuplicateFragment => {}
            }
        }
    }
    for (counter, items) in linear {
        match take.poses.get_mut(&counter) {
            Some(s) => s.linear = Some(items),
            None => take.orphans += 1,
        }
    }
    for (counter, c) in com {
        match take.poses.get_mut(&counter) {
            Some(s) => s.com = Some(c),
            None => take.orphans += 1,
        }
    }
    if take.poses.is_empty() {
        return Err(AcqError::device(
            &device.name,
            format!(
                "{}: no pose (02) message for character {character} in {} raw datagrams",
                path.display(),
                device.messages.len()
            ),
        ));
    }
    Ok(take)
}

/// The 23 body segments of a per-segment message, in segment order, or `None`
/// if one is missing (a pose from a sender without the full body).
pub(super) fn body_items<T: Copy>(
    items: &[T],
    id: impl Fn(&T) -> i32,
) -> Option<[T; SEGMENT_COUNT]> {
    let mut out: [Option<T>; SEGMENT_COUNT] = [None; SEGMENT_COUNT];
    for it in items {
        if let Some(s) = u32::try_from(id(it)).ok().and_then(Segment::from_wire_id) {
            out[s.index()].get_or_insert(*it);
        }
    }
    let mut full = [*items.first()?; SEGMENT_COUNT];
    for (f, o) in full.iter_mut().zip(out) {
        *f = o?;
    }
    Some(full)
}

pub(super) struct SuitLabels<'a> {
    pub(super) subject: &'a str,
    pub(super) take: &'a str,
    pub(super) session: &'a str,
    pub(super) device: &'a str,
    pub(super) file: &'a str,
    pub(super) start_ms: i64,
    pub(super) start_text: String,
}

pub(super) struct SuitWritten {
    pub(super) rate_hz: f64,
    pub(super) missing: u64,
    pub(super) calibrated: bool,
}

/// The frame rate from the time codes: the reciprocal of the median step per
/// sample, each step taken between samples `lag` counts apart (up to 240, a
/// second at MVN's usual rate), since the whole-millisecond time codes of a
/// single step (4 or 5 ms at 240 Hz) would give 250 Hz. `samples` are
/// (sample counter, time code ms) in counter order; lost samples only remove
/// steps.
pub(super) fn rate_from_time_codes(samples: &[(u32, u32)]) -> Option<f64> {
    let (first, last) = (samples.first()?.0, samples.last()?.0);
    let lag = last.wrapping_sub(first).min(240);
    if lag == 0 {
        return None;
    }
    let steps: Vec<f64> = samples
        .iter()
        .filter_map(|a| {
            let want = a.0.checked_add(lag)?;
            let b = samples[samples.binary_search_by_key(&want, |s| s.0).ok()?];
            let dt = b.1.checked_sub(a.1)?;
            (dt > 0).then(|| f64::from(dt) / f64::from(lag))
        })
        .collect();
    let median_ms = underfoot_drivers::quantile::median(&steps)?;
    // Round away the float noise of the division (1000 / 4.1666.. ms).
    Some((1000.0 / median_ms * 1000.0).round() / 1000.0)
}

pub(super) fn write_suit(
    take: &SuitTake,
    path: &Path,
    labels: &SuitLabels<'_>,
    notes: &mut Vec<String>,
) -> Result<SuitWritten, AcqError> {
    let device = labels.device;
    let mut frames: Vec<(u32, &SuitSample, [QuatItem; SEGMENT_COUNT])> = Vec::new();
    let mut partial = 0u64;
    for (&counter, s) in &take.poses {
        match body_items(&s.poses, |i| i.segment_id) {
            Some(body) => frames.push((counter, s, body)),
            None => partial += 1,
        }
    }
    if partial > 0 {
        notes.push(format!(
            "{device}: {partial} poses lack some of the 23 body segments and were left out"
        ));
    }
    let Some(&(first_counter, _, first_body)) = frames.first() else {
        return Err(AcqError::device(
            device,
            "no pose holds the 23 body segments (a full-body MVN stream was expected)",
        ));
    };
    let counters: Vec<(u32, u32)> = frames.iter().map(|(c, s, _)| (*c, s.time_ms)).collect();
    let rate_hz = match rate_from_time_codes(&counters) {
        Some(r) => r,
        None => {
            notes.push(format!(
                "{device}: one pose or no time-code steps: the frame rate is written as MVN's usual 240 Hz"
            ));
            240.0
        }
    };
    notes.push(format!(
        "{device}: frame rate {rate_hz} Hz from the median time-code step"
    ));

    let (rest, skeleton) = rest_skeleton(take, &first_body, device, notes);
    let calibrated = rest.is_some();
    let identity = [Quat::IDENTITY; SEGMENT_COUNT];
    let comment = format!(
        "underfoot export of take {} (session {}) from device {}, {}",
        labels.take, labels.session, device, labels.file
    );
    let mut header = full_body_header(&skeleton, labels.subject, &comment, &[]);
    header.mvn_version = Some(format!(
        "underfoot-acquisition {}",
        env!("CARGO_PKG_VERSION")
    ));
    header.frame_rate_hz = rate_hz;
    header.rec_date = Some(labels.start_text.clone());
    header.rec_date_ms = Some(labels.start_ms);
    header.original_filename = Some(labels.file.to_string());
    header.configuration = Some("FullBody".into());

    let last_counter = frames.last().map_or(first_counter, |f| f.0);
    let span = u64::from(last_counter.wrapping_sub(first_counter)) + 1;
    let missing = span - frames.len() as u64;
    atomic_write(path, |out| {
        let mut w = MvnxWriter::new(out, &header)?;
        if let Some(rest) = rest {
            for t in [FrameType::Identity, FrameType::TPose, FrameType::TPoseIsb] {
                let mut f = MvnxFrame::new(t, 0.0, -1);
                f.set(
                    Element::Orientation,
                    identity.iter().flat_map(|q| [q.w, q.x, q.y, q.z]).collect(),
                );
                f.set(
                    Element::Position,
                    rest.iter().flat_map(|v| v.to_array()).collect(),
                );
                w.write_frame(&f)?;
            }
        }
        for (counter, s, body) in &frames {
            let f = normal_frame(counter.wrapping_sub(first_counter), s, body);
            w.write_frame(&f)?;
        }
        w.finish()?;
        Ok(())
    })?;
    if take.orphans > 0 {
        notes.push(format!(
            "{device}: {} kinematics or centre-of-mass messages had no pose and were left out",
            take.orphans
        ));
    }
    if missing > 0 {
        notes.push(format!(
            "{device}: {missing} of {span} frames missing (index gaps)"
        ));
    }
    Ok(SuitWritten {
        rate_hz,
        missing,
        calibrated,
    })
}

/// The header's skeleton: from the scale message's rest pose (then also the
/// calibration frames' positions), else from the first pose.
pub(super) fn rest_skeleton(
    take: &SuitTake,
    first_body: &[QuatItem; SEGMENT_COUNT],
    device: &str,
    notes: &mut Vec<String>,
) -> (Option<[Vec3; SEGMENT_COUNT]>, Skeleton) {
    // The rest pose: the scale message's segment origins with identity
    // orientations, as MVN's identity calibration frame holds it.
    let rest: Option<[Vec3; SEGMENT_COUNT]> = take.scale.as_ref().and_then(|segs| {
        let mut out = [None; SEGMENT_COUNT];
        for (name, origin) in segs {
            if let Some(s) = Segment::from_label(name) {
                out[s.index()] = Some(Vec3::from_array(*origin));
            }
        }
        let mut full = [Vec3::ZERO; SEGMENT_COUNT];
        for (f, o) in full.iter_mut().zip(out) {
            *f = o?;
        }
        Some(full)
    });
    let identity = [Quat::IDENTITY; SEGMENT_COUNT];
    let skeleton = match rest {
        Some(r) => Skeleton::from_pose(&identity, &r).ok(),
        None => None,
    };
    let calibrated = skeleton.is_some();
    let skeleton = match skeleton {
        Some(s) => s,
        None => {
            // Joint points of the header from the first pose; no calibration
            // frames, so readers take the skeleton from the first frame and
            // the sync interpolates positions.
            let q: Vec<Quat> = first_body
                .iter()
                .map(|i| {
                    let [w, x, y, z] = i.orientation_wxyz;
                    Quat::from_xyzw(x, y, z, w)
                })
                .collect();
            let p: Vec<Vec3> = first_body
                .iter()
                .map(|i| Vec3::from_array(i.position_m))
                .collect();
            notes.push(format!(
                "{device}: no scale (13) message with the 23 segments was recorded: the header's joint points come from the first pose and the file has no calibration frames"
            ));
            Skeleton::from_pose(&q, &p).unwrap_or(Skeleton {
                offsets_m: [Vec3::ZERO; SEGMENT_COUNT],
            })
        }
    };
    (rest.filter(|_| calibrated), skeleton)
}

/// One normal frame: the pose, with 22's velocity and acceleration and
/// 24's centre of mass where they came with it.
pub(super) fn normal_frame(
    index: u32,
    s: &SuitSample,
    body: &[QuatItem; SEGMENT_COUNT],
) -> MvnxFrame {
    let index = i64::from(index);
    let mut f = MvnxFrame::new(FrameType::Normal, f64::from(s.time_ms), index);
    f.ms = Some((s.log_ns / 1_000_000) as f64);
    f.set(
        Element::Orientation,
        body.iter().flat_map(|i| i.orientation_wxyz).collect(),
    );
    f.set(
        Element::Position,
        body.iter().flat_map(|i| i.position_m).collect(),
    );
    if let Some(lin) = s
        .linear
        .as_ref()
        .and_then(|l| body_items(l, |i| i.segment_id))
    {
        f.set(
            Element::Velocity,
            lin.iter().flat_map(|i| i.velocity_m_s).collect(),
        );
        f.set(
            Element::Acceleration,
            lin.iter().flat_map(|i| i.acceleration_m_s2).collect(),
        );
    }
    if let Some(c) = &s.com {
        let mut v = c.position_m.to_vec();
        if let (Some(vel), Some(acc)) = (c.velocity_m_s, c.acceleration_m_s2) {
            v.extend(vel);
            v.extend(acc);
        }
        f.set(Element::CenterOfMass, v);
    }
    f
}
