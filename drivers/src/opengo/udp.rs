//! The OpenGo software's live UDP output: one ASCII datagram per sample,
//! whitespace-separated numbers in a layout set by the app's channel filter.
//! The layout is configurable; the default is all 51 channels.

use std::fmt;
use std::io::Write;

use thiserror::Error;

use crate::body::Side;
use crate::insole::{CELL_COUNT, InsoleSample};

/// One value of a side's block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SideChannel {
    /// Cell 1..16 (index 0..15), N/cm².
    Pressure(u8),
    /// Axis 0..2 (X, Y, Z), g.
    Acceleration(u8),
    /// Axis 0..2, dps.
    Angular(u8),
    /// N.
    TotalForce,
    /// Axis 0..1 (X along the foot, Y across), normalised -0.5..+0.5.
    Cop(u8),
}

/// What one whitespace-separated field of a datagram holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UdpChannel {
    /// Seconds on the app's clock.
    Time,
    Side(Side, SideChannel),
    /// A field the receiver ignores.
    Skip,
}

const AXES: [&str; 3] = ["x", "y", "z"];

impl fmt::Display for UdpChannel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UdpChannel::Time => f.write_str("time"),
            UdpChannel::Skip => f.write_str("skip"),
            UdpChannel::Side(side, c) => {
                let s = side.name();
                match c {
                    SideChannel::Pressure(i) => write!(f, "{s}.pressure.{}", i + 1),
                    SideChannel::Acceleration(a) => {
                        write!(f, "{s}.acceleration.{}", AXES[usize::from(*a)])
                    }
                    SideChannel::Angular(a) => write!(f, "{s}.angular.{}", AXES[usize::from(*a)]),
                    SideChannel::TotalForce => write!(f, "{s}.force"),
                    SideChannel::Cop(a) => write!(f, "{s}.cop.{}", AXES[usize::from(*a)]),
                }
            }
        }
    }
}

impl std::str::FromStr for UdpChannel {
    type Err = String;
    fn from_str(s: &str) -> Result<UdpChannel, String> {
        let s = s.trim();
        match s {
            "time" => return Ok(UdpChannel::Time),
            "skip" => return Ok(UdpChannel::Skip),
            _ => {}
        }
        let bad = || {
            format!(
                "`{s}` is not a channel (time, skip, left|right.pressure.1..16, \
                 .acceleration.x|y|z, .angular.x|y|z, .force, .cop.x|y)"
            )
        };
        let mut parts = s.split('.');
        let side = match parts.next() {
            Some("left") => Side::Left,
            Some("right") => Side::Right,
            _ => return Err(bad()),
        };
        let axis = |a: Option<&str>, n: usize| {
            AXES[..n]
                .iter()
                .position(|x| Some(*x) == a)
                .map(|i| i as u8)
        };
        let c = match (parts.next(), parts.next()) {
            (Some("pressure"), Some(n)) => match n.parse::<u8>() {
                Ok(k @ 1..=16) => SideChannel::Pressure(k - 1),
                _ => return Err(bad()),
            },
            (Some("acceleration"), a) => SideChannel::Acceleration(axis(a, 3).ok_or_else(bad)?),
            (Some("angular"), a) => SideChannel::Angular(axis(a, 3).ok_or_else(bad)?),
            (Some("cop"), a) => SideChannel::Cop(axis(a, 2).ok_or_else(bad)?),
            (Some("force"), None) => SideChannel::TotalForce,
            _ => return Err(bad()),
        };
        if parts.next().is_some() {
            return Err(bad());
        }
        Ok(UdpChannel::Side(side, c))
    }
}

/// The order of the fields in a datagram.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UdpLayout {
    pub channels: Vec<UdpChannel>,
}

impl Default for UdpLayout {
    fn default() -> Self {
        UdpLayout::all_channels()
    }
}

