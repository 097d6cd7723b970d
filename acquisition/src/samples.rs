//! Per device kind: what its raw channel holds, the JSON of its decoded
//! samples (with the JSON Schema Foxglove reads), its key value for the live
//! view and the body-weight signal the live jump detector watches.

use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::json;
use underfoot_drivers::Side;
use underfoot_drivers::ble::BleSample;
use underfoot_drivers::mvn_stream::{Body, MvnPacket};
use underfoot_drivers::opengo::{SideValues, UdpSample};
use underfoot_drivers::xbus::XbusSample;

use crate::config::{DeviceConfig, DeviceKind};
use crate::rawlog::ChannelSpec;
use crate::status::KeyValue;

/// Standard gravity, m/s².
pub const G_M_S2: f32 = 9.80665;

/// The raw channel's message encoding of a kind (see docs/raw-log.md).
pub fn raw_encoding(kind: DeviceKind) -> &'static str {
    match kind {
        DeviceKind::Mvn => "mvn-mxtp",
        DeviceKind::OpenGo => "opengo-udp-text",
        DeviceKind::Xbus => "xbus-frame",
        DeviceKind::Ble => "underfoot-ble-v1",
    }
}

fn vec_schema(n: usize, unit: &str) -> serde_json::Value {
    json!({"type": "array", "items": {"type": ["number", "null"]}, "minItems": n, "maxItems": n, "description": unit})
}

fn schema(kind: DeviceKind) -> (&'static str, serde_json::Value) {
    let num = |d: &str| json!({"type": ["number", "null"], "description": d});
    match kind {
        DeviceKind::Mvn => (
            "underfoot.MvnPose",
            json!({
                "title": "MVN pose (network stream type 02)",
                "type": "object",
                "properties": {
                    "character": {"type": "integer"},
                    "sample_counter": {"type": "integer"},
                    "time_s": num("the suit's time code, s"),
                    "pelvis_height_m": num("pelvis origin height, m, Z up"),
                    "positions_m": {"type": "array", "items": vec_schema(3, "m, Z up")},
                    "orientations_wxyz": {"type": "array", "items": vec_schema(4, "unit quaternion w, x, y, z")}
                },
                "required": ["character", "sample_counter", "time_s", "positions_m", "orientations_wxyz"]
            }),
        ),
        DeviceKind::OpenGo => {
            let side = json!({
                "type": "object",
                "properties": {
                    "pressure_n_cm2": vec_schema(16, "N/cm², cells 1..16"),
                    "acceleration_g": vec_schema(3, "g, insole frame"),
                    "angular_rate_dps": vec_schema(3, "degrees per second"),
                    "total_force_n": num("N"),
                    "cop": vec_schema(2, "normalised insole frame, -0.5..0.5")
                }
            });
            (
                "underfoot.OpenGoSample",
                json!({
                    "title": "OpenGo UDP sample (both insoles)",
                    "type": "object",
                    "properties": {"time_s": num("the app's time, s"), "left": side, "right": side},
                    "required": ["time_s", "left", "right"]
                }),
            )
        }
        DeviceKind::Xbus => (
            "underfoot.XbusSample",
            json!({
                "title": "Xbus MTData2 sample",
                "type": "object",
                "properties": {
                    "packet_counter": {"type": ["integer", "null"]},
                    "time_s": num("SampleTimeFine, unwrapped, s"),
                    "acceleration_m_s2": vec_schema(3, "specific force, sensor frame, m/s²"),
                    "free_acceleration_m_s2": vec_schema(3, "gravity removed, m/s²"),
                    "rate_of_turn_rad_s": vec_schema(3, "rad/s"),
                    "quaternion_wxyz": vec_schema(4, "w, x, y, z")
                }
            }),
        ),
        DeviceKind::Ble => (
            "underfoot.BleInsoleSample",
            json!({
                "title": "BLE insole sample (one side)",
                "type": "object",
                "properties": {
                    "side": {"enum": ["left", "right"]},
                    "sequence": {"type": "integer"},
                    "time_s": num("device time, s"),
                    "peripheral": {"type": "string"},
                    "pressure_n_cm2": vec_schema(16, "N/cm², cells 1..16"),
                    "acceleration_g": vec_schema(3, "g"),
                    "angular_rate_dps": vec_schema(3, "degrees per second"),
                    "total_force_n": num("N")
                },
                "required": ["side", "sequence", "time_s", "pressure_n_cm2"]
            }),
        ),
    }
}

