//! A communicator that times itself (issue: distributed runs, per-rank compute,
//! communication and wait): every collective first waits at a small reduction for the other
//! ranks (the *wait*: what load imbalance costs), then runs (the *communication*: the
//! transfer itself); the rest of a rank's wall time is its compute. The counters also give
//! the messages and bytes this rank sent, for a model of more ranks than a machine here has.

use super::Communicator;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// `inner`, timed.
pub struct Timed {
    inner: Arc<dyn Communicator>,
    wait_ns: AtomicU64,
    comm_ns: AtomicU64,
    calls: AtomicU64,
    bytes: AtomicU64,
}

/// What a [`Timed`] communicator counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CommTimes {
    /// Seconds waiting for the other ranks before collectives.
    pub wait: f64,
    /// Seconds inside the collectives once every rank arrived.
    pub communication: f64,
    /// Collectives called.
    pub calls: u64,
    /// Bytes this rank sent to the others: personalised exchanges (halo rows, migrations)
    /// and its part of every all-gather (the halo's boxes, the unknowns' counts, the
    /// gathered particles of an output), once per other rank.
    pub bytes_sent: u64,
}

impl Timed {
    /// Times `inner`'s collectives.
    pub fn new(inner: Arc<dyn Communicator>) -> Self {
        Self {
            inner,
            wait_ns: AtomicU64::new(0),
            comm_ns: AtomicU64::new(0),
            calls: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
        }
    }

    /// The counts so far.
    pub fn times(&self) -> CommTimes {
        let s = |a: &AtomicU64| a.load(Ordering::Relaxed) as f64 * 1e-9;
        CommTimes {
            wait: s(&self.wait_ns),
            communication: s(&self.comm_ns),
            calls: self.calls.load(Ordering::Relaxed),
            bytes_sent: self.bytes.load(Ordering::Relaxed),
        }
    }

    fn timed<T>(&self, op: impl FnOnce(&dyn Communicator) -> T) -> T {
        let t0 = Instant::now();
        if self.inner.size() > 1 {
            // Every rank arrives here before the collective proper starts.
            self.inner.all_reduce_max(0.0);
        }
        let t1 = Instant::now();
        let r = op(self.inner.as_ref());
        let t2 = Instant::now();
        let ns = |d: std::time::Duration| d.as_nanos() as u64;
        self.wait_ns.fetch_add(ns(t1 - t0), Ordering::Relaxed);
        self.comm_ns.fetch_add(ns(t2 - t1), Ordering::Relaxed);
        self.calls.fetch_add(1, Ordering::Relaxed);
        r
    }

    fn sent(&self, bytes: usize) {
        self.bytes.fetch_add(bytes as u64, Ordering::Relaxed);
    }
}

impl Communicator for Timed {
    fn rank(&self) -> usize {
        self.inner.rank()
    }
    fn size(&self) -> usize {
        self.inner.size()
    }
    fn all_reduce_sum(&self, x: &mut [f64]) {
        self.timed(|c| c.all_reduce_sum(x))
    }
    fn all_reduce_min(&self, x: f64) -> f64 {
        self.timed(|c| c.all_reduce_min(x))
    }
    fn all_reduce_max(&self, x: f64) -> f64 {
        self.timed(|c| c.all_reduce_max(x))
    }
    fn all_gather(&self, local: &[f64], global: &mut Vec<f64>) {
        self.sent(8 * local.len() * (self.size() - 1));
        self.timed(|c| c.all_gather(local, global))
    }
    fn all_gather_count(&self, count: usize) -> Vec<usize> {
        self.sent(8 * (self.size() - 1));
        self.timed(|c| c.all_gather_count(count))
    }
    fn exchange(&self, send: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.sent(8 * off_rank(send, self.rank()));
        self.timed(|c| c.exchange(send))
    }
    fn exchange_indices(&self, send: &[Vec<u32>]) -> Vec<Vec<u32>> {
        self.sent(4 * off_rank(send, self.rank()));
        self.timed(|c| c.exchange_indices(send))
    }
}

