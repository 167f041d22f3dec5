//! `bench`: the shakebench command line.

fn main() -> std::process::ExitCode {
    shakebench::cli::main()
}
