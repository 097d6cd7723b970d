//! Where the tests' external truth lives (fixtures, Python, emulators), and whether a test may go without it.
//!
//! Tests that hold our code to something we did not write (vendor files in the
//! shared fixtures, published code run in numpy, the Python readers of our
//! files, CPUs emulated by QEMU) ask this crate, and only this crate, whether
//! they can run:
//!
//! ```no_run
//! let Some(ext) = underfoot_external::needs!()
//!     .fixture("mvnx/Meri-020.mvnx")
//!     .python(&["numpy"])
//!     .check()
//! else {
//!     return;
//! };
//! let mvnx = ext.fixture("mvnx/Meri-020.mvnx");
//! let output = ext.python().arg("-c").arg("import numpy").output().unwrap();
//! # let _ = (mvnx, output);
//! ```
//!
//! The environment decides the rest:
//! - `UNDERFOOT_FIXTURES`: the fixtures folder (default `../shared/fixtures`
//!   next to the workspace); a relative path is taken from the workspace root.
//! - `UNDERFOOT_PYTHON`: the Python that runs the references and readers
//!   (default `python3` on the `PATH`; a relative path with a `/` is taken
//!   from the workspace root, e.g. `.ci/venv/bin/python`).
//! - `UNDERFOOT_REQUIRE_EXTERNAL=1`: a test that would skip fails instead,
//!   panicking with what is missing (unset, empty or `0`: it skips, printing
//!   why on stderr).
//! - `UNDERFOOT_EXTERNAL_LOG=FILE`: each check appends one line to FILE,
//!   `ran NAME` or `skipped NAME: REASON`, so that CI can count them.

#![forbid(unsafe_code)]

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace root (the folder above this crate).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the external crate lives in the workspace root")
        .to_path_buf()
}

/// The fixtures folder: `UNDERFOOT_FIXTURES`, or `../shared/fixtures` next to
/// the workspace.
pub fn fixtures_dir() -> PathBuf {
    Config::from_env().fixtures
}

/// A command that runs the Python of the external tests (`UNDERFOOT_PYTHON`,
/// default `python3`).
pub fn python() -> Command {
    Command::new(Config::from_env().python)
}

/// Whether a missing external truth fails the test (`UNDERFOOT_REQUIRE_EXTERNAL`).
pub fn required() -> bool {
    Config::from_env().require
}

/// What the environment says (read once per check, so that a test sees one view).
#[derive(Clone, Debug)]
struct Config {
    root: PathBuf,
    fixtures: PathBuf,
    python: OsString,
    require: bool,
    log: Option<PathBuf>,
}

impl Config {
    fn from_env() -> Self {
        Self::from_vars(workspace_root(), |k| std::env::var_os(k))
    }

    /// The configuration from `var` (the process environment, or a test's).
    fn from_vars(root: PathBuf, var: impl Fn(&str) -> Option<OsString>) -> Self {
        let var = |k: &str| var(k).filter(|v| !v.is_empty());
        let fixtures = var("UNDERFOOT_FIXTURES").map_or_else(
            || {
                root.parent()
                    .unwrap_or(&root)
                    .join("shared")
                    .join("fixtures")
            },
            |v| root.join(v),
        );
        let python = var("UNDERFOOT_PYTHON").map_or_else(
            || OsString::from("python3"),
            |v| {
                let p = Path::new(&v);
                if p.is_relative() && p.components().count() > 1 {
                    root.join(p).into_os_string()
                } else {
                    v
                }
            },
        );
        let require = var("UNDERFOOT_REQUIRE_EXTERNAL").is_some_and(|v| v != "0");
        let log = var("UNDERFOOT_EXTERNAL_LOG").map(|v| root.join(v));
        Self {
            root,
            fixtures,
            python,
            require,
            log,
        }
    }

