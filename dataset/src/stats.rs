//! What a dataset holds: minutes per activity and per subject (the layout of
//! UnderPressure's table of categories), contact ratios, the vGRF distribution.

use std::collections::BTreeMap;
use std::fmt::{self, Write as _};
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

impl Stats {
    /// Minutes per activity and subject (UnderPressure's table of categories,
    /// subjects in their natural order: S2 before S10) and the contact ratios,
    /// as text.
    pub fn minutes_table(&self) -> String {
        let mut subjects: Vec<&String> = self.minutes.values().flat_map(|m| m.keys()).collect();
        subjects.sort_by_key(|id| (id.len(), *id));
        subjects.dedup();
        let mut out = format!("{:<16}", "minutes");
        for id in &subjects {
            let _ = write!(out, " {id:>7}");
        }
        let _ = writeln!(out, " {:>8}", "total");
        let mut per_subject = vec![0.0; subjects.len()];
        for (activity, by) in &self.minutes {
            let _ = write!(out, "{activity:<16}");
            let mut total = 0.0;
            for (k, id) in subjects.iter().enumerate() {
                let m = by.get(*id).copied().unwrap_or(0.0);
                per_subject[k] += m;
                total += m;
                let _ = write!(out, " {m:>7.2}");
            }
            let _ = writeln!(out, " {total:>8.2}");
        }
        let _ = write!(out, "{:<16}", "total");
        for m in &per_subject {
            let _ = write!(out, " {m:>7.2}");
        }
        let _ = writeln!(out, " {:>8.2}", per_subject.iter().sum::<f64>());
        let _ = writeln!(out, "contact ratio (fraction of frames):");
        for (label, r) in &self.contact_ratio {
            let _ = writeln!(out, "  {label:<12} {r:.3}");
        }
        out
    }
}

/// `underfoot stats`' text: the minutes table, the contact ratios and the
/// loaded feet's vGRF percentiles (body weights).
impl fmt::Display for Stats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.minutes_table())?;
        let p: Vec<String> = self
            .force_percentiles
            .iter()
            .map(|(p, v)| format!("p{p} {v:.2}"))
            .collect();
        write!(
            f,
            "per-foot vGRF when loaded, body weights: {}, max {:.2}",
            p.join(", "),
            self.force_max
        )
    }
}

#[cfg(test)]
mod text_tests {
    use super::*;

    #[test]
    fn the_text_has_subjects_in_natural_order_totals_and_percentiles() {
        let mut s = Stats::default();
        for (activity, subject, m) in [
            ("walk", "S10", 1.5),
            ("walk", "S2", 2.25),
            ("run", "S2", 0.5),
        ] {
            s.minutes
                .entry(activity.to_string())
                .or_default()
                .insert(subject.to_string(), m);
        }
        s.contact_ratio.insert("left_heel".into(), 0.4567);
        s.force_percentiles = vec![(50, 0.5), (99, 1.234)];
        s.force_max = 2.5;
        let expected = "\
minutes               S2     S10    total
run                 0.50    0.00     0.50
walk                2.25    1.50     3.75
total               2.75    1.50     4.25
contact ratio (fraction of frames):
  left_heel    0.457
per-foot vGRF when loaded, body weights: p50 0.50, p99 1.23, max 2.50";
        assert_eq!(s.to_string(), expected);
    }
}
