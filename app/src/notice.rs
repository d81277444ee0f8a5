//! The one-line notice under the top bar: what the last action did, or why
//! it failed.

use std::fmt;

use eframe::egui::Color32;

/// A message for the student: news, or an error (also logged as a warning).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Notice {
    /// Something worked ("Added 4 trajectories …").
    Info(String),
    /// Something was refused or failed; the state did not change.
    Error(String),
}

impl Notice {
    /// The text shown.
    pub fn text(&self) -> &str {
        match self {
            Notice::Info(text) | Notice::Error(text) => text,
        }
    }

    pub fn is_error(&self) -> bool {
        matches!(self, Notice::Error(_))
    }

    /// Red for errors, green for news.
    pub fn color(&self) -> Color32 {
        match self {
            Notice::Info(_) => Color32::from_rgb(150, 220, 150),
            Notice::Error(_) => Color32::from_rgb(255, 120, 100),
        }
    }
}

impl fmt::Display for Notice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.text())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_notice_shows_its_text_and_errors_are_red() {
        let info = Notice::Info("saved".into());
        let error = Notice::Error("export failed: disk full".into());
        assert_eq!((info.text(), info.is_error()), ("saved", false));
        assert_eq!((error.text(), error.is_error()), ("export failed: disk full", true));
        assert_eq!(error.to_string(), "export failed: disk full");
        assert_eq!(error.color(), Color32::from_rgb(255, 120, 100));
        assert_eq!(info.color(), Color32::from_rgb(150, 220, 150));
    }
}
