//! liboptv's quicksorts of the correspondence stage (`qs_coord2d_x`, `qs_con`), reproduced
//! exactly.
//!
//! They are Hoare-style with the middle element as pivot and are **not stable**: elements with
//! equal keys end up in whatever order this particular algorithm leaves them, and that order
//! decides ties downstream (candidate order, which clique wins). So the same comparisons and
//! swaps are replayed (`crate::sort::hoare_sort`, shared with detection's
//! `quicksort_target_y`); `slice::sort_by` would give different tie orders.

use super::FlatCoord;
use crate::sort::hoare_sort;

/// liboptv's `quicksort_coord2d_x`: flat coordinates sorted by x, ties in liboptv's order.
pub fn sort_coords_x(coords: &mut [FlatCoord]) {
    // With all x distinct and none NaN the ascending order is unique, so any correct sort
    // gives liboptv's permutation; otherwise replay its quicksort (ties, NaN).
    if coords.iter().all(|c| !c.x.is_nan()) {
        let mut fast = coords.to_vec();
        fast.sort_unstable_by(|a, b| a.x.total_cmp(&b.x));
        if fast.windows(2).all(|w| w[0].x < w[1].x) {
            coords.copy_from_slice(&fast);
            return;
        }
    }
    hoare_sort(coords, |c| c.x, |a, b| a < b);
}

/// Reusable buffers of [`sort_desc_by_corr`].
#[derive(Debug, Default)]
pub(crate) struct SortScratch {
    pairs: Vec<(f64, u32)>,
    keys: Vec<(u64, u32)>,
    tmp: Vec<(u64, u32)>,
    counts: Vec<u32>,
}

/// A key whose ascending unsigned order is the descending order of `v` by
/// [`f64::total_cmp`] (IEEE total order: sign bit set: all bits flipped, else the sign bit
/// flipped; then complemented for descending).
#[inline]
pub(crate) fn desc_key(v: f64) -> u64 {
    let b = v.to_bits();
    !(if b >> 63 == 1 { !b } else { b | 1 << 63 })
}

/// Sorts `keys` by their `u64` (not stable): one counting pass distributes them into about
/// `len / 2` buckets of equal key ranges, each bucket is then sorted by comparison (a few
/// keys on average). `tmp` and `counts` are scratch.
pub(crate) fn bucket_sort(
    keys: &mut Vec<(u64, u32)>,
    tmp: &mut Vec<(u64, u32)>,
    counts: &mut Vec<u32>,
) {
    let n = keys.len();
    let (mut kmin, mut kmax) = (u64::MAX, 0u64);
    for &(k, _) in keys.iter() {
        kmin = kmin.min(k);
        kmax = kmax.max(k);
    }
    if n < 2 || kmin == kmax {
        return;
    }
    let nb_log = (n / 2)
        .next_power_of_two()
        .clamp(256, 1 << 16)
        .trailing_zeros();
    let range_bits = 64 - (kmax - kmin).leading_zeros();
    let shift = range_bits.saturating_sub(nb_log);
    let nb = (((kmax - kmin) >> shift) + 1) as usize;
    counts.clear();
    counts.resize(nb + 1, 0);
    for &(k, _) in keys.iter() {
        counts[(((k - kmin) >> shift) + 1) as usize] += 1;
    }
    for b in 0..nb {
        counts[b + 1] += counts[b];
    }
    tmp.clear();
    tmp.resize(n, (0, 0));
    {
        // `counts[b]` runs from bucket b's start; afterwards it is bucket b + 1's start.
        let (starts, _) = counts.split_at_mut(nb);
        for &e in keys.iter() {
            let slot = &mut starts[((e.0 - kmin) >> shift) as usize];
            tmp[*slot as usize] = e;
            *slot += 1;
        }
    }
    let mut lo = 0;
    for &hi in &counts[..nb] {
        let hi = hi as usize;
        match hi - lo {
            0 | 1 => {}
            2..=16 => insertion_sort(&mut tmp[lo..hi]),
            _ => tmp[lo..hi].sort_unstable_by_key(|e| e.0),
        }
        lo = hi;
    }
    std::mem::swap(keys, tmp);
}

