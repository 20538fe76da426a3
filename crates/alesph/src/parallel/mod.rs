//! Parallelism: the communicator that global reductions go through, and thread control.
//!
//! Threads (rayon) work inside a rank; ranks (MPI, a later cargo feature) talk only through
//! [`Communicator`]. The serial communicator is the default and the reference.

mod comm;

pub use comm::{Communicator, SerialComm};

/// Runs `f` on a dedicated pool of `threads` threads (1 = the serial path).
pub fn with_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .expect("building a rayon thread pool")
        .install(f)
}
