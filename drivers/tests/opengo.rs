//! OpenGo text export: exact parsing, both header formats, columns by name,
//! error reporting, and writer round trips (property-tested).

use proptest::prelude::*;
use underfoot_drivers::Side;
use underfoot_drivers::opengo::{
    Channel, Decimals, ExtraColumn, ExtraColumns, OpenGoErrorKind, OpenGoExport, OpenGoFormat,
    OpenGoHeader, Quantity, ReadOptions, read_opengo_from, write_opengo_to,
};

fn read(text: &str) -> Result<OpenGoExport, underfoot_drivers::opengo::OpenGoError> {
    read_opengo_from(text.as_bytes(), "take.txt", &ReadOptions::default())
}

fn columns(side: &str) -> String {
    Quantity::all()
        .map(|q| format!("{side} {}", q.column_name()))
        .collect::<Vec<_>>()
        .join("\t")
}

const HEADER: &str = "# Start timestamp: 1663250316241\n# Start time: 15.09.2022 15:58:36.241\n# Duration: 00:04.990\n# Sensor insoles: Left SN5392, Right SN6181\n# Size: 3\n# Recording type: live\n# Name: walking\n# Notes:\n# Tag:\n";

fn row(t: &str, left: Option<f32>, right: Option<f32>) -> String {
    let side = |v: Option<f32>| match v {
        Some(v) => (0..25)
            .map(|i| format!("{:.2}", v + i as f32 * 0.25))
            .collect::<Vec<_>>()
            .join("\t"),
        None => vec![""; 25].join("\t"),
    };
    format!("{t}\t{}\t{}", side(left), side(right))
}

fn sample_text() -> String {
    format!(
        "{HEADER}# time\t{}\t{}\n{}\n{}\n{}\n",
        columns("left"),
        columns("right"),
        row("0.00", None, Some(1.0)),
        row("0.01", Some(2.0), Some(1.5)),
        row("0.02", Some(2.5), None)
    )
}

#[test]
fn current_format_header_and_values() {
    let e = read(&sample_text()).unwrap();
    let h = &e.header;
    assert_eq!(h.format, OpenGoFormat::Current);
    assert_eq!(h.start_timestamp_ms, Some(1663250316241));
    assert_eq!(h.start_time.unwrap().to_string(), "2022-09-15 15:58:36.241");
    assert_eq!(h.duration_s, Some(4.99));
    assert_eq!(
        (h.left_serial.as_deref(), h.right_serial.as_deref()),
        (Some("SN5392"), Some("SN6181"))
    );
    assert_eq!(h.insole_size, Some(3));
    assert_eq!(
        (
            h.recording_type.as_deref(),
            h.name.as_deref(),
            h.notes.as_deref()
        ),
        (Some("live"), Some("walking"), None)
    );
    assert_eq!(e.time_s, [0.0, 0.01, 0.02]);
    assert_eq!(e.frame_rate_hz(), Some(100.0));
    let s = e.sample(Side::Right, 1).unwrap();
    assert_eq!(s.pressure_n_cm2[0], 1.5);
    assert_eq!(s.pressure_n_cm2[15], 1.5 + 15.0 * 0.25);
    assert_eq!(s.acceleration_g.x, 1.5 + 16.0 * 0.25);
    assert_eq!(s.total_force_n, 1.5 + 22.0 * 0.25);
    assert_eq!(s.cop.y, 1.5 + 24.0 * 0.25);
    assert!(e.sample(Side::Left, 0).is_none());
    assert!(e.sample(Side::Right, 2).is_none());
    assert_eq!(
        (e.missing_rows(Side::Left), e.missing_rows(Side::Right)),
        (1, 1)
    );
    let ch = e.channel(Side::Left, Quantity::Pressure(1)).unwrap();
    assert_eq!(ch.present, [false, true, true]);
    assert!(ch.values[0].is_nan());
}

#[test]
fn columns_are_matched_by_name_not_position() {
    // Right block first, extra columns in between: same values.
    let mut cols: Vec<String> = Quantity::all()
        .map(|q| format!("right {}", q.column_name()))
        .collect();
    cols.insert(3, "right steps[]".into());
    cols.extend(Quantity::all().map(|q| format!("left {}", q.column_name())));
    cols.push("Events label[]".into());
    cols.push("Events[]".into());
    let mut fields: Vec<String> = (0..25).map(|i| format!("{}", 10 + i)).collect();
    fields.insert(3, "21.00".into());
    fields.extend((0..25).map(|i| format!("{}", 100 + i)));
    fields.push("heel strike".into());
    fields.push(String::new());
    let text = format!(
        "# Size: 4\n# time\t{}\n0.5\t{}\n",
        cols.join("\t"),
        fields.join("\t")
    );
    let e = read(&text).unwrap();
    assert_eq!(e.sample(Side::Right, 0).unwrap().pressure_n_cm2[3], 13.0);
    assert_eq!(e.sample(Side::Left, 0).unwrap().pressure_n_cm2[0], 100.0);
    let extras: Vec<(&str, Option<&str>)> = e
        .extras
        .iter()
        .map(|x| (x.name.as_str(), x.values[0].as_deref()))
        .collect();
    assert_eq!(
        extras,
        [
            ("right steps[]", Some("21.00")),
            ("Events label[]", Some("heel strike")),
            ("Events[]", None)
        ]
    );

    let keep_steps = ReadOptions {
        extra_columns: ExtraColumns::Named(vec!["right steps[]".into()]),
    };
    let e = read_opengo_from(text.as_bytes(), "t.txt", &keep_steps).unwrap();
    assert_eq!(e.extras.len(), 1);
    let none = ReadOptions {
        extra_columns: ExtraColumns::None,
    };
    assert!(
        read_opengo_from(text.as_bytes(), "t.txt", &none)
            .unwrap()
            .extras
            .is_empty()
    );
}

