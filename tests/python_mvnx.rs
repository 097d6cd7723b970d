//! The MVNX files we write read back in the published Python parser `mvnx`
//! (PyPI, Alex Harston), which indexes children by position. `.ci/run` installs
//! it; elsewhere the test skips with the reason (fails under
//! `UNDERFOOT_REQUIRE_EXTERNAL=1`).

use std::process::Command;

const SCRIPT: &str = r#"
import sys, mvnx
m = mvnx.load(sys.argv[1])
print(m.frameRate, m.segmentCount, len(m.segments), len(m.sensors), len(m.joints))
print(m.orientation.shape, m.position.shape, m.velocity.shape, m.footContacts.shape)
print(len(m.time), m.time[1], m.position[1][2])
"#;

#[test]
fn python_mvnx_reads_our_files() {
    let Some(ext) = underfoot_external::needs!().python(&["mvnx"]).check() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_underfoot"))
        .args([
            "sim",
            "--out",
            dir.path().to_str().unwrap(),
            "--subjects",
            "1",
            "--activities",
            "walk",
            "--seconds",
            "6",
            "--seed",
            "2",
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let file = dir.path().join("S1/xsens.mvnx/walk_1.mvnx");
    let out = ext
        .python()
        .args(["-c", SCRIPT, file.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let ours = underfoot_drivers::mvnx::read_mvnx(&file).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "240 23 23 17 22");
    let n = ours.frames.len();
    assert_eq!(lines[1], format!("({n}, 92) ({n}, 69) ({n}, 69) ({n}, 4)"));
    let z = ours.frames[1]
        .get(underfoot_drivers::mvnx::Element::Position)
        .unwrap()[2];
    // Python prints the float64 of our shortest f32 text: the same digits.
    assert_eq!(lines[2], format!("{n} {} {z}", ours.frames[1].time_ms));
}
