//! Summary statistics exactly as evo reports them (numpy conventions):
//! `rmse = √(Σe²/n)`, `mean`, `median` (mean of the two middle values for even n), population
//! `std` (ddof = 0: `√(mean((e − mean)²))`), `min`, `max`, `sse = Σe²`.
//! Also [`percentile`] with numpy's default linear interpolation (for Monte-Carlo p95).

use crate::EvalError;
use crate::rows::Rows;
use serde::Serialize;

/// evo-style statistics of an error vector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Number of values.
    pub n: usize,
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    /// Population standard deviation (ddof = 0).
    pub std: f64,
    pub min: f64,
    pub max: f64,
    /// Sum of squares.
    pub sse: f64,
}

/// Statistics of `values`; `None` when empty or when a value is NaN.
pub fn stats(values: &[f64]) -> Option<Stats> {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let n = values.len();
    let nf = n as f64;
    let sse: f64 = values.iter().map(|e| e * e).sum();
    let mean = values.iter().sum::<f64>() / nf;
    let var = values.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / nf;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 {
        sorted[n / 2]
    } else {
        (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
    };
    Some(Stats {
        n,
        rmse: (sse / nf).sqrt(),
        mean,
        median,
        std: var.sqrt(),
        min: sorted[0],
        max: sorted[n - 1],
        sse,
    })
}

/// `s` when every statistic is a finite number; otherwise an error naming the metric
/// (`name`) and its largest value: errors beyond ~1e154 square to infinity, and a printed
/// `rmse inf` would be a silently wrong answer.
pub fn finite_stats(name: &str, s: Stats) -> Result<Stats, EvalError> {
    if [s.rmse, s.mean, s.median, s.std, s.min, s.max, s.sse]
        .iter()
        .all(|v| v.is_finite())
    {
        Ok(s)
    } else {
        Err(EvalError::Degenerate(format!(
            "{name} cannot be computed: its largest value is {:e} and its sum of squares \
             overflows (is a pose of the input that far off?)",
            s.max
        )))
    }
}

/// [`stats`] of column `col` of a row store, bit for bit, in constant memory: the sums run in
/// row order as `stats` runs them, the variance takes a second pass, and the median's order
/// statistics are selected by radix over the values' total order (four passes of 16 bits each).
pub fn column_stats(rows: &mut dyn Rows, col: usize) -> Result<Option<Stats>, EvalError> {
    let n = rows.len();
    if n == 0 {
        return Ok(None);
    }
    let (mut sse, mut sum) = (-0.0, -0.0);
    let (mut min, mut max) = (u64::MAX, 0u64);
    let mut nan = false;
    for_column(rows, col, |e| {
        nan |= e.is_nan();
        sse += e * e;
        sum += e;
        min = min.min(order_key(e));
        max = max.max(order_key(e));
    })?;
    if nan {
        return Ok(None);
    }
    let nf = n as f64;
    let mean = sum / nf;
    let mut var = -0.0;
    for_column(rows, col, |e| var += (e - mean) * (e - mean))?;
    let median = if n % 2 == 1 {
        select(rows, col, n / 2)?
    } else {
        (select(rows, col, n / 2 - 1)? + select(rows, col, n / 2)?) / 2.0
    };
    Ok(Some(Stats {
        n,
        rmse: (sse / nf).sqrt(),
        mean,
        median,
        std: (var / nf).sqrt(),
        min: from_order_key(min),
        max: from_order_key(max),
        sse,
    }))
}

/// Calls `f` on column `col` of every row, in order.
fn for_column(rows: &mut dyn Rows, col: usize, mut f: impl FnMut(f64)) -> Result<(), EvalError> {
    let mut row = vec![0.0; rows.width()];
    let mut c = rows.cursor()?;
    while c.next_row(&mut row)? {
        f(row[col]);
    }
    Ok(())
}

/// A key whose unsigned order is `f64::total_cmp`'s order.
fn order_key(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 { !b } else { b | 1 << 63 }
}

fn from_order_key(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

/// The `k`-th smallest value (0-based, total order) of column `col`: the key is fixed 16 bits
/// a pass, counting the next digit among the values that share the digits fixed so far.
fn select(rows: &mut dyn Rows, col: usize, mut k: usize) -> Result<f64, EvalError> {
    let mut prefix = 0u64;
    let mut counts = vec![0usize; 1 << 16];
    for pass in 0..4u32 {
        let shift = 48 - 16 * pass;
        counts.fill(0);
        for_column(rows, col, |e| {
            let key = order_key(e);
            if pass == 0 || key >> (shift + 16) == prefix {
                counts[((key >> shift) & 0xffff) as usize] += 1;
            }
        })?;
        let mut digit = 0;
        while k >= counts[digit] {
            k -= counts[digit];
            digit += 1;
        }
        prefix = (prefix << 16) | digit as u64;
    }
    Ok(from_order_key(prefix))
}

/// The `q`-th percentile (0–100) with linear interpolation between order statistics
/// (numpy's default `method='linear'`): position `(n − 1)·q/100`.
pub fn percentile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() || !(0.0..=100.0).contains(&q) || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let pos = (s.len() - 1) as f64 * q / 100.0;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    let frac = pos - lo as f64;
    Some(s[lo] + (s[hi] - s[lo]) * frac)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn hand_computed_vector() {
        // e = [3, 1, 4, 1, 5, 9]: Σ = 23, mean = 23/6, Σe² = 133, sorted 1 1 3 4 5 9.
        let s = stats(&[3.0, 1.0, 4.0, 1.0, 5.0, 9.0]).unwrap();
        assert_eq!(s.n, 6);
        assert_relative_eq!(s.mean, 23.0 / 6.0, epsilon = 1e-15);
        assert_relative_eq!(s.sse, 133.0);
        assert_relative_eq!(s.rmse, (133.0f64 / 6.0).sqrt(), epsilon = 1e-15);
        assert_relative_eq!(s.median, 3.5);
        // Population variance = Σe²/n − mean² = 133/6 − 529/36 = 269/36.
        assert_relative_eq!(s.std, (269.0f64 / 36.0).sqrt(), epsilon = 1e-14);
        assert_eq!((s.min, s.max), (1.0, 9.0));
        let odd = stats(&[2.0, 7.0, 1.0]).unwrap();
        assert_eq!(odd.median, 2.0);
        assert_eq!(
            odd.std,
            (((2.0f64 - 10.0 / 3.0).powi(2)
                + (7.0f64 - 10.0 / 3.0).powi(2)
                + (1.0f64 - 10.0 / 3.0).powi(2))
                / 3.0)
                .sqrt()
        );
        assert!(stats(&[]).is_none());
        assert!(stats(&[1.0, f64::NAN]).is_none());
    }

    #[test]
    fn percentile_like_numpy() {
        let v = [10.0, 20.0, 30.0, 40.0, 50.0];
        assert_eq!(percentile(&v, 50.0), Some(30.0));
        // (n−1)·0.95 = 3.8 → 40 + 0.8·10.
        assert_relative_eq!(percentile(&v, 95.0).unwrap(), 48.0, epsilon = 1e-12);
        assert_eq!(percentile(&v, 0.0), Some(10.0));
        assert_eq!(percentile(&v, 100.0), Some(50.0));
        assert!(percentile(&v, 101.0).is_none());
    }

    fn column(values: &[f64], width: usize, col: usize) -> crate::rows::MemoryRows {
        let mut r = crate::rows::MemoryRows::new(width);
        let mut row = vec![7.0; width];
        for &v in values {
            row[col] = v;
            r.push(&row).unwrap();
        }
        r
    }

    fn bits(s: &Stats) -> [u64; 7] {
        [s.rmse, s.mean, s.median, s.std, s.min, s.max, s.sse].map(f64::to_bits)
    }

    /// Issue 16: `fuse --json` takes its statistics from temporary storage; they must be
    /// `stats`' to the bit: the hand vector, signed zeros (total order puts −0 first), ties,
    /// one value, infinities, NaN and the empty column.
    #[test]
    fn issue16_column_stats_are_stats_bit_for_bit_on_edge_cases() {
        for v in [
            vec![3.0, 1.0, 4.0, 1.0, 5.0, 9.0],
            vec![0.0, -0.0, 0.0, -0.0],
            vec![-0.0],
            vec![2.5; 7],
            vec![1e-310, -1e-310, 5e-324, f64::MAX],
            vec![f64::INFINITY, 1.0, f64::NEG_INFINITY, 2.0, 3.0],
        ] {
            let want = stats(&v).unwrap();
            let got = column_stats(&mut column(&v, 3, 1), 1).unwrap().unwrap();
            assert_eq!(got.n, want.n);
            assert_eq!(bits(&got), bits(&want), "{v:?}");
        }
        assert!(
            column_stats(&mut column(&[1.0, f64::NAN], 1, 0), 0)
                .unwrap()
                .is_none()
        );
        assert!(column_stats(&mut column(&[], 1, 0), 0).unwrap().is_none());
    }

    proptest::proptest! {
        #[test]
        fn issue16_column_stats_are_stats_bit_for_bit(
            v in proptest::collection::vec(
                proptest::prop_oneof![-1e3..1e3f64, 0.0..1e-3f64, proptest::num::f64::NORMAL],
                1..300,
            ),
            dup in 0usize..4,
        ) {
            // repeats make ties around the median
            let mut v = v;
            let head: Vec<f64> = v.iter().take(dup * 5).copied().collect();
            v.extend(head);
            let want = stats(&v).unwrap();
            let got = column_stats(&mut column(&v, 2, 0), 0).unwrap().unwrap();
            proptest::prop_assert_eq!(bits(&got), bits(&want));
        }
    }
}
