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
    let net = ConvNet::new(VGRF_OUTPUTS, &device)
        .start_outputs_at(x(), None, &target)
        .unwrap();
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

/// Mean and standard deviation of a tensor's values.
fn moments<const D: usize>(t: Tensor<D>) -> (f64, f64, f64) {
    let v: Vec<f32> = t.into_data().try_to_vec::<f32>().unwrap();
    let n = v.len() as f64;
    let mean = v.iter().map(|x| f64::from(*x)).sum::<f64>() / n;
    let var = v
        .iter()
        .map(|x| (f64::from(*x) - mean).powi(2))
        .sum::<f64>()
        / n;
    let max = v.iter().map(|x| f64::from(x.abs())).fold(0.0, f64::max);
    (mean, var.sqrt(), max)
}

#[test]
fn the_published_initialisation_is_xavier_normal_with_relu_gain() {
    use underfoot_models::Init;
    let device = Backend::Flex.device();
    let net = ConvNet::with_init(VGRF_OUTPUTS, Init::Published, &device);
    // Xavier normal, gain √2: std = √2 · sqrt(2 / (fan_in + fan_out)), with a
    // convolution's fans counting the 7 taps; biases zero.
    let expect = |fan_in: f64, fan_out: f64| 2f64.sqrt() * (2.0 / (fan_in + fan_out)).sqrt();
    let convs = [
        (&net.conv1, 69.0, 128.0),
        (&net.conv2, 128.0, 128.0),
        (&net.conv3, 128.0, 256.0),
        (&net.conv4, 256.0, 256.0),
    ];
    for (conv, cin, cout) in convs {
        let (mean, std, _) = moments(conv.weight.val());
        let want = expect(7.0 * cin, 7.0 * cout);
        assert!(
            (std - want).abs() < 0.03 * want,
            "conv {cin}->{cout}: {std} vs {want}"
        );
        assert!(mean.abs() < 0.05 * want, "{mean}");
        let (_, _, bias) = moments(conv.bias.as_ref().unwrap().val());
        assert_eq!(bias, 0.0);
    }
    for fc in [&net.fc1, &net.fc2] {
        let (_, std, _) = moments(fc.weight.val());
        let want = expect(256.0, 256.0);
        assert!((std - want).abs() < 0.03 * want, "fc: {std} vs {want}");
        assert_eq!(moments(fc.bias.as_ref().unwrap().val()).2, 0.0);
    }
    // The head keeps PyTorch's default, uniform within ±1/√256: std 1/(16√3).
    let (_, std, max) = moments(net.head.weight.val());
    assert!(max <= 1.0 / 16.0 + 1e-6, "{max}");
    assert!(
        (std - 1.0 / (16.0 * 3f64.sqrt())).abs() < 0.05 / 16.0,
        "{std}"
    );
}

#[test]
fn chunked_estimates_of_raw_inputs_equal_one_pass() {
    use underfoot_models::model::{Network, Trained};
    use underfoot_models::{ContactParams, InputConvention};
    let device = Backend::Flex.device();
    let net = ConvNet::new(VGRF_OUTPUTS, &device);
    let frames = 1000;
    // Global positions far from the origin, moving: a centring would show.
    let positions: Vec<f32> = (0..frames * INPUT_CHANNELS)
        .map(|i| {
            let (k, c) = (i / INPUT_CHANNELS, i % INPUT_CHANNELS);
            ((i as f32) * 0.37).sin() * 0.3
                + if c % 3 == 0 {
                    4.0 + 0.01 * k as f32
                } else {
                    -2.0
                }
        })
        .collect();
    let x = Tensor::<3>::from_data(
        TensorData::new(positions.clone(), [1, frames, INPUT_CHANNELS]),
        &device,
    );
    let one: Vec<f32> = net.vgrf(x).into_data().try_to_vec::<f32>().unwrap();
    let model = Trained::Network(
        underfoot_models::model::ModelKind::Vgrf,
        Network::Conv(net),
        InputConvention::Raw,
    );
    let est = model
        .estimate(&positions, frames, &ContactParams::default(), &device)
        .unwrap();
    let chunked = est.vgrf.unwrap();
    let worst = chunked
        .iter()
        .zip(&one)
        .map(|(a, b)| (a - b).abs() / (1.0 + b.abs()))
        .fold(0.0f32, f32::max);
    // 240-frame chunks with ±12 frames of context: one pass's values.
    assert!(worst < 1e-5, "chunked against one pass: {worst}");
}
