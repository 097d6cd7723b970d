//! What a dataset holds: minutes per activity and per subject (the layout of
//! UnderPressure's table of categories), contact ratios, the vGRF distribution.

use std::collections::BTreeMap;
use std::path::Path;

use arrow_array::{BooleanArray, Float32Array};
use serde::Serialize;
use underfoot_drivers::quantile::Sorted;

use crate::error::DatasetError;
use crate::reader::Dataset;
use crate::table::{column, read_columns};

#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    /// Activity -> subject -> minutes.
    pub minutes: BTreeMap<String, BTreeMap<String, f64>>,
    /// Fraction of frames in contact, per label (`left_heel`, ...).
    pub contact_ratio: BTreeMap<String, f64>,
    /// Per-foot total vGRF (body weights) percentiles 5, 25, 50, 75, 95, 99 and max,
    /// over frames with the foot loaded (above 0.01), by the workspace's one
    /// definition ([`underfoot_drivers::quantile`]).
    pub force_percentiles: Vec<(u8, f64)>,
    pub force_max: f64,
    /// Per-foot total vGRF of every frame, for plotting (body weights).
    #[serde(skip)]
    pub forces: Vec<f32>,
}

/// Reads the dataset's tables and take files (each take's forces and contacts
/// only). A dataset without a take is an error: there is nothing to count, and
/// a table of zeros would read as a dataset.
pub fn stats(root: &Path) -> Result<Stats, DatasetError> {
    let d = Dataset::open(root)?;
    if d.takes().is_empty() {
        return Err(DatasetError::NoTake {
            path: root.display().to_string(),
        });
    }
    let mut out = Stats::default();
    let mut on: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    let columns = [
        "force_left",
        "force_right",
        "contact_left_heel",
        "contact_left_toe",
        "contact_right_heel",
        "contact_right_toe",
    ];
    for t in d.takes() {
        *out.minutes
            .entry(t.activity.clone())
            .or_default()
            .entry(t.subject.clone())
            .or_default() += t.seconds / 60.0;
        let take = d.take_path(t);
        for tb in read_columns(&take, &columns, &[])? {
            for side in ["left", "right"] {
                let f = column::<Float32Array>(&tb, &format!("force_{side}"), &take, "float32")?;
                out.forces.extend(f.values().iter().copied());
                for loc in ["heel", "toe"] {
                    let c = column::<BooleanArray>(
                        &tb,
                        &format!("contact_{side}_{loc}"),
                        &take,
                        "boolean",
                    )?;
                    let e = on.entry(format!("{side}_{loc}")).or_default();
                    e.0 += c.true_count();
                    e.1 += c.len();
                }
            }
        }
    }
    out.contact_ratio = on
        .into_iter()
        .map(|(k, (a, n))| (k, a as f64 / n.max(1) as f64))
        .collect();
    let loaded = Sorted::new(
        out.forces
            .iter()
            .filter(|f| **f > 0.01)
            .map(|&f| f64::from(f)),
    );
    if let Some(max) = loaded.quantile(1.0) {
        out.force_percentiles = [5u8, 25, 50, 75, 95, 99]
            .iter()
            .filter_map(|&p| Some((p, loaded.quantile(f64::from(p) / 100.0)?)))
            .collect();
        out.force_max = max;
    }
    Ok(out)
}
