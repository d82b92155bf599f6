//! Stamp association, exactly as evo's `sync.associate_trajectories` (nearest time).
//!
//! The trajectory with fewer poses drives (on a tie, the estimate drives). For each driver
//! stamp `s`, the other trajectory's stamps (shifted by the offset) are searched by bisection
//! (`numpy.searchsorted(side='right')`): of the two neighbours the nearer wins, a tie goes to
//! the earlier stamp; the pair is kept when `|Δt| ≤ max_diff`. Driver stamps outside
//! `[first − max_diff, last + max_diff]` of the other trajectory are skipped. There is no
//! one-to-one constraint and no interpolation.
//!
//! The offset is added to the estimate's stamps. As in evo it is applied to whichever
//! trajectory is searched: `+offset` to the estimate when it is the longer one, `−offset` to
//! the truth otherwise.

use crate::EvalError;
use crate::rows::RowCursor;

/// Association options (evo defaults: `max_diff_s = 0.01`, `offset_s = 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AssociationOptions {
    /// Largest accepted |Δt| (s).
    pub max_diff_s: f64,
    /// Added to the estimate's stamps (s).
    pub offset_s: f64,
}

impl Default for AssociationOptions {
    fn default() -> Self {
        AssociationOptions {
            max_diff_s: 0.01,
            offset_s: 0.0,
        }
    }
}

/// Matched index pairs, in the driver's order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Association {
    /// Indices into the estimate.
    pub est: Vec<usize>,
    /// Indices into the truth.
    pub truth: Vec<usize>,
}

impl Association {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.est.len()
    }
    /// True when nothing matched.
    pub fn is_empty(&self) -> bool {
        self.est.is_empty()
    }
}

/// For each `driver` stamp, the index of the nearest `other` stamp (after adding
/// `offset_other` to `other`), kept when within `max_diff`. `other` must be sorted.
/// Returns (driver indices, other indices).
pub fn matching_time_indices(
    driver: &[f64],
    other: &[f64],
    max_diff: f64,
    offset_other: f64,
) -> (Vec<usize>, Vec<usize>) {
    let mut out_d = Vec::with_capacity(driver.len());
    let mut out_o = Vec::with_capacity(driver.len());
    if other.is_empty() {
        return (out_d, out_o);
    }
    let shifted: std::borrow::Cow<[f64]> = if offset_other == 0.0 {
        std::borrow::Cow::Borrowed(other)
    } else {
        std::borrow::Cow::Owned(other.iter().map(|s| s + offset_other).collect())
    };
    let first = shifted[0];
    let last = shifted[shifted.len() - 1];
    for (i, &s) in driver.iter().enumerate() {
        if s < first - max_diff || s > last + max_diff {
            continue;
        }
        // searchsorted(side='right'): number of elements <= s.
        let j = shifted.partition_point(|&x| x <= s);
        let k = if j == 0 {
            0
        } else if j == shifted.len() || (shifted[j - 1] - s).abs() <= (shifted[j] - s).abs() {
            j - 1
        } else {
            j
        };
        if (shifted[k] - s).abs() <= max_diff {
            out_d.push(i);
            out_o.push(k);
        }
    }
    (out_d, out_o)
}

/// Associates estimate and truth stamps as evo does (see the module docs).
pub fn associate(
    est_stamps: &[f64],
    truth_stamps: &[f64],
    opts: &AssociationOptions,
) -> Association {
    if est_stamps.len() > truth_stamps.len() {
        // evo: the second trajectory (the estimate) is longer; the truth drives and the
        // estimate's stamps are shifted by +offset.
        let (t, e) =
            matching_time_indices(truth_stamps, est_stamps, opts.max_diff_s, opts.offset_s);
        Association { est: e, truth: t }
    } else {
        let (e, t) =
            matching_time_indices(est_stamps, truth_stamps, opts.max_diff_s, -opts.offset_s);
        Association { est: e, truth: t }
    }
}

