//! Process-wide settings that make training these small networks on a
//! CPU fast. Measured on the 2-core VM (`teleop-train`, 30 skilled
//! pick-and-place episodes, 30 epochs): 7.2 s with candle's defaults,
//! 5.3 s with one gemm thread, 2.8 s with freed memory kept as well.

use std::sync::Once;

/// Keeps freed memory in the heap instead of handing it back to the
/// kernel. Candle allocates fresh buffers for every op's result; glibc
/// maps the large ones and unmaps them when freed, so each training step
/// paid for page faults and zeroed pages (a fifth of its time). With the
/// thresholds raised, freed buffers are reused. Idempotent; glibc only
/// (elsewhere it does nothing).
pub fn keep_freed_memory() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        {
            const THRESHOLD: libc::c_int = 256 << 20;
            // SAFETY: mallopt only changes glibc's allocator parameters; it
            // takes the allocator's own lock.
            unsafe {
                libc::mallopt(libc::M_MMAP_THRESHOLD, THRESHOLD);
                libc::mallopt(libc::M_TRIM_THRESHOLD, THRESHOLD);
            }
        }
    });
}

/// Runs candle's matrix products on one thread unless `RAYON_NUM_THREADS`
/// says otherwise: with 128-wide layers and batches of 64, splitting a
/// product costs more than it gains (1.35x slower on 2 cores), and
/// `teleop report` trains two models at once instead.
///
/// # Safety
///
/// It sets an environment variable: call it first in `main`, before any
/// other thread exists.
pub unsafe fn one_matmul_thread_by_default() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: the caller guarantees no other thread runs.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    }
}
