//! End to end over a pseudo-terminal: the simulator plays an MTi on the master
//! side, the driver configures it and reads it through serialport on the slave
//! path.

use std::sync::Mutex;
use std::thread;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};
use underfoot_drivers::xbus::data_id::{self, CoordinateFrame, NumberFormat};
use underfoot_drivers::xbus::output_config::{MAX_RATE, OutputSetting};
use underfoot_drivers::xbus::{XbusDevice, XbusError, XbusRecord, message_id};
use underfoot_sim::stream::xbus::{EmitterReport, MtiConfig, MtiEmitter, StopReason};
use underfoot_sim::{Activity, Take, TakeConfig};

/// `TTYPort::pair` is not thread-safe.
static PTY: Mutex<()> = Mutex::new(());

fn take() -> Take {
    let subject = &underfoot_sim::session::session_subjects(1, 11)[0];
    Take::new(subject, "walk", &TakeConfig::new(Activity::Walk, 5.0), 11)
}

fn settings(format: NumberFormat, rate: u16) -> Vec<OutputSetting> {
    let real = |k| data_id::make(k, format, CoordinateFrame::Enu);
    vec![
        OutputSetting::new(data_id::PACKET_COUNTER, MAX_RATE),
        OutputSetting::new(data_id::SAMPLE_TIME_FINE, MAX_RATE),
        OutputSetting::new(real(data_id::QUATERNION), rate),
        OutputSetting::new(real(data_id::ACCELERATION), rate),
        OutputSetting::new(real(data_id::RATE_OF_TURN), rate),
    ]
}

struct Run {
    device_id: u32,
    records: Vec<XbusRecord>,
    stats: underfoot_drivers::xbus::DeviceStats,
    report: EmitterReport,
    unknown_reply: Option<XbusError>,
}

/// Plays `config` and reads until the stream has been quiet for 300 ms.
fn run(config: MtiConfig, request: &[OutputSetting], ask_unknown: bool) -> Run {
    let _pty = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let (master, slave) = TTYPort::pair().expect("pseudo-terminal pair");
    let path = slave.name().expect("slave name");
    let emitter = MtiEmitter::new(take(), config);
    // The thread hands the master back: closing it before the driver has
    // read everything would end the slave's reads with EIO.
    let player = thread::spawn(move || {
        let mut master = master;
        master.set_timeout(Duration::from_millis(1)).unwrap();
        let report = emitter.run(&mut master);
        (master, report)
    });
    let mut dev = XbusDevice::open(&path, 115_200).expect("open the slave");
    let device_id = dev.configure(request).expect("configuration");
    let unknown_reply = ask_unknown.then(|| {
        dev.request("unknown", 0x77, &[], 0x78)
            .expect_err("an Error message")
    });
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let records = rt.block_on(async {
        let mut records = Vec::new();
        while let Ok(Some(r)) =
            tokio::time::timeout(Duration::from_millis(300), dev.next_record()).await
        {
            records.push(r.expect("a sample"));
            assert!(records.len() < 100_000);
        }
        records
    });
    let stats = dev.stats();
    drop(dev);
    let (master, report) = player.join().unwrap();
    let report = report.expect("emitter");
    drop((master, slave));
    Run {
        device_id,
        records,
        stats,
        report,
        unknown_reply,
    }
}

