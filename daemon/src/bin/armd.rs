//! `armd`: the control daemon. For now it only reports its version; the real-time loop and
//! its services land with the daemon issue.

fn main() {
    let arg = std::env::args().nth(1);
    match arg.as_deref() {
        None | Some("--version") | Some("-V") => {
            println!(
                "armd {} (IPC protocol {})",
                env!("CARGO_PKG_VERSION"),
                armd_ipc_types::PROTOCOL_VERSION
            );
        }
        Some(other) => {
            eprintln!("armd: unknown argument `{other}` (this build only supports --version)");
            std::process::exit(2);
        }
    }
}
