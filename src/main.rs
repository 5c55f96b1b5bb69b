//! The granhcs-gpu binary: a thin wrapper around [`granhcs_gpu::cli`], plus how it ends when the
//! reader of its output goes away.

fn main() -> std::process::ExitCode {
    end_quietly_on_a_closed_pipe();
    granhcs_gpu::cli::main_with_args(std::env::args_os())
}

/// `print!` panics when stdout is a pipe whose reader has closed it (`scan … | head -1`). The
/// reader has what it wanted and the results are in files, so end the way Unix tools end on
/// SIGPIPE: no message, exit status 141 (128 + SIGPIPE). Every other panic keeps its message.
fn end_quietly_on_a_closed_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if is_closed_stdout(message) {
            std::process::exit(141);
        }
        default(info);
    }));
}

/// Whether a panic message is the standard library's for a write to a closed stdout pipe
/// ("failed printing to stdout: Broken pipe (os error 32)"; EPIPE is 32 on Linux and macOS).
fn is_closed_stdout(message: &str) -> bool {
    message.starts_with("failed printing to stdout")
        && (message.contains("Broken pipe") || message.contains("os error 32"))
}
