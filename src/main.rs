//! The `pdd` command line. Errors are reported with `anyhow` here and in `cli`, only.

mod cli;

fn main() {
    pdd::encoders::kernels::configure_candle_threads();
    std::process::exit(cli::main());
}
