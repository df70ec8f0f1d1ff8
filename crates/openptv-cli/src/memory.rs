//! Memory settings of the `openptv track` process (glibc on Linux only).
//!
//! Tracking holds a few frames' particles and targets, a few MiB that glibc's malloc hands
//! out in 4 KiB pages, each faulted in on its first touch; several threads also spread
//! them over per-thread arenas that fault their own pages. On the benchmark VM
//! (docs/benchmarks.md) a minor page fault costs 1.5-2.2 us, and `openptv track --both` on
//! test_cavity took 3,200 of them: about 5 ms of its 70 ms CPU.
//!
//! [`tune_for_tracking`] therefore sets, before any other thread exists:
//! - one malloc arena (`M_ARENA_MAX` 1): all threads share the main heap and reuse each
//!   other's freed memory;
//! - a 64 MiB top pad and a 256 MiB trim threshold: the heap grows in large steps and
//!   freed memory is kept for reuse instead of being returned and faulted in again;
//! - no `mmap` below 4 MiB (`M_MMAP_THRESHOLD`): the frames' buffers come from that heap;
//! - `madvise(MADV_HUGEPAGE)` on the heap's first 64 MiB: with transparent huge pages in
//!   `madvise` mode (the usual default), one fault maps 2 MiB.
//!
//! Measured (25 interleaved runs, docs/benchmarks.md): `track --both` 3,100 -> 740 faults,
//! CPU 67 -> 62 ms, wall 46 -> 38 ms. Nothing is computed differently: the outputs are the same
//! bytes. `OPENPTV_MALLOC=system` keeps glibc's defaults (for comparisons).
//!
//! Only `openptv track` uses it. The image stages of `openptv run` allocate large zeroed
//! buffers from several threads: on a synthetic 8,000-particle experiment the same settings
//! made `run` about 9 % slower (one arena shared by the threads; zeroed buffers from the
//! heap are cleared by `calloc`, fresh `mmap` pages are not), so `run` and the other
//! commands keep the defaults. The Python package never changes its host's allocator.

/// Environment variable: `system` keeps glibc's malloc defaults.
pub const ENV: &str = "OPENPTV_MALLOC";

/// The top pad and the range advised for huge pages (bytes).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const TOP_PAD: usize = 64 << 20;

/// Applies the settings of the module docs (glibc on Linux; elsewhere nothing). Call it
/// first in `main`, before any thread is spawned.
pub fn tune_for_tracking() {
    if std::env::var_os(ENV).is_some_and(|v| v == "system") {
        return;
    }
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    glibc::tune();
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
mod glibc {
    use super::TOP_PAD;

    const HUGE: usize = 2 << 20;

    pub(super) fn tune() {
        // SAFETY: `mallopt` only changes malloc's tunables; it has no memory-safety
        // preconditions and takes malloc's own locks. A refused setting (return 0) leaves
        // the default, which is harmless. The values fit in a C int.
        unsafe {
            libc::mallopt(libc::M_ARENA_MAX, 1);
            libc::mallopt(libc::M_TOP_PAD, TOP_PAD as libc::c_int);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20);
            libc::mallopt(libc::M_MMAP_THRESHOLD, 4 << 20);
        }
        // SAFETY: `sbrk(0)` only returns the current program break (it moves nothing).
        // `malloc` / `free` are paired and the block is never touched (`free(NULL)` is
        // allowed): its only purpose is to make malloc grow the heap by the new top pad
        // now. `madvise` with MADV_HUGEPAGE is advice on pages the heap owns, [aligned,
        // end) lying inside [start, end), the heap's growth (brk memory, mapped and
        // unused: nothing is read or changed); it cannot affect memory safety, and its
        // failure (e.g. without transparent huge pages) is ignored.
        unsafe {
            let start = libc::sbrk(0) as usize;
            // black_box: the compiler may otherwise drop an unused malloc/free pair.
            let block = std::hint::black_box(libc::malloc(1 << 20));
            let end = libc::sbrk(0) as usize;
            libc::free(block);
            // glibc may place the heap elsewhere (a failed brk): then the break did not
            // move and nothing is advised.
            let aligned = start.div_ceil(HUGE) * HUGE;
            if start != usize::MAX && end > aligned && end - aligned <= 2 * TOP_PAD {
                libc::madvise(
                    aligned as *mut libc::c_void,
                    end - aligned,
                    libc::MADV_HUGEPAGE,
                );
            }
        }
    }
}
