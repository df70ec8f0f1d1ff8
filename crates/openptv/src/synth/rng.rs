//! A small, self-contained pseudo-random generator (SplitMix64), so that synthetic
//! experiments are bit-for-bit reproducible from a seed on every platform and crate version.

/// SplitMix64 (Steele, Lea, Flood 2014): 64-bit state, period 2^64; plenty for test data.
/// Independent streams come from [`SplitMix64::from_keys`].
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
    /// A second normal deviate left over from the last Box-Muller pair.
    spare: Option<f64>,
}

const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output function (a strong 64-bit mixer).
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl SplitMix64 {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64 {
            state: seed,
            spare: None,
        }
    }

    /// An independent stream for `seed` and a list of keys (e.g. camera, frame, particle
    /// id): the keys are hashed into the starting state.
    pub fn from_keys(seed: u64, keys: &[u64]) -> Self {
        let mut s = mix(seed.wrapping_add(GAMMA));
        for &k in keys {
            s = mix(s ^ mix(k.wrapping_add(GAMMA)));
        }
        SplitMix64::new(s)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        mix(self.state)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Standard normal deviate (Box-Muller, both values of a pair used).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // 1 - u is in (0, 1]: the logarithm is finite.
        let u1 = 1.0 - self.next_f64();
        let u2 = self.next_f64();
        let r = (-2.0 * u1.ln()).sqrt();
        let t = std::f64::consts::TAU * u2;
        self.spare = Some(r * t.sin());
        r * t.cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values of SplitMix64 seeded with 1234567, from the algorithm's published
    /// C code (Vigna, prng.di.unimi.it/splitmix64.c).
    #[test]
    fn matches_reference_sequence() {
        let mut r = SplitMix64::new(1234567);
        assert_eq!(r.next_u64(), 6457827717110365317);
        assert_eq!(r.next_u64(), 3203168211198807973);
        assert_eq!(r.next_u64(), 9817491932198370423);
    }

    /// Sample moments of 200k normals: mean within 5 sigma of the mean's standard error
    /// (5 / sqrt(200000) = 0.011), variance within 0.02 of 1.
    #[test]
    fn normal_moments() {
        const N: usize = 200_000;
        let mut r = SplitMix64::from_keys(7, &[1, 2]);
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..N {
            let z = r.normal();
            s += z;
            s2 += z * z;
        }
        let mean = s / N as f64;
        let var = s2 / N as f64 - mean * mean;
        assert!(mean.abs() < 0.011, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
    }

    #[test]
    fn streams_differ_by_key() {
        let a = SplitMix64::from_keys(1, &[0, 5]).next_u64();
        let b = SplitMix64::from_keys(1, &[5, 0]).next_u64();
        let c = SplitMix64::from_keys(1, &[0, 5]).next_u64();
        assert_ne!(a, b);
        assert_eq!(a, c);
    }
}
