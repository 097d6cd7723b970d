//! Gap filling for insole channels, a separate and explicit step: the reader keeps
//! missing values missing.
//!
//! Two conventions exist: UnderPressure interpolates linearly and replicates the
//! edges; Moticon's own library repeats the previous sample. Both return the mask of
//! the rows they filled so that derived data can say which values were measured.

use super::model::Channel;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum GapFill {
    /// Linear in time between the nearest present samples; leading and trailing
    /// gaps take the nearest present value (UnderPressure's convention).
    #[default]
    Linear,
    /// The previous present sample; a leading gap takes the first present value
    /// (Moticon's library).
    Previous,
}

/// `--gap-fill`'s choices by name. Written out rather than derived: a
/// derived `ValueEnum` would add the variants' docs to the option's help,
/// which already says what each does.
#[cfg(feature = "clap")]
impl clap::ValueEnum for GapFill {
    fn value_variants<'a>() -> &'a [Self] {
        &[GapFill::Linear, GapFill::Previous]
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(match self {
            GapFill::Linear => "linear",
            GapFill::Previous => "previous",
        }))
    }
}

/// Fills one channel's gaps on the time axis `time_s`; returns the filled values
/// and the mask of rows that were filled. A channel with no present value stays
/// all NaN and all unfilled.
pub fn fill(channel: &Channel, time_s: &[f64], method: GapFill) -> (Vec<f32>, Vec<bool>) {
    fill_values(&channel.values, &channel.present, time_s, method)
}

pub fn fill_values(
    values: &[f32],
    present: &[bool],
    time_s: &[f64],
    method: GapFill,
) -> (Vec<f32>, Vec<bool>) {
    let n = values.len();
    let mut out = values.to_vec();
    let mut filled = vec![false; n];
    let Some(first) = present.iter().position(|p| *p) else {
        return (out, filled);
    };
    let mut last = first;
    for i in 0..n {
        if present[i] {
            if method == GapFill::Linear && i > last + 1 {
                let (t0, t1) = (time_s[last], time_s[i]);
                let (v0, v1) = (values[last], values[i]);
                for j in last + 1..i {
                    let a = if t1 > t0 {
                        ((time_s[j] - t0) / (t1 - t0)) as f32
                    } else {
                        0.5
                    };
                    out[j] = v0 + a * (v1 - v0);
                }
            }
            last = i;
            continue;
        }
        filled[i] = true;
        out[i] = if i < first {
            values[first]
        } else {
            // Linear fills are overwritten when the next present sample arrives;
            // trailing gaps keep this edge value.
            values[last]
        };
    }
    (out, filled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(feature = "clap")]
    #[test]
    fn the_command_line_names_each_fill_and_nothing_else() {
        use clap::ValueEnum;
        assert_eq!(GapFill::from_str("linear", false), Ok(GapFill::Linear));
        assert_eq!(GapFill::from_str("previous", false), Ok(GapFill::Previous));
        assert!(GapFill::from_str("nearest", false).is_err());
        let names: Vec<String> = GapFill::value_variants()
            .iter()
            .filter_map(|g| g.to_possible_value())
            .map(|v| v.get_name().to_string())
            .collect();
        assert_eq!(names, ["linear", "previous"]);
        // No help per value: the option's own help says what each does.
        assert!(
            GapFill::Linear
                .to_possible_value()
                .unwrap()
                .get_help()
                .is_none()
        );
    }

    #[test]
    fn linear_interpolates_in_time_and_replicates_edges() {
        let nan = f32::NAN;
        let values = [nan, 1.0, nan, nan, 4.0, nan];
        let present = [false, true, false, false, true, false];
        let time = [0.0, 0.01, 0.02, 0.03, 0.04, 0.05];
        let (v, f) = fill_values(&values, &present, &time, GapFill::Linear);
        assert_eq!(f, [true, false, true, true, false, true]);
        let want = [1.0, 1.0, 2.0, 3.0, 4.0, 4.0];
        for (a, b) in v.iter().zip(want) {
            assert!((a - b).abs() < 1e-5, "{v:?}");
        }
    }

    #[test]
    fn previous_repeats_last_value() {
        let nan = f32::NAN;
        let (v, f) = fill_values(
            &[nan, 2.0, nan, 5.0],
            &[false, true, false, true],
            &[0.0, 1.0, 2.0, 3.0],
            GapFill::Previous,
        );
        assert_eq!(v, [2.0, 2.0, 2.0, 5.0]);
        assert_eq!(f, [true, false, true, false]);
    }

    #[test]
    fn all_missing_stays_missing() {
        let (v, f) = fill_values(
            &[f32::NAN; 3],
            &[false; 3],
            &[0.0, 1.0, 2.0],
            GapFill::Linear,
        );
        assert!(v.iter().all(|x| x.is_nan()));
        assert_eq!(f, [false; 3]);
    }
}
