//! The instability detector on synthetic spectrum sequences (docs/model.md §3).
//!
//! Spectra are built from chosen percent differences with values that are exact in binary
//! (P(2) = 4, P(1) = 4·(1 + pct/100) with pct a multiple of 25), so the expected averages are
//! exact and compared with `==`.

use granhcs_gpu::detector::{detect, Detector, DetectorResult, Field, Reference, Rule};

/// A vortex sample with percent difference `pct` (P(1) vs P(2)) and a growing tail.
fn p_sample(pct: f64) -> Vec<f64> {
    vec![4.0 * (1.0 + pct / 100.0), 4.0, 16.0, 32.0]
}

/// Run the vortex detector over samples every 10 cpp.
fn vortex(pcts: &[f64]) -> DetectorResult {
    let samples: Vec<Vec<f64>> = pcts.iter().map(|&p| p_sample(p)).collect();
    detect(
        Field::Vortex,
        samples
            .iter()
            .enumerate()
            .map(|(i, s)| (10.0 * (i + 1) as f64, s.as_slice())),
    )
    .unwrap()
}

fn cluster(samples: &[[f64; 3]]) -> DetectorResult {
    detect(
        Field::Cluster,
        samples
            .iter()
            .enumerate()
            .map(|(i, s)| (10.0 * (i + 1) as f64, s.as_slice())),
    )
    .unwrap()
}

const NEVER: DetectorResult = DetectorResult {
    unstable: false,
    onset_cpp: None,
    mean_pct_diff: None,
    shell: None,
};

#[test]
fn a_homogeneous_run_never_starts_averaging() {
    assert_eq!(vortex(&[-50.0; 40]), NEVER);
    assert_eq!(cluster(&[[1.0, 2.0, 4.0]; 40]), NEVER);
}

#[test]
fn a_single_spike_or_two_in_a_row_do_not_count() {
    assert_eq!(vortex(&[-50.0, -50.0, 75.0, -50.0, -50.0]), NEVER);
    assert_eq!(
        vortex(&[-50.0, 75.0, 75.0, -25.0, 75.0, 75.0, -50.0]),
        NEVER
    );
    // Two in a row at the very end of the run are not enough either.
    assert_eq!(vortex(&[-50.0, 75.0, 75.0]), NEVER);
}

#[test]
fn exactly_three_in_a_row_start_averaging_at_the_third_and_include_it() {
    // Samples at cpp 10, 20, …: excited at 30, 40, 50; averaging starts at cpp 50 and runs over
    // 50, 60, 70: (25 + 50 − 25)/3 = 50/3.
    let r = vortex(&[-50.0, -25.0, 75.0, 75.0, 25.0, 50.0, -25.0]);
    assert_eq!(r.onset_cpp, Some(50.0));
    assert_eq!(r.mean_pct_diff, Some(50.0 / 3.0));
    assert_eq!(r.shell, Some(1));
    assert!(r.unstable);
}

#[test]
fn a_broken_streak_restarts_the_count() {
    // Excited, excited, not, then three: onset at the third of the second streak (cpp 60).
    let r = vortex(&[75.0, 75.0, -25.0, 25.0, 25.0, 25.0]);
    assert_eq!(r.onset_cpp, Some(60.0));
    assert_eq!(r.mean_pct_diff, Some(25.0));
}

#[test]
fn an_excitation_that_dies_away_is_judged_by_the_average() {
    // Three small excitations, then the spectrum relaxes for good: mean (25 − 7·25)/… < 0.
    let mut pcts = vec![-50.0, 25.0, 25.0, 25.0];
    pcts.extend([-25.0; 7]);
    let r = vortex(&pcts);
    assert_eq!(r.onset_cpp, Some(40.0));
    assert_eq!(r.mean_pct_diff, Some((25.0 - 7.0 * 25.0) / 8.0));
    assert!(!r.unstable, "averaging started but the average is negative");
    // A strong excitation that later relaxes a little stays unstable.
    let r = vortex(&[200.0, 200.0, 200.0, -25.0, -25.0, -25.0]);
    assert_eq!(r.mean_pct_diff, Some((200.0 - 3.0 * 25.0) / 4.0));
    assert!(r.unstable);
}

