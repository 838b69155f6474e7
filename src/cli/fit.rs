//! `animatron fit FILE.fap`.

use std::path::Path;

use super::CliResult;

pub fn run(_file: &Path) -> CliResult {
    super::pending::not_landed("fit", 6)
}