/// One rank's share of a distributed run's wall time.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RankSeconds {
    /// The rank.
    pub rank: usize,
    /// Wall seconds of the timed part.
    pub wall: f64,
    /// Wall seconds outside the collectives.
    pub compute: f64,
    /// Seconds inside the collectives once every rank arrived.
    pub communication: f64,
    /// Seconds waiting for the other ranks.
    pub wait: f64,
    /// Collectives called.
    pub collectives: u64,
    /// Bytes sent to other ranks in personalised exchanges and all-gathers.
    pub bytes_sent: u64,
}

impl Timed {
    /// Every rank's split of `wall` seconds, counted from `since` (collective; every rank
    /// gets the list, in rank order).
    pub fn rank_seconds(&self, wall: f64, since: CommTimes) -> Vec<RankSeconds> {
        let now = self.times();
        let mine = [
            wall,
            now.communication - since.communication,
            now.wait - since.wait,
            (now.calls - since.calls) as f64,
            (now.bytes_sent - since.bytes_sent) as f64,
        ];
        let mut all = Vec::new();
        // Not timed itself: the report is not part of the run.
        self.inner.all_gather(&mine, &mut all);
        all.chunks_exact(mine.len())
            .enumerate()
            .map(|(rank, c)| RankSeconds {
                rank,
                wall: c[0],
                compute: c[0] - c[1] - c[2],
                communication: c[1],
                wait: c[2],
                collectives: c[3] as u64,
                bytes_sent: c[4] as u64,
            })
            .collect()
    }
}

/// Entries sent to other ranks.
fn off_rank<T>(send: &[Vec<T>], rank: usize) -> usize {
    send.iter()
        .enumerate()
        .filter(|(r, _)| *r != rank)
        .map(|(_, v)| v.len())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parallel::ThreadComm;

    #[test]
    fn timed_collectives_give_the_inner_results_and_count_the_bytes() {
        let got: Vec<_> = std::thread::scope(|scope| {
            let handles: Vec<_> = ThreadComm::group(2)
                .into_iter()
                .map(|c| {
                    scope.spawn(move || {
                        let t = Timed::new(Arc::new(c));
                        let mut x = [t.rank() as f64 + 1.0];
                        t.all_reduce_sum(&mut x);
                        // Rank r sends 3 + r numbers to rank 0 and 5 to rank 1.
                        let send = vec![vec![1.0; 3 + t.rank()], vec![2.0; 5]];
                        let got = t.exchange(&send);
                        (x[0], got, t.times())
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(got[0].0, 3.0);
        assert_eq!(got[0].1[1], vec![1.0; 4], "rank 0 gets rank 1's row for it");
        assert_eq!(got[1].1[0], vec![2.0; 5], "rank 1 gets rank 0's row for it");
        for (_, _, times) in &got {
            assert_eq!(times.calls, 2);
            assert!(times.wait >= 0.0 && times.communication >= 0.0);
        }
        assert_eq!(got[0].2.bytes_sent, 8 * 5, "rank 0 sends 5 numbers away");
        assert_eq!(got[1].2.bytes_sent, 8 * 4, "rank 1 sends 4 numbers away");
        // An all-gather sends a rank's part to every other rank.
        let sent: Vec<u64> = std::thread::scope(|scope| {
            let handles: Vec<_> = ThreadComm::group(3)
                .into_iter()
                .map(|c| {
                    scope.spawn(move || {
                        let t = Timed::new(Arc::new(c));
                        let mut all = Vec::new();
                        t.all_gather(&vec![1.0; 1 + t.rank()], &mut all);
                        assert_eq!(all.len(), 6);
                        t.times().bytes_sent
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(sent, [16, 32, 48], "its part to each of the two others");
    }
}
