//! Argument values clap's own parsers do not read: seconds and durations,
//! never negative.

use std::time::Duration;

/// A finite, non-negative number of seconds (the benches' options' parser:
/// one definition for every command).
pub use underfoot_bench::seconds::parse as seconds;

/// `60s`, `2m`, `1.5m`, `500ms`, `1h` or plain seconds.
pub fn duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let (num, unit) = match s.find(|c: char| c.is_ascii_alphabetic()) {
        Some(i) => s.split_at(i),
        None => (s, "s"),
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: expected a duration such as 60s, 2m or 90"))?;
    if v < 0.0 {
        return Err(format!("`{s}`: a duration cannot be negative"));
    }
    let scale = match unit {
        "ms" => 1e-3,
        "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        other => return Err(format!("`{s}`: unknown unit `{other}` (ms, s, m, h)")),
    };
    Duration::try_from_secs_f64(v * scale).map_err(|e| format!("`{s}`: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_in_the_units_an_operator_types() {
        assert_eq!(duration("60s").unwrap(), Duration::from_secs(60));
        assert_eq!(duration("2m").unwrap(), Duration::from_secs(120));
        assert_eq!(duration("90").unwrap(), Duration::from_secs(90));
        assert_eq!(duration("500ms").unwrap(), Duration::from_millis(500));
        assert!(duration("abc").is_err());
        assert!(duration("3 parsecs").is_err());
        assert_eq!(
            duration("-5s").unwrap_err(),
            "`-5s`: a duration cannot be negative"
        );
    }
}
