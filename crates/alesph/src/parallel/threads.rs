//! Ranks run as threads of one process ([`ThreadComm`]): the distributed code paths tested
//! without MPI, in every build.

use super::Communicator;
use std::any::Any;
use std::sync::{Arc, Barrier, Mutex};

/// Each rank's contribution to the collective in progress.
type Slots = Arc<Mutex<Vec<Option<Box<dyn Any + Send>>>>>;

/// One rank of a group of ranks that are threads of one process. Every collective meets at a
/// barrier and combines the ranks' contributions in rank order, as [`super::MpiComm`] does, so
/// a distributed routine gives the same bits on threads and on MPI processes.
pub struct ThreadComm {
    rank: usize,
    size: usize,
    barrier: Arc<Barrier>,
    slots: Slots,
}

impl ThreadComm {
    /// The `size` ranks of a new group; give each to its own thread (a collective called by
    /// fewer than all of them waits forever, as in MPI).
    pub fn group(size: usize) -> Vec<ThreadComm> {
        let barrier = Arc::new(Barrier::new(size));
        let slots = Arc::new(Mutex::new((0..size).map(|_| None).collect()));
        (0..size)
            .map(|rank| ThreadComm {
                rank,
                size,
                barrier: barrier.clone(),
                slots: slots.clone(),
            })
            .collect()
    }

    /// Every rank's `mine`, in rank order.
    fn meet<T: Clone + Send + 'static>(&self, mine: T) -> Vec<T> {
        self.slots.lock().expect("a rank thread panicked")[self.rank] = Some(Box::new(mine));
        self.barrier.wait();
        let all = self
            .slots
            .lock()
            .expect("a rank thread panicked")
            .iter()
            .map(|s| {
                s.as_ref()
                    .and_then(|b| b.downcast_ref::<T>())
                    .expect("every rank called the same collective")
                    .clone()
            })
            .collect();
        // Nobody may overwrite a slot before every rank has read them all.
        self.barrier.wait();
        all
    }
}

impl Communicator for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn all_reduce_sum(&self, x: &mut [f64]) {
        let all = self.meet(x.to_vec());
        super::comm::sum_in_rank_order(&all, x);
    }
    fn all_reduce_min(&self, x: f64) -> f64 {
        self.meet(x).into_iter().fold(f64::INFINITY, f64::min)
    }
    fn all_reduce_max(&self, x: f64) -> f64 {
        self.meet(x).into_iter().fold(f64::NEG_INFINITY, f64::max)
    }
    fn all_gather(&self, local: &[f64], global: &mut Vec<f64>) {
        global.clear();
        for r in self.meet(local.to_vec()) {
            global.extend_from_slice(&r);
        }
    }
    fn all_gather_count(&self, count: usize) -> Vec<usize> {
        self.meet(count)
    }
    fn exchange(&self, send: &[Vec<f64>]) -> Vec<Vec<f64>> {
        assert_eq!(send.len(), self.size, "exchange: one buffer per rank");
        let all = self.meet(send.to_vec());
        all.into_iter()
            .map(|mut s| std::mem::take(&mut s[self.rank]))
            .collect()
    }
    fn exchange_indices(&self, send: &[Vec<u32>]) -> Vec<Vec<u32>> {
        assert_eq!(send.len(), self.size, "exchange: one buffer per rank");
        let all = self.meet(send.to_vec());
        all.into_iter()
            .map(|mut s| std::mem::take(&mut s[self.rank]))
            .collect()
    }
}

/// Runs `f(comm)` on `size` threads, one rank each, and returns their results in rank order.
pub fn on_thread_ranks<T: Send>(size: usize, f: impl Fn(&ThreadComm) -> T + Sync) -> Vec<T> {
    let group = ThreadComm::group(size);
    std::thread::scope(|scope| {
        let f = &f;
        let handles: Vec<_> = group
            .iter()
            .map(|comm| scope.spawn(move || f(comm)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a rank thread panicked"))
            .collect()
    })
}
