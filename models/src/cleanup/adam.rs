//! Adam on flat parameter vectors, as PyTorch's defaults (betas 0.9 and
//! 0.999, eps 1e-8, bias-corrected, no weight decay): the cleanup's
//! parameters are plain arrays between iterations, not a burn module.

#[derive(Clone, Debug)]
pub struct Adam {
    learning_rate: f64,
    step: i32,
    m: Vec<f64>,
    v: Vec<f64>,
}

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPS: f64 = 1e-8;

impl Adam {
    pub fn new(len: usize, learning_rate: f64) -> Adam {
        Adam {
            learning_rate,
            step: 0,
            m: vec![0.0; len],
            v: vec![0.0; len],
        }
    }

    /// One update of `params` against `grads` (same length).
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        debug_assert_eq!(params.len(), grads.len());
        self.step += 1;
        let c1 = 1.0 - BETA1.powi(self.step);
        let c2 = 1.0 - BETA2.powi(self.step);
        for ((p, &g), (m, v)) in params
            .iter_mut()
            .zip(grads)
            .zip(self.m.iter_mut().zip(self.v.iter_mut()))
        {
            let g = f64::from(g);
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            let update = self.learning_rate * (*m / c1) / ((*v / c2).sqrt() + EPS);
            *p = (f64::from(*p) - update) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_steps_are_pytorchs() {
        // By hand: step 1, g = 0.5: m = 0.05, v = 0.00025, m̂ = 0.5, v̂ = 0.25,
        // update = lr x 0.5 / (0.5 + 1e-8) ≈ lr. Step 2, g = -1: m = 0.045 - 0.1
        // = -0.055, v = 0.00024975 + 0.001 = 0.00124975, m̂ = -0.055 / 0.19 =
        // -0.289474, v̂ = 0.00124975 / 0.001999 = 0.625188, update = lr x
        // -0.289474 / 0.790688 = -0.366102 lr.
        let mut a = Adam::new(1, 0.01);
        let mut p = [1.0f32];
        a.step(&mut p, &[0.5]);
        assert!((p[0] - 0.99).abs() < 1e-7, "{}", p[0]);
        a.step(&mut p, &[-1.0]);
        assert!((p[0] - (0.99 + 0.003_661_02)).abs() < 1e-6, "{}", p[0]);
    }
}
