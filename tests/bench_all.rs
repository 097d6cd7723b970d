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
            "## models"
        ]
    );
    // Each section holds its benchmark's own output, verbatim.
    assert!(text.contains("`underfoot bench formats --mvnx-mb 2 --text-mb 1 --runs 1`"));
    assert!(text.contains("flex (fused)"), "{text}");
    assert_eq!(text.matches("```text\n").count(), 8);
    assert!(!text.contains("Failed ("), "{text}");
}
