//! Evaluation metrics for patch classification and orientation.
//!
//! The paper's 94.2% (Sec. 6.1) is accuracy "evaluated on a balanced test
//! set"; on an unbalanced one the same quantity is the balanced accuracy, the
//! mean of the true-positive and true-negative rates. A patch is predicted
//! positive when its score is `>= threshold` (0.5 for the paper's figure).

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::orientation::angle_difference_mod_pi;

fn check(metric: &'static str, scores: &[f64], labels: &[bool]) -> Result<(usize, usize)> {
    if scores.len() != labels.len() {
        return Err(LearnError::Metric {
            metric,
            reason: format!("{} scores for {} labels", scores.len(), labels.len()),
        });
    }
    if let Some(i) = scores.iter().position(|s| !s.is_finite()) {
        return Err(LearnError::Metric {
            metric,
            reason: format!("score {} at index {i} is not finite", scores[i]),
        });
    }
    let pos = labels.iter().filter(|&&l| l).count();
    Ok((pos, labels.len() - pos))
}

fn need_both(metric: &'static str, pos: usize, neg: usize) -> Result<()> {
    if pos == 0 || neg == 0 {
        return Err(LearnError::Metric {
            metric,
            reason: format!("needs both classes, got {pos} positives and {neg} negatives"),
        });
    }
    Ok(())
}

/// Counts at a threshold.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confusion {
    pub tp: usize,
    pub fp: usize,
    pub tn: usize,
    pub fn_: usize,
}

impl Confusion {
    pub fn new(scores: &[f64], labels: &[bool], threshold: f64) -> Result<Self> {
        check("confusion", scores, labels)?;
        let mut c = Confusion {
            tp: 0,
            fp: 0,
            tn: 0,
            fn_: 0,
        };
        for (&s, &l) in scores.iter().zip(labels) {
            match (s >= threshold, l) {
                (true, true) => c.tp += 1,
                (true, false) => c.fp += 1,
                (false, false) => c.tn += 1,
                (false, true) => c.fn_ += 1,
            }
        }
        Ok(c)
    }

    /// True-positive rate (recall); `None` without positives.
    pub fn tpr(&self) -> Option<f64> {
        ratio(self.tp, self.tp + self.fn_)
    }

    /// True-negative rate; `None` without negatives.
    pub fn tnr(&self) -> Option<f64> {
        ratio(self.tn, self.tn + self.fp)
    }

    /// Precision; `None` when nothing is predicted positive.
    pub fn precision(&self) -> Option<f64> {
        ratio(self.tp, self.tp + self.fp)
    }
}

fn ratio(a: usize, b: usize) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

/// `(TPR + TNR) / 2` at `threshold`.
pub fn balanced_accuracy(scores: &[f64], labels: &[bool], threshold: f64) -> Result<f64> {
    let (pos, neg) = check("balanced accuracy", scores, labels)?;
    need_both("balanced accuracy", pos, neg)?;
    let c = Confusion::new(scores, labels, threshold)?;
    Ok(0.5 * (c.tpr().unwrap_or(0.0) + c.tnr().unwrap_or(0.0)))
}

/// Precision and recall at a threshold.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrecisionRecall {
    /// `None` when no sample scores at or above the threshold.
    pub precision: Option<f64>,
    pub recall: f64,
}

pub fn precision_recall(
    scores: &[f64],
    labels: &[bool],
    threshold: f64,
) -> Result<PrecisionRecall> {
    let (pos, _) = check("precision/recall", scores, labels)?;
    if pos == 0 {
        return Err(LearnError::Metric {
            metric: "precision/recall",
            reason: "recall needs at least one positive".into(),
        });
    }
    let c = Confusion::new(scores, labels, threshold)?;
    Ok(PrecisionRecall {
        precision: c.precision(),
        recall: c.tpr().unwrap_or(0.0),
    })
}

