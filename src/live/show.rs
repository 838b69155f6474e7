//! A show file: the figures of one show (each a `serve --zenoh`, on this
//! machine or another) and its cues, read and checked whole before anything
//! is sent, so a mistake in cue 40 is found before cue 1 plays.
//!
//! In the data flow: `SHOW.toml ─► Show (validated; documents read) ─►
//! one show message per figure (live API JSON commands, times from the
//! start) ─► animatron/R/cmd`, where each figure schedules its cues
//! (`zenoh_api::ShowPlan`).
//!
//! ```toml
//! [show]
//! name = "twins"
//! lead_s = 2.0                  # optional: send → start, for synthesis
//!
//! [[figure]]
//! name = "left"                 # its --zenoh-name (animatron/left/...)
//! connect = "tcp/127.0.0.1:7448"  # optional: where to reach it
//!
//! [[cue]]
//! at = 0.5                      # seconds from the start
//! figure = "left"               # a figure, or "all"
//! emotion = "surprise"          # or perform = "hello.xml", or command = { type = "gaze", ... }
//! intensity = 0.9
//! duration = 2.5
//! ```

use std::path::Path;

use serde::Deserialize;
use serde_json::{Value, json};
use toml::Spanned;

use super::zenoh_api::{self, MAX_CUES, MAX_SHOW_S};
use crate::mpeg4::file::ParseError;
use crate::rig::lines::LineIndex;

/// Seconds from sending a show to its start, unless the file or `--lead`
/// says: a 10-minute document synthesises in well under a second.
pub const DEFAULT_LEAD_S: f64 = 2.0;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    show: Option<Head>,
    #[serde(default)]
    figure: Vec<Spanned<FigureRaw>>,
    #[serde(default)]
    cue: Vec<Spanned<CueRaw>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Head {
    name: Option<String>,
    lead_s: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FigureRaw {
    name: Spanned<String>,
    connect: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CueRaw {
    at: Spanned<f64>,
    figure: Spanned<String>,
    emotion: Option<Spanned<String>>,
    intensity: Option<f64>,
    duration: Option<f64>,
    perform: Option<Spanned<String>>,
    timing: Option<String>,
    command: Option<Spanned<toml::Value>>,
}

/// A figure of the show.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    pub name: String,
    pub connect: Option<String>,
}

/// One cue: when, for which figures, the live API command.
#[derive(Clone, Debug, PartialEq)]
pub struct Cue {
    pub at: f64,
    /// Indices into [`Show::figures`].
    pub figures: Vec<usize>,
    pub command: Value,
    /// How long it plays, where that is known (an emotion's duration).
    pub lasts: f64,
    /// Its place in the file, for messages.
    pub line: usize,
}

/// A show, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Show {
    pub name: String,
    pub lead_s: f64,
    pub figures: Vec<Figure>,
    pub cues: Vec<Cue>,
}

/// Every mistake in a show file, each with its file:line:col.
#[derive(Debug, thiserror::Error)]
pub enum ShowError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{}", each(.0))]
    Parse(Vec<ParseError>),
}

fn each(errors: &[ParseError]) -> String {
    errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("\n")
}

impl Show {
    /// Read a show file; `perform` paths are taken from its folder.
    pub fn load(path: &Path) -> Result<Show, ShowError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ShowError::Io {
            path: name.clone(),
            source,
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Show::parse(&text, &name, &dir)
    }

