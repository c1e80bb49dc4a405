//! The `flapstack` command line: parse arguments, load the assembly, run the engine, print and
//! write reports. All computation lives in the library; this shell only does I/O.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
