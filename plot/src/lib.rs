//! What every underfoot figure (the sync jumps, the dataset's statistics,
//! the evaluation report) needs from plotters: a TrueType font for its
//! labels, registered once per process as `sans-serif`, and the look its
//! charts share ([`series`]: named lines and their legend).
//!
//! plotters built without its system-font backend draws no text until a font
//! is registered; a figure without labels would be a silent defect, so
//! drawing stops with [`FontError`] instead.

#![forbid(unsafe_code)]

pub mod series;

use std::sync::OnceLock;

use plotters::style::FontStyle;
use thiserror::Error;

/// Where distributions put DejaVu Sans (Debian's fonts-dejavu-core, Arch).
pub const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// The environment variable naming a `.ttf` file to use before those.
pub const FONT_VAR: &str = "UNDERFOOT_FONT";

/// No usable TrueType font: `tried` lists the paths, in order.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
#[error(
    "the figure needs a TrueType font for its labels; none usable at {} (install fonts-dejavu-core, or set UNDERFOOT_FONT to a .ttf file)",
    tried.join(", ")
)]
pub struct FontError {
    pub tried: Vec<String>,
}

/// Registers the first usable font of `UNDERFOOT_FONT` and [`FONT_PATHS`]
/// as `sans-serif`. Only the first call looks: the font's bytes then live
/// as long as the process, and the outcome is the same for every figure.
pub fn register_font() -> Result<(), FontError> {
    static REGISTERED: OnceLock<Result<(), FontError>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| register_first(&candidates(std::env::var(FONT_VAR).ok())))
        .clone()
}

fn candidates(from_env: Option<String>) -> Vec<String> {
    from_env
        .into_iter()
        .chain(FONT_PATHS.iter().map(|s| s.to_string()))
        .collect()
}

fn register_first(paths: &[String]) -> Result<(), FontError> {
    for path in paths {
        if let Ok(bytes) = std::fs::read(path) {
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                return Ok(());
            }
        }
    }
    Err(FontError {
        tried: paths.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_environments_font_is_tried_first() {
        let c = candidates(Some("/x/my.ttf".into()));
        assert_eq!(c[0], "/x/my.ttf");
        assert_eq!(&c[1..], FONT_PATHS.map(String::from));
        assert_eq!(candidates(None), FONT_PATHS.map(String::from));
    }

    #[test]
    fn no_usable_font_names_every_path_tried() {
        let dir = tempfile::tempdir().unwrap();
        let not_a_font = dir.path().join("empty.ttf");
        std::fs::write(&not_a_font, b"not a font").unwrap();
        let paths = vec![
            dir.path().join("missing.ttf").display().to_string(),
            not_a_font.display().to_string(),
        ];
        let e = register_first(&paths).unwrap_err();
        assert_eq!(e.tried, paths);
        let text = e.to_string();
        assert!(text.contains("missing.ttf, "), "{text}");
        assert!(
            text.contains("empty.ttf (install fonts-dejavu-core"),
            "{text}"
        );
    }
}
