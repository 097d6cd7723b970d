//! The evaluation report: `report.json`'s content and `report.md`'s tables
//! (the paper's Table 5.2 layout, vGRF error per category, F1 against
//! tolerance and noise, footskate robustness), the whole run that writes
//! them ([`evaluate_report`]: checkpoints checked against the split, then
//! evaluated) and, with the `plots` feature, its PNG plots ([`plots`]).

mod evaluation;
#[cfg(feature = "plots")]
pub mod plots;

use std::fmt::{self, Write as _};

pub use evaluation::{
    CheckedEvaluation, EvalNote, EvalRequest, Evaluation, check, evaluate_report,
};

use underfoot_dataset::Split;

use crate::eval::{CATEGORIES, ModelReport};
use crate::robustness::FootskateRobustness;

fn cell(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "–".into(),
    }
}

/// A Markdown table's two head lines: a header cell per name, then the rule
/// under them.
fn head<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    let (mut cells, mut rule) = (String::from("|"), String::from("|"));
    for name in names {
        let _ = write!(cells, " {name} |");
        rule.push_str("---|");
    }
    format!("{cells}\n{rule}\n")
}

/// The paper's Table 5.2 layout: one row per model, F1 overall and per category.
pub fn table(reports: &[ModelReport]) -> String {
    let mut s = head(
        ["model", "overall"]
            .into_iter()
            .chain(CATEGORIES)
            .chain(["vGRF RMSE (% BW)", "CoP median error (mm)"]),
    );
    for r in reports {
        let _ = write!(s, "| {} | {:.3} |", r.model, r.f1);
        for c in CATEGORIES {
            let _ = write!(s, " {} |", cell(r.f1_by_category.get(c).copied(), 3));
        }
        let _ = writeln!(
            s,
            " {} | {} |",
            cell(r.force_rmse_percent, 1),
            cell(r.cop_median_error_mm, 1)
        );
    }
    s
}

/// The footskate bins as a table: one row per bin, F1 per model.
pub fn footskate_table(f: &FootskateRobustness) -> String {
    let models = f.models.iter().map(|m| m.model.as_str());
    let mut s = head(["footskate (m/s)", "chunks"].into_iter().chain(models));
    // Every model has the same bins: they come from the chunks' footskate.
    let Some(first) = f.models.first() else {
        return s;
    };
    for (b, bin) in first.bins.iter().enumerate() {
        let _ = write!(
            s,
            "| {:.3}–{:.3} | {} |",
            bin.footskate_lo_m_s, bin.footskate_hi_m_s, bin.chunks
        );
        for m in &f.models {
            let _ = write!(s, " {:.3} |", m.bins[b].f1);
        }
        s.push('\n');
    }
    let _ = write!(s, "| all | {} |", f.chunks);
    for m in &f.models {
        let _ = write!(s, " {:.3} |", m.f1_overall);
    }
    s.push('\n');
    s
}

/// The report's footskate section: how the chunks were made, then the table.
pub fn footskate_section(f: &FootskateRobustness) -> String {
    let mut md = String::from("\n## Robustness to footskate\n\n");
    let _ = write!(
        md,
        "{} blended chunks of {} frames from {} distinct (pair, foot) combinations (of {} qualifying, \
         among {} candidate chunks every {} frames), seed {}. Two chunks from different takes whose \
         heel and toe labels of one foot are identical on every frame are aligned at their first \
         frame (rotated about Z to the same hips' heading, pelvis onto pelvis horizontally plus a \
         random offset of up to {} m) and blended with a weight ramping linearly between two uniform random values, which makes that \
         foot skate while its labels stay true; F1 is on that foot's labels, pooled over bins of \
         equal chunk count, against each blended chunk's footskate (mean horizontal speed of its \
         contact points in contact, m/s).",
        f.chunks,
        f.chunk_frames,
        f.distinct_pairs,
        f.qualifying_pairs,
        f.candidate_chunks,
        f.chunk_step_frames,
        f.seed,
        f.max_offset_m
    );
    if let Some(q) = &f.footskate_m_s {
        let _ = write!(
            md,
            " Footskate: median {:.3} m/s, 10–90 % {:.3}–{:.3} m/s, max {:.3} m/s.",
            q.median, q.p10, q.p90, q.max
        );
    }
    if f.distinct_pairs < f.chunks {
        let _ = write!(
            md,
            " Fewer distinct pairs than chunks: pairs were reused with fresh weights."
        );
    }
    md.push_str("\n\n");
    md.push_str(&footskate_table(f));
    md
}

