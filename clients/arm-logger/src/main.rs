//! `arm-logger`: records armd's state to CSV and MCAP. The program is the library's
//! `run`; `armctl plot` reads the files through the library's `read`.

use std::process::ExitCode;

fn main() -> ExitCode {
    arm_logger::run()
}
