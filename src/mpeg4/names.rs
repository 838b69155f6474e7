//! Nearest-name suggestions, shared by the FAP and BAP look-ups (and by the
//! rig and lexicon, which name parameters in text a person typed).

use std::fmt;

/// A name that is not in a table, with the closest names that are.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct UnknownName {
    pub kind: &'static str,
    pub name: String,
    pub nearest: Vec<String>,
}

impl UnknownName {
    pub fn new(kind: &'static str, name: &str, nearest: Vec<String>) -> Self {
        UnknownName {
            kind,
            name: name.to_string(),
            nearest,
        }
    }
}

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {} `{}`", self.kind, self.name)?;
        match self.nearest.as_slice() {
            [] => Ok(()),
            [one] if !one.contains(' ') => write!(f, "; did you mean `{one}`?"),
            [one] => write!(f, "; {one}"),
            many => {
                write!(f, "; nearest: ")?;
                for (i, n) in many.iter().enumerate() {
                    if i > 0 {
                        write!(f, ", ")?;
                    }
                    write!(f, "`{n}`")?;
                }
                Ok(())
            }
        }
    }
}

/// Edit distance (Levenshtein) between two short names.
pub fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Up to three candidates closest to `name`, nearest first; only those close
/// enough to be a plausible typo (or sharing the name as a substring).
pub fn nearest<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Vec<String> {
    let lower = name.to_ascii_lowercase();
    let mut scored: Vec<(usize, &str)> = candidates
        .map(|c| {
            let d = distance(&lower, c);
            let d = if c.contains(&lower) && lower.len() >= 3 {
                d.min(2)
            } else {
                d
            };
            (d, c)
        })
        .collect();
    scored.sort_by_key(|&(d, c)| (d, c.len()));
    let limit = (lower.chars().count() / 2).max(3);
    scored
        .into_iter()
        .filter(|&(d, _)| d <= limit)
        .take(3)
        .map(|(_, c)| c.to_string())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        assert_eq!(distance("kitten", "sitting"), 3);
        assert_eq!(distance("", "abc"), 3);
        assert_eq!(distance("same", "same"), 0);
    }
}
