//! JSON values that keep each number as it was written: `json!` and
//! `serde_json::to_value` widen an f32 to the nearest f64 (a height of 1.78
//! becomes 1.7799999713897705); serialised to text first, an f32 keeps its
//! shortest decimal. The cleanup's provenance and the footskate summary hold
//! f32 settings and heights this way.

use serde::Serialize;
use serde_json::Value;

/// `v` as a JSON value, f32 numbers as their shortest decimal.
pub fn json<T: Serialize + ?Sized>(v: &T) -> Value {
    serde_json::to_string(v)
        .and_then(|text| serde_json::from_str(&text))
        // Our values serialise (no map has non-string keys); NaN is null
        // either way.
        .unwrap_or(Value::Null)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_f32_keeps_the_value_that_was_written() {
        assert_eq!(json(&1.78f32).to_string(), "1.78");
        assert_eq!(serde_json::json!(1.78f32).to_string(), "1.7799999713897705");
        assert_eq!(json(&[0.1f32, -2.5]).to_string(), "[0.1,-2.5]");
        assert_eq!(json(&f32::NAN), Value::Null);
        assert_eq!(json(&0.1f64).to_string(), "0.1");
    }
}
