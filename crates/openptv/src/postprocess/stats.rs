//! Summaries for plots and reports: probability density functions of a sample and counts per
//! frame.

/// A histogram normalised to a probability density: `density[k]` over the bin centred at
/// `centre[k]`, integrating to the share of the sample inside the range.
#[derive(Debug, Clone, PartialEq)]
pub struct Pdf {
    /// Bin centres, in the sample's unit.
    pub centre: Vec<f64>,
    /// Density, 1 / the sample's unit.
    pub density: Vec<f64>,
}

/// The PDF of the finite values of `x` over `bins` equal bins spanning `[lo, hi]`; values
/// outside count in the normalisation but in no bin. Empty for no finite values, `bins ==
/// 0` or an empty range.
pub fn pdf(x: &[f64], lo: f64, hi: f64, bins: usize) -> Pdf {
    let n = x.iter().filter(|v| v.is_finite()).count();
    if n == 0 || bins == 0 || hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return Pdf {
            centre: vec![],
            density: vec![],
        };
    }
    let w = (hi - lo) / bins as f64;
    let mut count = vec![0usize; bins];
    for &v in x.iter().filter(|v| v.is_finite()) {
        if v >= lo && v <= hi {
            count[(((v - lo) / w) as usize).min(bins - 1)] += 1;
        }
    }
    Pdf {
        centre: (0..bins).map(|k| lo + (k as f64 + 0.5) * w).collect(),
        density: count.iter().map(|&c| c as f64 / (n as f64 * w)).collect(),
    }
}

/// The `q` quantile (0..=1) of the finite values of `x` (nearest rank); `None` without
/// finite values.
pub fn quantile(x: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let k = ((q.clamp(0.0, 1.0) * (v.len() - 1) as f64).round()) as usize;
    Some(v[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A uniform sample on [0, 1) (bin-interior values) has density 1 in every bin; the
    /// quantiles are its ranks.
    #[test]
    fn uniform_density() {
        let x: Vec<f64> = (0..1000)
            .map(|k| (k as f64 + 0.5) / 1000.0)
            .chain([f64::NAN])
            .collect();
        let p = pdf(&x, 0.0, 1.0, 10);
        assert_eq!(p.centre.len(), 10);
        assert!((p.centre[0] - 0.05).abs() < 1e-12);
        assert!(
            p.density.iter().all(|d| (d - 1.0).abs() < 1e-9),
            "{:?}",
            p.density
        );
        // Nearest rank: index round(0.5 * 999) = 500.
        assert_eq!(quantile(&x, 0.5), Some(0.5005));
        assert!(pdf(&[], 0.0, 1.0, 3).centre.is_empty());
    }
}
