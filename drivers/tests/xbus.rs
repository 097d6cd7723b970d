//! Xbus against real captures (einride/xsens-go's test data, in the shared
//! fixtures; skipped with a message where absent, failed under
//! `UNDERFOOT_REQUIRE_EXTERNAL=1`) and property tests of the
//! framing and the number formats.

use std::fs;
use std::path::PathBuf;

use proptest::prelude::*;
use underfoot_drivers::xbus::data_id::{self, NumberFormat};
use underfoot_drivers::xbus::frame::{self, DecodeEvent, Frame, FrameDecoder, decode_all};
use underfoot_drivers::xbus::mtdata2::{decode_value, write_value};
use underfoot_drivers::xbus::{
    CoordinateFrame, XbusSample, decode_mtdata2, decode_output_config, encode_output_config,
    format_output_config, message_id,
};

/// The fixtures' Xbus folder (its captures `1` and `2`), or None where the
/// running test skips (see `underfoot_external`).
fn fixture_dir() -> Option<PathBuf> {
    underfoot_external::needs!()
        .fixture("xbus/1")
        .fixture("xbus/2")
        .check()
        .map(|ext| ext.fixture("xbus"))
}

/// Every message of a capture as hex lines, fed in awkward chunks, with the
/// decoded MTData2 samples.
fn decode_capture(bytes: &[u8], chunk: usize) -> (String, Vec<XbusSample>, frame::DecoderStats) {
    let mut d = FrameDecoder::new();
    let mut text = String::new();
    let mut samples = Vec::new();
    let mut on = |e: DecodeEvent<'_>| {
        if let DecodeEvent::Frame(f) = e {
            text.push_str(&f.hex());
            text.push('\n');
            if f.message_id == message_id::MTDATA2 {
                match decode_mtdata2(f.data) {
                    Ok(s) => samples.push(s),
                    Err(e) => panic!("MTData2 at byte {}: {e}", f.offset),
                }
            }
        }
    };
    for c in bytes.chunks(chunk) {
        d.feed(c, &mut on);
    }
    d.finish(&mut on);
    (text, samples, d.stats())
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[test]
fn xbus_captures_decode_to_their_golden_messages() {
    let Some(dir) = fixture_dir() else { return };
    for (set, first_counter, first_fine) in
        [("1", 0xa986u16, 0x0314_ed53u32), ("2", 0xa9ea, 0x0315_18da)]
    {
        let bin = fs::read(dir.join(set).join("output.bin")).unwrap();
        let golden = fs::read_to_string(dir.join(set).join("messages.golden")).unwrap();
        for chunk in [1, 7, 64, 4096, bin.len()] {
            let (text, samples, stats) = decode_capture(&bin, chunk);
            assert_eq!(text, golden, "set {set}, chunks of {chunk}");
            assert_eq!(stats.bad_checksums, 0);
            assert_eq!(samples.len(), golden.lines().count());
            let s = &samples[0];
            assert_eq!(s.packet_counter, Some(first_counter), "set {set}");
            assert_eq!(s.sample_time_fine, Some(first_fine), "set {set}");
        }
        let (_, samples, _) = decode_capture(&bin, 4096);
        let first = &samples[0];
        let utc = first.utc_time.expect("UtcTime item");
        assert_eq!((utc.year, utc.month, utc.day), (2019, 1, 20), "set {set}");
        // Every message has a counter stepping by one; SampleTimeFine steps by
        // 100 ticks a sample (100 Hz), except in the messages that carry GNSS
        // PVT data, which are stamped at the GNSS solution's time.
        let has_pvt = |s: &XbusSample| {
            s.unknown
                .iter()
                .any(|u| u.data_id == data_id::GNSS_PVT_DATA)
        };
        for w in samples.windows(2) {
            assert_eq!(
                w[1].packet_counter.unwrap(),
                w[0].packet_counter.unwrap().wrapping_add(1)
            );
        }
        let imu: Vec<&XbusSample> = samples.iter().filter(|s| !has_pvt(s)).collect();
        assert!(
            imu.len() >= 90,
            "set {set}: {} of {}",
            imu.len(),
            samples.len()
        );
        for w in imu.windows(2) {
            let (a, b) = (w[0], w[1]);
            let packets = b
                .packet_counter
                .unwrap()
                .wrapping_sub(a.packet_counter.unwrap());
            let ticks = b
                .sample_time_fine
                .unwrap()
                .wrapping_sub(a.sample_time_fine.unwrap());
            // A PVT message takes a counter value of its own.
            assert!(
                ticks.is_multiple_of(100) && ticks > 0 && ticks <= 100 * u32::from(packets),
                "set {set}: {ticks} ticks over {packets} packets"
            );
        }
        // Not every message carries every output (the captures mix rates).
        let full: Vec<&&XbusSample> = imu
            .iter()
            .filter(|s| s.euler.is_some() && s.acceleration.is_some())
            .collect();
        assert!(full.len() >= 50, "set {set}: {} full samples", full.len());
        for s in &full {
            let euler = s.euler.unwrap();
            assert!(
                euler.iter().all(|a| a.is_finite() && a.abs() <= 180.0),
                "{euler:?}"
            );
            assert_eq!(s.frame, Some(CoordinateFrame::Enu));
            let acc = s.acceleration.unwrap();
            // The tracker lay still: the specific force is gravity.
            assert!(
                (norm(&acc) - 9.81).abs() < 0.3,
                "set {set}: |acc| = {}",
                norm(&acc)
            );
            if let Some(rot) = s.rate_of_turn {
                assert!(norm(&rot) < 0.1, "set {set}: {rot:?} rad/s");
            }
            if let Some(dq) = s.delta_q {
                assert!(
                    (norm(&dq) - 1.0).abs() < 1e-3,
                    "set {set}: |dq| = {}",
                    norm(&dq)
                );
            }
            if let Some(dv) = s.delta_v {
                assert!(dv.iter().all(|v| v.abs() < 0.2), "{dv:?}");
            }
        }
        // LatLon, AltitudeEllipsoid and VelocityXYZ stay raw.
        for id in [
            data_id::LAT_LON,
            data_id::ALTITUDE_ELLIPSOID,
            data_id::VELOCITY_XYZ,
        ] {
            assert!(
                samples
                    .iter()
                    .any(|s| s.unknown.iter().any(|u| data_id::kind(u.data_id) == id)),
                "set {set}: no raw item 0x{id:04x}"
            );
        }
        if set == "1" {
            assert!(first.status_word.is_some() && first.status_byte.is_none());
        } else {
            assert!(first.status_byte.is_some() && first.status_word.is_none());
        }
        assert!(
            samples.iter().any(|s| s
                .unknown
                .iter()
                .any(|u| u.data_id == data_id::GNSS_PVT_DATA)),
            "set {set}: GNSS PVT data at 4 Hz"
        );
    }
}

