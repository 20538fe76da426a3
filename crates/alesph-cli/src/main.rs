//! The `alesph` command. A thin shell over the library: parse arguments, call
//! [`cli::main`], print errors and set the exit code.

mod bench;
mod cli;
mod info;
mod validate;
mod validate_tgv_study;
mod validate_walls;

fn main() {
    if let Err(e) = cli::main(std::env::args().skip(1).collect()) {
        eprintln!("alesph: {e}");
        std::process::exit(e.exit_code());
    }
}