/// Sorts a few keys in place by their `u64` (inline: most buckets hold one to three).
#[inline]
fn insertion_sort(v: &mut [(u64, u32)]) {
    for i in 1..v.len() {
        let e = v[i];
        let mut j = i;
        while j > 0 && v[j - 1].0 > e.0 {
            v[j] = v[j - 1];
            j -= 1;
        }
        v[j] = e;
    }
}

/// Below this many entries [`sort_desc_by_corr`] uses the comparison sort, above it the
/// bucket sort (same order whenever the keys are distinct).
const BUCKET_MIN: usize = 256;

/// liboptv's `quicksort_con` on a permutation: `order` (indices into `corr`) sorted by
/// descending `corr`, ties in liboptv's order (sorting the indices with the same comparisons
/// and swaps gives the permutation liboptv applies to its tuples).
pub(crate) fn sort_desc_by_corr(order: &mut [u32], corr: &[f64], scratch: &mut SortScratch) {
    // With all keys distinct and none NaN, the descending order is unique, so any correct
    // sort gives liboptv's permutation; otherwise replay its quicksort (ties, NaN).
    if order.iter().all(|&k| !corr[k as usize].is_nan()) {
        if order.len() >= BUCKET_MIN {
            let keys = &mut scratch.keys;
            keys.clear();
            keys.extend(order.iter().map(|&k| (desc_key(corr[k as usize]), k)));
            bucket_sort(keys, &mut scratch.tmp, &mut scratch.counts);
            // Strictly increasing keys are strictly decreasing scores, except -0.0 and
            // +0.0 (two keys, one f64 value: a tie).
            let zero = (desc_key(0.0), desc_key(-0.0));
            if keys
                .windows(2)
                .all(|w| w[0].0 < w[1].0 && !(w[0].0 == zero.0 && w[1].0 == zero.1))
            {
                for (o, e) in order.iter_mut().zip(keys.iter()) {
                    *o = e.1;
                }
                return;
            }
        } else {
            let pairs = &mut scratch.pairs;
            pairs.clear();
            pairs.extend(order.iter().map(|&k| (corr[k as usize], k)));
            pairs.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
            if pairs.windows(2).all(|w| w[0].0 > w[1].0) {
                for (o, p) in order.iter_mut().zip(pairs.iter()) {
                    *o = p.1;
                }
                return;
            }
        }
    }
    replay(order, corr, scratch)
}

