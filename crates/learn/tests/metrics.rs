//! Metrics on hand-computed examples.

use learn::{balanced_accuracy, pr_curve, precision_recall, roc_auc, roc_curve, Confusion};

const T: bool = true;
const F: bool = false;

#[test]
fn balanced_accuracy_by_hand() {
    // Positives score 0.9, 0.6, 0.2 (2 of 3 found); negatives 0.7, 0.1, 0.3,
    // 0.4 (3 of 4 rejected): (2/3 + 3/4) / 2 = 17/24.
    let s = [0.9, 0.6, 0.2, 0.7, 0.1, 0.3, 0.4];
    let l = [T, T, T, F, F, F, F];
    let b = balanced_accuracy(&s, &l, 0.5).unwrap();
    assert!((b - 17.0 / 24.0).abs() < 1e-15, "{b}");
    let c = Confusion::new(&s, &l, 0.5).unwrap();
    assert_eq!((c.tp, c.fp, c.tn, c.fn_), (2, 1, 3, 1));
    // The threshold is inclusive.
    let c = Confusion::new(&[0.5], &[T], 0.5).unwrap();
    assert_eq!(c.tp, 1);
    let pr = precision_recall(&s, &l, 0.5).unwrap();
    assert!((pr.precision.unwrap() - 2.0 / 3.0).abs() < 1e-15);
    assert!((pr.recall - 2.0 / 3.0).abs() < 1e-15);
    assert_eq!(precision_recall(&s, &l, 2.0).unwrap().precision, None);
    // Balanced accuracy is blind to class imbalance: duplicating the
    // negatives does not change it.
    let s2: Vec<f64> = s.iter().chain(&s[3..]).copied().collect();
    let l2: Vec<bool> = l.iter().chain(&l[3..]).copied().collect();
    assert!((balanced_accuracy(&s2, &l2, 0.5).unwrap() - b).abs() < 1e-15);
}

#[test]
fn auc_with_ties_by_hand() {
    // Pairs (pos, neg): (0.4, 0.1) 1, (0.4, 0.4) 1/2, (0.8, 0.1) 1,
    // (0.8, 0.4) 1: 3.5 / 4.
    let auc = roc_auc(&[0.1, 0.4, 0.4, 0.8], &[F, T, F, T]).unwrap();
    assert!((auc - 0.875).abs() < 1e-15, "{auc}");
    assert_eq!(roc_auc(&[0.3; 5], &[T, F, T, F, F]).unwrap(), 0.5);
    assert_eq!(roc_auc(&[0.9, 0.8, 0.1], &[T, T, F]).unwrap(), 1.0);
    assert_eq!(roc_auc(&[0.1, 0.2, 0.9], &[T, T, F]).unwrap(), 0.0);
    // Brute force over pairs on a bigger tied example.
    let s: Vec<f64> = (0..60).map(|i| ((i * 37) % 7) as f64 / 7.0).collect();
    let l: Vec<bool> = (0..60).map(|i| (i * 13) % 5 < 2).collect();
    let mut num = 0.0;
    let mut den = 0.0;
    for i in 0..60 {
        for j in 0..60 {
            if l[i] && !l[j] {
                den += 1.0;
                num += if s[i] > s[j] {
                    1.0
                } else if s[i] == s[j] {
                    0.5
                } else {
                    0.0
                };
            }
        }
    }
    assert!((roc_auc(&s, &l).unwrap() - num / den).abs() < 1e-12);
}

#[test]
fn curves_by_hand() {
    let s = [0.1, 0.4, 0.4, 0.8];
    let l = [F, T, F, T];
    let roc = roc_curve(&s, &l).unwrap();
    let pts: Vec<(f64, f64)> = roc.iter().map(|p| (p.fpr, p.tpr)).collect();
    assert_eq!(pts, vec![(0.0, 0.0), (0.0, 0.5), (0.5, 1.0), (1.0, 1.0)]);
    assert!(roc[0].threshold.is_infinite());
    // Trapezoids under the ROC curve give the rank AUC.
    let area: f64 = pts
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) * (w[1].1 + w[0].1) / 2.0)
        .sum();
    assert!((area - roc_auc(&s, &l).unwrap()).abs() < 1e-15);
    let pr = pr_curve(&s, &l).unwrap();
    let pts: Vec<(f64, f64, f64)> = pr
        .iter()
        .map(|p| (p.threshold, p.precision, p.recall))
        .collect();
    assert_eq!(
        pts,
        vec![(0.8, 1.0, 0.5), (0.4, 2.0 / 3.0, 1.0), (0.1, 0.5, 1.0)]
    );
}

#[test]
fn metric_errors() {
    assert!(balanced_accuracy(&[0.1, 0.2], &[T, T], 0.5).is_err());
    assert!(roc_auc(&[0.1, 0.2], &[F, F]).is_err());
    assert!(roc_auc(&[0.1], &[F, T]).is_err());
    assert!(roc_auc(&[f64::NAN, 0.2], &[F, T]).is_err());
    assert!(pr_curve(&[0.1, 0.2], &[F, F]).is_err());
    assert!(precision_recall(&[0.1], &[F], 0.5).is_err());
}
