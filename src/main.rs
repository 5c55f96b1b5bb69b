//! The granhcs-gpu binary: a thin wrapper around [`granhcs_gpu::cli`].

fn main() -> std::process::ExitCode {
    granhcs_gpu::cli::main_with_args(std::env::args_os())
}
