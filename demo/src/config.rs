//! The demo's configuration (TOML): its embedded defaults are
//! [`DEFAULT_CONFIG`] (`demo/demo.toml`), and every field can be left out.

use serde::Deserialize;
use underfoot_models::train::TrainConfig;
use underfoot_sim::{Activity, SessionConfig};

use crate::DemoError;

/// The embedded defaults: `demo/demo.toml`.
pub const DEFAULT_CONFIG: &str = include_str!("../demo.toml");

/// The name [`DemoConfig::defaults`] gives the embedded text in errors.
pub const DEFAULT_CONFIG_NAME: &str = "embedded demo.toml";

/// `[session]`: the simulated cohort.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SessionSection {
    pub subjects: usize,
    /// `all` or comma-separated activity names.
    pub activities: String,
    /// Seconds of each activity per take (the sync jumps come on top).
    pub seconds: f64,
    pub seed: u64,
}

impl Default for SessionSection {
    fn default() -> Self {
        SessionSection {
            subjects: 6,
            activities: "all".into(),
            seconds: 30.0,
            seed: 2026,
        }
    }
}

/// `[split]`: subject-wise; the test subjects are never trained on.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SplitSection {
    pub test: Vec<String>,
    pub val_fraction: f64,
    pub seed: u64,
}

impl Default for SplitSection {
    fn default() -> Self {
        SplitSection {
            test: vec!["S4".into(), "S5".into(), "S6".into()],
            val_fraction: 0.1,
            seed: 0,
        }
    }
}

/// `[baselines]`: the models trained and evaluated beside Ψ.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BaselineSection {
    pub models: Vec<String>,
    pub max_seconds: f64,
    /// A step budget instead of (or as well as) the time budget.
    pub max_steps: Option<usize>,
}

impl Default for BaselineSection {
    fn default() -> Self {
        BaselineSection {
            models: vec!["thresholds".into(), "mlp".into()],
            max_seconds: 150.0,
            max_steps: None,
        }
    }
}

/// `[live]`: the take recorded live from the simulator's emitters on loopback.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiveSection {
    /// Record it (the demo's only step with real-time pace).
    pub enabled: bool,
    /// Seconds of walking (the sync jumps come on top), in real time.
    pub seconds: f64,
    /// The subject who records it (a training subject by default).
    pub subject: String,
    pub seed: u64,
}

impl Default for LiveSection {
    fn default() -> Self {
        LiveSection {
            enabled: true,
            seconds: 10.0,
            subject: "S1".into(),
            seed: 7,
        }
    }
}

/// `[eval]`: what the evaluation measures beyond the paper's tables.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalSection {
    /// Blended chunks of the footskate robustness curve (0: none).
    pub footskate_chunks: usize,
    pub footskate_seed: u64,
}

impl Default for EvalSection {
    fn default() -> Self {
        EvalSection {
            footskate_chunks: 10_000,
            footskate_seed: 0,
        }
    }
}

/// `[cleanup]`: one walk of the first test subject cleaned with Ψ.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CleanupSection {
    pub enabled: bool,
    /// The take cleaned, of the first test subject.
    pub take: String,
    /// Frames of it (from its first), at 100 Hz.
    pub frames: usize,
    /// Amplitude of the injected wobble, metres (0.7 of it sideways).
    pub wobble_m: f64,
    pub wobble_hz: f64,
    pub iterations: usize,
}

impl Default for CleanupSection {
    fn default() -> Self {
        CleanupSection {
            enabled: true,
            take: "walk_1".into(),
            frames: 500,
            wobble_m: 0.01,
            wobble_hz: 4.0,
            iterations: underfoot_models::cleanup::CleanupConfig::default().iterations,
        }
    }
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DemoConfig {
    pub session: SessionSection,
    pub live: LiveSection,
    pub split: SplitSection,
    pub psi: TrainConfig,
    pub baselines: BaselineSection,
    pub cleanup: CleanupSection,
    pub eval: EvalSection,
    /// The configuration's text as read, written into the report.
    #[serde(skip)]
    pub text: String,
    /// Where the text came from (a path, or [`DEFAULT_CONFIG_NAME`]), for errors.
    #[serde(skip)]
    pub name: String,
}

impl DemoConfig {
    /// Parses `text`; `name` (its file) is what errors name.
    pub fn parse(text: &str, name: &str) -> Result<DemoConfig, DemoError> {
        let mut cfg: DemoConfig = toml::from_str(text).map_err(|source| DemoError::Config {
            name: name.to_string(),
            source,
        })?;
        cfg.text = text.to_string();
        cfg.name = name.to_string();
        Ok(cfg)
    }

    /// The embedded defaults, [`DEFAULT_CONFIG`].
    pub fn defaults() -> Result<DemoConfig, DemoError> {
        DemoConfig::parse(DEFAULT_CONFIG, DEFAULT_CONFIG_NAME)
    }

