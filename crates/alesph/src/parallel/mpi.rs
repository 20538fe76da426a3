//! The MPI communicator (cargo feature `mpi`): the `mpi` crate (rsmpi) over the system's MPI
//! library (Open MPI in CI).
//!
//! Reductions are made by gathering every rank's contribution and combining them in rank
//! order on every rank, instead of `MPI_Allreduce`, whose order of summation is the MPI
//! library's choice: so every rank holds the same bits, a run on N ranks is repeatable, and
//! the result is the one [`super::ThreadComm`] gives. The reductions carry a handful of
//! numbers (a time step, two dot products), where a gather costs what a reduction does.

use super::Communicator;
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator as _, CommunicatorCollectives as _, Equivalence};
use mpi::Count;

/// Why MPI could not be started.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// `MPI_Init_thread` failed or MPI was already initialised in this process.
    #[error("MPI could not be initialised (it is initialised once per process)")]
    Init,
    /// The library gives less thread support than a rank needs.
    #[error("the MPI library offers thread support {0:?}; alesph needs at least Serialized")]
    Threading(mpi::Threading),
}

/// `MPI_COMM_WORLD` of this process, with MPI kept initialised while it lives (finalised
/// when it is dropped).
pub struct MpiComm {
    world: SimpleCommunicator,
    // Dropped after `world`: finalises MPI.
    _universe: mpi::environment::Universe,
}

// SAFETY: MPI is initialised with at least `MPI_THREAD_SERIALIZED`, and every collective of a
// rank is called from its driving thread, one at a time (the `Communicator` contract: never
// from inside a rayon loop). That thread need not be the process's main thread: `--threads N`
// runs the command inside a rayon pool, on one of its workers.
unsafe impl Send for MpiComm {}
unsafe impl Sync for MpiComm {}

impl MpiComm {
    /// Initialises MPI and returns the world communicator.
    ///
    /// # Errors
    /// [`Error::Init`] when MPI cannot be initialised (or was already, in this process);
    /// [`Error::Threading`] when the library offers less than `MPI_THREAD_SERIALIZED`.
    pub fn init() -> Result<Self, Error> {
        let (universe, threading) =
            mpi::initialize_with_threading(mpi::Threading::Serialized).ok_or(Error::Init)?;
        if matches!(threading, mpi::Threading::Single | mpi::Threading::Funneled) {
            return Err(Error::Threading(threading));
        }
        Ok(MpiComm {
            world: universe.world(),
            _universe: universe,
        })
    }

    /// Every rank's `local`, in rank order (lengths may differ).
    fn gather_all<T: Equivalence + Default + Clone>(&self, local: &[T]) -> Vec<Vec<T>> {
        let size = self.world.size() as usize;
        let n = local.len() as Count;
        let mut counts = vec![0 as Count; size];
        self.world.all_gather_into(&n, &mut counts[..]);
        let displs = offsets(&counts);
        let total = counts.iter().map(|&c| c as usize).sum();
        let mut buf = vec![T::default(); total];
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            self.world.all_gather_varcount_into(local, &mut part);
        }
        split(buf, &counts)
    }

    /// `send[r]` to rank `r`; what every rank sent here, in rank order.
    fn all_to_all<T: Equivalence + Default + Clone>(&self, send: &[Vec<T>]) -> Vec<Vec<T>> {
        let size = self.world.size() as usize;
        assert_eq!(send.len(), size, "exchange: one buffer per rank");
        let send_counts: Vec<Count> = send.iter().map(|s| s.len() as Count).collect();
        let mut recv_counts = vec![0 as Count; size];
        self.world
            .all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let flat: Vec<T> = send.iter().flatten().cloned().collect();
        let send_displs = offsets(&send_counts);
        let recv_displs = offsets(&recv_counts);
        let total = recv_counts.iter().map(|&c| c as usize).sum();
        let mut buf = vec![T::default(); total];
        {
            let part_send = Partition::new(&flat[..], &send_counts[..], &send_displs[..]);
            let mut part_recv = PartitionMut::new(&mut buf[..], &recv_counts[..], &recv_displs[..]);
            self.world
                .all_to_all_varcount_into(&part_send, &mut part_recv);
        }
        split(buf, &recv_counts)
    }
}

fn offsets(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |acc, &c| {
            let start = *acc;
            *acc += c;
            Some(start)
        })
        .collect()
}

fn split<T: Clone>(buf: Vec<T>, counts: &[Count]) -> Vec<Vec<T>> {
    let mut out = Vec::with_capacity(counts.len());
    let mut start = 0;
    for &c in counts {
        out.push(buf[start..start + c as usize].to_vec());
        start += c as usize;
    }
    out
}

impl Communicator for MpiComm {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }
    fn size(&self) -> usize {
        self.world.size() as usize
    }
    fn all_reduce_sum(&self, x: &mut [f64]) {
        let all = self.gather_all(x);
        super::comm::sum_in_rank_order(&all, x);
    }
    fn all_reduce_min(&self, x: f64) -> f64 {
        self.gather_all(&[x])
            .into_iter()
            .fold(f64::INFINITY, |m, r| m.min(r[0]))
    }
    fn all_reduce_max(&self, x: f64) -> f64 {
        self.gather_all(&[x])
            .into_iter()
            .fold(f64::NEG_INFINITY, |m, r| m.max(r[0]))
    }
    fn all_gather(&self, local: &[f64], global: &mut Vec<f64>) {
        global.clear();
        for r in self.gather_all(local) {
            global.extend_from_slice(&r);
        }
    }
    fn all_gather_count(&self, count: usize) -> Vec<usize> {
        self.gather_all(&[count as u64])
            .into_iter()
            .map(|r| r[0] as usize)
            .collect()
    }
    fn exchange(&self, send: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.all_to_all(send)
    }
    fn exchange_indices(&self, send: &[Vec<u32>]) -> Vec<Vec<u32>> {
        self.all_to_all(send)
    }
}
