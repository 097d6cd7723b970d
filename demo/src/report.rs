//! The demo's additions to the evaluation's `report.md` (the sync of every
//! take, the live take, the cleanup, the configuration) and `cleanup.json`.

use std::path::Path;

use crate::DemoError;
use crate::config::DemoConfig;
use crate::stages::{Built, Cleaned, Recorded};

/// Appends the demo's sections to `report_md` (the evaluation's) and
/// writes `cleanup.json` beside it; `seconds` is the whole demo's time.
pub fn finish(
    report_md: &Path,
    cfg: &DemoConfig,
    raw: &Path,
    built: &Built,
    live: Option<&Recorded>,
    cleaned: Option<&Cleaned>,
    seconds: f64,
) -> Result<(), DemoError> {
    let io = |source| DemoError::Report {
        path: report_md.to_path_buf(),
        source,
    };
    let mut md = std::fs::read_to_string(report_md).map_err(io)?;
    md.push_str(&crate::sync_table::sync_section(
        raw,
        &built.dataset,
        &built.reports,
    )?);
    if let Some(live) = live {
        md.push_str(&crate::live::section(&live.take));
    }
    if let Some(c) = cleaned {
        md.push_str(&crate::cleanup::section(&c.cleanup, &cfg.cleanup));
        let path = report_md.with_file_name("cleanup.json");
        let json = serde_json::to_string_pretty(&c.cleanup).map_err(|source| DemoError::Json {
            path: path.clone(),
            source,
        })?;
        std::fs::write(&path, json).map_err(|source| DemoError::Report { path, source })?;
    }
    md.push_str(&configuration_section(cfg, seconds));
    std::fs::write(report_md, md).map_err(io)
}

/// The configuration's text as read, and the demo's time.
fn configuration_section(cfg: &DemoConfig, seconds: f64) -> String {
    format!(
        "\n## Configuration\n\n```toml\n{}{}```\n\nThe whole demo took {seconds:.0} s.\n",
        cfg.text,
        if cfg.text.ends_with('\n') { "" } else { "\n" },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_configuration_section_quotes_the_text_as_read() {
        let cfg = DemoConfig::parse("[live]\nenabled = false", "d.toml").unwrap();
        assert_eq!(
            configuration_section(&cfg, 61.4),
            "\n## Configuration\n\n```toml\n[live]\nenabled = false\n```\n\nThe whole demo took 61 s.\n"
        );
        let defaults = DemoConfig::defaults().unwrap();
        let s = configuration_section(&defaults, 1.0);
        assert!(s.contains(crate::DEFAULT_CONFIG), "{s}");
        assert!(s.contains("\n```\n\nThe whole demo took 1 s."), "{s}");
    }
}
