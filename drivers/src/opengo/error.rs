use thiserror::Error;

/// An OpenGo text read error: the file, the 1-based line and what was wrong.
#[derive(Debug, Error)]
#[error("{file}: line {line}: {kind}")]
pub struct OpenGoError {
    pub file: String,
    pub line: usize,
    pub kind: OpenGoErrorKind,
}

#[derive(Debug, Error)]
pub enum OpenGoErrorKind {
    #[error("I/O error: {0}")]
    Io(#[from] std::io::Error),
    #[error("no column header line (`# time<TAB>...`) before the data")]
    NoColumnHeader,
    #[error("the first column is `{0}`, expected `time`")]
    NoTimeColumn(String),
    #[error(
        "column {column} `{name}`: unknown unit `[{unit}]` for {quantity}, expected {expected}"
    )]
    UnknownUnit {
        column: usize,
        name: String,
        unit: String,
        quantity: &'static str,
        expected: &'static str,
    },
    #[error("column {column} `{name}` appears twice")]
    DuplicateColumn { column: usize, name: String },
    #[error("{found} fields, expected {expected} (one per column of the header)")]
    FieldCount { found: usize, expected: usize },
    #[error("column {column} `{name}`: `{value}` is not a number")]
    NotNumber {
        column: usize,
        name: String,
        value: String,
    },
    #[error("empty time field")]
    MissingTime,
    #[error("header `{key}`: expected {expected}, found `{value}`")]
    Header {
        key: String,
        expected: &'static str,
        value: String,
    },
    #[error("not UTF-8 text")]
    NotUtf8,
    #[error("no column `{side} {column}`: {why}")]
    MissingColumn {
        side: crate::body::Side,
        column: String,
        why: &'static str,
    },
}
