//! The `alesph` command. A thin shell over the libraries (`alesph`, and `alesph-validate` for
//! the studies): parse arguments, call [`cli::main`], print errors and set the exit code.
//!
//! Modules: `args` (a leaf: options, parser, error type) ← `cli` (dispatch, `run`), `info`,
//! `bench`.

mod args;
mod bench;
mod cli;
mod info;

fn main() {
    if let Err(e) = cli::main(std::env::args().skip(1).collect()) {
        eprintln!("alesph: {e}");
        std::process::exit(e.exit_code());
    }
}