#[test]
fn legacy_measurement_format() {
    let cols: Vec<String> = Quantity::all()
        .map(|q| {
            let name = q.column_name().replace("[-0.5...+0.5]", "[%]");
            format!("External Input left {name}")
        })
        .collect();
    let values: Vec<String> = (0..25)
        .map(|i| {
            if i >= 23 {
                "-12.5".into()
            } else {
                format!("{i}")
            }
        })
        .collect();
    let text = format!(
        "# Measurement Wed, 12 Jan 2022 - 14:03:22.123 (01:23.456) left and right, size 6, 100 Hz\n# time[s]\t{}\n0.00\t{}\n0.01\t{}\n",
        cols.join("\t"),
        values.join("\t"),
        values.join("\t")
    );
    let e = read(&text).unwrap();
    assert_eq!(e.header.format, OpenGoFormat::Legacy);
    assert_eq!(e.header.insole_size, Some(6));
    assert_eq!(
        e.header.start_time.unwrap().to_string(),
        "2022-01-12 14:03:22.123"
    );
    assert_eq!(e.header.duration_s, Some(83.456));
    assert_eq!(e.sides(), [Side::Left]);
    let s = e.sample(Side::Left, 1).unwrap();
    assert_eq!(s.pressure_n_cm2[2], 2.0);
    // Percent of the normalised frame -> -0.5..+0.5.
    assert_eq!(s.cop.x, -0.125);
}

#[test]
fn errors_name_the_line_and_what_was_expected() {
    let good = sample_text();
    let lines: Vec<&str> = good.lines().collect();
    let with = |line: usize, replacement: &str| {
        let mut l = lines.clone();
        l[line] = replacement;
        l.join("\n")
    };
    // A row with the wrong number of fields.
    let short = lines[11].rsplit_once('\t').unwrap().0.to_string();
    let e = read(&with(11, &short)).unwrap_err();
    assert_eq!(e.line, 12);
    assert!(
        matches!(
            e.kind,
            OpenGoErrorKind::FieldCount {
                found: 50,
                expected: 51
            }
        ),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "take.txt: line 12: 50 fields, expected 51 (one per column of the header)"
    );
    // A non-numeric value.
    let bad = lines[11].replacen("\t2.00\t", "\t2,00\t", 1);
    let e = read(&with(11, &bad)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "take.txt: line 12: column 2 `left pressure 1[N/cm²]`: `2,00` is not a number"
    );
    // An unknown unit.
    let header = lines[9].replace("left total force[N]", "left total force[kgf]");
    let e = read(&with(9, &header)).unwrap_err();
    assert!(
        matches!(&e.kind, OpenGoErrorKind::UnknownUnit { column: 24, unit, .. } if unit == "kgf"),
        "{e}"
    );
    assert_eq!(e.line, 10);
    // A malformed header value.
    let e = read(&with(4, "# Size: large")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "take.txt: line 5: header `Size`: expected an insole size 1..8, found `large`"
    );
    // No column header at all.
    let e = read("# Size: 3\n0.00\t1\n").unwrap_err();
    assert!(matches!(e.kind, OpenGoErrorKind::NoColumnHeader), "{e}");
    // An empty time.
    let e = read(&with(10, &lines[10].replacen("0.00", "", 1))).unwrap_err();
    assert!(matches!(e.kind, OpenGoErrorKind::MissingTime), "{e}");
}

