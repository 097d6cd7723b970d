//! A snapshot of a take in progress, as the live view shows it: plain data,
//! refreshed by the recorder a few times a second.

use serde::Serialize;

/// Where a take is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TakeState {
    /// Session mode, between takes.
    Idle,
    /// The take's file and devices are being opened.
    Starting,
    Recording,
    Stopping,
    Finished,
}

/// The last value of a device's key channel.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum KeyValue {
    /// Total insole force per foot, newtons (NaN where a side is missing).
    InsoleForce {
        left_n: f32,
        right_n: f32,
    },
    /// One insole's total force (a BLE insole is one side), newtons.
    SideForce {
        left: bool,
        force_n: f32,
    },
    /// The suit's pelvis height, metres (Z up).
    PelvisHeight {
        metres: f32,
    },
    /// An IMU's acceleration magnitude, m/s².
    Acceleration {
        m_s2: f32,
    },
    None,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeviceStatus {
    pub name: String,
    /// `mvn`, `opengo`, `xbus` or `ble`.
    pub kind: String,
    /// Samples per second over the last second.
    pub rate_hz: f64,
    pub received: u64,
    pub lost: u64,
    pub malformed: u64,
    /// Receive-to-disk latency over the last second, ms (None before data).
    pub latency_p50_ms: Option<f64>,
    pub latency_p99_ms: Option<f64>,
    pub key: KeyValue,
    /// Seconds since the last sample (None before the first).
    pub silent_s: Option<f64>,
    /// Silent for longer than its stall limit.
    pub stalled: bool,
    /// Gaps so far in this take.
    pub gaps: usize,
    /// Sync jumps seen in this device's data this take.
    pub jumps: usize,
    /// The device clock stepped against the host's (seconds of the step), if
    /// it did in the last few seconds.
    pub clock_jump_s: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LiveStatus {
    pub session: String,
    /// The take's name (empty while idle).
    pub take: String,
    pub state: TakeState,
    /// Seconds since the take started.
    pub elapsed_s: f64,
    /// Bytes of the take's raw log on disk so far.
    pub bytes_written: u64,
    pub devices: Vec<DeviceStatus>,
    /// Sync jumps confirmed so far (devices agreeing within a second), take time, s.
    pub jumps_confirmed: Vec<f64>,
    /// What the operator is asked to do now (e.g. "jump now").
    pub prompt: Option<String>,
    /// Recent warnings, newest last.
    pub warnings: Vec<String>,
}

impl LiveStatus {
    pub fn idle(session: &str) -> LiveStatus {
        LiveStatus {
            session: session.to_string(),
            take: String::new(),
            state: TakeState::Idle,
            elapsed_s: 0.0,
            bytes_written: 0,
            devices: Vec::new(),
            jumps_confirmed: Vec::new(),
            prompt: None,
            warnings: Vec::new(),
        }
    }
}
