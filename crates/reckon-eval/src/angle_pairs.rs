//! The all-pairs search of RPE with an angular delta (`--all-pairs --rpe-unit d|r`): every
//! index pair (i, j), j > i, whose relative rotation angle `angle(R_i⁻¹R_j)` lies within
//! `[lo, hi]`, in evo's order (i ascending, then j ascending).
//!
//! The rotation angle of `q_i⁻¹q_j` is `2·acos(|q_i·q_j|)` (the 4-D dot product of the unit
//! quaternions), so the pairs of one i lie in the set of quaternions whose |dot| with q_i falls
//! in `[cos(hi/2), cos(lo/2)]`. A k-d tree over the quaternions finds them: a node whose
//! bounding box cannot reach that band is skipped whole. The band is widened by a margin far
//! above the rounding of either formula, and every candidate is then tested with the very
//! expression the exhaustive search used ([`crate::metrics::delta_step`]), so the pairs are the
//! same ones, in the same order, and the RPE values bit for bit the same. The work is the
//! number of pairs found plus a logarithmic search per pose, instead of n²/2 angle
//! evaluations.

use nalgebra::Isometry3;

/// Poses per leaf of the tree.
const LEAF: usize = 16;
/// Margin (rad) by which the search band is widened before the exact test: the two angle
/// formulas agree to ~1e-8 rad (the acos of a dot product near 1 amplifies its rounding).
const MARGIN_RAD: f64 = 1e-6;

struct Node {
    lo: [f64; 4],
    hi: [f64; 4],
    /// Range of `order` this node covers.
    start: usize,
    end: usize,
    /// Children (0: a leaf).
    left: usize,
    right: usize,
}

/// A k-d tree over unit quaternions (as 4-vectors).
struct Tree {
    points: Vec<[f64; 4]>,
    order: Vec<usize>,
    nodes: Vec<Node>,
}

impl Tree {
    fn new(points: Vec<[f64; 4]>) -> Self {
        let mut t = Tree {
            order: (0..points.len()).collect(),
            points,
            nodes: Vec::new(),
        };
        if !t.points.is_empty() {
            t.build(0, t.points.len());
        }
        t
    }

    /// Builds the node over `order[start..end]`; returns its index.
    fn build(&mut self, start: usize, end: usize) -> usize {
        let mut lo = [f64::INFINITY; 4];
        let mut hi = [f64::NEG_INFINITY; 4];
        for &k in &self.order[start..end] {
            for ((l, h), v) in lo.iter_mut().zip(hi.iter_mut()).zip(&self.points[k]) {
                *l = l.min(*v);
                *h = h.max(*v);
            }
        }
        let id = self.nodes.len();
        self.nodes.push(Node {
            lo,
            hi,
            start,
            end,
            left: 0,
            right: 0,
        });
        if end - start > LEAF {
            let dim = (0..4)
                .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
                .unwrap_or(0);
            let mid = (end - start) / 2;
            let points = &self.points;
            self.order[start..end]
                .select_nth_unstable_by(mid, |&a, &b| points[a][dim].total_cmp(&points[b][dim]));
            let left = self.build(start, start + mid);
            let right = self.build(start + mid, end);
            self.nodes[id].left = left;
            self.nodes[id].right = right;
        }
        id
    }

    /// Pushes onto `out` every index whose |dot| with `q` may lie in `[d_lo, d_hi]`.
    fn query(&self, q: &[f64; 4], d_lo: f64, d_hi: f64, out: &mut Vec<usize>) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = vec![0usize];
        while let Some(id) = stack.pop() {
            let n = &self.nodes[id];
            let (mut dmin, mut dmax) = (0.0, 0.0);
            for ((qd, lo), hi) in q.iter().zip(&n.lo).zip(&n.hi) {
                let (a, b) = (qd * lo, qd * hi);
                dmin += a.min(b);
                dmax += a.max(b);
            }
            let abs_max = f64::max(-dmin, dmax);
            let abs_min = if dmin <= 0.0 && dmax >= 0.0 {
                0.0
            } else {
                f64::min(dmin.abs(), dmax.abs())
            };
            if abs_max < d_lo || abs_min > d_hi {
                continue;
            }
            if n.left == 0 {
                for &k in &self.order[n.start..n.end] {
                    let p = &self.points[k];
                    let dot = (q[0] * p[0] + q[1] * p[1] + q[2] * p[2] + q[3] * p[3]).abs();
                    if dot >= d_lo && dot <= d_hi {
                        out.push(k);
                    }
                }
            } else {
                stack.push(n.right);
                stack.push(n.left);
            }
        }
    }
}

/// Every (i, j), j > i, with `lo <= angle(i, j) <= hi`, `angle` the exact test in the delta's
/// unit and `lo_rad`, `hi_rad` the same bounds in radians (for the search band).
pub(crate) fn pairs_within_angle(
    poses: &[Isometry3<f64>],
    (lo, hi): (f64, f64),
    (lo_rad, hi_rad): (f64, f64),
    angle: impl Fn(usize, usize) -> f64,
) -> Vec<(usize, usize)> {
    let points: Vec<[f64; 4]> = poses
        .iter()
        .map(|p| {
            let c = p.rotation.quaternion().coords;
            [c[0], c[1], c[2], c[3]]
        })
        .collect();
    let half = |a: f64| (a / 2.0).clamp(0.0, std::f64::consts::FRAC_PI_2);
    let d_lo = (half(hi_rad + MARGIN_RAD)).cos() - 1e-12;
    let d_hi = if lo_rad - MARGIN_RAD <= 0.0 {
        f64::INFINITY
    } else {
        half(lo_rad - MARGIN_RAD).cos() + 1e-12
    };
    let tree = Tree::new(points);
    let mut out = Vec::new();
    let mut candidates = Vec::new();
    for i in 0..poses.len().saturating_sub(1) {
        candidates.clear();
        tree.query(&tree.points[i], d_lo, d_hi, &mut candidates);
        candidates.retain(|&j| j > i);
        candidates.sort_unstable();
        for &j in &candidates {
            let a = angle(i, j);
            if lo <= a && a <= hi {
                out.push((i, j));
            }
        }
    }
    out
}
