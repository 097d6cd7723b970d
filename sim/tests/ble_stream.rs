//! The BLE driver against the simulated insole: injected loss, reordering,
//! duplicates, garbage and a connection drop are counted exactly, and the
//! decoded samples are the simulated ones within the profile's quantisation.

use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use underfoot_drivers::ble::{Backoff, BleConfig, BleError, BleInsoleDriver};
use underfoot_drivers::{Arrival, Side};
use underfoot_sim::stream::Impairments;
use underfoot_sim::stream::ble::{SimBleConfig, SimBleTransport, take_samples};
use underfoot_sim::{Activity, Take, TakeConfig, random_subject};

fn take() -> Take {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let subject = random_subject(&mut rng, "S1");
    Take::new(&subject, "walk", &TakeConfig::new(Activity::Walk, 4.0), 11)
}

fn driver_config() -> BleConfig {
    BleConfig {
        backoff: Backoff {
            initial: Duration::from_millis(1),
            max: Duration::from_millis(2),
            factor: 2.0,
        },
        max_reconnects: Some(2),
        scan_timeout: Duration::from_millis(10),
        ..BleConfig::default()
    }
}

#[tokio::test]
async fn ble_counters_match_the_injected_faults_and_samples_the_simulation() {
    let take = take();
    let side = Side::Right;
    let truth = take_samples(&take, side);
    let n = truth.len() as u64;
    assert!(n > 500, "{n} samples");
    let config = SimBleConfig {
        speed: 0.0,
        impairments: Impairments {
            loss: 0.03,
            reorder: 0.03,
            duplicate: 0.03,
            garbage: 0.02,
            seed: 5,
        },
        // One drop: the second connection plays fewer than this.
        drop_after: Some(n * 3 / 5),
        // Across the wrap of the 32-bit sequence number.
        first_sequence: u32::MAX - 200,
        ..SimBleConfig::default()
    };
    let sim = SimBleTransport::new(truth.clone(), side, &config);
    let mut driver = BleInsoleDriver::new(sim, driver_config());
    let mut got = Vec::new();
    let end = loop {
        match tokio::time::timeout(Duration::from_secs(30), driver.next()).await {
            Ok(Some(Ok(s))) => got.push(s),
            Ok(Some(Err(e))) => break e,
            Ok(None) => panic!("ended without an error"),
            Err(_) => panic!("driver hung"),
        }
    };
    assert!(
        matches!(end, BleError::ReconnectsExhausted { attempts: 2, .. }),
        "{end}"
    );

    let report = driver.transport().report();
    let i = report.injected;
    assert!(report.finished && report.played == n);
    assert_eq!((report.drops, report.connections), (1, 2));
    assert_eq!(driver.reconnects(), 1);
    assert!(
        i.dropped > 0 && i.reordered > 0 && i.duplicated > 0 && i.garbage > 0,
        "{i:?}"
    );
    let c = driver.counters();
    eprintln!("{n} samples; injected {i:?}; counted {c:?}");
    assert_eq!(c.received, i.sent, "{c:?} {i:?}");
    assert_eq!(c.lost, i.dropped, "{c:?} {i:?}");
    assert_eq!(c.out_of_order, i.reordered, "{c:?} {i:?}");
    assert_eq!(c.duplicated, i.duplicated, "{c:?} {i:?}");
    assert_eq!(c.malformed, i.garbage, "{c:?} {i:?}");
    assert_eq!(got.len() as u64, n - i.dropped);
    assert_eq!(
        got.iter().filter(|s| s.arrival == Arrival::Late).count() as u64,
        i.reordered
    );

    for s in &got {
        let k = (s.sequence as u32).wrapping_sub(config.first_sequence) as usize;
        let want = &truth[k];
        let have = &s.stamped.sample;
        assert_eq!(have.side, side);
        // Pressures are multiples of 0.25 N/cm² on both sides: exact.
        assert_eq!(have.pressure_n_cm2, want.pressure_n_cm2, "sample {k}");
        assert!((have.device_time_s - want.device_time_s).abs() <= 0.5e-4 + 1e-9);
        assert_eq!(s.stamped.stamp.device_time_s, Some(have.device_time_s));
        let close = |a: f32, b: f32, step: f32| (a - b).abs() <= step / 2.0 + 1e-5;
        for j in 0..3 {
            assert!(close(
                have.acceleration_g[j],
                want.acceleration_g[j],
                1.0 / 2048.0
            ));
            assert!(close(
                have.angular_rate_dps[j],
                want.angular_rate_dps[j],
                0.07
            ));
        }
        assert!(close(have.total_force_n, want.total_force_n, 1.0));
        assert!(close(have.cop.x, want.cop.x, 1e-4) && close(have.cop.y, want.cop.y, 1e-4));
    }
}

#[tokio::test]
async fn ble_real_time_pace_follows_the_device_clock() {
    let take = take();
    let truth: Vec<_> = take_samples(&take, Side::Left)
        .into_iter()
        .take(31)
        .collect();
    let span = truth[30].device_time_s - truth[0].device_time_s;
    let config = SimBleConfig {
        speed: 2.0,
        ..SimBleConfig::default()
    };
    let mut driver = BleInsoleDriver::new(
        SimBleTransport::new(truth, Side::Left, &config),
        driver_config(),
    );
    let t0 = std::time::Instant::now();
    let mut host = Vec::new();
    for _ in 0..31 {
        let s = driver.next().await.expect("sample").expect("no error");
        host.push(s.stamped.stamp.host_time_s);
    }
    let elapsed = t0.elapsed().as_secs_f64();
    // 0.3 s of device time at twice real time: about 0.15 s.
    assert!(
        elapsed >= span / 2.0 * 0.9 && elapsed < span / 2.0 + 0.5,
        "{elapsed} for {span}"
    );
    assert!(host.windows(2).all(|w| w[1] >= w[0]));
}

#[tokio::test]
async fn ble_the_scan_filter_selects_the_side() {
    let take = take();
    let config = SimBleConfig {
        speed: 0.0,
        ..SimBleConfig::default()
    };
    let sim = SimBleTransport::from_take(&take, Side::Left, &config);
    assert_eq!(
        sim.peripheral().name.as_deref(),
        Some("underfoot-insole-L-SIM0001")
    );
    let mut c = driver_config();
    c.filter.name = Some("underfoot-insole-R".into());
    let mut driver = BleInsoleDriver::new(sim, c);
    let e = driver.next().await.unwrap().unwrap_err();
    assert!(matches!(e, BleError::NotFound { .. }), "{e}");
}
