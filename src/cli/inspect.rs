//! `animatron inspect FILE`.

use std::path::Path;

use super::CliResult;

pub fn run(_file: &Path) -> CliResult {
    super::pending::not_landed("inspect", 2)
}