#[test]
fn two_clusters_excite_shell_two_against_shell_three() {
    // R(1) < R(2) but R(2) > R(3): the period-L/2 wave of paper Fig. 2c. 100·(6 − 4)/4 = 50.
    let r = cluster(&[
        [1.0, 2.0, 4.0],
        [2.0, 6.0, 4.0],
        [2.0, 6.0, 4.0],
        [2.0, 6.0, 4.0],
    ]);
    assert_eq!(r.onset_cpp, Some(40.0));
    assert_eq!(r.shell, Some(2));
    assert_eq!(r.mean_pct_diff, Some(50.0));
    assert!(r.unstable);
    // The vortex rule on the same numbers (read as P) sees nothing: P(1) < P(2) throughout.
    let as_p = detect(
        Field::Vortex,
        [[2.0, 6.0, 4.0]; 4]
            .iter()
            .enumerate()
            .map(|(i, s)| (i as f64, s.as_slice())),
    )
    .unwrap();
    assert_eq!(as_p, NEVER);
}

#[test]
fn one_cluster_that_splits_into_two_stays_clustered() {
    // R(1) > R(2) for three samples (pct 100), then the cluster halves: R(2) > R(3) by 25%
    // while R(1) < R(2) (pct −60). The per-sample difference follows the excited shell, so the
    // average over the third sample and the two after it is (100 + 2·25)/3 = 50, and not
    // (100 − 2·60)/3 < 0, which a shell fixed at onset would give.
    let r = cluster(&[
        [8.0, 4.0, 2.0],
        [8.0, 4.0, 2.0],
        [8.0, 4.0, 2.0],
        [2.0, 5.0, 4.0],
        [2.0, 5.0, 4.0],
    ]);
    assert_eq!(r.shell, Some(1));
    assert_eq!(r.mean_pct_diff, Some(50.0));
    assert!(r.unstable);
}

#[test]
fn ties_are_not_excitations_and_a_zero_average_is_stable() {
    // P(1) = P(2) exactly, forever: no excitation.
    assert_eq!(vortex(&[0.0; 10]), NEVER);
    // Three excitations and then a tie: a tie does not stop the averaging, it adds 0.
    let r = vortex(&[25.0, 25.0, 25.0, 0.0]);
    assert_eq!(r.mean_pct_diff, Some(25.0 / 2.0));
    // An average of exactly 0 (the third excited sample, +25, then −25) is not > 0.
    let r = vortex(&[25.0, 25.0, 25.0, -25.0]);
    assert_eq!(r.mean_pct_diff, Some(0.0));
    assert!(!r.unstable);
    // Equal differences on both cluster shells: shell 1 wins. R = 4, 2, 1: both 100%.
    let r = cluster(&[[4.0, 2.0, 1.0]; 3]);
    assert_eq!(r.shell, Some(1));
    assert_eq!(r.mean_pct_diff, Some(100.0));
}

#[test]
fn bad_samples_are_errors_and_leave_the_detector_unchanged() {
    let mut d = Detector::new(Field::Cluster);
    d.push(10.0, &[8.0, 4.0, 2.0]).unwrap();
    let before = d.clone();
    assert!(d.push(20.0, &[8.0, 4.0]).is_err(), "too few shells");
    assert!(d.push(20.0, &[8.0, f64::NAN, 2.0]).is_err(), "NaN");
    assert!(
        d.push(20.0, &[8.0, 4.0, 0.0]).is_err(),
        "zero reference shell"
    );
    assert!(d.push(20.0, &[8.0, -4.0, 2.0]).is_err(), "negative");
    assert!(d.push(10.0, &[8.0, 4.0, 2.0]).is_err(), "repeated cpp");
    assert_eq!(d, before);
    // A zero first shell is a legitimate value (no power at k = 2π).
    assert!(d.push(20.0, &[0.0, 4.0, 2.0]).is_ok());
}

#[test]
fn the_result_serialises_with_exactly_the_result_json_keys() {
    let r = vortex(&[25.0, 25.0, 25.0]);
    let json = serde_json::to_value(&r).unwrap();
    let keys: Vec<&String> = json.as_object().unwrap().keys().collect();
    assert_eq!(keys, ["unstable", "onset_cpp", "mean_pct_diff", "shell"]);
    assert_eq!(json["onset_cpp"], 30.0);
    let never = serde_json::to_value(NEVER).unwrap();
    assert!(never["onset_cpp"].is_null() && never["shell"].is_null());
    let back: DetectorResult = serde_json::from_value(json).unwrap();
    assert_eq!(back, r);
}

