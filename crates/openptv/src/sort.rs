//! liboptv's Hoare quicksort, shared by the stages that must order ties as liboptv does:
//! detection (`quicksort_target_y`, [`crate::detection::sort_targets_y`]) and
//! correspondences (`quicksort_coord2d_x`, `quicksort_con`, in
//! [`crate::correspondences::sort`]).
//!
//! The sort is **not stable**: elements with equal keys end up in whatever order this
//! particular algorithm leaves them, and downstream results depend on that order, so the C
//! routine's comparisons and swaps are replayed exactly.

/// Sorts `v` with liboptv's Hoare quicksort. `before(a, b)` is the strict "a goes before b"
/// test on keys (`a < b` ascending, `a > b` descending); `key` extracts the key.
///
/// The C code recurses into `left..j` then `i..right`; the two ranges are disjoint, so the
/// order in which they are processed does not change the result, and an explicit stack is
/// used here instead of recursion (no stack overflow on adversarial input).
pub(crate) fn hoare_sort<T>(
    v: &mut [T],
    key: impl Fn(&T) -> f64,
    before: impl Fn(f64, f64) -> bool,
) {
    if v.len() < 2 {
        return;
    }
    let mut stack: Vec<(isize, isize)> = vec![(0, v.len() as isize - 1)];
    while let Some((left, right)) = stack.pop() {
        let (mut i, mut j) = (left, right);
        let pivot = key(&v[((left + right) / 2) as usize]);
        loop {
            while before(key(&v[i as usize]), pivot) && i < right {
                i += 1;
            }
            while before(pivot, key(&v[j as usize])) && j > left {
                j -= 1;
            }
            if i <= j {
                v.swap(i as usize, j as usize);
                i += 1;
                j -= 1;
            }
            if i > j {
                break;
            }
        }
        if i < right {
            stack.push((i, right));
        }
        if left < j {
            stack.push((left, j));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight transcription of the recursive C routine, to check the stack version
    /// against (on indices, so tie order is visible).
    fn recursive(v: &mut [(f64, usize)], left: isize, right: isize) {
        let (mut i, mut j) = (left, right);
        let xm = v[((left + right) / 2) as usize].0;
        loop {
            while v[i as usize].0 < xm && i < right {
                i += 1;
            }
            while xm < v[j as usize].0 && j > left {
                j -= 1;
            }
            if i <= j {
                v.swap(i as usize, j as usize);
                i += 1;
                j -= 1;
            }
            if i > j {
                break;
            }
        }
        if left < j {
            recursive(v, left, j);
        }
        if i < right {
            recursive(v, i, right);
        }
    }

    #[test]
    fn stack_version_equals_recursive_including_ties() {
        // Deterministic pseudo-random keys with many ties (values 0..7).
        let mut state = 12345u64;
        for n in [1usize, 2, 3, 5, 8, 17, 64, 300] {
            let v: Vec<(f64, usize)> = (0..n)
                .map(|k| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (((state >> 33) % 8) as f64, k)
                })
                .collect();
            let mut a = v.clone();
            let mut b = v.clone();
            recursive(&mut a, 0, n as isize - 1);
            hoare_sort(&mut b, |e| e.0, |x, y| x < y);
            assert_eq!(a, b, "n = {n}");
            assert!(b.windows(2).all(|w| w[0].0 <= w[1].0));
        }
    }
}