/// Exact ROC AUC by ranking (Mann-Whitney U): the probability that a random
/// positive scores above a random negative, ties counting one half (tied
/// scores share their mid-rank).
pub fn roc_auc(scores: &[f64], labels: &[bool]) -> Result<f64> {
    let (pos, neg) = check("ROC AUC", scores, labels)?;
    need_both("ROC AUC", pos, neg)?;
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]));
    let mut pos_rank_sum = 0.0;
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && scores[order[j + 1]] == scores[order[i]] {
            j += 1;
        }
        // Ranks i+1 ..= j+1 share their mean.
        let mid = 0.5 * ((i + 1) as f64 + (j + 1) as f64);
        let p_in_group = order[i..=j].iter().filter(|&&k| labels[k]).count();
        pos_rank_sum += mid * p_in_group as f64;
        i = j + 1;
    }
    let (p, n) = (pos as f64, neg as f64);
    Ok((pos_rank_sum - p * (p + 1.0) / 2.0) / (p * n))
}

/// Sorted distinct thresholds, highest first, with cumulative (tp, fp) when
/// everything scoring `>= threshold` is called positive.
fn sweep(scores: &[f64], labels: &[bool]) -> Vec<(f64, usize, usize)> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    let mut out = Vec::new();
    let (mut tp, mut fp) = (0, 0);
    let mut i = 0;
    while i < order.len() {
        let t = scores[order[i]];
        while i < order.len() && scores[order[i]] == t {
            if labels[order[i]] {
                tp += 1;
            } else {
                fp += 1;
            }
            i += 1;
        }
        out.push((t, tp, fp));
    }
    out
}

/// One point of a ROC curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RocPoint {
    pub threshold: f64,
    pub fpr: f64,
    pub tpr: f64,
}

/// ROC curve from (0, 0) (threshold +∞) through every distinct score.
pub fn roc_curve(scores: &[f64], labels: &[bool]) -> Result<Vec<RocPoint>> {
    let (pos, neg) = check("ROC curve", scores, labels)?;
    need_both("ROC curve", pos, neg)?;
    let mut pts = vec![RocPoint {
        threshold: f64::INFINITY,
        fpr: 0.0,
        tpr: 0.0,
    }];
    pts.extend(
        sweep(scores, labels)
            .into_iter()
            .map(|(t, tp, fp)| RocPoint {
                threshold: t,
                fpr: fp as f64 / neg as f64,
                tpr: tp as f64 / pos as f64,
            }),
    );
    Ok(pts)
}

/// One point of a precision-recall curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrPoint {
    pub threshold: f64,
    pub precision: f64,
    pub recall: f64,
}

/// Precision-recall points at every distinct score, from the highest
/// threshold (lowest recall) down to the lowest (recall 1).
pub fn pr_curve(scores: &[f64], labels: &[bool]) -> Result<Vec<PrPoint>> {
    let (pos, _) = check("PR curve", scores, labels)?;
    if pos == 0 {
        return Err(LearnError::Metric {
            metric: "PR curve",
            reason: "needs at least one positive".into(),
        });
    }
    Ok(sweep(scores, labels)
        .into_iter()
        .map(|(t, tp, fp)| PrPoint {
            threshold: t,
            precision: tp as f64 / (tp + fp) as f64,
            recall: tp as f64 / pos as f64,
        })
        .collect())
}

/// Fraction of predicted gripper angles within `tol_deg` degrees of the truth,
/// the angle difference taken modulo π (the Appendix's 30° requirement:
/// `orientation_accuracy(pred, truth, 30.0)`). Angles in radians.
pub fn orientation_accuracy(pred: &[f64], truth: &[f64], tol_deg: f64) -> Result<f64> {
    let metric = "orientation accuracy";
    if pred.len() != truth.len() || pred.is_empty() {
        return Err(LearnError::Metric {
            metric,
            reason: format!("{} predictions for {} true angles", pred.len(), truth.len()),
        });
    }
    if let Some(i) = (0..pred.len()).find(|&i| !(pred[i].is_finite() && truth[i].is_finite())) {
        return Err(LearnError::Metric {
            metric,
            reason: format!("non-finite angle at index {i}"),
        });
    }
    let tol = tol_deg.to_radians();
    let within = pred
        .iter()
        .zip(truth)
        .filter(|(&p, &t)| angle_difference_mod_pi(p, t) <= tol)
        .count();
    Ok(within as f64 / pred.len() as f64)
}