    /// Appends `line` to the log, if one is set; a log that cannot be written
    /// fails the test (CI's counts would be wrong).
    fn record(&self, line: &str) {
        let Some(log) = &self.log else { return };
        let line = format!("{}\n", line.replace(['\n', '\r'], " "));
        let written = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            // One write per line: O_APPEND keeps concurrent tests' lines whole.
            .and_then(|mut f| f.write_all(line.as_bytes()));
        if let Err(e) = written {
            panic!("UNDERFOOT_EXTERNAL_LOG {}: {e}", log.display());
        }
    }
}

/// The external truth one test needs; [`Needs::check`] decides whether it runs.
/// Start one with [`needs!`] (named after the running test) or [`Needs::named`].
#[must_use = "a test's needs decide nothing until `check` is called"]
#[derive(Debug)]
pub struct Needs {
    name: String,
    config: Config,
    missing: Vec<String>,
}

/// Starts the [`Needs`] of the running test, named `CRATE::TEST` (libtest
/// names each test's thread after the test).
#[macro_export]
macro_rules! needs {
    () => {
        $crate::Needs::for_test(module_path!())
    };
}

impl Needs {
    /// The needs of the external test `name` (as the log and the messages say it).
    pub fn named(name: impl Into<String>) -> Self {
        Self::with_config(name.into(), Config::from_env())
    }

    /// The needs of the running test, from its caller's `module_path!()`
    /// (what [`needs!`] expands to).
    #[doc(hidden)]
    pub fn for_test(module_path: &str) -> Self {
        let krate = module_path.split("::").next().unwrap_or(module_path);
        let name = match std::thread::current().name() {
            Some(test) if test != "main" => format!("{krate}::{test}"),
            _ => module_path.to_string(),
        };
        Self::named(name)
    }

    fn with_config(name: String, config: Config) -> Self {
        Self {
            name,
            config,
            missing: Vec::new(),
        }
    }

    /// The file or folder `rel` of the fixtures folder.
    pub fn fixture(mut self, rel: &str) -> Self {
        let path = self.config.fixtures.join(rel);
        if !path.exists() {
            self.missing.push(format!(
                "fixture {} is absent (set UNDERFOOT_FIXTURES to the fixtures folder; default ../shared/fixtures next to the workspace)",
                path.display()
            ));
        }
        self
    }

    /// The Python modules `modules` (their pip packages have the same names),
    /// imported by the Python of the external tests.
    pub fn python(mut self, modules: &[&str]) -> Self {
        let python = self.config.python.to_string_lossy().into_owned();
        let list = modules.join(", ");
        let hint = format!(
            "pip install {} into it, or set UNDERFOOT_PYTHON to a Python that has them (.ci/run makes .ci/venv)",
            modules.join(" ")
        );
        match Command::new(&self.config.python)
            .args(["-c", &format!("import {list}")])
            .output()
        {
            Ok(o) if o.status.success() => {}
            Ok(o) => {
                let stderr = String::from_utf8_lossy(&o.stderr);
                let why = stderr.lines().last().unwrap_or("no message").trim();
                self.missing
                    .push(format!("{python} cannot import {list} ({why}); {hint}"));
            }
            Err(e) => self
                .missing
                .push(format!("Python `{python}` does not run ({e}); {hint}")),
        }
        self
    }

    /// The program `program`, which must exit successfully on `args` (e.g.
    /// `--version`); `install` says how to get it.
    pub fn tool(mut self, program: &str, args: &[&str], install: &str) -> Self {
        match Command::new(program).args(args).output() {
            Ok(o) if o.status.success() => {}
            Ok(o) => self.missing.push(format!(
                "`{program} {}` failed ({}); {install}",
                args.join(" "),
                o.status
            )),
            Err(e) => self
                .missing
                .push(format!("{program} does not run ({e}); {install}")),
        }
        self
    }

    /// Any other condition: `ok`, or missing for `reason`.
    pub fn that(mut self, ok: bool, reason: impl Into<String>) -> Self {
        if !ok {
            self.missing.push(reason.into());
        }
        self
    }

