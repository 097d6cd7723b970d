//! The OpenGo UDP datagram: the default 51-value layout, a filtered layout,
//! exact text both ways, and never a panic on damaged input.

use proptest::prelude::*;
use underfoot_drivers::Side;
use underfoot_drivers::opengo::{SideChannel, UdpChannel, UdpError, UdpLayout, UdpSample};

/// A datagram of the 51 default values, written out by hand: time; left
/// acceleration, angular rate, COP, 16 pressures, force; then the right.
const DATAGRAM: &str = "12.340 0.0156 -0.9844 0.1250 1.50 -2.10 0.00 0.1234 -0.0567 \
1.00 2.00 3.00 4.00 5.00 6.00 7.00 8.00 9.00 10.00 11.00 12.00 13.00 14.00 15.00 16.25 \
512 0.0000 -1.0000 0.0000 0.00 0.07 -0.07 0.0000 0.0000 \
0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0";

#[test]
fn the_default_layout_reads_every_value() {
    let layout = UdpLayout::all_channels();
    assert_eq!(layout.channels.len(), 51);
    assert_eq!(
        layout.channels[25],
        UdpChannel::Side(Side::Left, SideChannel::TotalForce)
    );
    assert_eq!(
        layout.channels[34],
        UdpChannel::Side(Side::Right, SideChannel::Pressure(0))
    );
    let mut s = UdpSample::missing();
    layout.parse_datagram(DATAGRAM.as_bytes(), &mut s).unwrap();
    assert_eq!(s.time_s, 12.34);
    assert_eq!(s.left.acceleration_g, [0.0156, -0.9844, 0.125]);
    assert_eq!(s.left.angular_rate_dps, [1.5, -2.1, 0.0]);
    assert_eq!(s.left.cop, [0.1234, -0.0567]);
    assert_eq!(s.left.pressure_n_cm2[0], 1.0);
    assert_eq!(s.left.pressure_n_cm2[15], 16.25);
    assert_eq!(s.left.total_force_n, 512.0);
    assert_eq!(s.right.acceleration_g, [0.0, -1.0, 0.0]);
    assert_eq!(s.right.angular_rate_dps, [0.0, 0.07, -0.07]);
    assert_eq!(s.right.total_force_n, 0.0);
    // Written back with Moticon's decimals, byte for byte.
    let mut out = Vec::new();
    layout.write_datagram(&s, &mut out);
    assert_eq!(String::from_utf8(out).unwrap(), DATAGRAM);
}

#[test]
fn a_filtered_layout_leaves_the_rest_missing() {
    let layout = UdpLayout::parse("time, right.force skip left.pressure.16").unwrap();
    let mut s = UdpSample::missing();
    layout
        .parse_datagram(b"0.010 700 99 3.25\n", &mut s)
        .unwrap();
    assert_eq!(s.time_s, 0.01);
    assert_eq!(s.right.total_force_n, 700.0);
    assert_eq!(s.left.pressure_n_cm2[15], 3.25);
    assert!(s.left.pressure_n_cm2[0].is_nan());
    assert!(s.right.acceleration_g[0].is_nan());
    assert!(s.left.has_pressure() && !s.right.has_pressure());
    assert_eq!(
        UdpLayout::parse("time,left.pressure.17").unwrap_err(),
        "`left.pressure.17` is not a channel (time, skip, left|right.pressure.1..16, \
         .acceleration.x|y|z, .angular.x|y|z, .force, .cop.x|y)"
    );
    assert!(UdpLayout::parse("left.force").is_err(), "no time channel");
    let names: Vec<String> = layout.channels.iter().map(|c| c.to_string()).collect();
    assert_eq!(names, ["time", "right.force", "skip", "left.pressure.16"]);
}

#[test]
fn errors_name_the_field() {
    let layout = UdpLayout::all_channels();
    let mut s = UdpSample::missing();
    assert_eq!(
        layout.parse_datagram(b"1.0 2.0", &mut s),
        Err(UdpError::FieldCount {
            found: 2,
            expected: 51
        })
    );
    let bad = DATAGRAM.replacen("512", "5x2", 1);
    let e = layout.parse_datagram(bad.as_bytes(), &mut s).unwrap_err();
    assert_eq!(
        e.to_string(),
        "field 25 (left.force): `5x2` is not a number"
    );
    let long = format!("{DATAGRAM} 1");
    assert!(matches!(
        layout.parse_datagram(long.as_bytes(), &mut s),
        Err(UdpError::FieldCount { found: 52, .. })
    ));
    let negative = DATAGRAM.replacen("12.340", "-1", 1);
    assert!(matches!(
        layout.parse_datagram(negative.as_bytes(), &mut s),
        Err(UdpError::BadTime { .. })
    ));
    assert!(matches!(
        layout.parse_datagram(&[0xff, 0x20], &mut s),
        Err(UdpError::NotText { offset: 0 })
    ));
}

proptest! {
    #[test]
    fn any_prefix_or_bit_flip_never_panics(cut in 0usize..400, flip in 0usize..4000) {
        let layout = UdpLayout::all_channels();
        let mut s = UdpSample::missing();
        let b = DATAGRAM.as_bytes();
        let prefix = &b[..cut.min(b.len())];
        let r = layout.parse_datagram(prefix, &mut s);
        // The last field is one digit: only the whole datagram has 51 fields.
        prop_assert_eq!(r.is_ok(), prefix.len() == b.len());
        let mut f = b.to_vec();
        let bit = flip % (f.len() * 8);
        f[bit / 8] ^= 1 << (bit % 8);
        let _ = layout.parse_datagram(&f, &mut s);
    }

    #[test]
    fn written_datagrams_read_back(t in 0.0f64..1e4, p in prop::array::uniform16(0u16..400), f in 0u16..3000) {
        let layout = UdpLayout::all_channels();
        let mut s = UdpSample::missing();
        s.time_s = (t * 100.0).round() / 100.0;
        for (k, v) in p.iter().enumerate() {
            s.left.pressure_n_cm2[k] = f32::from(*v) * 0.25;
        }
        s.left.total_force_n = f32::from(f);
        let mut out = Vec::new();
        layout.write_datagram(&s, &mut out);
        let mut back = UdpSample::missing();
        layout.parse_datagram(&out, &mut back).unwrap();
        prop_assert!((back.time_s - s.time_s).abs() < 1e-9);
        prop_assert_eq!(back.left.pressure_n_cm2, s.left.pressure_n_cm2);
        prop_assert_eq!(back.left.total_force_n, s.left.total_force_n);
        prop_assert!(back.right.pressure_n_cm2[0].is_nan());
    }
}
