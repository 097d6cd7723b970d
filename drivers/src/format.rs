//! Which of the formats underfoot reads a file holds, told from its first bytes
//! rather than its name (exports are often renamed, and `.txt` says little).

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

use thiserror::Error;

/// How many leading bytes [`sniff_file`] looks at: enough for an MVNX file's
/// XML declaration and comments before `<mvnx`.
pub const SNIFF_BYTES: usize = 4096;

/// A file format [`sniff`] recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FileFormat {
    /// Xsens MVN's XML export.
    Mvnx,
    /// Moticon OpenGo's text export (`#` header lines, then tab-separated rows).
    OpenGoText,
    /// An UnderPressure `sync.csv` (`obj,start,stop`).
    UnderPressureSync,
    /// An UnderPressure `subjects.csv` (`Id,...`).
    UnderPressureSubjects,
}

impl FileFormat {
    /// The format's name as `underfoot inspect` prints it.
    pub fn name(self) -> &'static str {
        match self {
            FileFormat::Mvnx => "mvnx",
            FileFormat::OpenGoText => "opengo-txt",
            FileFormat::UnderPressureSync => "underpressure-sync-csv",
            FileFormat::UnderPressureSubjects => "underpressure-subjects-csv",
        }
    }
}

#[derive(Debug, Error)]
pub enum SniffError {
    /// The file could not be opened or read.
    #[error(transparent)]
    Io(#[from] io::Error),
    #[error(
        "unknown format: expected MVNX (XML with <mvnx>), an OpenGo text export (`#` header lines), sync.csv or subjects.csv"
    )]
    Unknown,
}

/// The format of a file starting with `head` (its first [`SNIFF_BYTES`] or fewer),
/// or `None` if it is none of them. Invalid UTF-8 is read leniently: only ASCII
/// markers decide.
pub fn sniff(head: &[u8]) -> Option<FileFormat> {
    let head = String::from_utf8_lossy(head);
    let first = head
        .lines()
        .next()
        .unwrap_or("")
        .trim_start_matches('\u{feff}');
    if head.contains("<mvnx") {
        Some(FileFormat::Mvnx)
    } else if first.starts_with('#') {
        Some(FileFormat::OpenGoText)
    } else if first.trim() == "obj,start,stop" {
        Some(FileFormat::UnderPressureSync)
    } else if first.starts_with("Id,") {
        Some(FileFormat::UnderPressureSubjects)
    } else {
        None
    }
}

/// The format of the file at `path`, from its first [`SNIFF_BYTES`].
pub fn sniff_file(path: impl AsRef<Path>) -> Result<FileFormat, SniffError> {
    let mut head = Vec::with_capacity(SNIFF_BYTES);
    File::open(path)?
        .take(SNIFF_BYTES as u64)
        .read_to_end(&mut head)?;
    sniff(&head).ok_or(SniffError::Unknown)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn each_format_from_its_first_bytes() {
        let cases: [(&[u8], Option<FileFormat>); 12] = [
            (
                b"<?xml version=\"1.0\"?>\n<mvnx version=\"4\">",
                Some(FileFormat::Mvnx),
            ),
            // `<mvnx` anywhere in the head, after a comment line too.
            (b"<!-- x -->\n\n<mvnx>", Some(FileFormat::Mvnx)),
            // Even when the first line would say OpenGo.
            (b"# <mvnx", Some(FileFormat::Mvnx)),
            (b"# Size: 6\n# time\tleft", Some(FileFormat::OpenGoText)),
            (
                "\u{feff}# Size: 6\n".as_bytes(),
                Some(FileFormat::OpenGoText),
            ),
            (
                b"obj,start,stop\nmocap,1,2\n",
                Some(FileFormat::UnderPressureSync),
            ),
            (
                b"  obj,start,stop \r\n",
                Some(FileFormat::UnderPressureSync),
            ),
            (
                b"Id,Gender,Age\nS1,M,48\n",
                Some(FileFormat::UnderPressureSubjects),
            ),
            (b"", None),
            (b"\n# second line", None),
            (b"id,gender\n", None),
            (b"obj,start\n", None),
        ];
        for (bytes, expected) in cases {
            assert_eq!(
                sniff(bytes),
                expected,
                "{:?}",
                String::from_utf8_lossy(bytes)
            );
        }
    }

    #[test]
    fn invalid_utf8_is_read_leniently() {
        assert_eq!(sniff(b"\xff\xfe<mvnx"), Some(FileFormat::Mvnx));
        assert_eq!(sniff(b"#\xff\n"), Some(FileFormat::OpenGoText));
        assert_eq!(sniff(b"\xff\xfe\x00\x01"), None);
    }

    #[test]
    fn names_are_the_inspect_names() {
        let names = [
            FileFormat::Mvnx,
            FileFormat::OpenGoText,
            FileFormat::UnderPressureSync,
            FileFormat::UnderPressureSubjects,
        ]
        .map(FileFormat::name);
        assert_eq!(
            names,
            [
                "mvnx",
                "opengo-txt",
                "underpressure-sync-csv",
                "underpressure-subjects-csv"
            ]
        );
    }

    #[test]
    fn files_are_sniffed_from_their_head_only() {
        let dir = tempfile::tempdir().unwrap();
        // `<mvnx` past the first SNIFF_BYTES is not seen.
        let late = dir.path().join("late.xml");
        let mut text = vec![b' '; SNIFF_BYTES];
        text.extend_from_slice(b"<mvnx>");
        std::fs::write(&late, &text).unwrap();
        assert!(matches!(sniff_file(&late), Err(SniffError::Unknown)));
        text.drain(..10);
        std::fs::write(&late, &text).unwrap();
        assert_eq!(sniff_file(&late).unwrap(), FileFormat::Mvnx);

        let absent = dir.path().join("absent.mvnx");
        let e = sniff_file(&absent).unwrap_err();
        assert!(matches!(&e, SniffError::Io(io) if io.kind() == io::ErrorKind::NotFound));
        // The I/O error's own message, as `inspect` printed it before.
        assert_eq!(e.to_string(), File::open(&absent).unwrap_err().to_string());
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2 * SNIFF_BYTES)) {
            let format = sniff(&bytes);
            // A head holding `<mvnx` is always MVNX, whatever surrounds it.
            let mut marked = bytes.clone();
            marked.extend_from_slice(b"<mvnx");
            prop_assert_eq!(sniff(&marked), Some(FileFormat::Mvnx));
            if format == Some(FileFormat::Mvnx) {
                prop_assert!(bytes.windows(5).any(|w| w == b"<mvnx"));
            }
        }
    }
}
