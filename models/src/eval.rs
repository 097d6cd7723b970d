//! Evaluation on a split (the test subjects): F1 of contacts overall and per
//! activity category (the layout of the paper's Table 5.2), RMSE of per-foot
//! total vGRF in % body weight, median centre-of-pressure error, F1 against a
//! temporal tolerance and against Gaussian noise on the positions, and example
//! traces of estimated against measured vGRF and contacts.

use std::collections::BTreeMap;

use burn::tensor::Device;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use underfoot_dataset::ContactParams;
use underfoot_dataset::vgrf::centre_of_pressure_mm;
use underfoot_drivers::CELL_COUNT;
use underfoot_drivers::insole::outline_m;

use crate::data::{Data, VGRF_CHANNELS};
use crate::error::ModelError;
use crate::metrics::{Confusion, confusion, force_rmse_percent, median};
use crate::model::{ModelKind, Trained};
use crate::provenance::Provenance;

/// The paper's categories of activities.
pub const CATEGORIES: [&str; 6] = [
    "walking",
    "running",
    "obstacles",
    "hopping",
    "stairs",
    "idle",
];

/// The category of an activity name (`walk-fast` is walking, `sit` idle...).
pub fn category(activity: &str) -> &'static str {
    let a = activity.to_ascii_lowercase();
    if a.starts_with("walk") {
        "walking"
    } else if a.starts_with("run") {
        "running"
    } else if a.starts_with("obstacle") {
        "obstacles"
    } else if a.starts_with("hop") || a.starts_with("jump") {
        "hopping"
    } else if a.starts_with("stair") {
        "stairs"
    } else {
        "idle"
    }
}

/// Temporal tolerances of the F1 curve, seconds.
pub const TOLERANCES_S: [f64; 6] = [0.0, 0.05, 0.1, 0.15, 0.2, 0.25];
/// Standard deviations of the position noise of the robustness curve, metres.
pub const NOISE_M: [f64; 6] = [0.0, 0.01, 0.02, 0.03, 0.04, 0.05];