impl UdpLayout {
    /// The 51 values sent with every channel selected: time; per side
    /// (left, then right) acceleration xyz, angular rate xyz, COP xy,
    /// pressures 1–16; the total force after each side's pressures.
    pub fn all_channels() -> UdpLayout {
        let mut channels = vec![UdpChannel::Time];
        for side in [Side::Left, Side::Right] {
            channels.extend((0..3).map(|a| UdpChannel::Side(side, SideChannel::Acceleration(a))));
            channels.extend((0..3).map(|a| UdpChannel::Side(side, SideChannel::Angular(a))));
            channels.extend((0..2).map(|a| UdpChannel::Side(side, SideChannel::Cop(a))));
            channels.extend((0..16).map(|c| UdpChannel::Side(side, SideChannel::Pressure(c))));
            channels.push(UdpChannel::Side(side, SideChannel::TotalForce));
        }
        UdpLayout { channels }
    }

    /// A layout from channel names separated by commas or whitespace, e.g.
    /// `time,left.pressure.1,...,right.force`.
    pub fn parse(spec: &str) -> Result<UdpLayout, String> {
        let channels = spec
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(str::parse)
            .collect::<Result<Vec<UdpChannel>, String>>()?;
        if !channels.contains(&UdpChannel::Time) {
            return Err("the layout has no `time` channel".into());
        }
        Ok(UdpLayout { channels })
    }

    /// Reads one datagram into `out` (fields the layout lacks are NaN). Does
    /// not allocate unless the datagram is malformed.
    pub fn parse_datagram(&self, bytes: &[u8], out: &mut UdpSample) -> Result<(), UdpError> {
        let text = std::str::from_utf8(bytes).map_err(|e| UdpError::NotText {
            offset: e.valid_up_to(),
        })?;
        *out = UdpSample::missing();
        let mut fields = text.split_ascii_whitespace();
        for (index, channel) in self.channels.iter().enumerate() {
            let Some(field) = fields.next() else {
                return Err(UdpError::FieldCount {
                    found: index,
                    expected: self.channels.len(),
                });
            };
            if *channel == UdpChannel::Skip {
                continue;
            }
            let value = fast_float2::parse::<f64, _>(field).map_err(|_| UdpError::NotNumber {
                index,
                channel: *channel,
                value: field.chars().take(24).collect(),
            })?;
            match channel {
                UdpChannel::Time => {
                    if !(value.is_finite() && value >= 0.0) {
                        return Err(UdpError::BadTime { value });
                    }
                    out.time_s = value;
                }
                UdpChannel::Side(side, c) => {
                    let v = out.side_mut(*side);
                    let x = value as f32;
                    match c {
                        SideChannel::Pressure(i) => v.pressure_n_cm2[usize::from(*i)] = x,
                        SideChannel::Acceleration(a) => v.acceleration_g[usize::from(*a)] = x,
                        SideChannel::Angular(a) => v.angular_rate_dps[usize::from(*a)] = x,
                        SideChannel::TotalForce => v.total_force_n = x,
                        SideChannel::Cop(a) => v.cop[usize::from(*a)] = x,
                    }
                }
                UdpChannel::Skip => {}
            }
        }
        let extra = fields.count();
        if extra > 0 {
            return Err(UdpError::FieldCount {
                found: self.channels.len() + extra,
                expected: self.channels.len(),
            });
        }
        Ok(())
    }