    /// Reads and parses the file at `path`.
    pub fn read(path: &std::path::Path) -> Result<DemoConfig, DemoError> {
        let text = std::fs::read_to_string(path).map_err(|source| DemoError::ReadConfig {
            path: path.to_path_buf(),
            source,
        })?;
        DemoConfig::parse(&text, &path.display().to_string())
    }

    /// The simulator's session of `[session]` (no sync CSVs: the demo's
    /// sync table is built from the takes themselves).
    pub fn session(&self) -> Result<SessionConfig, DemoError> {
        let mut activities = Vec::new();
        for a in self.session.activities.split(',').map(str::trim) {
            if a == "all" {
                activities.extend(Activity::ALL);
            } else {
                activities.push(a.parse::<Activity>().map_err(|e| self.bad("session", e))?);
            }
        }
        if self.session.subjects == 0 {
            return Err(self.bad("session", "subjects: must be at least 1"));
        }
        let mut cfg = SessionConfig::new(
            self.session.subjects,
            activities,
            self.session.seconds,
            self.session.seed,
        );
        cfg.sync_csv = false;
        Ok(cfg)
    }

    /// An error about a value of section `key`.
    pub(crate) fn bad(&self, key: &'static str, message: impl std::fmt::Display) -> DemoError {
        DemoError::ConfigValue {
            name: self.name.clone(),
            key,
            message: message.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_defaults_are_the_types_defaults() {
        let cfg = DemoConfig::defaults().unwrap();
        let d = DemoConfig::default();
        assert_eq!(cfg.session.subjects, 6);
        assert_eq!(cfg.session.subjects, d.session.subjects);
        assert_eq!(cfg.session.activities, d.session.activities);
        assert_eq!(cfg.session.seconds, d.session.seconds);
        assert_eq!(cfg.session.seed, d.session.seed);
        assert_eq!(cfg.live.enabled, d.live.enabled);
        assert_eq!(cfg.live.seconds, d.live.seconds);
        assert_eq!(cfg.live.subject, d.live.subject);
        assert_eq!(cfg.live.seed, d.live.seed);
        assert_eq!(cfg.split.test, vec!["S4", "S5", "S6"]);
        assert_eq!(cfg.split.test, d.split.test);
        assert_eq!(cfg.split.val_fraction, d.split.val_fraction);
        assert_eq!(cfg.baselines.models, d.baselines.models);
        assert_eq!(cfg.baselines.max_seconds, d.baselines.max_seconds);
        assert_eq!(cfg.eval.footskate_chunks, 10_000);
        assert_eq!(cfg.cleanup.take, d.cleanup.take);
        assert_eq!(cfg.cleanup.frames, d.cleanup.frames);
        assert_eq!(cfg.cleanup.wobble_m, d.cleanup.wobble_m);
        assert_eq!(cfg.cleanup.iterations, d.cleanup.iterations);
        // Ψ's short-run settings, which differ from TrainConfig's own defaults.
        assert_eq!(cfg.psi.learning_rate, 1.5e-3);
        assert_eq!(cfg.psi.batch_size, 16);
        assert_eq!(cfg.psi.max_seconds, Some(420.0));
        assert_eq!(cfg.text, DEFAULT_CONFIG);
        let session = cfg.session().unwrap();
        assert_eq!(session.activities, Activity::ALL.to_vec());
        assert!(!session.sync_csv);
    }

    #[test]
    fn an_unknown_key_is_named_with_the_file() {
        let e = DemoConfig::parse("[session]\nsubject = 3\n", "my-demo.toml").unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, DemoError::Config { .. }), "{e:?}");
        assert!(text.starts_with("my-demo.toml: "), "{text}");
        assert!(text.contains("subject"), "{text}");
        assert!(text.contains("line 2"), "{text}");
    }

    #[test]
    fn a_wrongly_typed_value_is_named() {
        let e = DemoConfig::parse("[split]\nval_fraction = \"a tenth\"\n", "d.toml").unwrap_err();
        let text = e.to_string();
        assert!(text.contains("val_fraction"), "{text}");
    }

    #[test]
    fn an_unknown_activity_names_the_section() {
        let cfg =
            DemoConfig::parse("[session]\nactivities = \"walk, moonwalk\"\n", "d.toml").unwrap();
        let e = cfg.session().unwrap_err();
        assert!(
            matches!(&e, DemoError::ConfigValue { key: "session", .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("moonwalk"), "{e}");
        let walk = DemoConfig::parse("[session]\nactivities = \"walk\"\n", "d.toml").unwrap();
        assert_eq!(walk.session().unwrap().activities, vec![Activity::Walk]);
    }
}