/// `report.json`: the dataset, the split, every model's report and the
/// footskate robustness when measured.
pub fn report_json(
    dataset: &str,
    split: Split,
    reports: &[ModelReport],
    footskate: Option<&FootskateRobustness>,
) -> Result<serde_json::Value, serde_json::Error> {
    let mut json = serde_json::json!({
        "dataset": dataset,
        "split": split.as_str(),
        "underfoot_version": env!("CARGO_PKG_VERSION"),
        "models": as_written(reports)?,
    });
    if let Some(f) = footskate {
        json["footskate"] = as_written(f)?;
    }
    Ok(json)
}

/// `v` as JSON through its text, so that f32 values (the traces' measured
/// forces, read from the take files) keep their shortest decimal:
/// `serde_json::to_value` widens 0.553227 to 0.5532270073890686.
pub fn as_written<T: serde::Serialize + ?Sized>(
    v: &T,
) -> Result<serde_json::Value, serde_json::Error> {
    serde_json::from_str(&serde_json::to_string(v)?)
}

/// The report's section on where each row came from: its checkpoint, the
/// dataset and split it trained on, its training and validation subjects;
/// then any row evaluated on subjects it trained on.
pub fn runs_section(reports: &[ModelReport]) -> String {
    let mut md = String::from(
        "\n## Runs\n\n| row | checkpoint | trained on | takes.parquet SHA-256 | test subjects of its split | training subjects | validation subjects |\n|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        let checkpoint = r.checkpoint.as_deref().unwrap_or("–");
        match &r.provenance {
            None => {
                let _ = writeln!(
                    md,
                    "| {} | {checkpoint} | not recorded (imported, or older than the record) | – | – | – | – |",
                    r.model
                );
            }
            Some(p) => {
                let (path, hash, test) = match &p.dataset {
                    Some(d) => (
                        d.path.as_str(),
                        d.short_hash(),
                        d.split_plan
                            .as_ref()
                            .map_or("–".to_string(), |s| s.test_subjects.join(", ")),
                    ),
                    None => ("data in memory", "–", "–".to_string()),
                };
                let _ = writeln!(
                    md,
                    "| {} | {checkpoint} | split {} of {path} | {hash} | {test} | {} | {} |",
                    r.model,
                    p.split,
                    p.training_subjects.join(", "),
                    p.validation_subjects.join(", ")
                );
            }
        }
    }
    for r in reports.iter().filter(|r| !r.leaked_subjects.is_empty()) {
        let _ = writeln!(
            md,
            "\n**{}** was evaluated on subject(s) it trained or validated on ({}), as told (`--allow-leak`): its scores are not a test.",
            r.model,
            r.leaked_subjects.join(", ")
        );
    }
    md
}

/// `report.md` up to its plots: F1 per category, vGRF RMSE per category, F1
/// against tolerance and noise, the footskate section when measured, and
/// where each row came from.
pub fn report_markdown(
    dataset: &str,
    split: Split,
    reports: &[ModelReport],
    footskate: Option<&FootskateRobustness>,
) -> String {
    let mut md = format!(
        "# Evaluation on split `{split}` of `{}`\n\n## F1 of contact labels (heel and toe, both feet, every frame)\n\n{}\n",
        dataset,
        table(reports)
    );
    md.push_str("## vGRF RMSE per category (% body weight, per-foot total)\n\n");
    md.push_str(&head(std::iter::once("model").chain(CATEGORIES)));
    for r in reports.iter().filter(|r| r.force_rmse_percent.is_some()) {
        let _ = write!(md, "| {} |", r.model);
        for c in CATEGORIES {
            let _ = write!(
                md,
                " {} |",
                cell(r.force_rmse_by_category.get(c).copied(), 1)
            );
        }
        md.push('\n');
    }
    md.push_str("\n## F1 against temporal tolerance and position noise\n\n| model | tolerance (s): F1 | noise std (cm): F1 |\n|---|---|---|\n");
    for r in reports {
        let tol: Vec<String> = r
            .f1_by_tolerance
            .iter()
            .map(|(t, f)| format!("{t:.2}: {f:.3}"))
            .collect();
        let noise: Vec<String> = r
            .f1_by_noise
            .iter()
            .map(|(n, f)| format!("{:.0}: {f:.3}", n * 100.0))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} |",
            r.model,
            tol.join(", "),
            noise.join(", ")
        );
    }
    if let Some(f) = footskate {
        md.push_str(&footskate_section(f));
    }
    md.push_str(&runs_section(reports));
    md
}

