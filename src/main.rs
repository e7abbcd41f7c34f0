//! The `bidirlab` command: argument parsing only; each subcommand lives in `cli/`.

mod cli;

fn main() {
    bidirlab::memory::return_freed_memory_promptly();
    std::process::exit(cli::run());
}