#[derive(Clone, Debug, Serialize)]
pub struct Trace {
    pub take: String,
    pub start_frame: usize,
    /// Per frame: measured and estimated per-foot force (body weights; the
    /// estimate only for Ψ), measured and estimated contacts.
    pub measured_force: Vec<[f32; 2]>,
    pub estimated_force: Option<Vec<[f32; 2]>>,
    pub measured_contact: Vec<[bool; 4]>,
    pub estimated_contact: Vec<[bool; 4]>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ModelReport {
    /// The row's label: the model and its run (`Ours (Ψ) — run psi-a`).
    pub model: String,
    pub kind: ModelKind,
    /// The run (see `provenance::run_name`) and the checkpoint evaluated,
    /// when it came from a file.
    pub run: Option<String>,
    pub checkpoint: Option<String>,
    /// What the checkpoint says it was trained on (none: imported or older).
    pub provenance: Option<Provenance>,
    /// Subjects of the evaluated split that the model trained or validated
    /// on: empty, unless told to evaluate a leak anyway.
    pub leaked_subjects: Vec<String>,
    pub f1: f64,
    pub precision: f64,
    pub recall: f64,
    pub f1_by_category: BTreeMap<String, f64>,
    /// Ψ only: RMSE of per-foot total vGRF, % body weight, overall and by category.
    pub force_rmse_percent: Option<f64>,
    pub force_rmse_by_category: BTreeMap<String, f64>,
    /// Ψ only: median distance between estimated and measured centres of
    /// pressure over loaded frames (measured foot force >= 0.1 BW), mm.
    pub cop_median_error_mm: Option<f64>,
    /// (tolerance s, F1).
    pub f1_by_tolerance: Vec<(f64, f64)>,
    /// (noise std m, F1).
    pub f1_by_noise: Vec<(f64, f64)>,
    pub frames: usize,
    pub traces: Vec<Trace>,
}

/// Estimated and measured per-foot forces, frame by frame.
type ForcePairs = (Vec<[f32; 2]>, Vec<[f32; 2]>);

/// Evaluates one trained model on every take of `data` (`name` labels it).
pub fn evaluate(
    name: &str,
    model: &Trained,
    data: &Data,
    params: &ContactParams,
    device: &Device,
    seed: u64,
) -> Result<ModelReport, ModelError> {
    let kind = model.kind();
    let mut all = Confusion::default();
    let mut by_cat: BTreeMap<&str, Confusion> = BTreeMap::new();
    let mut tol = vec![Confusion::default(); TOLERANCES_S.len()];
    let mut noise = vec![Confusion::default(); NOISE_M.len()];
    let mut forces: ForcePairs = (Vec::new(), Vec::new());
    let mut forces_by_cat: BTreeMap<&str, ForcePairs> = BTreeMap::new();
    let mut cop_errors = Vec::new();
    let mut traces = Vec::new();
    let mut frames = 0;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for t in &data.takes {
        let est = model.estimate(&t.positions, t.frames, params, device)?;
        frames += t.frames;
        // Frames whose insole values were invented are no ground truth.
        let mask = t.label_mask(0..t.frames);
        let c = confusion(&est.contact, &t.contact, 0, Some(&mask));
        all.add(c);
        let cat = category(&t.activity);
        by_cat.entry(cat).or_default().add(c);
        for (i, s) in TOLERANCES_S.iter().enumerate() {
            tol[i].add(confusion(
                &est.contact,
                &t.contact,
                (s * 100.0).round() as usize,
                Some(&mask),
            ));
        }
        for (i, &std) in NOISE_M.iter().enumerate() {
            if std == 0.0 {
                noise[i].add(c);
                continue;
            }
            let n = Normal::new(0.0, std as f32).expect("a valid std");
            let noisy: Vec<f32> = t.positions.iter().map(|p| p + n.sample(&mut rng)).collect();
            let e = model.estimate(&noisy, t.frames, params, device)?;
            noise[i].add(confusion(&e.contact, &t.contact, 0, Some(&mask)));
        }
        let measured: Vec<[f32; 2]> = (0..t.frames).map(|k| t.force(k)).collect();
        // NaN where the insole did not measure: the RMSE and CoP skip those.
        let truth: Vec<[f32; 2]> = (0..t.frames)
            .map(|k| {
                [0, 1].map(|s| {
                    if t.measured[k][s] {
                        measured[k][s]
                    } else {
                        f32::NAN
                    }
                })
            })
            .collect();
        let estimated: Option<Vec<[f32; 2]>> = est.vgrf.as_ref().map(|v| {
            v.chunks_exact(VGRF_CHANNELS)
                .map(|f| [f[..CELL_COUNT].iter().sum(), f[CELL_COUNT..].iter().sum()])
                .collect()
        });
        if let (Some(e), Some(v)) = (&estimated, &est.vgrf) {
            forces.0.extend(e);
            forces.1.extend(&truth);
            let entry = forces_by_cat.entry(cat).or_default();
            entry.0.extend(e);
            entry.1.extend(&truth);
            if let Some((length_m, width_m)) = outline_m(t.insole_size) {
                for (k, m) in truth.iter().enumerate() {
                    for (s, &force) in m.iter().enumerate() {
                        if force.is_nan() || force < 0.1 || !t.cop_mm[k][s][0].is_finite() {
                            continue;
                        }
                        let o = k * VGRF_CHANNELS + s * CELL_COUNT;
                        let cells: [f32; CELL_COUNT] = std::array::from_fn(|c| v[o + c]);
                        let cop = centre_of_pressure_mm(&cells, length_m, width_m);
                        // In f64: an f32 distance would print, widened, digits
                        // it never had.
                        let d = (f64::from(cop[0]) - f64::from(t.cop_mm[k][s][0]))
                            .hypot(f64::from(cop[1]) - f64::from(t.cop_mm[k][s][1]));
                        cop_errors.push(d);
                    }
                }
            }
        }
        // One trace per category: 4 s from the middle of its first take.
        if !traces.iter().any(|tr: &(String, Trace)| tr.0 == cat) {
            let len = 400.min(t.frames);
            let start = (t.frames - len) / 2;
            traces.push((
                cat.to_string(),
                Trace {
                    take: format!("{}/{}", t.subject, t.take),
                    start_frame: start,
                    measured_force: measured[start..start + len].to_vec(),
                    estimated_force: estimated.as_ref().map(|e| e[start..start + len].to_vec()),
                    measured_contact: t.contact[start..start + len].to_vec(),
                    estimated_contact: est.contact[start..start + len].to_vec(),
                },
            ));
        }
    }
    let psi = kind == ModelKind::Vgrf;
    Ok(ModelReport {
        model: name.to_string(),
        kind,
        run: None,
        checkpoint: None,
        provenance: None,
        leaked_subjects: Vec::new(),
        f1: all.f1(),
        precision: all.precision(),
        recall: all.recall(),
        f1_by_category: by_cat
            .iter()
            .map(|(k, c)| (k.to_string(), c.f1()))
            .collect(),
        force_rmse_percent: psi.then(|| force_rmse_percent(&forces.0, &forces.1)),
        force_rmse_by_category: forces_by_cat
            .iter()
            .map(|(k, (e, m))| (k.to_string(), force_rmse_percent(e, m)))
            .collect(),
        cop_median_error_mm: psi.then(|| median(cop_errors)),
        f1_by_tolerance: TOLERANCES_S
            .iter()
            .copied()
            .zip(tol.iter().map(Confusion::f1))
            .collect(),
        f1_by_noise: NOISE_M
            .iter()
            .copied()
            .zip(noise.iter().map(Confusion::f1))
            .collect(),
        frames,
        traces: traces.into_iter().map(|t| t.1).collect(),
    })
}
