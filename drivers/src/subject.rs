//! Subject metadata: who wore the suit and the insoles.

use std::fmt;

use thiserror::Error;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Sex {
    Female,
    Male,
}

impl Sex {
    /// One-letter code as in UnderPressure's `subjects.csv` ("F", "M").
    pub fn code(self) -> &'static str {
        match self {
            Sex::Female => "F",
            Sex::Male => "M",
        }
    }

    pub fn from_code(code: &str) -> Option<Sex> {
        match code.trim() {
            "F" | "f" => Some(Sex::Female),
            "M" | "m" => Some(Sex::Male),
            _ => None,
        }
    }
}

impl fmt::Display for Sex {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.code())
    }
}

/// As its code, `"F"` or `"M"` (the dataset's take metadata).
#[cfg(feature = "serde")]
impl serde::Serialize for Sex {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.code())
    }
}

#[cfg(feature = "serde")]
impl<'de> serde::Deserialize<'de> for Sex {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Sex, D::Error> {
        let code = String::deserialize(d)?;
        Sex::from_code(&code).ok_or_else(|| {
            serde::de::Error::invalid_value(serde::de::Unexpected::Str(&code), &"\"F\" or \"M\"")
        })
    }
}

/// A subject of a capture session.
///
/// Sex, age and arm span are descriptive metadata that no stage computes
/// with, so they may be unknown (`None`: an empty cell of `subjects.csv`, a
/// session config that left them out); weight, height, shoe length and insole
/// size are required (the vGRF divides by the weight, the cell areas follow
/// the insole size). With `serde` it is the dataset's take metadata's
/// `subject`: the fields by these names, an unknown one `null`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Subject {
    /// Identifier, e.g. "S1".
    pub id: String,
    pub sex: Option<Sex>,
    pub age_years: Option<u32>,
    pub height_cm: f32,
    pub shoe_length_cm: f32,
    pub arm_span_cm: Option<f32>,
    /// Weight with the full equipment on, kg: the vGRF normalisation.
    pub weight_kg: f32,
    /// Moticon insole size (1..=8 for OpenGo).
    pub insole_size: u8,
}

#[derive(Debug, Error, PartialEq)]
pub enum SubjectError {
    #[error("subject {id}: {field} must be a positive finite number, got {value}")]
    NotPositive {
        id: String,
        field: &'static str,
        value: f32,
    },
    #[error("subject {id}: insole size {size} is outside the OpenGo range 1..=8")]
    InsoleSize { id: String, size: u8 },
    #[error("subject id is empty")]
    EmptyId,
}

impl Subject {
    /// Checks the physical plausibility that later stages rely on (a weight of zero
    /// would make every vGRF infinite).
    pub fn validate(&self) -> Result<(), SubjectError> {
        if self.id.trim().is_empty() {
            return Err(SubjectError::EmptyId);
        }
        for (field, value) in [
            ("height_cm", Some(self.height_cm)),
            ("shoe_length_cm", Some(self.shoe_length_cm)),
            ("arm_span_cm", self.arm_span_cm),
            ("weight_kg", Some(self.weight_kg)),
        ] {
            // An unknown arm span is allowed; a known one must be plausible.
            let Some(value) = value else { continue };
            if !(value.is_finite() && value > 0.0) {
                return Err(SubjectError::NotPositive {
                    id: self.id.clone(),
                    field,
                    value,
                });
            }
        }
        if !(1..=8).contains(&self.insole_size) {
            return Err(SubjectError::InsoleSize {
                id: self.id.clone(),
                size: self.insole_size,
            });
        }
        Ok(())
    }

    /// The optional fields that are unknown, by their names in the session
    /// config and the dataset (`sex`, `age_years`, `arm_span_cm`), so that a
    /// warning can name what is missing.
    pub fn missing_fields(&self) -> Vec<&'static str> {
        [
            ("sex", self.sex.is_none()),
            ("age_years", self.age_years.is_none()),
            ("arm_span_cm", self.arm_span_cm.is_none()),
        ]
        .into_iter()
        .filter_map(|(name, missing)| missing.then_some(name))
        .collect()
    }
}

#[cfg(all(test, feature = "serde"))]
mod tests {
    use super::*;

    fn s1() -> Subject {
        Subject {
            id: "S1".into(),
            sex: Some(Sex::Female),
            age_years: None,
            height_cm: 178.0,
            shoe_length_cm: 27.5,
            arm_span_cm: None,
            weight_kg: 72.5,
            insole_size: 7,
        }
    }

    /// The take metadata's `subject`: the fields in order, the sex as its
    /// code, an unknown field `null`; read back equal.
    #[test]
    fn a_subject_is_written_as_the_take_metadata_holds_it() {
        let text = serde_json::to_string(&s1()).unwrap();
        assert_eq!(
            text,
            r#"{"id":"S1","sex":"F","age_years":null,"height_cm":178.0,"shoe_length_cm":27.5,"arm_span_cm":null,"weight_kg":72.5,"insole_size":7}"#
        );
        assert_eq!(serde_json::from_str::<Subject>(&text).unwrap(), s1());
    }

    #[test]
    fn a_sex_other_than_f_or_m_is_refused() {
        let text = r#"{"id":"S1","sex":"X","age_years":null,"height_cm":178.0,"shoe_length_cm":27.5,"arm_span_cm":null,"weight_kg":72.5,"insole_size":7}"#;
        let e = serde_json::from_str::<Subject>(text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"X\"") && e.contains("\"F\" or \"M\""), "{e}");
    }
}