    /// Writes a datagram as the app does (NaN as `nan`), with Moticon's
    /// decimals: time 3, pressure 2, acceleration 4, angular rate 2, force 0,
    /// COP 4.
    pub fn write_datagram(&self, s: &UdpSample, out: &mut Vec<u8>) {
        out.clear();
        for (k, channel) in self.channels.iter().enumerate() {
            if k > 0 {
                out.push(b' ');
            }
            let (v, decimals) = match channel {
                UdpChannel::Time => (s.time_s, 3),
                UdpChannel::Skip => (0.0, 0),
                UdpChannel::Side(side, c) => {
                    let v = s.side(*side);
                    match c {
                        SideChannel::Pressure(i) => {
                            (f64::from(v.pressure_n_cm2[usize::from(*i)]), 2)
                        }
                        SideChannel::Acceleration(a) => {
                            (f64::from(v.acceleration_g[usize::from(*a)]), 4)
                        }
                        SideChannel::Angular(a) => {
                            (f64::from(v.angular_rate_dps[usize::from(*a)]), 2)
                        }
                        SideChannel::TotalForce => (f64::from(v.total_force_n), 0),
                        SideChannel::Cop(a) => (f64::from(v.cop[usize::from(*a)]), 4),
                    }
                }
            };
            let _ = if v.is_nan() {
                out.write_all(b"nan")
            } else {
                write!(out, "{v:.decimals$}")
            };
        }
    }
}

/// Why a datagram was rejected.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum UdpError {
    #[error("not ASCII text (invalid UTF-8 at byte {offset})")]
    NotText { offset: usize },
    #[error("{found} fields, the layout has {expected}")]
    FieldCount { found: usize, expected: usize },
    #[error("field {index} ({channel}): `{value}` is not a number")]
    NotNumber {
        index: usize,
        channel: UdpChannel,
        value: String,
    },
    #[error("time {value} s is not a finite, non-negative number")]
    BadTime { value: f64 },
}

/// One side's values in a datagram; NaN where the layout or the sender has none.
/// Serialised (feature `serde`) as `listen opengo --json` prints a side:
/// `pressure` (N/cm², cells 1..16), `acceleration` (g), `angular` (dps),
/// `force` (N), `cop` (normalised insole frame); each f32 as its shortest
/// decimal, NaN as null.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct SideValues {
    #[cfg_attr(feature = "serde", serde(rename = "pressure"))]
    pub pressure_n_cm2: [f32; CELL_COUNT],
    #[cfg_attr(feature = "serde", serde(rename = "acceleration"))]
    pub acceleration_g: [f32; 3],
    #[cfg_attr(feature = "serde", serde(rename = "angular"))]
    pub angular_rate_dps: [f32; 3],
    #[cfg_attr(feature = "serde", serde(rename = "force"))]
    pub total_force_n: f32,
    pub cop: [f32; 2],
}

impl SideValues {
    pub const MISSING: SideValues = SideValues {
        pressure_n_cm2: [f32::NAN; CELL_COUNT],
        acceleration_g: [f32::NAN; 3],
        angular_rate_dps: [f32::NAN; 3],
        total_force_n: f32::NAN,
        cop: [f32::NAN; 2],
    };

    /// Whether any pressure arrived (a side that has not started sends none).
    pub fn has_pressure(&self) -> bool {
        self.pressure_n_cm2.iter().any(|p| !p.is_nan())
    }

    pub fn from_sample(s: &InsoleSample) -> SideValues {
        SideValues {
            pressure_n_cm2: s.pressure_n_cm2,
            acceleration_g: s.acceleration_g.to_array(),
            angular_rate_dps: s.angular_rate_dps.to_array(),
            total_force_n: s.total_force_n,
            cop: s.cop.to_array(),
        }
    }

    /// The side as an insole sample, if its pressures arrived.
    pub fn to_sample(&self, side: Side, device_time_s: f64) -> Option<InsoleSample> {
        self.has_pressure().then(|| InsoleSample {
            side,
            device_time_s,
            pressure_n_cm2: self.pressure_n_cm2,
            acceleration_g: glam::Vec3::from_array(self.acceleration_g),
            angular_rate_dps: glam::Vec3::from_array(self.angular_rate_dps),
            total_force_n: self.total_force_n,
            cop: glam::Vec2::from_array(self.cop),
        })
    }
}

/// One datagram: the time and both sides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UdpSample {
    pub time_s: f64,
    pub left: SideValues,
    pub right: SideValues,
}

