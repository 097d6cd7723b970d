//! What a dataset holds: minutes per activity and per subject (the layout of
//! UnderPressure's table of categories), contact ratios, the vGRF distribution.

use std::collections::BTreeMap;
use std::path::Path;

use arrow_array::{Array, BooleanArray, Float32Array, Float64Array, StringArray};
use serde::Serialize;

use crate::error::DatasetError;
use crate::table::{parquet_error, read};

#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    /// Activity -> subject -> minutes.
    pub minutes: BTreeMap<String, BTreeMap<String, f64>>,
    /// Fraction of frames in contact, per label (`left_heel`, ...).
    pub contact_ratio: BTreeMap<String, f64>,
    /// Per-foot total vGRF (body weights) percentiles 5, 25, 50, 75, 95, 99 and max,
    /// over frames with the foot loaded (above 0.01).
    pub force_percentiles: Vec<(u8, f64)>,
    pub force_max: f64,
    /// Per-foot total vGRF of every frame, for plotting (body weights).
    #[serde(skip)]
    pub forces: Vec<f32>,
}

fn column<'a, T: 'static>(
    b: &'a arrow_array::RecordBatch,
    name: &str,
    path: &Path,
) -> Result<&'a T, DatasetError> {
    b.column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| parquet_error(path, format!("no column {name} of the expected type")))
}

/// Reads the dataset's tables and take files.
pub fn stats(root: &Path) -> Result<Stats, DatasetError> {
    let takes_path = root.join("takes.parquet");
    let mut out = Stats::default();
    let mut on: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for b in read(&takes_path)? {
        let subject = column::<StringArray>(&b, "subject", &takes_path)?;
        let activity = column::<StringArray>(&b, "activity", &takes_path)?;
        let seconds = column::<Float64Array>(&b, "seconds", &takes_path)?;
        let path = column::<StringArray>(&b, "path", &takes_path)?;
        for i in 0..b.num_rows() {
            *out.minutes
                .entry(activity.value(i).to_string())
                .or_default()
                .entry(subject.value(i).to_string())
                .or_default() += seconds.value(i) / 60.0;
            let take = root.join(path.value(i));
            for tb in read(&take)? {
                for side in ["left", "right"] {
                    let f = column::<Float32Array>(&tb, &format!("force_{side}"), &take)?;
                    out.forces.extend(f.values().iter().copied());
                    for loc in ["heel", "toe"] {
                        let c =
                            column::<BooleanArray>(&tb, &format!("contact_{side}_{loc}"), &take)?;
                        let e = on.entry(format!("{side}_{loc}")).or_default();
                        e.0 += c.true_count();
                        e.1 += c.len();
                    }
                }
            }
        }
    }
    out.contact_ratio = on
        .into_iter()
        .map(|(k, (a, n))| (k, a as f64 / n.max(1) as f64))
        .collect();
    let mut loaded: Vec<f32> = out.forces.iter().copied().filter(|f| *f > 0.01).collect();
    loaded.sort_by(f32::total_cmp);
    if !loaded.is_empty() {
        let at = |p: f64| f64::from(loaded[((loaded.len() - 1) as f64 * p).round() as usize]);
        out.force_percentiles = [5u8, 25, 50, 75, 95, 99]
            .iter()
            .map(|&p| (p, at(f64::from(p) / 100.0)))
            .collect();
        out.force_max = at(1.0);
    }
    Ok(out)
}