#[test]
fn xbus_serial_configures_and_streams_through_the_counter_wrap_without_loss() {
    let config = MtiConfig {
        device_id: 0x0370_0042,
        speed: 20.0,
        start_counter: 65_500,
        start_time_fine: u32::MAX - 5_000,
        max_samples: Some(200),
        ..MtiConfig::default()
    };
    let r = run(config, &settings(NumberFormat::Float32, 100), false);
    assert_eq!(r.device_id, 0x0370_0042);
    assert_eq!(r.report.stopped, StopReason::Samples);
    assert_eq!(r.records.len(), 200);
    let c = r.stats.counters;
    assert_eq!(
        (
            c.received,
            c.lost,
            c.duplicated,
            c.out_of_order,
            c.malformed
        ),
        (200, 0, 0, 0, 0)
    );
    assert_eq!(r.stats.skipped_bytes, 0);
    let counters: Vec<u16> = r
        .records
        .iter()
        .map(|x| x.stamped.sample.packet_counter.unwrap())
        .collect();
    assert_eq!(counters[0], 65_500);
    assert!(counters.windows(2).all(|w| w[1] == w[0].wrapping_add(1)));
    assert!(counters.contains(&65_535) && counters.contains(&0));
    // Device time unwraps across SampleTimeFine's wrap: 10 ms a sample.
    let times: Vec<f64> = r
        .records
        .iter()
        .map(|x| x.stamped.stamp.device_time_s.unwrap())
        .collect();
    assert!(
        times.windows(2).all(|w| (w[1] - w[0] - 0.01).abs() < 1e-6),
        "{times:?}"
    );
    for x in &r.records {
        let s = &x.stamped.sample;
        let q = s.quaternion.unwrap();
        assert!((q.iter().map(|v| v * v).sum::<f64>().sqrt() - 1.0).abs() < 1e-5);
        let a = s.acceleration.unwrap();
        let g = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(g > 2.0 && g < 40.0, "|acc| {g} m/s²");
        assert!(s.rate_of_turn.unwrap().iter().all(|w| w.abs() < 20.0));
        // The raw bytes are the frame itself.
        assert_eq!(x.raw[0], 0xFA);
        assert_eq!(x.raw[2], message_id::MTDATA2);
    }
}

#[test]
fn xbus_serial_skips_garbage_bursts_without_losing_samples() {
    let config = MtiConfig {
        speed: 20.0,
        garbage: 0.15,
        seed: 5,
        max_samples: Some(300),
        ..MtiConfig::default()
    };
    let r = run(config, &settings(NumberFormat::Fixed1220, 100), false);
    assert!(r.report.garbage_bursts > 20, "{:?}", r.report);
    assert_eq!(r.records.len(), 300);
    let c = r.stats.counters;
    assert_eq!((c.received, c.lost, c.duplicated), (300, 0, 0));
    // Every injected byte, and nothing else, was skipped.
    assert_eq!(
        r.stats.skipped_bytes, r.report.garbage_bytes,
        "{:?} {:?}",
        r.stats, r.report
    );
    // One malformed event per burst: the bytes between two good frames.
    assert_eq!(c.malformed, r.report.garbage_bursts, "{:?}", r.report);
    for x in &r.records {
        let q = x.stamped.sample.quaternion.unwrap();
        // 12.20 keeps about six decimals.
        assert!((q.iter().map(|v| v * v).sum::<f64>().sqrt() - 1.0).abs() < 1e-4);
    }
}

#[test]
fn xbus_serial_configures_a_streaming_tracker_and_reports_device_errors() {
    let config = MtiConfig {
        speed: 10.0,
        measuring_at_start: true,
        max_samples: Some(150),
        ..MtiConfig::default()
    };
    let r = run(config, &settings(NumberFormat::Fixed1632, 50), true);
    assert!(
        matches!(r.unknown_reply, Some(XbusError::Device { code: 0x04, .. })),
        "{:?}",
        r.unknown_reply
    );
    assert_eq!(r.report.errors_sent, 1);
    assert!(!r.records.is_empty());
    assert_eq!(r.stats.counters.lost, 0);
    // The requested 50 Hz was applied: 200 ticks of 10 kHz a sample.
    let fine: Vec<u32> = r
        .records
        .iter()
        .map(|x| x.stamped.sample.sample_time_fine.unwrap())
        .collect();
    assert!(
        fine.windows(2).all(|w| w[1].wrapping_sub(w[0]) == 200),
        "{fine:?}"
    );
    assert_eq!(
        r.records.last().unwrap().stamped.sample.packet_counter,
        r.report.last_counter
    );
}