/// [`sort_desc_by_corr`]'s replay of liboptv's quicksort on `(key, index)` pairs (the same
/// comparisons and swaps, without the indirection).
fn replay(order: &mut [u32], corr: &[f64], scratch: &mut SortScratch) {
    let pairs = &mut scratch.pairs;
    pairs.clear();
    pairs.extend(order.iter().map(|&k| (corr[k as usize], k)));
    hoare_sort(pairs, |p| p.0, |a, b| a > b);
    for (o, p) in order.iter_mut().zip(pairs.iter()) {
        *o = p.1;
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    /// `order` (indices into `corr`) sorted by descending `corr` by [`sort_desc_by_corr`],
    /// and by the Hoare replay of liboptv's `qs_con` (the ground truth).
    fn desc_fast_and_replayed(order: Vec<u32>, corr: &[f64]) -> (Vec<u32>, Vec<u32>) {
        let mut slow: Vec<(f64, u32)> = order.iter().map(|&k| (corr[k as usize], k)).collect();
        hoare_sort(&mut slow, |p| p.0, |a, b| a > b);
        let mut fast = order;
        sort_desc_by_corr(&mut fast, corr, &mut SortScratch::default());
        (fast, slow.iter().map(|p| p.1).collect())
    }

    #[test]
    fn fast_path_equals_quicksort_for_distinct_keys() {
        let mut state = 99u64;
        let corr: Vec<f64> = (0..5000)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64
            })
            .collect();
        let (fast, slow) = desc_fast_and_replayed((0..5000).collect(), &corr);
        assert_eq!(fast, slow);
    }

    #[test]
    fn bucket_path_equals_quicksort_with_signs_zeros_and_ties() {
        // Ground truth: the Hoare replay (liboptv's qs_con). Keys of both signs, -0.0 and
        // +0.0 (equal as f64: a tie), subnormals, huge values; distinct sets take the bucket
        // path, sets with ties must come out in the replay's order too.
        let mut state = 4242u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            state >> 11
        };
        for (n, levels) in [(300usize, 0u64), (3000, 0), (3000, 50), (257, 3)] {
            let mut corr: Vec<f64> = (0..n)
                .map(|_| {
                    let r = next();
                    let v = if levels > 0 {
                        (r % levels) as f64 - (levels / 2) as f64
                    } else {
                        (r as f64 - (1u64 << 52) as f64) * 1e-3
                    };
                    match r % 97 {
                        0 => v * 1e-310,
                        1 => v * 1e290,
                        _ => v,
                    }
                })
                .collect();
            if levels == 0 {
                corr[7] = 0.0;
                corr[11] = f64::MIN_POSITIVE / 8.0;
                corr[13] = -f64::MIN_POSITIVE / 8.0;
            } else {
                corr[7] = -0.0;
                corr[11] = 0.0;
            }
            let (fast, slow) = desc_fast_and_replayed((0..n as u32).rev().collect(), &corr);
            assert_eq!(fast, slow, "n {n} levels {levels}");
            if levels == 0 {
                assert!(slow
                    .windows(2)
                    .all(|w| corr[w[0] as usize] > corr[w[1] as usize]));
                let mut keys: Vec<(u64, u32)> = (0..n as u32)
                    .map(|k| (desc_key(corr[k as usize]), k))
                    .collect();
                bucket_sort(&mut keys, &mut Vec::new(), &mut Vec::new());
                let via_bucket: Vec<u32> = keys.iter().map(|e| e.1).collect();
                assert_eq!(via_bucket, slow, "bucket n {n}");
            }
        }
    }

    #[test]
    fn signed_zeros_are_a_tie_on_the_bucket_path() {
        // 400 distinct scores plus -0.0 and +0.0: distinct keys but equal f64 values, so
        // the order must be the Hoare replay's (ground truth), whichever zero comes first.
        for (a, b) in [(0.0, -0.0), (-0.0, 0.0)] {
            let mut corr: Vec<f64> = (0..400).map(|k| (k as f64 - 200.5) * 0.37).collect();
            corr[17] = a;
            corr[301] = b;
            let (fast, slow) = desc_fast_and_replayed((0..400).collect(), &corr);
            assert_eq!(fast, slow);
        }
    }

    #[test]
    fn coords_fast_path_equals_quicksort() {
        // Distinct x (fast path) and x with ties (replayed quicksort) against the plain
        // Hoare sort (liboptv's qs_coord2d_x).
        let mut state = 7u64;
        for levels in [1u64 << 40, 5] {
            let crd: Vec<FlatCoord> = (0..3000)
                .map(|pnr| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let x = ((state >> 11) % levels) as f64 - 2.0;
                    FlatCoord { pnr, x, y: 0.0 }
                })
                .collect();
            let mut a = crd.clone();
            let mut b = crd;
            sort_coords_x(&mut a);
            hoare_sort(&mut b, |c| c.x, |x, y| x < y);
            assert_eq!(a, b);
        }
    }

    #[test]
    fn descending_by_corr() {
        let corr = [1.0, 5.0, 3.0, 5.0, 0.5];
        let mut order: Vec<u32> = (0..5).collect();
        sort_desc_by_corr(&mut order, &corr, &mut SortScratch::default());
        let sorted: Vec<f64> = order.iter().map(|&k| corr[k as usize]).collect();
        assert_eq!(sorted, vec![5.0, 5.0, 3.0, 1.0, 0.5]);
    }
}
