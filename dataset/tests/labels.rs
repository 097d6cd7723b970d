//! Contact labels from simulated pressures (through the files and the sync)
//! against the simulator's truth: at least 99 % of label-frames agree with the
//! physical contacts, and at least 99 % of frames agree in all four labels with
//! Γ applied to the noise-free truth vGRF.

use underfoot_dataset::vgrf::vgrf;
use underfoot_dataset::{ContactParams, contacts};
use underfoot_drivers::CELL_COUNT;
use underfoot_sim::session::session_subjects;
use underfoot_sim::{Activity, Take, TakeConfig};
use underfoot_sync::{SyncOptions, read_take, sync_take};

#[test]
fn labels_from_pressures_agree_with_the_truth() {
    let mut agree = 0usize;
    let mut total = 0usize;
    let mut all_agree = 0usize;
    let mut frames_total = 0usize;
    let (mut ideal_all, mut ideal_labels, mut filter_all) = (0usize, 0usize, 0usize);
    for (i, activity) in [
        Activity::Walk,
        Activity::Run,
        Activity::Hop,
        Activity::StairsDown,
        Activity::Idle,
        Activity::Sit,
        Activity::WalkBackward,
        Activity::Obstacle,
    ]
    .into_iter()
    .enumerate()
    {
        let seed = 40 + i as u64;
        let subject = &session_subjects(3, seed)[i % 3];
        let take = Take::new(
            subject,
            activity.name(),
            &TakeConfig::new(activity, 15.0),
            seed,
        );
        let (mvnx, text) = take.file_bytes().unwrap();
        let (motion, insoles) = read_take(&mvnx[..], "take.mvnx", &text[..], "take.txt").unwrap();
        let r = sync_take(
            activity.name(),
            &motion,
            [&insoles[0], &insoles[1]],
            &SyncOptions::default(),
        )
        .unwrap();
        let truth = take.truth_frames();
        let a = &r.take;
        let size = subject.subject.insole_size;
        let mass = subject.subject.weight_kg;
        let measured: Vec<Vec<[f32; CELL_COUNT]>> = a
            .insoles
            .iter()
            .map(|ins| {
                ins.pressure_n_cm2
                    .iter()
                    .map(|p| {
                        vgrf(p, size, mass)
                            .unwrap()
                            .map(|x| if x.is_finite() { x } else { 0.0 })
                    })
                    .collect()
            })
            .collect();
        let labels = contacts([&measured[0], &measured[1]], &ContactParams::default());
        // Γ applied to the noise-free truth vGRF: what the labels would be from
        // perfect insoles, so that Γ's own smoothing is told apart from the pipeline.
        let truth_vgrf: Vec<Vec<[f32; CELL_COUNT]>> = (0..2)
            .map(|s| truth.iter().map(|f| f.vgrf[s]).collect())
            .collect();
        let ideal = contacts([&truth_vgrf[0], &truth_vgrf[1]], &ContactParams::default());
        let (mut take_agree, mut take_total) = (0, 0);
        for k in 0..a.frames() {
            if !(a.insoles[0].present[k] && a.insoles[1].present[k]) {
                continue;
            }
            let t = truth[(a.time_s[k] * 100.0).round() as usize].contact;
            let ours = [
                [labels[0].heel[k], labels[0].toe[k]],
                [labels[1].heel[k], labels[1].toe[k]],
            ];
            let same = (0..2)
                .flat_map(|s| (0..2).map(move |l| (s, l)))
                .filter(|&(s, l)| ours[s][l] == t[s][l])
                .count();
            let g = (a.time_s[k] * 100.0).round() as usize;
            let ideal_k = [
                [ideal[0].heel[g], ideal[0].toe[g]],
                [ideal[1].heel[g], ideal[1].toe[g]],
            ];
            let same_ideal = (0..2)
                .flat_map(|s| (0..2).map(move |l| (s, l)))
                .filter(|&(s, l)| ours[s][l] == ideal_k[s][l])
                .count();
            ideal_all += usize::from(same_ideal == 4);
            ideal_labels += same_ideal;
            let same_truth_ideal = (0..2)
                .flat_map(|s| (0..2).map(move |l| (s, l)))
                .filter(|&(s, l)| ideal_k[s][l] == t[s][l])
                .count();
            filter_all += usize::from(same_truth_ideal == 4);
            take_agree += same;
            take_total += 4;
            all_agree += usize::from(same == 4);
            frames_total += 1;
        }
        println!(
            "{:13} labels agree on {:.2} % of {} label-frames",
            activity.name(),
            100.0 * take_agree as f64 / take_total as f64,
            take_total
        );
        agree += take_agree;
        total += take_total;
    }
    let rate = agree as f64 / total as f64;
    let frame_rate = all_agree as f64 / frames_total as f64;
    println!(
        "overall: {:.2} % of labels, {:.2} % of frames with all four",
        100.0 * rate,
        100.0 * frame_rate
    );
    let ideal_rate = ideal_all as f64 / frames_total as f64;
    println!(
        "against Γ of the noise-free vGRF: {:.2} % of labels, {:.2} % of frames with all four; \
         Γ of the noise-free vGRF against the thresholds: {:.2} % of frames with all four",
        100.0 * ideal_labels as f64 / (4 * frames_total) as f64,
        100.0 * ideal_rate,
        100.0 * filter_all as f64 / frames_total as f64
    );
    // Against the physical truth (instantaneous thresholds), per label: Γ's
    // smoothing and majority filter move edges by a frame, so all four labels of
    // a frame agree less often (about 96.5 %) by Γ's own definition.
    assert!(rate >= 0.99, "labels agree on {:.2} %", 100.0 * rate);
    assert!(
        frame_rate >= 0.95,
        "all four agree on {:.2} %",
        100.0 * frame_rate
    );
    // Against Γ on the noise-free vGRF, every frame with all four labels: this is
    // what the pipeline (files, sync, gaps, vGRF, Γ) must reproduce.
    assert!(
        ideal_rate >= 0.99,
        "all four agree with Γ of the noise-free vGRF on {:.2} %",
        100.0 * ideal_rate
    );
}
