//! The error that means "the user asked for something invalid" (exit code 2), shared by all modules.
//!
//! Modules keep their own `thiserror` enums for failures while running (exit code 1); bad input is
//! always an [`InputError`], so the binary can tell the two apart by downcasting and so every
//! message names the option that fixes it.

/// Bad input: a value outside its allowed range, a malformed list, a missing folder.
///
/// Displayed as `OPTION: MESSAGE`, e.g. `--e: 1.5 is outside the allowed range (0, 1]`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{option}: {message}")]
pub struct InputError {
    /// The option (or positional argument, or scene key) the user should change, e.g. `--phi`.
    pub option: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl InputError {
    /// An input error for `option` with a message that says what is allowed.
    pub fn new(option: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            option: option.into(),
            message: message.into(),
        }
    }
}

/// Exit code for bad input (the same code clap uses for malformed command lines).
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code for a failure while running.
pub const EXIT_FAILURE: u8 = 1;
