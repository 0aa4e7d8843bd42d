//! Worker pools that survive `fork`.
//!
//! Design note: rayon's global pool is made once per process. A child made by `fork` inherits
//! the pool's bookkeeping but none of its threads (`fork` copies only the calling thread), so
//! the child's first parallel call queues work that no thread will ever run and waits forever
//! on a futex. Python forks often: Gymnasium's async vector env and `multiprocessing` start
//! their workers with `fork` by default on Linux. So spatialnav never uses rayon's global pool:
//! every parallel section runs through [`install`] (or a [`WorkerPool`] of its own size), and a
//! `WorkerPool` remembers the process that built its threads and builds new ones when it finds
//! itself in another process. The old pool is leaked, not dropped (one small allocation per
//! fork): its threads do not exist in the child.

use std::sync::{Arc, Mutex};

/// A rayon pool of a fixed size that is rebuilt in a forked child before it is used there.
#[derive(Debug)]
pub struct WorkerPool {
    threads: usize,
    /// The process id the pool's threads were started in, and the pool.
    built: Mutex<Option<(u32, Arc<rayon::ThreadPool>)>>,
}

impl WorkerPool {
    /// A pool of `threads` workers (0 = rayon's default: `RAYON_NUM_THREADS`, else one per
    /// logical core). The threads start on first use.
    pub const fn new(threads: usize) -> Self {
        Self {
            threads,
            built: Mutex::new(None),
        }
    }

    /// The number of workers asked for (0 = rayon's default).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The pool's rayon pool in this process, started (again) if this process has none.
    ///
    /// # Panics
    /// When the OS refuses to start the threads, as rayon's own global pool does; call
    /// [`WorkerPool::start`] first to get that as an error instead.
    pub fn pool(&self) -> Arc<rayon::ThreadPool> {
        self.start()
            .expect("the OS refused to start worker threads")
    }

    /// Starts the pool's threads in this process now (if not yet started here), or says why
    /// the OS refused them.
    pub fn start(&self) -> Result<Arc<rayon::ThreadPool>, rayon::ThreadPoolBuildError> {
        let pid = std::process::id();
        // A poisoned lock only means a panic while building; the slot is still consistent.
        let mut built = self.built.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((owner, pool)) = built.as_ref() {
            if *owner == pid {
                return Ok(pool.clone());
            }
        }
        if let Some(stale) = built.take() {
            // Its threads live in the parent only. Dropping it would signal them through
            // locks that a parent thread may have held at the fork; leaking touches nothing.
            std::mem::forget(stale);
        }
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(self.threads)
                .thread_name(|i| format!("spatialnav-worker-{i}"))
                .build()?,
        );
        *built = Some((pid, pool.clone()));
        Ok(pool)
    }

    /// Runs `op` on this pool: its parallel iterators use these workers.
    pub fn install<R: Send>(&self, op: impl FnOnce() -> R + Send) -> R {
        self.pool().install(op)
    }
}

/// The process-wide pool behind [`install`].
static DEFAULT_POOL: WorkerPool = WorkerPool::new(0);

/// Runs `op` where its parallel iterators are safe after `fork`: inline when the caller is
/// already a worker of some rayon pool (so a caller's choice of pool and size holds, as a
/// one-thread benchmark pool does), else on the process-wide [`WorkerPool`].
pub fn install<R: Send>(op: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        op()
    } else {
        DEFAULT_POOL.install(op)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    #[test]
    fn install_runs_parallel_work_and_keeps_a_callers_pool() {
        let sum: u64 = install(|| (0..10_000u64).into_par_iter().sum());
        assert_eq!(sum, 49_995_000);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let threads = one.install(|| install(rayon::current_num_threads));
        assert_eq!(
            threads, 1,
            "install inside a pool must not move to another pool"
        );
    }

    #[test]
    fn a_pool_is_built_once_per_process() {
        let pool = WorkerPool::new(2);
        let a = pool.pool();
        let b = pool.pool();
        assert!(Arc::ptr_eq(&a, &b));
        assert_eq!(pool.install(rayon::current_num_threads), 2);
    }
}
