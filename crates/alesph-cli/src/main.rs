//! The `alesph` command. A thin shell over the libraries (`alesph`, and `alesph-validate` for
//! the studies): parse arguments, call [`cli::main`], print errors and set the exit code.
//!
//! Modules: `args` (a leaf: options, parser, error type) ← `cli` (dispatch, `run`), `info`,
//! `bench`.

mod args;
mod bench;
mod cli;
mod info;

use alesph::parallel::Communicator;
use std::sync::Arc;

fn main() {
    let ranks = ranks();
    let rank = ranks.as_ref().map_or(0, |c| c.rank());
    let many = ranks.as_ref().is_some_and(|c| c.size() > 1);
    let result = cli::main(std::env::args().skip(1).collect(), ranks);
    // MPI is finalised here, when the last handle goes (before `exit`, which would skip it).
    if let Err(e) = result {
        if many {
            eprintln!("alesph (rank {rank}): {e}");
        } else {
            eprintln!("alesph: {e}");
        }
        std::process::exit(e.exit_code());
    }
}

/// The MPI ranks of this process (feature `mpi`; `None` without it).
#[cfg(feature = "mpi")]
fn ranks() -> Option<Arc<dyn Communicator>> {
    match alesph::parallel::MpiComm::init() {
        Ok(c) => Some(Arc::new(c)),
        Err(e) => {
            eprintln!("alesph: {e}");
            std::process::exit(1);
        }
    }
}

/// The MPI ranks of this process (feature `mpi`; `None` without it). Started by mpirun with
/// more than one process, a binary built without MPI would run the case once per process,
/// all writing the same files: it stops instead.
#[cfg(not(feature = "mpi"))]
fn ranks() -> Option<Arc<dyn Communicator>> {
    for var in ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"] {
        if std::env::var(var).is_ok_and(|n| n.trim() != "1") {
            eprintln!(
                "alesph: started as one of several MPI processes ({var}), but built without \
                 MPI: build with `cargo build --release -p alesph-cli --features mpi`"
            );
            std::process::exit(2);
        }
    }
    None
}