    /// Check show text; `file` names it in messages, `dir` is where its
    /// documents are.
    pub fn parse(text: &str, file: &str, dir: &Path) -> Result<Show, ShowError> {
        let lines = LineIndex::new(text, file);
        let err = |at: usize, message: String| ParseError {
            at: lines.locate(at),
            message,
        };
        let raw: File = toml::from_str(text).map_err(|e| {
            ShowError::Parse(vec![err(
                e.span().map_or(0, |s| s.start),
                e.message().trim().to_string(),
            )])
        })?;
        let mut errors = Vec::new();
        let head = raw.show.unwrap_or(Head {
            name: None,
            lead_s: None,
        });
        let name = head.name.unwrap_or_else(|| {
            Path::new(file)
                .file_stem()
                .map_or("show".into(), |s| s.to_string_lossy().into_owned())
        });
        let mut lead_s = DEFAULT_LEAD_S;
        if let Some(l) = &head.lead_s {
            if (0.1..=zenoh_api::MAX_SHOW_LEAD_S).contains(l.get_ref()) {
                lead_s = *l.get_ref();
            } else {
                errors.push(err(
                    l.span().start,
                    format!(
                        "lead_s {}: expected 0.1 to {} seconds",
                        l.get_ref(),
                        zenoh_api::MAX_SHOW_LEAD_S
                    ),
                ));
            }
        }
        let mut figures: Vec<Figure> = Vec::new();
        for f in &raw.figure {
            let f = f.get_ref();
            let n = f.name.get_ref();
            if let Err(e) = zenoh_api::check_name(n, false) {
                errors.push(err(f.name.span().start, e.to_string()));
            } else if n == "all" {
                errors.push(err(
                    f.name.span().start,
                    "figure name `all` is taken: a cue's `figure = \"all\"` means every figure"
                        .into(),
                ));
            } else if figures.iter().any(|g| &g.name == n) {
                errors.push(err(
                    f.name.span().start,
                    format!("figure `{n}` is named twice"),
                ));
            }
            figures.push(Figure {
                name: n.clone(),
                connect: f.connect.clone(),
            });
        }
        if figures.is_empty() {
            errors.push(err(
                0,
                "no [[figure]]: a show names each figure it plays (its --zenoh-name)".into(),
            ));
        }
        if raw.cue.len() > MAX_CUES {
            errors.push(err(
                raw.cue[MAX_CUES].span().start,
                format!("more than {MAX_CUES} cues"),
            ));
        }
        let mut cues = Vec::new();
        for c in raw.cue.iter().take(MAX_CUES) {
            let start = c.span().start;
            let line = lines.locate(start).line;
            let c = c.get_ref();
            let at = *c.at.get_ref();
            if !(0.0..=MAX_SHOW_S).contains(&at) {
                errors.push(err(
                    c.at.span().start,
                    format!("at {at}: expected seconds from the start, 0 to {MAX_SHOW_S}"),
                ));
                continue;
            }
            let who = c.figure.get_ref();
            let targets: Vec<usize> = if who == "all" {
                (0..figures.len()).collect()
            } else {
                match figures.iter().position(|f| &f.name == who) {
                    Some(i) => vec![i],
                    None => {
                        let known: Vec<&str> = figures.iter().map(|f| f.name.as_str()).collect();
                        errors.push(err(
                            c.figure.span().start,
                            format!(
                                "figure `{who}` is not among the show's figures ({}) nor `all`",
                                known.join(", ")
                            ),
                        ));
                        continue;
                    }
                }
            };
            let kinds = [
                c.emotion.is_some(),
                c.perform.is_some(),
                c.command.is_some(),
            ];
            if kinds.iter().filter(|&&k| k).count() != 1 {
                errors.push(err(
                    start,
                    "a cue takes one of `emotion`, `perform` or `command`".into(),
                ));
                continue;
            }
            let (command, at_span) = if let Some(word) = &c.emotion {
                let mut m = json!({"type": "emotion", "word": word.get_ref()});
                if let Some(i) = c.intensity {
                    m["intensity"] = json!(i);
                }
                if let Some(d) = c.duration {
                    m["duration"] = json!(d);
                }
                (m, word.span().start)
            } else if let Some(doc) = &c.perform {
                let p = dir.join(doc.get_ref());
                match std::fs::read_to_string(&p) {
                    Ok(d) => {
                        let mut m = json!({"type": "perform", "document": d});
                        if let Some(t) = &c.timing {
                            match std::fs::read_to_string(dir.join(t)) {
                                Ok(t) => m["timing"] = json!(t),
                                Err(e) => {
                                    errors.push(err(doc.span().start, format!("timing {t}: {e}")));
                                    continue;
                                }
                            }
                        }
                        (m, doc.span().start)
                    }
                    Err(e) => {
                        errors.push(err(doc.span().start, format!("{}: {e}", p.display())));
                        continue;
                    }
                }
            } else {
                let cmd = c.command.as_ref().expect("one of the three");
                let v = serde_json::to_value(cmd.get_ref()).unwrap_or(Value::Null);
                (v, cmd.span().start)
            };
            if c.emotion.is_none() && (c.intensity.is_some() || c.duration.is_some()) {
                errors.push(err(
                    start,
                    "intensity and duration go with `emotion`".into(),
                ));
                continue;
            }
            // Checked as each figure will check it, so a bad cue is found
            // here, with its line, before anything is sent.
            match zenoh_api::zenoh_command(&command.to_string()) {
                Ok(super::Command::Estop) => {
                    errors.push(err(
                        at_span,
                        "estop is not a cue (it is for emergencies); use stop".into(),
                    ));
                    continue;
                }
                Ok(_) => {}
                Err(e) => {
                    errors.push(err(at_span, e));
                    continue;
                }
            }
            let lasts = command["duration"].as_f64().unwrap_or(0.0);
            cues.push(Cue {
                at,
                figures: targets,
                command,
                lasts,
                line,
            });
        }
        if !errors.is_empty() {
            return Err(ShowError::Parse(errors));
        }
        Ok(Show {
            name,
            lead_s,
            figures,
            cues,
        })
    }

