//! `glassgrasp`: the command line of the benchmark ([`bench::main`]); each subcommand lives in
//! the library's `cmd_*` modules.
fn main() -> std::process::ExitCode {
    bench::main()
}
