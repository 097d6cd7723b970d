//! Smooth one-dimensional curves of time: monotone cubic interpolation through
//! keyframes, cubic Hermite pieces and easing, with their derivatives.

/// Monotone piecewise-cubic interpolation (Fritsch–Carlson) through keyframes
/// `(t, y)`; constant before the first and after the last. Monotone data gives a
/// monotone curve and a local extremum gets a zero slope, so progress never runs
/// backwards and alternating sway keyframes give a smooth oscillation.
#[derive(Clone, Debug, Default)]
pub struct Curve {
    t: Vec<f64>,
    y: Vec<f64>,
    slope: Vec<f64>,
}

impl Curve {
    /// Keyframes must be in increasing time; equal times keep the last value.
    pub fn new(mut keys: Vec<(f64, f64)>) -> Curve {
        keys.dedup_by(|b, a| {
            if (b.0 - a.0).abs() < 1e-9 {
                a.1 = b.1;
                true
            } else {
                false
            }
        });
        let t: Vec<f64> = keys.iter().map(|k| k.0).collect();
        let y: Vec<f64> = keys.iter().map(|k| k.1).collect();
        let n = t.len();
        let mut slope = vec![0.0; n];
        if n >= 2 {
            let d: Vec<f64> = (0..n - 1)
                .map(|i| (y[i + 1] - y[i]) / (t[i + 1] - t[i]))
                .collect();
            for i in 1..n - 1 {
                if d[i - 1] * d[i] > 0.0 {
                    // Weighted harmonic mean (Fritsch–Butland): monotone and smooth.
                    let h0 = t[i] - t[i - 1];
                    let h1 = t[i + 1] - t[i];
                    let w0 = 2.0 * h1 + h0;
                    let w1 = h1 + 2.0 * h0;
                    slope[i] = (w0 + w1) / (w0 / d[i - 1] + w1 / d[i]);
                }
            }
        }
        Curve { t, y, slope }
    }

    pub fn constant(y: f64) -> Curve {
        Curve::new(vec![(0.0, y)])
    }

    /// Value, first and second derivative at `t`.
    pub fn eval3(&self, t: f64) -> (f64, f64, f64) {
        let n = self.t.len();
        if n == 0 {
            return (0.0, 0.0, 0.0);
        }
        if t <= self.t[0] {
            return (self.y[0], 0.0, 0.0);
        }
        if t >= self.t[n - 1] {
            return (self.y[n - 1], 0.0, 0.0);
        }
        let i = self.t.partition_point(|&k| k <= t) - 1;
        hermite3(
            self.t[i],
            self.t[i + 1],
            self.y[i],
            self.slope[i],
            self.y[i + 1],
            self.slope[i + 1],
            t,
        )
    }

    pub fn at(&self, t: f64) -> f64 {
        self.eval3(t).0
    }

    pub fn last_time(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }
}

/// Cubic Hermite between `(t0, y0, v0)` and `(t1, y1, v1)`: value, first and second
/// derivative at `t`.
pub fn hermite3(t0: f64, t1: f64, y0: f64, v0: f64, y1: f64, v1: f64, t: f64) -> (f64, f64, f64) {
    let h = t1 - t0;
    let s = ((t - t0) / h).clamp(0.0, 1.0);
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let value = h00 * y0 + h10 * h * v0 + h01 * y1 + h11 * h * v1;
    let d00 = 6.0 * s2 - 6.0 * s;
    let d10 = 3.0 * s2 - 4.0 * s + 1.0;
    let d01 = -6.0 * s2 + 6.0 * s;
    let d11 = 3.0 * s2 - 2.0 * s;
    let first = (d00 * y0 + d01 * y1) / h + d10 * v0 + d11 * v1;
    let e00 = 12.0 * s - 6.0;
    let e10 = 6.0 * s - 4.0;
    let e01 = -12.0 * s + 6.0;
    let e11 = 6.0 * s - 2.0;
    let second = (e00 * y0 + e01 * y1) / (h * h) + (e10 * v0 + e11 * v1) / h;
    (value, first, second)
}

/// 0 below `a`, 1 above `b`, C1 smooth in between.
pub fn smoothstep(a: f64, b: f64, x: f64) -> f64 {
    if b <= a {
        return if x < a { 0.0 } else { 1.0 };
    }
    let s = ((x - a) / (b - a)).clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotone_keys_give_monotone_curve_with_exact_knots() {
        let c = Curve::new(vec![(0.0, 0.0), (1.0, 0.1), (2.0, 3.0), (3.0, 3.05)]);
        let mut last = -1.0;
        for i in 0..=300 {
            let v = c.at(i as f64 / 100.0);
            assert!(v >= last - 1e-12, "not monotone at {i}");
            last = v;
        }
        assert_eq!(c.at(2.0), 3.0);
        assert_eq!(c.at(-5.0), 0.0);
        assert_eq!(c.at(9.0), 3.05);
    }

    #[test]
    fn hermite_derivatives_match_finite_differences() {
        let f = |t| hermite3(0.2, 0.9, 1.0, -2.0, 0.3, 4.0, t);
        let h = 1e-5;
        for t in [0.25, 0.5, 0.8] {
            let (_, d1, d2) = f(t);
            let fd1 = (f(t + h).0 - f(t - h).0) / (2.0 * h);
            let fd2 = (f(t + h).0 - 2.0 * f(t).0 + f(t - h).0) / (h * h);
            assert!((d1 - fd1).abs() < 1e-6 && (d2 - fd2).abs() < 1e-3);
        }
    }
}
