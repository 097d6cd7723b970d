//! The training module's unit tests: the outputs' starting point, the
//! placements and the masked loss, against hand-computed values.

use burn::tensor::{Tensor, TensorData};
use underfoot_dataset::Split;

use super::config::TrainConfig;
use super::init::output_start;
use super::trainer::loss_of;
use crate::augment::Placement;
use crate::data::{Data, ORIENTATION_CHANNELS, POSITION_CHANNELS, TakeData, VGRF_CHANNELS};
use crate::model::ModelKind;
use crate::network::VGRF_OUTPUTS;

fn take(split: Split, frames: usize, load: impl Fn(usize) -> f32) -> TakeData {
    TakeData {
        subject: "S1".into(),
        take: "walk".into(),
        activity: "walk".into(),
        split,
        insole_size: 5,
        weight_kg: 70.0,
        frames,
        positions: vec![0.0; frames * POSITION_CHANNELS],
        orientations: vec![0.0; frames * ORIENTATION_CHANNELS],
        vgrf: (0..frames * VGRF_CHANNELS).map(&load).collect(),
        contact: (0..frames)
            .map(|k| [k % 2 == 0, k % 4 == 0, true, false])
            .collect(),
        cop_mm: vec![[[f32::NAN; 2]; 2]; frames],
        measured: vec![[true; 2]; frames],
    }
}

#[test]
fn outputs_start_at_the_training_takes_optimal_constants() {
    // Cell 0 of every frame carries 0 or e - 1 BW in turn: the MSLE-optimal
    // constant is e^(1/2) - 1; every other cell a constant 0.05 BW. The test
    // take's loads must not count.
    let load = |i: usize| match (i % VGRF_CHANNELS, (i / VGRF_CHANNELS) % 2) {
        (0, 0) => 0.0,
        (0, _) => std::f32::consts::E - 1.0,
        _ => 0.05,
    };
    let data = Data {
        takes: vec![take(Split::Train, 10, load), take(Split::Test, 10, |_| 3.0)],
        validation: Vec::new(),
        origin: None,
    };
    let pre = output_start(ModelKind::Vgrf, &data);
    let softplus = |x: f32| x.exp().ln_1p();
    assert_eq!(pre.len(), VGRF_OUTPUTS);
    assert!(
        (softplus(pre[0]) - (0.5f32.exp() - 1.0)).abs() < 1e-5,
        "{}",
        pre[0]
    );
    for &p in &pre[1..] {
        assert!((softplus(p) - 0.05).abs() < 1e-6, "{p}");
    }
    // Contacts: logits of the rates 5/10, 3/10, 1 and 0 over the 10
    // training frames, the certain ones held at 0.999 and 0.001.
    let logit = |p: f64| (p / (1.0 - p)).ln() as f32;
    let pre = output_start(ModelKind::Contacts, &data);
    let want = [logit(0.5), logit(0.3), logit(0.999), logit(0.001)];
    for (p, w) in pre.iter().zip(want) {
        assert!((p - w).abs() < 1e-5, "{pre:?}");
    }
}

#[test]
fn per_frame_baselines_keep_the_local_placement() {
    let cfg = TrainConfig::default();
    assert_eq!(cfg.placement(ModelKind::Vgrf), Placement::Published);
    assert_eq!(cfg.placement(ModelKind::Contacts), Placement::Published);
    for kind in [ModelKind::LinearFeet, ModelKind::Linear, ModelKind::Mlp] {
        assert_eq!(cfg.augment_for(kind).placement, Placement::Local);
    }
}

#[test]
fn the_loss_leaves_invented_targets_out() {
    let device = crate::backend::Backend::Flex.device();
    let t = |v: Vec<f32>| Tensor::<3>::from_data(TensorData::new(v, [1, 2, 2]), &device);
    // Pre-activations 0 (softplus: ln 2 BW); the second target of frame 0
    // was invented (mask 0) and would dominate the loss if it counted.
    let loss = loss_of(
        ModelKind::Vgrf,
        t(vec![0.0; 4]),
        t(vec![0.5, 100.0, 0.5, 0.5]),
        t(vec![1.0, 0.0, 1.0, 1.0]),
    );
    let value = f64::from(loss.into_scalar::<f32>());
    let want = ((1.0 + 2f64.ln()).ln() - 1.5f64.ln()).powi(2);
    assert!((value - want).abs() < 1e-6, "{value} vs {want}");
    // BCE on logits 0 is ln 2 per counted label, whatever the others say.
    let bce = loss_of(
        ModelKind::Contacts,
        t(vec![0.0; 4]),
        t(vec![1.0, 0.0, 1.0, 0.0]),
        t(vec![1.0, 1.0, 0.0, 0.0]),
    );
    let value = f64::from(bce.into_scalar::<f32>());
    assert!((value - 2f64.ln()).abs() < 1e-6, "{value}");
}