    /// The show message for figure `i`, starting at `start_ns` and sent at
    /// `sent_ns` on that figure's clock.
    pub fn message(&self, i: usize, sent_ns: u64, start_ns: u64) -> String {
        let cues: Vec<Value> = self
            .cues
            .iter()
            .filter(|c| c.figures.contains(&i))
            .map(|c| json!({"at": c.at, "command": c.command}))
            .collect();
        json!({"type": "show", "show": self.name, "sent_ns": sent_ns,
               "start_ns": start_ns, "cues": cues})
        .to_string()
    }

    /// When the last cue ends, seconds from the start.
    pub fn length(&self) -> f64 {
        self.cues.iter().map(|c| c.at + c.lasts).fold(0.0, f64::max)
    }

    /// Where figure `i` is reached, besides what the flags say.
    pub fn endpoints(&self) -> Vec<String> {
        self.figures
            .iter()
            .filter_map(|f| f.connect.clone())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"[show]
name = "twins"

[[figure]]
name = "left"

[[figure]]
name = "right"
connect = "tcp/127.0.0.1:7448"

[[cue]]
at = 0.5
figure = "all"
emotion = "surprise"
intensity = 0.9
duration = 2.5

[[cue]]
at = 1.0
figure = "right"
command = { type = "gaze", yaw_deg = 15, pitch_deg = 0 }
"#;

    #[test]
    fn a_show_is_read_and_split_per_figure() {
        let s = Show::parse(GOOD, "twins.toml", Path::new(".")).unwrap();
        assert_eq!(s.name, "twins");
        assert_eq!(s.lead_s, DEFAULT_LEAD_S);
        assert_eq!(s.cues.len(), 2);
        assert_eq!(s.cues[0].figures, [0, 1]);
        assert_eq!(s.length(), 3.0);
        assert_eq!(s.endpoints(), ["tcp/127.0.0.1:7448"]);
        let left: Value = serde_json::from_str(&s.message(0, 10, 20)).unwrap();
        assert_eq!(left["cues"].as_array().unwrap().len(), 1);
        let right: Value = serde_json::from_str(&s.message(1, 10, 20)).unwrap();
        assert_eq!(right["cues"][1]["command"]["yaw_deg"], 15);
        assert_eq!(right["start_ns"], 20);
        // What a figure will take.
        assert!(
            zenoh_api::ShowPlan::parse(&s.message(1, 1, crate::control::clock::wall_now())).is_ok()
        );
    }

    #[test]
    fn every_mistake_is_named_with_its_line_and_column() {
        let bad = GOOD
            .replace("figure = \"right\"", "figure = \"rigth\"")
            .replace("emotion = \"surprise\"", "emotion = \"surprize\"");
        let e = Show::parse(&bad, "twins.toml", Path::new("."))
            .unwrap_err()
            .to_string();
        let lines: Vec<&str> = e.lines().collect();
        assert_eq!(lines.len(), 2, "{e}");
        // The cue's own line for the unknown word; the figure's column.
        assert!(lines[0].starts_with("twins.toml:14:11: emotion"), "{e}");
        assert!(lines[0].contains("surprise"), "the suggestion: {e}");
        assert!(
            lines[1].starts_with("twins.toml:20:10: figure `rigth`"),
            "{e}"
        );
        let e = Show::parse("[[cue]]\nat = 1\n", "x.toml", Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x.toml:2:1: missing field `figure`") || e.contains("x.toml:1:1"),
            "{e}"
        );
        let e = Show::parse(
            "[[figure]]\nname = \"a\"\n[[cue]]\nat = 1\nfigure = \"a\"\nperform = \"nowhere.xml\"\n",
            "x.toml",
            Path::new("/nonexistent"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("x.toml:6:11: /nonexistent/nowhere.xml"),
            "{e}"
        );
        let e = Show::parse(
            "[[figure]]\nname = \"a\"\n[[cue]]\nat = 1\nfigure = \"a\"\ncommand = { type = \"estop\" }\n",
            "x.toml",
            Path::new("."),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("x.toml:6:11: estop is not a cue"), "{e}");
    }
}
