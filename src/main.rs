use std::process::ExitCode;

fn main() -> ExitCode {
    animatron::cli::main()
}
