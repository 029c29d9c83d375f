//! Class balancing by sampling negatives.
//!
//! Grasp points are rare: an image has a few positive patches among hundreds
//! of negatives. Training keeps every positive and a seeded random subset of
//! the negatives (`negatives_per_positive` of them per positive), which both
//! balances the classes (the paper reports accuracy on a balanced set,
//! Sec. 6.1) and bounds the training rows for the 2500-image set.

use rand::seq::index;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::{LearnError, Result};

/// Fixed mapping from a name to a 64-bit stream id (FNV-1a), so that the
/// random stream of a class-specific model depends only on the seed and the
/// class name, not on which other classes are trained alongside it.
pub fn stream_id(name: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The random generator used for sampling: ChaCha8 seeded with `seed`, on
/// stream `stream` (0 for the general model, [`stream_id`] of the class name
/// for a class-specific model).
pub fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Keeps every positive among `candidates` and a uniformly random subset of
/// `round(negatives_per_positive * positives)` negatives (all negatives if
/// there are fewer, or if `negatives_per_positive` is `None`). Returns the
/// kept row indices in increasing order.
pub fn balance_negatives(
    labels: &[bool],
    candidates: &[usize],
    negatives_per_positive: Option<f64>,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<usize>> {
    if let Some(r) = negatives_per_positive {
        if !(r.is_finite() && r > 0.0) {
            return Err(LearnError::Parameter {
                name: "negatives_per_positive",
                reason: format!("{r} is not a finite value > 0"),
            });
        }
    }
    crate::features::check_rows(candidates, labels.len())?;
    let (pos, neg): (Vec<usize>, Vec<usize>) = candidates.iter().partition(|&&r| labels[r]);
    let keep_neg = match negatives_per_positive {
        None => neg.len(),
        Some(r) => ((r * pos.len() as f64).round() as usize).min(neg.len()),
    };
    let mut kept = pos;
    if keep_neg == neg.len() {
        kept.extend_from_slice(&neg);
    } else {
        kept.extend(
            index::sample(rng, neg.len(), keep_neg)
                .into_iter()
                .map(|i| neg[i]),
        );
    }
    kept.sort_unstable();
    Ok(kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_all_positives_and_the_requested_ratio() {
        let labels: Vec<bool> = (0..1000).map(|i| i % 20 == 0).collect(); // 50 positives
        let cand: Vec<usize> = (0..1000).collect();
        let kept = balance_negatives(&labels, &cand, Some(2.0), &mut rng_for(7, 0)).unwrap();
        let pos = kept.iter().filter(|&&r| labels[r]).count();
        assert_eq!(pos, 50);
        assert_eq!(kept.len() - pos, 100);
        assert!(kept.windows(2).all(|w| w[0] < w[1]));
        let again = balance_negatives(&labels, &cand, Some(2.0), &mut rng_for(7, 0)).unwrap();
        assert_eq!(kept, again);
        let other = balance_negatives(&labels, &cand, Some(2.0), &mut rng_for(8, 0)).unwrap();
        assert_ne!(kept, other);
        let stream = balance_negatives(&labels, &cand, Some(2.0), &mut rng_for(7, 1)).unwrap();
        assert_ne!(kept, stream);
        // Ratio larger than available: everything.
        let all = balance_negatives(&labels, &cand, Some(100.0), &mut rng_for(7, 0)).unwrap();
        assert_eq!(all, cand);
        assert_eq!(
            balance_negatives(&labels, &cand, None, &mut rng_for(7, 0)).unwrap(),
            cand
        );
        assert!(balance_negatives(&labels, &cand, Some(-1.0), &mut rng_for(7, 0)).is_err());
    }
}
