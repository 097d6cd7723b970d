//! Contact ranges, their targets and their weights: what the contact term of
//! the cleanup pulls each contact point towards.

use glam::Vec3;

/// A run of consecutive contact frames of one location, `[start, stop)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ContactRange {
    /// Label (left heel, left toe, right heel, right toe).
    pub location: usize,
    pub start: usize,
    pub stop: usize,
}

impl ContactRange {
    pub fn len(&self) -> usize {
        self.stop - self.start
    }

    pub fn is_empty(&self) -> bool {
        self.stop == self.start
    }

    /// The frame whose position becomes the target: the published
    /// `(start + stop) // 2`.
    pub fn middle(&self) -> usize {
        (self.start + self.stop) / 2
    }
}

/// Every contact range of every location, location by location, in time order.
pub fn contact_ranges(contacts: &[[bool; 4]]) -> Vec<ContactRange> {
    let mut out = Vec::new();
    for location in 0..4 {
        let mut start = None;
        for (t, c) in contacts.iter().enumerate() {
            match (c[location], start) {
                (true, None) => start = Some(t),
                (false, Some(s)) => {
                    out.push(ContactRange {
                        location,
                        start: s,
                        stop: t,
                    });
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(s) = start {
            out.push(ContactRange {
                location,
                start: s,
                stop: contacts.len(),
            });
        }
    }
    out
}

/// The published smooth step on [0, 1]: 2x² below one half, 1 - 2(1 - x)²
/// above (`sigmoid_like` of degree 2).
fn smooth_step(x: f64) -> f64 {
    if x > 0.5 {
        1.0 - 2.0 * (1.0 - x).powi(2)
    } else {
        2.0 * x * x
    }
}

/// The weight of each frame of a contact range of `length` frames with a
/// `margin`: a rectangle whose first and last `margin` frames ramp up and
/// down along the smooth step sampled at k / (margin - 1), as the published
/// `weights`. A range shorter than two margins takes the first half of the
/// ramp up and the last half (rounded up) of the ramp down, as published, so
/// a one-frame range weighs 0. Margins 0 and 1 give a plain rectangle (the
/// published code divides by zero at margin 1).
pub fn range_weights(length: usize, margin: usize) -> Vec<f64> {
    if margin <= 1 {
        return vec![1.0; length];
    }
    let up: Vec<f64> = (0..margin)
        .map(|k| smooth_step(k as f64 / (margin - 1) as f64))
        .collect();
    let down: Vec<f64> = up.iter().map(|w| 1.0 - w).collect();
    if length >= 2 * margin {
        let mut w = up;
        w.extend(std::iter::repeat_n(1.0, length - 2 * margin));
        w.extend(down);
        w
    } else {
        let head = length / 2;
        let tail = length - head;
        up[..head]
            .iter()
            .chain(&down[margin - tail..])
            .copied()
            .collect()
    }
}

/// The contact term's dense form: per frame and location, the weight divided
/// by its range's length (the published term is a sum over ranges of
/// per-range means) and the target (x, y of the point at the range's middle
/// frame, z = 0); zero weight outside contact.
pub struct ContactTargets {
    /// frames x 4.
    pub weights: Vec<f32>,
    /// frames x 4 x 3, metres.
    pub targets: Vec<f32>,
    pub ranges: Vec<ContactRange>,
}

/// Targets of `ranges` from the initial contact points (frames x 4, metres).
pub fn contact_targets(
    ranges: Vec<ContactRange>,
    points: &[[Vec3; 4]],
    margin: usize,
) -> ContactTargets {
    let frames = points.len();
    let mut weights = vec![0.0f32; frames * 4];
    let mut targets = vec![0.0f32; frames * 12];
    for r in &ranges {
        let p = points[r.middle()][r.location];
        let w = range_weights(r.len(), margin);
        for (k, t) in (r.start..r.stop).enumerate() {
            weights[t * 4 + r.location] = (w[k] / r.len() as f64) as f32;
            targets[(t * 4 + r.location) * 3..][..3].copy_from_slice(&[p.x, p.y, 0.0]);
        }
    }
    ContactTargets {
        weights,
        targets,
        ranges,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_half_open_runs_per_location() {
        let c = [
            [true, false, false, false],
            [true, false, true, false],
            [false, false, true, false],
            [true, false, true, false],
        ];
        assert_eq!(
            contact_ranges(&c),
            vec![
                ContactRange {
                    location: 0,
                    start: 0,
                    stop: 2
                },
                ContactRange {
                    location: 0,
                    start: 3,
                    stop: 4
                },
                ContactRange {
                    location: 2,
                    start: 1,
                    stop: 4
                },
            ]
        );
    }

    #[test]
    fn weights_are_the_published_window() {
        // Margin 5: the step at 0, 1/4, 1/2, 3/4, 1 is 0, 0.125, 0.5, 0.875, 1.
        // The ramp down is 1 - step: 1, 0.875, 0.5, 0.125, 0; 12 - 2 x 5 = 2 ones between.
        assert_eq!(
            range_weights(12, 5),
            vec![
                0.0, 0.125, 0.5, 0.875, 1.0, 1.0, 1.0, 1.0, 0.875, 0.5, 0.125, 0.0
            ]
        );
        // Short ranges: 7 frames take up[..3] and the last 4 of the ramp down.
        assert_eq!(
            range_weights(7, 5),
            vec![0.0, 0.125, 0.5, 0.875, 0.5, 0.125, 0.0]
        );
        assert_eq!(range_weights(1, 5), vec![0.0]);
        assert_eq!(range_weights(4, 0), vec![1.0; 4]);
    }
}
