//! The command line's seconds: the benches' options read them, and the
//! program's other commands read them through the same parser.

/// A finite, non-negative number of seconds. Its arguments take
/// `allow_negative_numbers`, so that `-5` reaches this parser and is told it is
/// negative rather than taken for an unknown option.
pub fn parse(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: expected a number of seconds"))?;
    if v < 0.0 {
        return Err(format!("`{s}`: a number of seconds cannot be negative"));
    }
    if !v.is_finite() {
        return Err(format!("`{s}`: expected a finite number of seconds"));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_and_non_finite_seconds_are_refused_by_name() {
        assert_eq!(parse("2.5"), Ok(2.5));
        assert_eq!(parse(" 0 "), Ok(0.0));
        assert_eq!(
            parse("-5"),
            Err("`-5`: a number of seconds cannot be negative".into())
        );
        assert_eq!(
            parse("inf"),
            Err("`inf`: expected a finite number of seconds".into())
        );
        assert!(parse("NaN").unwrap_err().contains("finite"));
        assert_eq!(
            parse("ten"),
            Err("`ten`: expected a number of seconds".into())
        );
    }
}