/// [`matching_time_indices`] over two row streams sorted by stamp (column 0 of each row), in
/// constant memory: for each driver row, in order, `on_pair(driver_row, other_row)` with the
/// other row of the nearest stamp (a tie takes the earlier) when it lies within `max_diff`.
/// `other_span` is the other stream's first and last stamp. The pairs are those of
/// [`matching_time_indices`] on the same stamps, in the same order.
pub fn match_streams(
    (driver, driver_width): (&mut dyn RowCursor, usize),
    (other, other_width): (&mut dyn RowCursor, usize),
    other_span: (f64, f64),
    max_diff: f64,
    offset_other: f64,
    mut on_pair: impl FnMut(&[f64], &[f64]) -> Result<(), EvalError>,
) -> Result<(), EvalError> {
    let shift = |x: f64| {
        if offset_other == 0.0 {
            x
        } else {
            x + offset_other
        }
    };
    let (first, last) = (shift(other_span.0), shift(other_span.1));
    let mut d = vec![0.0; driver_width];
    // `prev` is the last other row with a stamp ≤ the driver's (index j − 1), `cur` the first
    // after it (index j); both move forward only, as the driver's stamps do.
    let mut prev = vec![0.0; other_width];
    let mut cur = vec![0.0; other_width];
    let mut have_prev = false;
    let mut have_cur = other.next_row(&mut cur)?;
    if !have_cur {
        return Ok(());
    }
    while driver.next_row(&mut d)? {
        let s = d[0];
        if s < first - max_diff || s > last + max_diff {
            continue;
        }
        while have_cur && shift(cur[0]) <= s {
            std::mem::swap(&mut prev, &mut cur);
            have_prev = true;
            have_cur = other.next_row(&mut cur)?;
        }
        let k = if !have_prev {
            &cur
        } else if !have_cur || (shift(prev[0]) - s).abs() <= (shift(cur[0]) - s).abs() {
            &prev
        } else {
            &cur
        };
        if (shift(k[0]) - s).abs() <= max_diff {
            on_pair(&d, k)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_with_ties_to_the_earlier_stamp() {
        // Driver 1.5 is equally far from 1.0 and 2.0 (exact in binary): the earlier wins.
        let (d, o) = matching_time_indices(&[1.5, 2.2, 3.9], &[1.0, 2.0, 3.0, 4.0], 0.6, 0.0);
        assert_eq!(d, vec![0, 1, 2]);
        assert_eq!(o, vec![0, 1, 3]);
    }

    #[test]
    fn max_diff_drops_and_range_skips() {
        let other = [0.0, 1.0, 2.0];
        let (d, o) =
            matching_time_indices(&[-0.5, 0.004, 0.5, 1.009, 2.011, 7.0], &other, 0.01, 0.0);
        assert_eq!(d, vec![1, 3]);
        assert_eq!(o, vec![0, 1]);
    }

    #[test]
    fn shorter_drives_and_reuse_is_allowed() {
        // Estimate (3 poses) is shorter: it drives; two estimate stamps may hit the same truth pose.
        let truth = [0.0, 0.1, 0.2, 0.3, 0.4];
        let est = [0.101, 0.104, 0.399];
        let a = associate(&est, &truth, &AssociationOptions::default());
        assert_eq!(a.est, vec![0, 1, 2]);
        assert_eq!(a.truth, vec![1, 1, 4]);
        // Swap the roles: now the truth is shorter and drives.
        let a = associate(&truth, &est, &AssociationOptions::default());
        assert_eq!(a.truth, vec![0, 1, 2]);
        assert_eq!(a.est, vec![1, 1, 4]);
    }

    #[test]
    fn offset_is_added_to_the_estimate() {
        let truth = [10.0, 11.0, 12.0, 13.0];
        let est = [0.0, 1.0, 2.0];
        let opts = AssociationOptions {
            max_diff_s: 0.01,
            offset_s: 11.0,
        };
        let a = associate(&est, &truth, &opts);
        assert_eq!(a.est, vec![0, 1, 2]);
        assert_eq!(a.truth, vec![1, 2, 3]);
        // Same offset when the estimate is the longer one.
        let est_long = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5];
        let a = associate(&est_long, &truth, &opts);
        assert_eq!(a.truth, vec![1, 2, 3]);
        assert_eq!(a.est, vec![0, 2, 4]);
    }

    #[test]
    fn equal_lengths_the_estimate_drives() {
        // Equal length: evo lets the estimate drive. Truth pose 0 is picked twice.
        let truth = [0.0, 1.0];
        let est = [0.001, 0.002];
        let a = associate(&est, &truth, &AssociationOptions::default());
        assert_eq!(a.est, vec![0, 1]);
        assert_eq!(a.truth, vec![0, 0]);
    }
}
