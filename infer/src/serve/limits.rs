//! What the server accepts, and the bounded queue in front of the
//! workers: `workers + queue` requests are admitted (more are answered
//! 503 at once, with Retry-After), `workers` of them reconstruct at a time.

use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{OwnedSemaphorePermit, Semaphore};

/// The server's limits.
#[derive(Debug, Clone)]
pub struct Limits {
    /// Reconstructions at once.
    pub workers: usize,
    /// Admitted requests waiting for a worker.
    pub queue: usize,
    /// Time a request may take, queueing included (504 after it).
    pub timeout: Duration,
    /// Largest request body (413 above it).
    pub max_body_bytes: usize,
    /// Largest `refine=N` a request may ask for (422 above it).
    pub max_refine_steps: usize,
    /// Finished results kept for `GET /api/result/{id}` (the oldest go first).
    pub results_kept: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            queue: 8,
            timeout: Duration::from_secs(60),
            max_body_bytes: 8_000_000,
            max_refine_steps: 1000,
            results_kept: 16,
        }
    }
}

/// The admission and worker semaphores.
pub struct Gate {
    admitted: Arc<Semaphore>,
    workers: Arc<Semaphore>,
}

/// A request's place: admitted, then (after [`Gate::work`]) a worker's too.
/// Held by the reconstruction itself, so that a request whose client left
/// or timed out keeps its place until its work has stopped.
pub struct Place {
    _admitted: OwnedSemaphorePermit,
    _worker: Option<OwnedSemaphorePermit>,
}

impl Gate {
    pub fn new(limits: &Limits) -> Self {
        let workers = limits.workers.max(1);
        Self { admitted: Arc::new(Semaphore::new(workers + limits.queue)), workers: Arc::new(Semaphore::new(workers)) }
    }

    /// A place in the queue, or None when it is full (503).
    pub fn admit(&self) -> Option<Place> {
        self.admitted.clone().try_acquire_owned().ok().map(|p| Place { _admitted: p, _worker: None })
    }

    /// Waits for a worker.
    pub async fn work(&self, mut place: Place) -> Place {
        let permit = self.workers.clone().acquire_owned().await.expect("the worker semaphore is never closed");
        place._worker = Some(permit);
        place
    }

    /// Requests admitted now, and those reconstructing.
    pub fn load(&self, limits: &Limits) -> (usize, usize) {
        let workers = limits.workers.max(1);
        (workers + limits.queue - self.admitted.available_permits(), workers - self.workers.available_permits())
    }
}