/// The channels of one configured device.
pub fn channel_spec(d: &DeviceConfig) -> ChannelSpec {
    let (schema_name, schema) = schema(d.kind);
    let mut metadata = BTreeMap::new();
    match d.kind {
        DeviceKind::Mvn => {
            let t = match d.transport() {
                crate::config::NetTransport::Udp => "udp",
                crate::config::NetTransport::Tcp => "tcp",
            };
            metadata.insert("transport".into(), t.into());
        }
        DeviceKind::OpenGo => {
            metadata.insert("layout".into(), opengo_layout_spec(d));
            metadata.insert("rate_hz".into(), d.rate_hz().to_string());
        }
        DeviceKind::Xbus => {
            metadata.insert("path".into(), d.path.clone().unwrap_or_default());
            metadata.insert("baud".into(), d.baud().to_string());
        }
        DeviceKind::Ble => {
            if let Some(n) = &d.ble_name {
                metadata.insert("name".into(), n.clone());
            }
            if let Some(s) = &d.ble_service {
                metadata.insert("service".into(), s.clone());
            }
            metadata.insert("rate_hz".into(), d.rate_hz().to_string());
        }
    }
    if let Some(a) = d.listen_addr() {
        metadata.insert("listen".into(), a.to_string());
    }
    ChannelSpec {
        device: d.name.clone(),
        kind: d.kind.as_str().into(),
        raw_encoding: raw_encoding(d.kind).into(),
        schema_name: schema_name.into(),
        schema_json: schema.to_string(),
        metadata,
    }
}

/// The OpenGo layout as its spec string (the default when unset).
pub fn opengo_layout_spec(d: &DeviceConfig) -> String {
    d.layout.clone().unwrap_or_else(|| {
        underfoot_drivers::opengo::UdpLayout::all_channels()
            .channels
            .iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join(",")
    })
}

/// What the recorder keeps of a decoded sample.
pub struct Decoded {
    pub json: Vec<u8>,
    /// Device time, s (None where the message has none).
    pub device_time_s: Option<f64>,
    pub key: KeyValue,
    /// What the live jump detector watches (see [`crate::jumps::Signal`]):
    /// body weights, or the suit's mean segment height in metres.
    pub jump_signal: Option<f32>,
}

#[derive(Serialize)]
struct MvnJson<'a> {
    character: u8,
    sample_counter: u32,
    time_s: f64,
    pelvis_height_m: Option<f32>,
    positions_m: Vec<&'a [f32; 3]>,
    orientations_wxyz: Vec<&'a [f32; 4]>,
}

/// The mean height of the segment origins, m: a stand-in for the centre of
/// mass whose second derivative reads the body's load live.
fn mean_height(p: &MvnPacket) -> Option<f32> {
    match &p.body {
        Body::PoseQuaternion(items) if !items.is_empty() => {
            let body = items.iter().take(23);
            let n = body.len() as f32;
            Some(body.map(|i| i.position_m[2]).sum::<f32>() / n)
        }
        _ => None,
    }
}

/// A pose message as JSON; other message types are kept raw only. The jump
/// signal is character 0's mean segment height.
pub fn mvn(p: &MvnPacket) -> Option<Decoded> {
    let Body::PoseQuaternion(items) = &p.body else {
        return None;
    };
    let pelvis = items.first().map(|i| i.position_m[2]);
    let j = MvnJson {
        character: p.header.character,
        sample_counter: p.header.sample_counter,
        time_s: f64::from(p.header.time_code_ms) / 1000.0,
        pelvis_height_m: pelvis,
        positions_m: items.iter().map(|i| &i.position_m).collect(),
        orientations_wxyz: items.iter().map(|i| &i.orientation_wxyz).collect(),
    };
    Some(Decoded {
        json: serde_json::to_vec(&j).unwrap_or_default(),
        device_time_s: Some(j.time_s),
        key: pelvis.map_or(KeyValue::None, |m| KeyValue::PelvisHeight { metres: m }),
        jump_signal: if p.header.character == 0 {
            mean_height(p)
        } else {
            None
        },
    })
}