/// One line, as `listen opengo` prints a sample: host time, the app's time
/// and each side's total force (`NaN` for a side the layout lacks), e.g.
/// `     1.250 s  time 0.010 s  force left 363 N right NaN N`.
impl std::fmt::Display for crate::Stamped<UdpSample> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:10.3} s  time {:.3} s  force left {} N right {} N",
            self.stamp.host_time_s,
            self.sample.time_s,
            self.sample.left.total_force_n,
            self.sample.right.total_force_n
        )
    }
}

impl UdpSample {
    pub fn missing() -> UdpSample {
        UdpSample {
            time_s: f64::NAN,
            left: SideValues::MISSING,
            right: SideValues::MISSING,
        }
    }

    pub fn side(&self, side: Side) -> &SideValues {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    pub fn side_mut(&mut self, side: Side) -> &mut SideValues {
        match side {
            Side::Left => &mut self.left,
            Side::Right => &mut self.right,
        }
    }
}

/// A received datagram as `listen opengo --json` prints it: `time` (the
/// app's time, s), `host_time_s` (the host's monotonic receive time), `left`,
/// `right`.
#[cfg(feature = "serde")]
impl serde::Serialize for crate::Stamped<UdpSample> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut m = s.serialize_struct("UdpSample", 4)?;
        m.serialize_field("time", &self.sample.time_s)?;
        m.serialize_field("host_time_s", &self.stamp.host_time_s)?;
        m.serialize_field("left", &self.sample.left)?;
        m.serialize_field("right", &self.sample.right)?;
        m.end()
    }
}

#[cfg(all(test, feature = "serde"))]
mod json_tests {
    use super::*;
    use crate::{Stamp, Stamped};

    #[test]
    fn a_datagram_serialises_as_the_listener_prints_it() {
        let mut left = SideValues::MISSING;
        left.pressure_n_cm2[0] = 1.25;
        left.pressure_n_cm2[15] = 0.1;
        left.acceleration_g = [0.98, -0.02, 0.1];
        left.angular_rate_dps = [1.5, 0.0, -3.0];
        left.total_force_n = 412.0;
        left.cop = [0.12, -0.03];
        let stamped = Stamped {
            stamp: Stamp {
                device_time_s: Some(1.23),
                host_time_s: 4.5,
                utc_ns: 0,
            },
            sample: UdpSample {
                time_s: 1.23,
                left,
                right: SideValues::MISSING,
            },
        };
        let nulls = |n: usize| vec!["null"; n].join(",");
        let expected = format!(
            concat!(
                r#"{{"time":1.23,"host_time_s":4.5,"#,
                r#""left":{{"pressure":[1.25,{},0.1],"acceleration":[0.98,-0.02,0.1],"angular":[1.5,0.0,-3.0],"force":412.0,"cop":[0.12,-0.03]}},"#,
                r#""right":{{"pressure":[{}],"acceleration":[{}],"angular":[{}],"force":null,"cop":[{}]}}}}"#
            ),
            nulls(14),
            nulls(16),
            nulls(3),
            nulls(3),
            nulls(2)
        );
        assert_eq!(serde_json::to_string(&stamped).unwrap(), expected);
    }
}

#[cfg(test)]
mod display_tests {
    use super::*;
    use crate::{Stamp, Stamped};

    #[test]
    fn a_datagram_s_line_has_the_times_and_each_side_s_force() {
        let mut right = SideValues::MISSING;
        right.total_force_n = 363.0;
        let mut x = Stamped {
            stamp: Stamp {
                device_time_s: Some(0.01),
                host_time_s: 1.25,
                utc_ns: 0,
            },
            sample: UdpSample {
                time_s: 0.01,
                left: SideValues::MISSING,
                right,
            },
        };
        assert_eq!(
            x.to_string(),
            "     1.250 s  time 0.010 s  force left NaN N right 363 N"
        );
        x.sample.left.total_force_n = 412.5;
        x.stamp.host_time_s = 12345.6789;
        assert_eq!(
            x.to_string(),
            " 12345.679 s  time 0.010 s  force left 412.5 N right 363 N"
        );
    }
}
