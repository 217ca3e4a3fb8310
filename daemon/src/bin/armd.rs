//! `armd`: the real-time control daemon. Everything lives in `armd::app`.

fn main() -> std::process::ExitCode {
    armd::app::main()
}
