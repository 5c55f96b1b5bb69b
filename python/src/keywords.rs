//! The one table between Python keywords and the CLI's options: `n=300` is `--n=300`, and an
//! error naming `--n` names `n=` instead. A keyword is the option's name with `_` for `-`,
//! except where [`IRREGULAR`] says otherwise.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// (Python keyword, CLI option) where the rule `l_over_d` ↔ `--l-over-d` does not hold: `from`
/// is a Python keyword, and `scene` is `run`'s positional SCENE file.
pub(crate) const IRREGULAR: &[(&str, &str)] = &[("from_", "--from"), ("scene", "SCENE")];

/// The options that take no value (`force=True` is `--force`; `False` leaves it out).
const SWITCHES: &[&str] = &[
    "--force",
    "--pictures",
    "--no-spectra",
    "--override-dump",
    "--bisect",
    "--keep-spectra",
];

/// The CLI option of a Python keyword.
fn option_of(keyword: &str) -> String {
    IRREGULAR.iter().find(|(k, _)| *k == keyword).map_or_else(
        || format!("--{}", keyword.replace('_', "-")),
        |(_, o)| o.to_string(),
    )
}

/// The Python keyword of a CLI option.
fn keyword_of(option: &str) -> String {
    IRREGULAR.iter().find(|(_, o)| *o == option).map_or_else(
        || option.trim_start_matches("--").replace('-', "_"),
        |(k, _)| k.to_string(),
    )
}

/// A keyword's value as Python gave it: text (numbers and lists already written out), or a
/// switch.
#[derive(Debug, FromPyObject)]
pub(crate) enum Value {
    /// `True` / `False` (a switch; `tc=True` is `--tc` with its default).
    Switch(bool),
    /// Anything else, written out by the Python side.
    Text(String),
}

/// The command line of `command` with `keywords` (in the order given): `[command, --n=300, …]`,
/// the positional SCENE last. A keyword the command does not know reaches clap as an option it
/// does not know, and is refused by name.
#[pyfunction]
pub(crate) fn argv(command: &str, keywords: Vec<(String, Value)>) -> PyResult<Vec<String>> {
    let mut out = vec![command.to_string()];
    let mut positional = Vec::new();
    for (keyword, value) in keywords {
        if keyword.is_empty() || keyword.starts_with('-') {
            return Err(PyValueError::new_err(format!(
                "'{keyword}' is not a keyword of {command}()"
            )));
        }
        let option = option_of(&keyword);
        match value {
            Value::Switch(false) => {}
            Value::Switch(true) => out.push(option),
            Value::Text(text) if !option.starts_with("--") => positional.push(text),
            Value::Text(text) => out.push(format!("{option}={text}")),
        }
    }
    if !positional.is_empty() {
        out.push("--".to_string());
        out.extend(positional);
    }
    Ok(out)
}

/// A CLI message in Python's words: every `--option` becomes `keyword=`, with its value where
/// the message gives one (`--cpp 400` → `cpp=400`, `give --out DIR` → `give out=DIR`) and
/// `=True` for a switch (`drop --force` → `drop force=True`).
pub(crate) fn to_python(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find("--") {
        let before_ok = at == 0 || !rest[..at].ends_with(|c: char| c.is_alphanumeric() || c == '-');
        let tail = &rest[at + 2..];
        let len = tail
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
            .unwrap_or(tail.len());
        if !before_ok || len == 0 || !tail.starts_with(|c: char| c.is_ascii_lowercase()) {
            out.push_str(&rest[..at + 2]);
            rest = tail;
            continue;
        }
        out.push_str(&rest[..at]);
        let option = &rest[at..at + 2 + len];
        let after = &tail[len..];
        out.push_str(&keyword_of(option));
        out.push('=');
        rest = after;
        if SWITCHES.contains(&option) {
            out.push_str("True");
        } else if let Some(value) = after.strip_prefix(' ') {
            // The value the message gives the option: a number, a placeholder (DIR, N), a
            // quoted or listed value.
            if value.starts_with(|c: char| {
                c.is_ascii_digit() || c.is_ascii_uppercase() || "-.'\"<".contains(c)
            }) && !value.starts_with("--")
            {
                rest = value;
            }
        }
    }
    out.push_str(rest);
    out
}
