//! Colours and styles, with a monochrome variant for `NO_COLOR` terminals.
//!
//! Owns every colour choice; panes ask for a role (ok/warn/bad/dim/accent), never a colour.

use ratatui::style::{Color, Modifier, Style};

/// Health level of a value against its thresholds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Within limits (green).
    Ok,
    /// Attention (yellow).
    Warn,
    /// Out of limits (red).
    Bad,
}

/// Styles by role.
#[derive(Clone, Copy, Debug)]
pub struct Theme {
    color: bool,
}

impl Theme {
    /// `color = false` honours `NO_COLOR`: levels become plain/bold/reversed text.
    pub fn new(color: bool) -> Self {
        Theme { color }
    }

    /// Style of a health level.
    pub fn level(&self, level: Level) -> Style {
        match (self.color, level) {
            (true, Level::Ok) => Style::new().fg(Color::Green),
            (true, Level::Warn) => Style::new().fg(Color::Yellow),
            (true, Level::Bad) => Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
            (false, Level::Ok) => Style::new(),
            (false, Level::Warn) => Style::new().add_modifier(Modifier::BOLD),
            (false, Level::Bad) => Style::new().add_modifier(Modifier::REVERSED),
        }
    }

    /// Secondary text.
    pub fn dim(&self) -> Style {
        if self.color {
            Style::new().fg(Color::DarkGray)
        } else {
            Style::new().add_modifier(Modifier::DIM)
        }
    }

    /// Titles and highlights.
    pub fn accent(&self) -> Style {
        if self.color {
            Style::new().fg(Color::Cyan).add_modifier(Modifier::BOLD)
        } else {
            Style::new().add_modifier(Modifier::BOLD)
        }
    }

    /// Colour for figure lines (Canvas draws colours only).
    pub fn figure(&self) -> Color {
        if self.color {
            Color::White
        } else {
            Color::Reset
        }
    }

    /// Colour for the T-pose ghost.
    pub fn ghost(&self) -> Color {
        if self.color {
            Color::DarkGray
        } else {
            Color::Reset
        }
    }

    /// Colour for joints.
    pub fn joint(&self) -> Color {
        if self.color {
            Color::Yellow
        } else {
            Color::Reset
        }
    }

    /// Colour of the first and second chart series.
    pub fn series(&self, i: usize) -> Color {
        match (self.color, i) {
            (false, _) => Color::Reset,
            (true, 0) => Color::Cyan,
            (true, _) => Color::Magenta,
        }
    }
}

/// Level of `value` where larger is worse.
pub fn level_above(value: f64, warn: f64, bad: f64) -> Level {
    if value >= bad || value.is_nan() {
        Level::Bad
    } else if value >= warn {
        Level::Warn
    } else {
        Level::Ok
    }
}
