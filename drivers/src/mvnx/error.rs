use std::fmt;

use thiserror::Error;

/// An MVNX read error: the file, the byte offset where it was seen and what was wrong.
#[derive(Debug, Error)]
#[error("{file}: byte {offset}: {kind}")]
pub struct MvnxError {
    pub file: String,
    pub offset: u64,
    pub kind: MvnxErrorKind,
}

#[derive(Debug, Error)]
pub enum MvnxErrorKind {
    #[error("I/O error: {0}")]
    Io(#[from] std::io::Error),
    #[error("malformed XML: {0}")]
    Xml(String),
    #[error("the file ends inside <{0}>: truncated?")]
    Truncated(String),
    #[error("not an MVNX file: expected the root element <mvnx>, found <{0}>")]
    NotMvnx(String),
    #[error("no <frames> element: the file holds no motion")]
    NoFrames,
    #[error("<{element}> attribute `{attribute}`: expected {expected}, found `{found}`")]
    Attribute {
        element: String,
        attribute: &'static str,
        expected: &'static str,
        found: String,
    },
    #[error("<{element}>: `{token}` is not a number")]
    NotNumber { element: String, token: String },
    #[error("frame {frame}: <{element}> appears twice")]
    Duplicate { frame: i64, element: String },
    #[error("frame {frame}: <{element}> holds {found} values, expected {expected} ({what})")]
    Count {
        frame: i64,
        element: String,
        found: usize,
        expected: usize,
        what: Counted,
    },
}

/// What an element's value count is checked against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Counted {
    Segments { count: usize, width: usize },
    Sensors { count: usize, width: usize },
    Joints { count: usize, width: usize },
    ErgonomicJoints { count: usize, width: usize },
    Fixed,
    MultipleOf(usize),
}

impl fmt::Display for Counted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Counted::Segments { count, width } => write!(f, "{count} segments x {width}"),
            Counted::Sensors { count, width } => write!(f, "{count} sensors x {width}"),
            Counted::Joints { count, width } => write!(f, "{count} joints x {width}"),
            Counted::ErgonomicJoints { count, width } => {
                write!(f, "{count} ergonomic joints x {width}")
            }
            Counted::Fixed => write!(f, "fixed size"),
            Counted::MultipleOf(n) => write!(f, "a multiple of {n}"),
        }
    }
}
