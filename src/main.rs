//! The `pdd` command line. Errors are reported with `anyhow` here and in `cli`, only.

mod cli;

fn main() {
    std::process::exit(cli::main());
}