#[test]
fn a_partial_channel_group_is_refused_by_name() {
    let good = sample_text();
    let without = |name: &str| without_column(&good, name);
    let e = read(&without("left pressure 5[N/cm²]")).unwrap_err();
    assert_eq!(e.line, 10);
    assert_eq!(
        e.to_string(),
        "take.txt: line 10: no column `left pressure 5[N/cm²]`: an insole's export holds its 16 pressure cells"
    );
    let e = read(&without("right acceleration Z[g]")).unwrap_err();
    assert!(
        matches!(&e.kind, OpenGoErrorKind::MissingColumn { side: Side::Right, column, .. } if column == "acceleration Z[g]"),
        "{e}"
    );
    let e = read(&without("left center of pressure Y[-0.5...+0.5]")).unwrap_err();
    assert!(
        e.to_string()
            .contains("`left center of pressure Y[-0.5...+0.5]`"),
        "{e}"
    );
    // A whole group left out by the export's settings is a valid file.
    let mut text = good.clone();
    for axis in ["X", "Y", "Z"] {
        for side in ["left", "right"] {
            text = without_column(&text, &format!("{side} angular {axis}[dps]"));
        }
    }
    let e = read(&text).unwrap();
    assert!(e.channel(Side::Left, Quantity::AngularRate(0)).is_none());
    assert_eq!(e.rows(), 3);
}

/// `text` without the column `name`, in its header and every row.
fn without_column(text: &str, name: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let header = lines.iter().position(|l| l.starts_with("# time")).unwrap();
    let at = lines[header].split('\t').position(|c| c == name).unwrap();
    lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if i < header {
                return l.to_string();
            }
            let mut f: Vec<&str> = l.split('\t').collect();
            f.remove(at);
            f.join("\t")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// `rate_hz` divides rather than multiplies so that times are the doubles nearest to
/// their 2-decimal text, as a reader gets them.
fn export(rows: usize, values: &[f32], present: &[bool], rate_hz: f64) -> OpenGoExport {
    let mut header = OpenGoHeader::new(OpenGoFormat::Current);
    header.left_serial = Some("SN1".into());
    header.right_serial = Some("SN2".into());
    header.insole_size = Some(6);
    header.start_time =
        chrono::NaiveDateTime::parse_from_str("01.02.2026 03:04:05.678", "%d.%m.%Y %H:%M:%S%.f")
            .ok();
    header.duration_s = Some(rows as f64 / rate_hz);
    header.name = Some("walk".into());
    let channels = Side::BOTH
        .into_iter()
        .flat_map(|side| Quantity::all().map(move |q| (side, q)))
        .enumerate()
        .map(|(c, (side, quantity))| {
            let idx = |i: usize| (c * rows + i) % values.len();
            let present: Vec<bool> = (0..rows)
                .map(|i| present[(c * rows + i) % present.len()])
                .collect();
            let values = (0..rows)
                .map(|i| if present[i] { values[idx(i)] } else { f32::NAN })
                .collect();
            Channel {
                side,
                quantity,
                values,
                present,
            }
        })
        .collect();
    let extras = vec![ExtraColumn {
        name: "left steps[]".into(),
        values: (0..rows)
            .map(|i| (i % 3 == 0).then(|| "11.00".into()))
            .collect(),
    }];
    OpenGoExport {
        header,
        time_s: (0..rows).map(|i| i as f64 / rate_hz).collect(),
        channels,
        extras,
    }
}

/// NaN != NaN: compare with missing values blanked.
fn same(a: &OpenGoExport, b: &OpenGoExport) -> bool {
    let norm = |e: &OpenGoExport| {
        let mut e = e.clone();
        for c in &mut e.channels {
            for (v, p) in c.values.iter_mut().zip(&c.present) {
                if !p {
                    *v = 0.0;
                }
            }
        }
        e
    };
    norm(a) == norm(b)
}

fn write(e: &OpenGoExport, decimals: Decimals) -> String {
    let mut out = Vec::new();
    write_opengo_to(&mut out, e, decimals).unwrap();
    String::from_utf8(out).unwrap()
}

#[test]
fn moticon_decimals_round_trip_quantised_values() {
    let values: Vec<f32> = (0..97).map(|i| (i as f32 - 20.0) * 0.25).collect();
    let present: Vec<bool> = (0..97).map(|i| i % 11 != 0).collect();
    let e = export(40, &values, &present, 100.0);
    let text = write(&e, Decimals::Moticon);
    assert!(text.starts_with("# Start time: 01.02.2026 03:04:05.678\n# Duration: 00:00.400\n# Sensor insoles: Left SN1, Right SN2\n# Size: 6\n"));
    let back = read(&text).unwrap();
    assert!(same(&back, &e));
    assert_eq!(write(&back, Decimals::Moticon), text);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn exact_decimals_round_trip_any_values(
        values in prop::collection::vec(-3000.0f32..3000.0, 1..64),
        present in prop::collection::vec(prop::bool::weighted(0.9), 1..64),
        rows in 1usize..30,
    ) {
        let e = export(rows, &values, &present, 100.0);
        let back = read(&write(&e, Decimals::Exact)).unwrap();
        prop_assert!(same(&back, &e));
    }

    #[test]
    fn arbitrary_lines_never_panic(body in "[ -~\t\n]{0,400}") {
        let _ = read(&format!("# time\t{}\n{body}", columns("left")));
        let _ = read(&body);
    }
}