    /// Whether the test runs: `Some` when all it needs is there (logged
    /// `ran NAME`); otherwise logged `skipped NAME: REASON` and then a panic
    /// with the reason under `UNDERFOOT_REQUIRE_EXTERNAL`, or `None` with the
    /// reason on stderr.
    pub fn check(self) -> Option<Found> {
        let Self {
            name,
            config,
            missing,
        } = self;
        if missing.is_empty() {
            config.record(&format!("ran {name}"));
            return Some(Found { config });
        }
        let reason = missing.join("; ");
        config.record(&format!("skipped {name}: {reason}"));
        if config.require {
            panic!("{name} cannot run and UNDERFOOT_REQUIRE_EXTERNAL forbids a skip: {reason}");
        }
        eprintln!("skipped {name}: {reason}");
        None
    }
}

/// What a test that may run uses: the fixtures and the Python it was checked with.
#[derive(Debug)]
pub struct Found {
    config: Config,
}

impl Found {
    /// The path of `rel` in the fixtures folder.
    pub fn fixture(&self, rel: &str) -> PathBuf {
        self.config.fixtures.join(rel)
    }

    /// The fixtures folder.
    pub fn fixtures_dir(&self) -> &Path {
        &self.config.fixtures
    }

    /// A command that runs the checked Python.
    pub fn python(&self) -> Command {
        Command::new(&self.config.python)
    }

