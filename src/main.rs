//! The `bidirlab` command: argument parsing only; each subcommand lives in `cli/`.

mod cli;

fn main() {
    std::process::exit(cli::run());
}
