//! Progress on the terminal: one line per stage (indicatif), drawn on stderr only when
//! stderr is a terminal and `--quiet` is not given. A finished stage leaves one line
//! (`fit       8/8 webs   21.4 s`); nothing else is printed while bars are drawn, so
//! warnings come after the stages and before the closing summary.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Where progress goes: the terminal's lines, or nowhere.
#[derive(Debug, Clone)]
pub struct Progress {
    shown: Option<MultiProgress>,
}

impl Progress {
    /// Bars are shown when `wanted` and stderr is a terminal.
    pub fn new(wanted: bool) -> Self {
        Self {
            shown: (wanted && std::io::stderr().is_terminal()).then(MultiProgress::new),
        }
    }

    /// No output at all (tests, library use).
    pub fn hidden() -> Self {
        Self { shown: None }
    }

    /// A stage with `len` steps of `unit` (None: a spinner with the elapsed time).
    pub fn stage(&self, name: &str, len: Option<u64>, unit: &str) -> Stage {
        let bar = match &self.shown {
            Some(lines) => lines.add(len.map_or_else(ProgressBar::no_length, ProgressBar::new)),
            None => ProgressBar::with_draw_target(len, ProgressDrawTarget::hidden()),
        };
        let template = match len {
            Some(_) => format!(
                "{{prefix:<9}} [{{bar:30}}] {{pos}}/{{len}} {unit}  {{elapsed_precise}} {{msg}}"
            ),
            None => "{prefix:<9} {spinner} {elapsed_precise} {msg}".to_string(),
        };
        if let Ok(style) = ProgressStyle::with_template(&template) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(name.to_string());
        if self.shown.is_some() {
            bar.enable_steady_tick(Duration::from_millis(200));
        }
        Stage {
            bar,
            started: Instant::now(),
        }
    }
}

/// One stage's bar.
pub struct Stage {
    bar: ProgressBar,
    started: Instant,
}

impl Stage {
    pub fn inc(&self) {
        self.bar.inc(1);
    }

    pub fn message(&self, m: String) {
        self.bar.set_message(m);
    }

    /// Leave one line: what was done and how long it took.
    pub fn finish(self, what: &str) {
        let s = self.started.elapsed().as_secs_f64();
        self.bar.set_style(
            ProgressStyle::with_template("{prefix:<9} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        self.bar.finish_with_message(format!("{what}  {s:.1} s"));
    }
}