#[derive(Serialize)]
struct SideJson<'a> {
    pressure_n_cm2: &'a [f32],
    acceleration_g: &'a [f32; 3],
    angular_rate_dps: &'a [f32; 3],
    total_force_n: f32,
    cop: &'a [f32; 2],
}

fn side_json(s: &SideValues) -> SideJson<'_> {
    SideJson {
        pressure_n_cm2: &s.pressure_n_cm2,
        acceleration_g: &s.acceleration_g,
        angular_rate_dps: &s.angular_rate_dps,
        total_force_n: s.total_force_n,
        cop: &s.cop,
    }
}

/// Total force of an insole, N: its own column, else none.
fn force(s: &SideValues) -> f32 {
    s.total_force_n
}

pub fn opengo(s: &UdpSample, weight_kg: f32) -> Decoded {
    let j = json!({
        "time_s": s.time_s,
        "left": side_json(&s.left),
        "right": side_json(&s.right),
    });
    let (l, r) = (force(&s.left), force(&s.right));
    let bw = (l + r) / (weight_kg * G_M_S2);
    Decoded {
        json: j.to_string().into_bytes(),
        device_time_s: Some(s.time_s),
        key: KeyValue::InsoleForce {
            left_n: l,
            right_n: r,
        },
        jump_signal: bw.is_finite().then_some(bw),
    }
}

fn arr<const N: usize>(v: Option<[f64; N]>) -> Option<Vec<f64>> {
    v.map(|a| a.to_vec())
}

pub fn xbus(s: &XbusSample, device_time_s: Option<f64>) -> Decoded {
    let j = json!({
        "packet_counter": s.packet_counter,
        "time_s": device_time_s,
        "acceleration_m_s2": arr(s.acceleration),
        "free_acceleration_m_s2": arr(s.free_acceleration),
        "rate_of_turn_rad_s": arr(s.rate_of_turn),
        "quaternion_wxyz": arr(s.quaternion),
    });
    // Specific force: about 1 g standing, about 0 in free fall, whatever the
    // tracker's orientation.
    let a = s
        .acceleration
        .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() as f32);
    Decoded {
        json: j.to_string().into_bytes(),
        device_time_s,
        key: a.map_or(KeyValue::None, |m| KeyValue::Acceleration { m_s2: m }),
        jump_signal: a.map(|m| m / G_M_S2),
    }
}

pub fn ble(s: &BleSample, weight_kg: f32) -> Decoded {
    let x = &s.stamped.sample;
    let left = x.side == Side::Left;
    let j = json!({
        "side": if left { "left" } else { "right" },
        "sequence": s.sequence,
        "time_s": x.device_time_s,
        "peripheral": s.peripheral,
        "pressure_n_cm2": x.pressure_n_cm2,
        "acceleration_g": x.acceleration_g.to_array(),
        "angular_rate_dps": x.angular_rate_dps.to_array(),
        "total_force_n": x.total_force_n,
    });
    // One side: in double stance it carries about half the body, and in a
    // flight none of it.
    let bw = 2.0 * x.total_force_n / (weight_kg * G_M_S2);
    Decoded {
        json: j.to_string().into_bytes(),
        device_time_s: Some(x.device_time_s),
        key: KeyValue::SideForce {
            left,
            force_n: x.total_force_n,
        },
        jump_signal: bw.is_finite().then_some(bw),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_json_and_name_units() {
        for kind in [
            DeviceKind::Mvn,
            DeviceKind::OpenGo,
            DeviceKind::Xbus,
            DeviceKind::Ble,
        ] {
            let (name, s) = schema(kind);
            assert!(name.starts_with("underfoot."));
            assert_eq!(s["type"], "object");
            let text = s.to_string();
            assert!(text.contains("time_s"), "{name}");
        }
    }

    #[test]
    fn opengo_json_writes_missing_values_as_null() {
        let mut s = UdpSample::missing();
        s.time_s = 1.25;
        s.left.total_force_n = 400.0;
        let d = opengo(&s, 80.0);
        let v: serde_json::Value = serde_json::from_slice(&d.json).unwrap();
        assert_eq!(v["time_s"], 1.25);
        assert_eq!(v["left"]["total_force_n"], 400.0);
        assert!(v["right"]["total_force_n"].is_null());
        assert_eq!(d.jump_signal, None);
        assert_eq!(d.device_time_s, Some(1.25));
    }
}
