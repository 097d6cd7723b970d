//! The typed file summaries (`underfoot inspect`) of the real vendor files in
//! `../shared/fixtures`: each test skips, saying why, where its file is
//! absent, and fails instead under `UNDERFOOT_REQUIRE_EXTERNAL=1`.

use underfoot_drivers::Side;
use underfoot_drivers::format::FileFormat;
use underfoot_drivers::mvnx::{Element, FrameType};
use underfoot_drivers::opengo::OpenGoFormat;
use underfoot_drivers::summary::{FileSummary, PerSide};

use crate::fixtures::fixture;

#[test]
fn meri_020_mvnx_summary() {
    let Some(path) = fixture("mvnx/Meri-020.mvnx") else {
        return;
    };
    let s = FileSummary::read(&path, None).unwrap();
    assert_eq!(s.format(), FileFormat::Mvnx);
    let FileSummary::Mvnx(m) = &s else {
        panic!("{s:?}")
    };
    assert_eq!((m.version, m.mvn_version.as_deref()), (3, Some("4.2.4")));
    assert_eq!((m.frame_rate_hz, m.frames), (240.0, 4));
    assert_eq!(m.duration_s, 4.0 / 240.0);
    assert_eq!((m.first_time_s, m.last_time_s), (Some(0.0), Some(0.012)));
    assert_eq!(m.segments.len(), 23);
    assert_eq!(m.segments[22], "LeftToe");
    assert_eq!((m.sensors.len(), m.joints.len()), (17, 22));
    assert_eq!(m.joints[16], "jRightAnkle");
    assert_eq!(m.calibration_frames, [FrameType::NPose, FrameType::TPose]);
    assert_eq!(m.elements.len(), 13);
    assert_eq!(m.elements[0], Element::Orientation);
    assert_eq!(m.elements[12], Element::CenterOfMass);
    assert!(m.full_body);
    assert_eq!(m.missing_values, 0);
    let json = serde_json::to_string(&s).unwrap();
    assert!(
        json.starts_with(
            r#"{"format":"mvnx","version":3,"mvn_version":"4.2.4","frame_rate_hz":240.0,"frames":4,"duration_s":0.016666666666666666,"first_time_s":0.0,"last_time_s":0.012,"segments":["Pelvis","L5","#
        ),
        "{json}"
    );
    assert!(
        json.ends_with(
            r#""calibration_frames":["npose","tpose"],"elements":["orientation","position","velocity","acceleration","angularVelocity","angularAcceleration","sensorAcceleration","sensorAngularVelocity","sensorMagneticField","sensorOrientation","jointAngle","jointAngleXZY","centerOfMass"],"full_body":true,"missing_values":0}"#
        ),
        "{json}"
    );
}

#[test]
fn opengo_export_summary() {
    let Some(path) = fixture("moticon/opengo_230927_102114.txt") else {
        return;
    };
    let s = FileSummary::read(&path, None).unwrap();
    let FileSummary::OpenGoText(o) = &s else {
        panic!("{s:?}")
    };
    assert_eq!(o.version, OpenGoFormat::Current);
    assert_eq!((o.frame_rate_hz, o.frames), (Some(100.0), 1750));
    assert_eq!(o.duration_s, 17.51);
    assert_eq!(o.insole_size, Some(7));
    assert_eq!(o.sides, [Side::Left, Side::Right]);
    assert_eq!(
        o.missing_rows,
        PerSide {
            left: 63,
            right: 13
        }
    );
    assert_eq!(
        o.missing_values,
        PerSide {
            left: 1575,
            right: 325
        }
    );
    assert_eq!(
        serde_json::to_string(&s).unwrap(),
        concat!(
            r#"{"format":"opengo-txt","version":"current","frame_rate_hz":100.0,"frames":1750,"duration_s":17.51,"#,
            r#""start_time":"2023-09-27 10:21:14.922","insole_size":7,"sides":["left","right"],"#,
            r#""serial_numbers":{"left":"SN5968","right":"SN9171"},"missing_rows":{"left":63,"right":13},"#,
            r#""missing_values":{"left":1575,"right":325},"extra_columns":["right steps[]","left steps[]"]}"#
        )
    );
}

#[test]
fn an_export_read_as_mvnx_fails_at_its_byte() {
    let Some(path) = fixture("moticon/opengo_230927_102114.txt") else {
        return;
    };
    let e = FileSummary::read(&path, Some(FileFormat::Mvnx)).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("opengo_230927_102114.txt: byte 579461") && text.contains("truncated"),
        "{text}"
    );
}
