//! `underfoot bench all --quick --markdown FILE`: every benchmark runs as a
//! child process and FILE holds each one's output under its own heading, with
//! the commit, the date, the machine and the build.

use std::process::Command;

#[test]
fn bench_all_writes_every_benchmark_into_one_markdown_file() {
    let dir = tempfile::tempdir().unwrap();
    let md = dir.path().join("BENCHMARKS.md");
    let out = Command::new(env!("CARGO_BIN_EXE_underfoot"))
        .args(["bench", "all", "--quick", "--markdown"])
        .arg(&md)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(text.starts_with("# Benchmarks\n"), "{text}");
    for line in [
        "- commit: `",
        "- date: 20",
        "- machine: ",
        "- build: ",
        "- sizes: `--quick`",
    ] {
        assert!(
            text.contains(&format!("\n{line}")),
            "no {line:?} in\n{text}"
        );
    }
    let headings: Vec<&str> = text.lines().filter(|l| l.starts_with("## ")).collect();
    assert_eq!(
        headings,
        [
            "## formats",
            "## sim",
            "## build",
            "## sync",
            "## live",
            "## record",
            "## cleanup",
            "## models",
            "## recover"
        ]
    );
    // Each section holds its benchmark's own output, verbatim.
    assert!(text.contains("`underfoot bench formats --mvnx-mb 2 --text-mb 1 --runs 1`"));
    assert!(text.contains("flex (fused)"), "{text}");
    assert_eq!(text.matches("```text\n").count(), 9);
    assert!(!text.contains("Failed ("), "{text}");
    // No figure that was not measured in this run: no literal anchor, and no
    // ratio to PyTorch without a PyTorch run (`--pytorch PYTHON`).
    for quoted in ["70-150", "PyTorch (anchor", "x PyTorch"] {
        assert!(!text.contains(quoted), "{quoted:?} in\n{text}");
    }
    // The committed BENCHMARKS.md is this program's output whole: the same
    // text as the file just written but for the figures (the code blocks),
    // the header's values and each section's command and time; nothing
    // spliced in by hand.
    let committed =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/BENCHMARKS.md")).unwrap();
    assert!(committed.contains("\n- build: release\n"), "{committed}");
    assert!(!committed.contains("- sizes: `--quick`"), "{committed}");
    assert_eq!(
        skeleton(&committed),
        skeleton(&text),
        "BENCHMARKS.md is not what `underfoot bench all --markdown BENCHMARKS.md` writes: rerun it"
    );
}

/// A BENCHMARKS.md without what differs from run to run.
fn skeleton(md: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_block = false;
    for line in md.lines() {
        if in_block {
            if line == "```" {
                in_block = false;
                out.push(line.to_string());
            }
            continue;
        }
        if line.starts_with("```") {
            in_block = true;
            out.push(line.to_string());
            continue;
        }
        if line.starts_with("- sizes: ") {
            continue;
        }
        if let Some(key) = [
            "- commit: ",
            "- date: ",
            "- machine: ",
            "- build: ",
            "- command: ",
        ]
        .into_iter()
        .find(|k| line.starts_with(k))
        {
            out.push(key.to_string());
            continue;
        }
        // "`underfoot bench NAME ARGS` (N s)", and nothing else on the line.
        let command = line.strip_prefix("`underfoot bench ").and_then(|rest| {
            let (cmd, time) = rest.split_once("` (")?;
            let secs = time.strip_suffix(" s)")?;
            (secs.parse::<u64>().is_ok() && !cmd.contains('`'))
                .then(|| cmd.split_whitespace().next().unwrap_or("").to_string())
        });
        match command {
            Some(name) => out.push(format!("`underfoot bench {name} ...` (N s)")),
            None => out.push(line.to_string()),
        }
    }
    out
}
