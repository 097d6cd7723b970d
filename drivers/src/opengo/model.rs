use chrono::NaiveDateTime;

use crate::body::Side;
use crate::insole::{CELL_COUNT, InsoleSample};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OpenGoFormat {
    /// OpenGo software: `# Start time`, `# Size`, ... header block.
    Current,
    /// Older Moticon software (the UnderPressure dataset): a `# Measurement` line.
    Legacy,
}

impl OpenGoFormat {
    /// `current` or `legacy`, as `underfoot inspect` prints it.
    pub fn name(self) -> &'static str {
        match self {
            OpenGoFormat::Current => "current",
            OpenGoFormat::Legacy => "legacy",
        }
    }
}

/// As its [`OpenGoFormat::name`].
#[cfg(feature = "serde")]
impl serde::Serialize for OpenGoFormat {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// The `#` lines before the column header.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenGoHeader {
    pub format: OpenGoFormat,
    /// `# Start timestamp`: Unix epoch milliseconds (newer exports only).
    pub start_timestamp_ms: Option<i64>,
    /// `# Start time` (or the date of `# Measurement`), local time of the recording app.
    pub start_time: Option<NaiveDateTime>,
    /// `# Duration`, seconds.
    pub duration_s: Option<f64>,
    /// `# Sensor insoles: Left SN.., Right SN..`.
    pub left_serial: Option<String>,
    pub right_serial: Option<String>,
    /// `# Size` (or `size N` of `# Measurement`).
    pub insole_size: Option<u8>,
    pub recording_type: Option<String>,
    pub name: Option<String>,
    pub notes: Option<String>,
    pub tag: Option<String>,
    /// The `# Measurement` line as written (legacy format).
    pub measurement: Option<String>,
    /// Other `# key: value` lines, in file order.
    pub other: Vec<(String, String)>,
}

impl OpenGoHeader {
    pub fn new(format: OpenGoFormat) -> OpenGoHeader {
        OpenGoHeader {
            format,
            start_timestamp_ms: None,
            start_time: None,
            duration_s: None,
            left_serial: None,
            right_serial: None,
            insole_size: None,
            recording_type: None,
            name: None,
            notes: None,
            tag: None,
            measurement: None,
            other: Vec::new(),
        }
    }

    pub fn serial(&self, side: Side) -> Option<&str> {
        match side {
            Side::Left => self.left_serial.as_deref(),
            Side::Right => self.right_serial.as_deref(),
        }
    }
}

/// What a per-side column measures, in the reader's units.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Quantity {
    /// Cell 1..=16, N/cm².
    Pressure(u8),
    /// Axis 0..3 (X, Y, Z), g.
    Acceleration(u8),
    /// Axis 0..3, dps.
    AngularRate(u8),
    /// Newtons.
    TotalForce,
    /// Axis 0..2 (X along the foot, Y across), normalised -0.5..+0.5.
    Cop(u8),
}

impl Quantity {
    /// Every per-side quantity, in the export's column order.
    pub fn all() -> impl Iterator<Item = Quantity> {
        (1..=CELL_COUNT as u8)
            .map(Quantity::Pressure)
            .chain((0..3).map(Quantity::Acceleration))
            .chain((0..3).map(Quantity::AngularRate))
            .chain(std::iter::once(Quantity::TotalForce))
            .chain((0..2).map(Quantity::Cop))
    }

    /// Column name without the side prefix, with the current format's unit.
    pub fn column_name(self) -> String {
        const AXES: [&str; 3] = ["X", "Y", "Z"];
        match self {
            Quantity::Pressure(c) => format!("pressure {c}[N/cm²]"),
            Quantity::Acceleration(a) => format!("acceleration {}[g]", AXES[a as usize]),
            Quantity::AngularRate(a) => format!("angular {}[dps]", AXES[a as usize]),
            Quantity::TotalForce => "total force[N]".to_string(),
            Quantity::Cop(a) => format!("center of pressure {}[-0.5...+0.5]", AXES[a as usize]),
        }
    }

    /// Position of this quantity in [`Quantity::all`].
    pub fn slot(self) -> usize {
        match self {
            Quantity::Pressure(c) => c as usize - 1,
            Quantity::Acceleration(a) => 16 + a as usize,
            Quantity::AngularRate(a) => 19 + a as usize,
            Quantity::TotalForce => 22,
            Quantity::Cop(a) => 23 + a as usize,
        }
    }
}

/// Number of per-side quantities.
pub const QUANTITY_COUNT: usize = 25;

impl InsoleSample {
    /// The sample's value of one per-side quantity, in the export's units.
    pub fn value(&self, quantity: Quantity) -> f32 {
        match quantity {
            Quantity::Pressure(c) => self.pressure_n_cm2[usize::from(c) - 1],
            Quantity::Acceleration(a) => self.acceleration_g[usize::from(a)],
            Quantity::AngularRate(a) => self.angular_rate_dps[usize::from(a)],
            Quantity::TotalForce => self.total_force_n,
            Quantity::Cop(a) => self.cop[usize::from(a)],
        }
    }
}