#[test]
fn the_pair_of_detectors_takes_a_sample_into_both_or_neither() {
    use granhcs_gpu::detector::Detectors;
    let mut d = Detectors::new();
    for cpp in [10.0, 20.0, 30.0] {
        // P excited (25%), R homogeneous.
        d.push(cpp, &[1.0, 2.0, 4.0], &p_sample(25.0)).unwrap();
    }
    let before = d.clone();
    // A bad R must not let the vortex detector advance alone.
    assert!(d
        .push(40.0, &[1.0, f64::NAN, 4.0], &p_sample(25.0))
        .is_err());
    assert_eq!(d, before);
    let (vortex, cluster) = d.results();
    assert_eq!(vortex.onset_cpp, Some(30.0));
    assert!(vortex.unstable);
    assert_eq!(cluster, NEVER);
}

/// The vortex detector with `rule` over samples every 10 cpp (cpp 10, 20, …).
fn vortex_with(rule: Rule, samples: &[Vec<f64>]) -> DetectorResult {
    let mut d = Detector::with_rule(Field::Vortex, rule);
    for (i, s) in samples.iter().enumerate() {
        d.push(10.0 * (i + 1) as f64, s).unwrap();
    }
    d.result()
}

/// Each parameter of [`Rule`] does what its name says, on sequences where it is the only thing
/// that decides (the detector study, issue 26 item 4, relies on each changing one thing). The
/// expected verdicts follow from the module docs' rule by hand; values exact in binary as above.
#[test]
fn each_rule_parameter_changes_the_verdict_it_names() {
    let paper = Rule::PAPER;
    let sample = |pct: f64| p_sample(pct);
    // One excited sample (+25%), then +0% ties: the paper never starts (3 needed), a rule of 1
    // starts at cpp 10 and averages (25 + 0 + 0 + 0)/4 > 0: unstable.
    let once: Vec<Vec<f64>> = [25.0, 0.0, 0.0, 0.0].iter().map(|&p| sample(p)).collect();
    assert_eq!(vortex_with(paper, &once).onset_cpp, None);
    let one = Rule {
        consecutive: 1,
        ..paper
    };
    let r = vortex_with(one, &once);
    assert_eq!(
        (r.onset_cpp, r.mean_pct_diff, r.unstable),
        (Some(10.0), Some(6.25), true)
    );
    // Excited from the start: the paper's onset at the third sample (cpp 30); no onset before
    // cpp 50 makes the third sample from cpp 50 on (cpp 70) the onset.
    let always: Vec<Vec<f64>> = (0..8).map(|_| sample(25.0)).collect();
    assert_eq!(vortex_with(paper, &always).onset_cpp, Some(30.0));
    let late = Rule {
        earliest_onset_cpp: 50.0,
        ..paper
    };
    assert_eq!(vortex_with(late, &always).onset_cpp, Some(70.0));
    // +25% samples are not excited above 50%: no onset; above 10% they are.
    let high = Rule {
        excited_above_pct: 50.0,
        ..paper
    };
    assert_eq!(vortex_with(high, &always).onset_cpp, None);
    let low = Rule {
        excited_above_pct: 10.0,
        ..paper
    };
    assert_eq!(vortex_with(low, &always).onset_cpp, Some(30.0));
    // A mean of +25% is unstable above 0% and above 10%, stable above 50%, with the same onset.
    for (above, unstable) in [(0.0, true), (10.0, true), (50.0, false)] {
        let r = vortex_with(
            Rule {
                unstable_above_pct: above,
                ..paper
            },
            &always,
        );
        assert_eq!(
            (r.onset_cpp, r.unstable),
            (Some(30.0), unstable),
            "above {above}%"
        );
    }
    // P = 5, 4, 8, 8: +25% against the next shell, (5 − 20/3)/(20/3) = −25% against the mean of
    // shells 2–4: excited under the paper, never against the higher shells.
    let dip: Vec<Vec<f64>> = (0..5).map(|_| vec![5.0, 4.0, 8.0, 8.0]).collect();
    assert!(vortex_with(paper, &dip).unstable);
    let higher = Rule {
        reference: Reference::HigherShells,
        ..paper
    };
    let r = vortex_with(higher, &dip);
    assert_eq!((r.onset_cpp, r.unstable), (None, false));
    // Against the higher shells a sample needs 4 shells; the paper's vortex rule needs 2.
    let mut d = Detector::with_rule(Field::Vortex, higher);
    assert!(d.push(10.0, &[5.0, 4.0, 8.0]).is_err());
    assert!(Detector::new(Field::Vortex).push(10.0, &[5.0, 4.0]).is_ok());
}
