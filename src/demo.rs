//! `underfoot demo`: the longest chain that exists, on embedded defaults.
//!
//! Today that is the file formats: a quiet-standing take on the default skeleton
//! is written as MVNX 4 and as an OpenGo text export, with `subjects.csv` and
//! `sync.csv`, then read back through the streaming readers; the skeleton is
//! recovered from the identity frame and compared with the one written. The
//! simulator, sync, dataset and model stages join this chain as they land.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

use anyhow::{Context, Result, ensure};
use underfoot_drivers::mvnx::MvnxReader;
use underfoot_drivers::opengo::{Decimals, gaps, read_opengo, write_opengo};
use underfoot_drivers::underpressure::{
    Span, SyncSpans, read_subjects, read_sync, write_subjects, write_sync,
};
use underfoot_drivers::{Segment, Sex, Side, Subject};

use crate::standing::{default_skeleton, standing_export, write_standing_mvnx};

pub fn run(out: Option<PathBuf>) -> Result<()> {
    let _tmp;
    let dir = match out {
        Some(d) => d,
        None => {
            _tmp = tempfile::tempdir()?;
            _tmp.path().to_path_buf()
        }
    };
    let take = dir.join("S1");
    std::fs::create_dir_all(take.join("xsens.mvnx"))?;
    std::fs::create_dir_all(take.join("moticon.txt"))?;
    std::fs::create_dir_all(take.join("sync.csv"))?;
    let seconds = 10;

    let subject = Subject {
        id: "S1".into(),
        sex: Sex::Female,
        age_years: 30,
        height_cm: 175.0,
        shoe_length_cm: 27.0,
        arm_span_cm: 174.0,
        weight_kg: 70.0,
        insole_size: 6,
    };
    write_subjects(dir.join("subjects.csv"), std::slice::from_ref(&subject))?;

    let skeleton = default_skeleton();
    let mvnx_path = take.join("xsens.mvnx/standing.mvnx");
    let frames = 240 * seconds;
    write_standing_mvnx(BufWriter::new(File::create(&mvnx_path)?), &skeleton, frames)?;

    let txt_path = take.join("moticon.txt/standing.txt");
    write_opengo(
        &txt_path,
        &standing_export(100 * seconds, subject.insole_size, 97),
        Decimals::Moticon,
    )?;
    let spans = SyncSpans {
        mocap: Span {
            start: 0,
            stop: frames as i64 - 1,
        },
        left_insole: Span {
            start: 0,
            stop: 100 * seconds as i64 - 1,
        },
        right_insole: Span {
            start: 0,
            stop: 100 * seconds as i64 - 1,
        },
    };
    write_sync(take.join("sync.csv/standing.csv"), &spans)?;

    // Read everything back.
    let subjects = read_subjects(dir.join("subjects.csv"))?;
    ensure!(subjects == [subject], "subjects.csv did not read back");
    ensure!(
        read_sync(take.join("sync.csv/standing.csv"))? == spans,
        "sync.csv did not read back"
    );
    let mut reader = MvnxReader::open(&mvnx_path)?;
    let recovered = reader
        .header()
        .skeleton(reader.calibration())
        .context("skeleton from the identity frame")?;
    let worst = Segment::ALL
        .iter()
        .map(|s| (recovered.offsets_m[s.index()] - skeleton.offsets_m[s.index()]).length())
        .fold(0.0f32, f32::max);
    let mut read = 0;
    let mut lowest_toe = f32::INFINITY;
    let read_header = reader.header().clone();
    for frame in &mut reader {
        let frame = frame?;
        let sample = read_header
            .motion_sample(&frame)
            .with_context(|| format!("{}: frame {}", mvnx_path.display(), frame.index))?;
        lowest_toe = lowest_toe.min(sample.position(Segment::LeftToe).z);
        read += 1;
    }
    ensure!(read == frames, "wrote {frames} MVNX frames, read {read}");
    let export = read_opengo(&txt_path)?;
    let right_p1 = export
        .channel(
            Side::Right,
            underfoot_drivers::opengo::Quantity::Pressure(1),
        )
        .context("right pressure 1")?;
    let (_, filled) = gaps::fill(right_p1, &export.time_s, gaps::GapFill::Linear);

    println!(
        "underfoot demo: file formats (simulator, sync, dataset and models are not built yet)"
    );
    println!("  folder            {}", dir.display());
    println!(
        "  MVNX 4            {} frames at {} Hz, {:.1} s, {} segments; {} calibration frames",
        read,
        reader.header().frame_rate_hz,
        read as f64 / 240.0,
        reader.header().segments.len(),
        reader.calibration().len()
    );
    println!(
        "  skeleton          recovered from the identity frame, worst offset error {:.1e} m; left leg {:.3} m",
        worst,
        recovered.bone_length_m(Segment::LeftLowerLeg) + recovered.bone_length_m(Segment::LeftFoot)
    );
    println!("  lowest toe        z = {lowest_toe:.4} m (ground at 0)");
    println!(
        "  OpenGo text       {} rows at {} Hz, insole size {}; right insole {} missing rows, {} filled by linear interpolation",
        export.rows(),
        export
            .frame_rate_hz()
            .context("no time step in the export")?,
        export
            .header
            .insole_size
            .context("no insole size in the export")?,
        export.missing_rows(Side::Right),
        filled.iter().filter(|f| **f).count()
    );
    println!(
        "  subjects.csv      {} subject(s), sync.csv spans {} output frames at 100 Hz",
        subjects.len(),
        spans.output_frames(240.0, 100.0)
    );
    Ok(())
}
