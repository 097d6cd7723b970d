//! Ψ has the published checkpoint's layout and gives the same outputs on both
//! CPU backends.

use burn::module::Module;
use burn::tensor::{Tensor, TensorData};
use underfoot_models::network::{CONTACT_OUTPUTS, INPUT_CHANNELS, VGRF_OUTPUTS};
use underfoot_models::{Backend, ConvNet};

#[test]
fn psi_has_the_published_parameter_count() {
    let device = Backend::Flex.device();
    // 61,952 + 114,816 + 229,632 + 459,008 (convolutions) + 2 x 65,792 + 8,192.
    assert_eq!(ConvNet::new(VGRF_OUTPUTS, &device).num_params(), 1_005_184);
    assert_eq!(
        ConvNet::new(CONTACT_OUTPUTS, &device).num_params(),
        1_005_184 - 28 * 256
    );
}

#[test]
fn both_backends_give_the_same_outputs_on_any_length() {
    let flex = Backend::Flex.device();
    let nd = Backend::Ndarray.device();
    let model = ConvNet::new(VGRF_OUTPUTS, &flex);
    let record = model.clone().into_record();
    let on_nd = ConvNet::new(VGRF_OUTPUTS, &nd).load_record(record);
    for frames in [1usize, 5, 240] {
        let values: Vec<f32> = (0..2 * frames * INPUT_CHANNELS)
            .map(|i| ((i as f32) * 0.37).sin() * 0.8 + 0.5)
            .collect();
        let data = TensorData::new(values, [2, frames, INPUT_CHANNELS]);
        let a = model.vgrf(Tensor::<3>::from_data(data.clone(), &flex));
        let b = on_nd.vgrf(Tensor::<3>::from_data(data, &nd));
        assert_eq!(a.dims(), [2, frames, VGRF_OUTPUTS]);
        let a: Vec<f32> = a.into_data().try_to_vec::<f32>().unwrap();
        let b: Vec<f32> = b.into_data().try_to_vec::<f32>().unwrap();
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs() / (1.0 + y.abs()))
            .fold(0.0f32, f32::max);
        // Summation order differs between the backends' kernels.
        assert!(worst < 1e-5, "frames {frames}: relative difference {worst}");
        assert!(a.iter().all(|v| *v >= 0.0 && v.is_finite()));
    }
}

#[test]
fn started_outputs_average_their_targets() {
    let device = Backend::Flex.device();
    let (rows, frames) = (3, 60);
    let values: Vec<f32> = (0..rows * frames * INPUT_CHANNELS)
        .map(|i| ((i as f32) * 0.113).sin() * 0.6 + 0.4)
        .collect();
    let x = || {
        Tensor::<3>::from_data(
            TensorData::new(values.clone(), [rows, frames, INPUT_CHANNELS]),
            &device,
        )
    };
    // softplus⁻¹ of loads between 0.01 and 0.08 body weights.
    let target: Vec<f32> = (0..VGRF_OUTPUTS)
        .map(|o| {
            let load = 0.01 + 0.07 * o as f64 / (VGRF_OUTPUTS - 1) as f64;
            load.exp_m1().ln() as f32
        })
        .collect();
    let net = ConvNet::new(VGRF_OUTPUTS, &device).start_outputs_at(x(), None, &target);
    let raw: Vec<f32> = net
        .forward_raw(x())
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    for (o, &t) in target.iter().enumerate() {
        let mean = raw.iter().skip(o).step_by(VGRF_OUTPUTS).sum::<f32>() / (rows * frames) as f32;
        // Exact up to f32 sums over 180 frames x 256 units.
        assert!(
            (mean - t).abs() < 1e-3,
            "output {o}: mean {mean}, target {t}"
        );
    }
    // The outputs still depend on the input: the start moves their mean only.
    let spread = raw
        .iter()
        .copied()
        .step_by(VGRF_OUTPUTS)
        .fold(f32::NAN, f32::max)
        - raw
            .iter()
            .copied()
            .step_by(VGRF_OUTPUTS)
            .fold(f32::NAN, f32::min);
    assert!(spread > 1e-3, "spread {spread}");
}