/// One per-side column. `present[i]` is false where row i's field was empty;
/// the value there is NaN.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    pub side: Side,
    pub quantity: Quantity,
    pub values: Vec<f32>,
    pub present: Vec<bool>,
}

impl Channel {
    pub fn missing_count(&self) -> usize {
        self.present.iter().filter(|p| !**p).count()
    }
}

/// A column this reader does not interpret (steps, events, COP velocity), kept by
/// name with its raw text; `None` where the field was empty.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtraColumn {
    /// The full header name, e.g. `left steps[]`.
    pub name: String,
    pub values: Vec<Option<String>>,
}

/// A parsed text export: both insoles on the app's time axis.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenGoExport {
    pub header: OpenGoHeader,
    /// The `time` column, seconds on the recording app's clock.
    pub time_s: Vec<f64>,
    /// Per-side columns in file order.
    pub channels: Vec<Channel>,
    pub extras: Vec<ExtraColumn>,
}

impl OpenGoExport {
    /// An export of both insoles' rows: `sides` in [`Side::BOTH`] order, `None`
    /// where a row's sample is missing; every per-side column in file order, no
    /// extra columns. `field(s, sample, quantity)` gives a field of side `s`'s
    /// sample, `None` to leave it empty.
    pub fn from_samples(
        header: OpenGoHeader,
        time_s: Vec<f64>,
        sides: [&[Option<InsoleSample>]; 2],
        mut field: impl FnMut(usize, &InsoleSample, Quantity) -> Option<f32>,
    ) -> OpenGoExport {
        let mut channels = Vec::new();
        for (s, side) in Side::BOTH.into_iter().enumerate() {
            for quantity in Quantity::all() {
                let fields: Vec<Option<f32>> = sides[s]
                    .iter()
                    .map(|x| x.as_ref().and_then(|x| field(s, x, quantity)))
                    .collect();
                channels.push(Channel {
                    side,
                    quantity,
                    values: fields.iter().map(|v| v.unwrap_or(f32::NAN)).collect(),
                    present: fields.iter().map(Option::is_some).collect(),
                });
            }
        }
        OpenGoExport {
            header,
            time_s,
            channels,
            extras: Vec::new(),
        }
    }

    pub fn rows(&self) -> usize {
        self.time_s.len()
    }

    pub fn channel(&self, side: Side, quantity: Quantity) -> Option<&Channel> {
        self.channels
            .iter()
            .find(|c| c.side == side && c.quantity == quantity)
    }

    /// Sides with at least one column in the export.
    pub fn sides(&self) -> Vec<Side> {
        Side::BOTH
            .into_iter()
            .filter(|s| self.channels.iter().any(|c| c.side == *s))
            .collect()
    }

    /// Rows where every column of `side` is empty (the insole had not started or
    /// had dropped out).
    pub fn missing_rows(&self, side: Side) -> usize {
        let cols: Vec<&Channel> = self.channels.iter().filter(|c| c.side == side).collect();
        if cols.is_empty() {
            return self.rows();
        }
        (0..self.rows())
            .filter(|&i| cols.iter().all(|c| !c.present[i]))
            .count()
    }

    /// Frame rate from the timestamps: the reciprocal of the median time step.
    pub fn frame_rate_hz(&self) -> Option<f64> {
        let dt: Vec<f64> = self
            .time_s
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .collect();
        let median = crate::quantile::median(&dt)?;
        // Timestamps are written with a few decimals: round away the float noise.
        Some((1.0 / median * 1000.0).round() / 1000.0)
    }

    /// Row `i` of one side as an [`InsoleSample`], if every channel of the side is
    /// present there.
    pub fn sample(&self, side: Side, i: usize) -> Option<InsoleSample> {
        let mut v = [f32::NAN; QUANTITY_COUNT];
        let mut seen = 0;
        for c in self.channels.iter().filter(|c| c.side == side) {
            if !c.present[i] {
                return None;
            }
            v[c.quantity.slot()] = c.values[i];
            seen += 1;
        }
        if seen != QUANTITY_COUNT {
            return None;
        }
        let mut pressure_n_cm2 = [0.0; CELL_COUNT];
        pressure_n_cm2.copy_from_slice(&v[..CELL_COUNT]);
        Some(InsoleSample {
            side,
            device_time_s: self.time_s[i],
            pressure_n_cm2,
            acceleration_g: glam::Vec3::new(v[16], v[17], v[18]),
            angular_rate_dps: glam::Vec3::new(v[19], v[20], v[21]),
            total_force_n: v[22],
            cop: glam::Vec2::new(v[23], v[24]),
        })
    }
}
