//! Commands whose issue has not landed yet say so in one line.

use super::{CliResult, Failure};

pub fn not_landed(command: &str, issue: u32) -> CliResult {
    Err(Failure(format!(
        "`{command}` is not available yet: it lands with issue {issue}"
    )))
}