/// What `underfoot eval` (and the demo) print of an evaluation: the
/// footskate robustness's size and time when measured, then the F1 table
/// and the footskate table.
impl fmt::Display for Evaluation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let (Some(r), Some(s)) = (&self.footskate, self.footskate_seconds) {
            writeln!(
                f,
                "footskate: {} blended chunks from {} distinct pairs, {} models, in {s:.1} s",
                r.chunks,
                r.distinct_pairs,
                self.models.len()
            )?;
        }
        f.write_str(&table(&self.models))?;
        if let Some(r) = &self.footskate {
            f.write_str(&footskate_table(r))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::model::ModelKind;

    fn psi() -> ModelReport {
        ModelReport {
            model: "Ours (Ψ)".into(),
            kind: ModelKind::Vgrf,
            run: None,
            checkpoint: None,
            provenance: None,
            leaked_subjects: Vec::new(),
            f1: 0.9512,
            precision: 0.95,
            recall: 0.95,
            f1_by_category: BTreeMap::from([
                ("walking".to_string(), 0.98),
                ("running".into(), 0.9),
            ]),
            force_rmse_percent: Some(7.44),
            force_rmse_by_category: BTreeMap::from([("walking".to_string(), 6.06)]),
            cop_median_error_mm: Some(2.35),
            f1_by_tolerance: vec![(0.0, 0.9512), (0.05, 0.99)],
            f1_by_noise: vec![(0.01, 0.9)],
            frames: 100,
            traces: Vec::new(),
        }
    }

    #[test]
    fn the_table_is_the_papers_layout_with_dashes_for_what_was_not_measured() {
        let t = table(&[psi()]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(
            lines[0],
            format!(
                "| model | overall | {} | vGRF RMSE (% BW) | CoP median error (mm) |",
                CATEGORIES.join(" | ")
            )
        );
        // Categories without takes show a dash; RMSE and CoP to 0.1.
        let mut want = String::from("| Ours (Ψ) | 0.951 |");
        for c in CATEGORIES {
            want.push_str(match c {
                "walking" => " 0.980 |",
                "running" => " 0.900 |",
                _ => " – |",
            });
        }
        want.push_str(" 7.4 | 2.4 |");
        assert_eq!(lines[2], want);
    }

    #[test]
    fn the_report_names_its_split_and_dataset_and_has_every_section() {
        let md = report_markdown("/data/ds", Split::Test, &[psi()], None);
        assert!(
            md.starts_with("# Evaluation on split `test` of `/data/ds`\n"),
            "{md}"
        );
        assert!(md.contains("## vGRF RMSE per category (% body weight, per-foot total)"));
        assert!(
            md.contains("| Ours (Ψ) | 0.00: 0.951, 0.05: 0.990 | 1: 0.900 |"),
            "{md}"
        );
        assert!(!md.contains("Robustness to footskate"));
        // Where the row came from: not recorded for this one.
        assert!(
            md.contains("## Runs\n\n| row | checkpoint | trained on |")
                && md.contains(
                    "| Ours (Ψ) | – | not recorded (imported, or older than the record) | – | – | – | – |"
                ),
            "{md}"
        );
        let json = report_json("/data/ds", Split::Test, &[psi()], None).unwrap();
        assert_eq!(json["split"], "test");
        assert_eq!(json["dataset"], "/data/ds");
        assert_eq!(json["models"][0]["f1"], 0.9512);
        assert!(json.get("footskate").is_none());
    }

    #[test]
    fn an_evaluation_prints_its_footskate_line_and_tables() {
        let mut e = Evaluation {
            models: vec![psi()],
            footskate: None,
            footskate_seconds: None,
            dataset: None,
            notes: Vec::new(),
            plots: Ok(Vec::new()),
        };
        assert_eq!(e.to_string(), table(&[psi()]));
        let robustness = FootskateRobustness {
            chunks: 40,
            distinct_pairs: 12,
            qualifying_pairs: 30,
            candidate_chunks: 50,
            seed: 0,
            chunk_frames: 80,
            chunk_step_frames: 40,
            max_offset_m: 0.5,
            footskate_m_s: None,
            models: Vec::new(),
        };
        e.footskate = Some(robustness.clone());
        e.footskate_seconds = Some(2.34);
        assert_eq!(
            e.to_string(),
            format!(
                "footskate: 40 blended chunks from 12 distinct pairs, 1 models, in 2.3 s\n{}{}",
                table(&[psi()]),
                footskate_table(&robustness)
            )
        );
    }
}
