//! Collective operations across ranks: the time step and diagnostics, the BiCGSTAB dot
//! products of Algorithm 1, and the exchanges of its matrix–vector products.

/// Collective operations over all ranks of a run.
///
/// Every rank calls the same collectives in the same order (they are made from the rank's
/// driving thread, never from inside a rayon loop). Implementations combine the ranks'
/// contributions in rank order, so every rank gets the same bits and a run on N ranks is
/// repeatable.
pub trait Communicator: Send + Sync {
    /// This rank's index.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Element-wise sum over ranks, in place.
    fn all_reduce_sum(&self, x: &mut [f64]);
    /// Minimum over ranks.
    fn all_reduce_min(&self, x: f64) -> f64;
    /// Maximum over ranks.
    fn all_reduce_max(&self, x: f64) -> f64;
    /// Sum of one value over ranks.
    fn sum(&self, x: f64) -> f64 {
        let mut v = [x];
        self.all_reduce_sum(&mut v);
        v[0]
    }
    /// Concatenates every rank's `local` slice, in rank order, into `global` (MPI AllGatherv).
    fn all_gather(&self, local: &[f64], global: &mut Vec<f64>) {
        debug_assert_eq!(self.size(), 1, "the default all_gather is the one-rank one");
        global.clear();
        global.extend_from_slice(local);
    }
    /// Every rank's `count`, in rank order (the row partition of a distributed matrix).
    fn all_gather_count(&self, count: usize) -> Vec<usize> {
        debug_assert_eq!(
            self.size(),
            1,
            "the default all_gather_count is the one-rank one"
        );
        vec![count]
    }
    /// Personalised exchange (MPI Alltoallv): `send[r]` goes to rank `r`; returns, for every
    /// rank `r`, what `r` sent to this one. `send` has one entry per rank.
    fn exchange(&self, send: &[Vec<f64>]) -> Vec<Vec<f64>> {
        debug_assert_eq!(send.len(), 1, "the default exchange is the one-rank one");
        send.to_vec()
    }
    /// [`exchange`](Self::exchange) of indices (the set-up of a halo: which rows a rank reads).
    fn exchange_indices(&self, send: &[Vec<u32>]) -> Vec<Vec<u32>> {
        debug_assert_eq!(send.len(), 1, "the default exchange is the one-rank one");
        send.to_vec()
    }
}

/// The contribution of the first rank whose `mine` is not empty, and that rank (collective;
/// `None` when every rank's is empty): how a failure on some ranks reaches all of them.
pub fn first_nonempty(comm: &dyn Communicator, mine: &[f64]) -> Option<(usize, Vec<f64>)> {
    let counts = comm.all_gather_count(mine.len());
    let first = counts.iter().position(|&k| k > 0)?;
    let mut all = Vec::new();
    comm.all_gather(mine, &mut all);
    let start: usize = counts[..first].iter().sum();
    Some((first, all[start..start + counts[first]].to_vec()))
}

/// Text as numbers for the collectives (one byte each), and back.
pub fn text_to_numbers(text: &str) -> impl Iterator<Item = f64> + '_ {
    text.bytes().map(f64::from)
}

/// See [`text_to_numbers`].
pub fn numbers_to_text(v: &[f64]) -> String {
    String::from_utf8_lossy(&v.iter().map(|&b| b as u8).collect::<Vec<u8>>()).into_owned()
}

/// `x[k] = Σ_r all[r][k]`, added in rank order from 0: the sum every implementation gives,
/// so every rank holds the same bits.
pub(crate) fn sum_in_rank_order(all: &[Vec<f64>], x: &mut [f64]) {
    for (k, v) in x.iter_mut().enumerate() {
        *v = all.iter().fold(0.0, |s, r| s + r[k]);
    }
}

/// The one-rank communicator: every reduction is the identity.
#[derive(Clone, Copy, Debug, Default)]
pub struct SerialComm;

impl Communicator for SerialComm {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_reduce_sum(&self, _x: &mut [f64]) {}
    fn all_reduce_min(&self, x: f64) -> f64 {
        x
    }
    fn all_reduce_max(&self, x: f64) -> f64 {
        x
    }
}
