//! Ψ on a position tensor with gradients flowing to the positions: the same
//! function `Trained::estimate` computes (softplus of the network's output;
//! centred networks see each 240-frame chunk, with its context, centred on the
//! chunk's first pelvis position), as tensor operations.

use burn::tensor::Tensor;

use crate::model::CHUNK_FRAMES;
use crate::network::{ConvNet, InputConvention, RECEPTIVE_HALF, softplus};
use underfoot_drivers::body::SEGMENT_COUNT;

/// vGRFs `[1, frames, 32]` (body weights) of positions `[1, frames, 69]`.
pub fn psi_vgrf(net: &ConvNet, positions: Tensor<3>, input: InputConvention) -> Tensor<3> {
    match input {
        // One pass: what the chunked inference gives, to float rounding.
        InputConvention::Raw => softplus(net.forward_raw(positions)),
        InputConvention::Centred => {
            let [_, frames, _] = positions.dims();
            let mut parts = Vec::new();
            let mut start = 0;
            while start < frames {
                let end = (start + CHUNK_FRAMES).min(frames);
                let a = start.saturating_sub(RECEPTIVE_HALF);
                let b = (end + RECEPTIVE_HALF).min(frames);
                let x = positions.clone().narrow(1, a, b - a);
                let first = x.clone().narrow(1, 0, 1).narrow(2, 0, 2);
                let shift = Tensor::cat(
                    vec![
                        first,
                        x.clone().narrow(2, 0, 1).zeros_like().narrow(1, 0, 1),
                    ],
                    2,
                );
                let shift = Tensor::cat(vec![shift; SEGMENT_COUNT], 2);
                let v = softplus(net.forward_raw(x - shift));
                parts.push(v.narrow(1, start - a, end - start));
                start = end;
            }
            Tensor::cat(parts, 1)
        }
    }
}
