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
