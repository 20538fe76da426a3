//! Global reductions across ranks (the time step, diagnostics, and later the BiCGSTAB dot
//! products of Algorithm 1).

/// Collective operations over all ranks of a run.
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
        global.clear();
        global.extend_from_slice(local);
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
