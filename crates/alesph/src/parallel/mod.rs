//! Parallelism: the communicator that ranks talk through, and thread control.
//!
//! Threads (rayon) work inside a rank; ranks talk only through [`Communicator`]. The serial
//! communicator is the default and the reference; [`ThreadComm`] runs ranks as threads of one
//! process (the distributed paths tested in every build); [`MpiComm`] (cargo feature `mpi`)
//! runs them as MPI processes. A distributed run splits the particles by bisection
//! ([`Partition`]), holds every particle array as `[owned | halo]` ([`Halo`]), and moves the
//! particles that cross a cut to their new rank ([`migrate`]).

mod comm;
mod decompose;
mod halo;
mod migrate;
#[cfg(feature = "mpi")]
mod mpi;
mod threads;
mod timed;

pub use comm::{first_nonempty, numbers_to_text, text_to_numbers, Communicator, SerialComm};
pub use decompose::{bisect, Partition};
pub use halo::Halo;
pub use migrate::migrate;
#[cfg(feature = "mpi")]
pub use mpi::{Error as MpiError, MpiComm};
pub use threads::{on_thread_ranks, ThreadComm};
pub use timed::{CommTimes, RankSeconds, Timed};

/// Runs `f` on a dedicated pool of `threads` threads (1 = the serial path).
pub fn with_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .expect("building a rayon thread pool")
        .install(f)
}