    /// The workspace root.
    pub fn workspace_root(&self) -> &Path {
        &self.config.root
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// A configuration from `vars` alone, the workspace root at `root`.
    fn config(root: &Path, vars: &[(&str, &str)]) -> Config {
        let vars: HashMap<String, OsString> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), OsString::from(v)))
            .collect();
        Config::from_vars(root.to_path_buf(), |k| vars.get(k).cloned())
    }

    fn log_lines(path: &Path) -> Vec<String> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect()
    }

    #[test]
    fn defaults_are_the_shared_fixtures_and_python3_without_requirement() {
        let c = config(Path::new("/w/main"), &[]);
        assert_eq!(c.fixtures, Path::new("/w/shared/fixtures"));
        assert_eq!(c.python, "python3");
        assert!(!c.require);
        assert!(c.log.is_none());
        // Empty and 0 do not require; relative paths are the workspace's.
        let c = config(
            Path::new("/w/main"),
            &[
                ("UNDERFOOT_REQUIRE_EXTERNAL", "0"),
                ("UNDERFOOT_FIXTURES", "fx"),
                ("UNDERFOOT_PYTHON", ".ci/venv/bin/python"),
                ("UNDERFOOT_EXTERNAL_LOG", "/tmp/x.log"),
            ],
        );
        assert!(!c.require);
        assert_eq!(c.fixtures, Path::new("/w/main/fx"));
        assert_eq!(c.python, "/w/main/.ci/venv/bin/python");
        assert_eq!(c.log.as_deref(), Some(Path::new("/tmp/x.log")));
        let c = config(
            Path::new("/w/main"),
            &[
                ("UNDERFOOT_REQUIRE_EXTERNAL", "1"),
                ("UNDERFOOT_PYTHON", "python3.12"),
            ],
        );
        assert!(c.require);
        assert_eq!(c.python, "python3.12");
        // This crate's own root is the workspace's.
        assert!(workspace_root().join("Cargo.toml").is_file());
        assert!(workspace_root().join("external").is_dir());
    }

    #[test]
    fn a_present_fixture_runs_with_its_path_and_is_logged() {
        let dir = tempfile::tempdir().unwrap();
        let fx = dir.path().join("fx");
        std::fs::create_dir_all(fx.join("mvnx")).unwrap();
        std::fs::write(fx.join("mvnx/a.mvnx"), b"<mvnx/>").unwrap();
        let log = dir.path().join("external.log");
        let vars = [
            ("UNDERFOOT_FIXTURES", fx.to_str().unwrap()),
            ("UNDERFOOT_REQUIRE_EXTERNAL", "1"),
            ("UNDERFOOT_EXTERNAL_LOG", log.to_str().unwrap()),
        ];
        let found = Needs::with_config("t::present".into(), config(dir.path(), &vars))
            .fixture("mvnx/a.mvnx")
            .check()
            .expect("the fixture is there");
        assert_eq!(found.fixture("mvnx/a.mvnx"), fx.join("mvnx/a.mvnx"));
        assert_eq!(found.fixtures_dir(), fx);
        assert_eq!(log_lines(&log), ["ran t::present"]);
    }

    #[test]
    fn a_missing_fixture_skips_with_its_path_and_is_logged() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("external.log");
        let vars = [
            ("UNDERFOOT_FIXTURES", "nowhere"),
            ("UNDERFOOT_EXTERNAL_LOG", log.to_str().unwrap()),
        ];
        let c = config(dir.path(), &vars);
        assert!(
            Needs::with_config("t::absent".into(), c.clone())
                .fixture("mvnx/a.mvnx")
                .check()
                .is_none()
        );
        assert!(Needs::with_config("t::other".into(), c).check().is_some());
        let lines = log_lines(&log);
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(
            lines[0].starts_with("skipped t::absent: fixture ")
                && lines[0].contains(&dir.path().join("nowhere/mvnx/a.mvnx").display().to_string()),
            "{lines:?}"
        );
        assert_eq!(lines[1], "ran t::other");
    }

    #[test]
    fn a_missing_fixture_under_require_panics_with_the_reason_after_logging_it() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("external.log");
        let vars = [
            ("UNDERFOOT_FIXTURES", "nowhere"),
            ("UNDERFOOT_REQUIRE_EXTERNAL", "1"),
            ("UNDERFOOT_EXTERNAL_LOG", log.to_str().unwrap()),
        ];
        let c = config(dir.path(), &vars);
        let panic = std::panic::catch_unwind(|| {
            Needs::with_config("t::required".into(), c)
                .fixture("xbus/1/output.bin")
                .check()
        })
        .expect_err("a skip under UNDERFOOT_REQUIRE_EXTERNAL fails");
        let message = panic.downcast_ref::<String>().cloned().unwrap_or_default();
        assert!(
            message.contains("t::required")
                && message.contains("UNDERFOOT_REQUIRE_EXTERNAL")
                && message.contains("xbus/1/output.bin"),
            "{message}"
        );
        let lines = log_lines(&log);
        assert_eq!(lines.len(), 1);
        assert!(
            lines[0].starts_with("skipped t::required: fixture "),
            "{lines:?}"
        );
    }

    #[test]
    fn a_python_without_the_module_or_a_missing_tool_is_a_skip_that_says_why() {
        let dir = tempfile::tempdir().unwrap();
        let c = config(dir.path(), &[("UNDERFOOT_PYTHON", "/nonexistent/python")]);
        let n = Needs::with_config("t::py".into(), c.clone())
            .python(&["numpy"])
            .tool(
                "/nonexistent/qemu-x86_64",
                &["--version"],
                "apt-get install qemu-user",
            )
            .that(false, "no font");
        assert_eq!(n.missing.len(), 3, "{:?}", n.missing);
        assert!(
            n.missing[0].contains("/nonexistent/python")
                && n.missing[0].contains("pip install numpy")
        );
        assert!(n.missing[1].contains("qemu-x86_64") && n.missing[1].contains("qemu-user"));
        assert_eq!(n.missing[2], "no font");
        assert!(n.check().is_none());
        // A tool that runs and a condition that holds are no skip.
        let n = Needs::with_config("t::ok".into(), c)
            .tool("true", &[], "coreutils")
            .that(true, "never");
        assert!(n.missing.is_empty());
    }

    #[test]
    fn needs_names_the_running_test() {
        let n = crate::needs!();
        assert!(
            n.name.starts_with("underfoot_external::")
                && n.name.ends_with("needs_names_the_running_test"),
            "{}",
            n.name
        );
    }
}
