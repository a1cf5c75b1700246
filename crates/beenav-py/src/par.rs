//! `threads=` as the library's `Par`, run without the GIL.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use entropy_image::Par;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// One rayon pool per thread count asked for, built on first use and kept.
fn pool(threads: usize) -> PyResult<Arc<rayon::ThreadPool>> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    let pools = POOLS.get_or_init(|| Mutex::new(HashMap::new()));
    let mut pools = pools
        .lock()
        .map_err(|_| PyRuntimeError::new_err("thread-pool cache poisoned"))?;
    if let Some(pool) = pools.get(&threads) {
        return Ok(Arc::clone(pool));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("threads={threads}: {e}")))?;
    let pool = Arc::new(pool);
    pools.insert(threads, Arc::clone(&pool));
    Ok(pool)
}

/// Run `work` with the GIL released and the parallelism `threads` names:
/// 1 → `Par::Seq`; 0 → `Par::Rayon(0)` on rayon's global pool (one thread
/// per core); n > 1 → `Par::Rayon(n)` on a pool of n threads. The library
/// gives the same numbers for every choice.
///
/// # Errors
/// A pool that cannot be built.
pub fn run<T, F>(py: Python<'_>, threads: usize, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(Par) -> T + Send,
{
    match threads {
        1 => Ok(py.detach(|| work(Par::Seq))),
        0 => Ok(py.detach(|| work(Par::Rayon(0)))),
        n => {
            let pool = pool(n)?;
            Ok(py.detach(|| pool.install(|| work(Par::Rayon(n)))))
        }
    }
}
