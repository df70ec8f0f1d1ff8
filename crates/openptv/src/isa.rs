//! The instruction sets the SIMD kernels choose from at run time (image_processing's
//! highpass, detection's scan maps). Each kernel has a portable form that gives the same
//! results; the AVX2 form runs only where `is_x86_feature_detected!` found AVX2.

/// A kernel's instruction set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Isa {
    /// Plain Rust, every target.
    Portable,
    /// AVX2 on x86-64, detected at run time.
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    /// The best the CPU offers.
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Isa::Avx2;
        }
        Isa::Portable
    }

    /// Every instruction set this CPU runs (the tests compare their kernels).
    #[cfg(test)]
    pub(crate) fn all() -> Vec<Isa> {
        let mut v = vec![Isa::Portable];
        if Isa::detect() != Isa::Portable {
            v.push(Isa::detect());
        }
        v
    }
}