#[test]
fn xbus_output_configurations_format_as_their_golden_text() {
    let Some(dir) = fixture_dir() else { return };
    for set in ["1", "2"] {
        let bin = fs::read(dir.join(set).join("outputconfig.bin")).unwrap();
        let golden = fs::read_to_string(dir.join(set).join("outputconfig.golden")).unwrap();
        let settings = decode_output_config(&bin).unwrap();
        assert_eq!(settings.len(), 13);
        assert_eq!(format_output_config(&settings), golden, "set {set}");
        let mut again = Vec::new();
        encode_output_config(&settings, &mut again);
        assert_eq!(again, bin);
    }
}

fn frame_strategy() -> impl Strategy<Value = Frame> {
    (
        any::<u8>(),
        any::<u8>(),
        prop::collection::vec(any::<u8>(), 0..600),
    )
        .prop_map(|(bus_id, message_id, data)| Frame {
            bus_id,
            message_id,
            data,
        })
}

fn encoded(f: &Frame) -> Vec<u8> {
    let mut v = Vec::new();
    f.encode(&mut v).unwrap();
    v
}

proptest! {
    #[test]
    fn xbus_frames_round_trip(frames in prop::collection::vec(frame_strategy(), 1..5),
                         junk in prop::collection::vec(any::<u8>().prop_filter("no preamble", |b| *b != frame::PREAMBLE), 0..40),
                         chunk in 1usize..300) {
        let mut stream = Vec::new();
        for f in &frames {
            stream.extend_from_slice(&junk);
            stream.extend(encoded(f));
        }
        let mut d = FrameDecoder::with_limits(frame::MAX_DATA_LEN, false);
        let mut got = Vec::new();
        let mut on = |e: DecodeEvent<'_>| if let DecodeEvent::Frame(f) = e { got.push(f.to_frame()) };
        for c in stream.chunks(chunk) {
            d.feed(c, &mut on);
        }
        d.finish(&mut on);
        prop_assert_eq!(got, frames.clone());
        prop_assert_eq!(d.stats().skipped_bytes, (junk.len() * frames.len()) as u64);
    }

    #[test]
    fn xbus_a_prefix_of_a_frame_is_never_a_frame(f in frame_strategy(), cut in 0.0f64..1.0) {
        let bytes = encoded(&f);
        let n = ((bytes.len() as f64) * cut) as usize; // < len
        let (frames, stats) = decode_all(&bytes[..n]);
        prop_assert!(!frames.contains(&f));
        prop_assert!(n == 0 || stats.skipped_bytes > 0 || !frames.is_empty());
    }

    #[test]
    fn xbus_a_bit_flip_is_an_error_or_a_counted_drop(f in frame_strategy(), bit in any::<prop::sample::Index>()) {
        let mut bytes = encoded(&f);
        let i = bit.index(bytes.len() * 8);
        bytes[i / 8] ^= 1 << (i % 8);
        let (frames, stats) = decode_all(&bytes);
        prop_assert!(!frames.contains(&f));
        prop_assert!(stats.skipped_bytes + stats.bad_checksums + stats.oversized > 0);
    }

    #[test]
    fn xbus_random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2000), chunk in 1usize..100) {
        let mut d = FrameDecoder::new();
        let mut seen = 0u64;
        let mut on = |e: DecodeEvent<'_>| if let DecodeEvent::Frame(f) = e {
            seen += f.raw.len() as u64;
            let _ = decode_mtdata2(f.data);
            let _ = decode_output_config(f.data);
        };
        for c in bytes.chunks(chunk) {
            d.feed(c, &mut on);
        }
        d.finish(&mut on);
        prop_assert_eq!(seen + d.stats().skipped_bytes, bytes.len() as u64);
        prop_assert_eq!(d.buffered(), 0);
        let _ = decode_mtdata2(&bytes);
        let _ = decode_output_config(&bytes);
    }

    #[test]
    fn xbus_fixed_point_values_round_trip_within_one_step(v in -2047.0f64..2047.0) {
        for (format, step) in [(NumberFormat::Fixed1220, 1.0 / f64::from(1u32 << 20)),
                               (NumberFormat::Fixed1632, 1.0 / (1u64 << 32) as f64),
                               (NumberFormat::Float64, 0.0),
                               (NumberFormat::Float32, v.abs() * 2.4e-7)] {
            let mut b = Vec::new();
            write_value(&mut b, format, v);
            let back = decode_value(&b, format).unwrap();
            prop_assert!((back - v).abs() <= step / 2.0 + 1e-15, "{format}: {v} -> {back}");
        }
    }
}
