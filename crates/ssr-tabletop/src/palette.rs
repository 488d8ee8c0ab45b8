//! The task's colours and the seen / unseen splits (TASK_SPEC, from
//! CLIPort's `utils.COLORS`).

use serde::{Deserialize, Serialize};
use ssr_core::Rgb;

/// A colour of the task palette.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Color {
    /// 78, 121, 167
    Blue,
    /// 255, 87, 89
    Red,
    /// 89, 169, 79
    Green,
    /// 242, 142, 43
    Orange,
    /// 237, 201, 72
    Yellow,
    /// 176, 122, 161
    Purple,
    /// 255, 157, 167
    Pink,
    /// 118, 183, 178
    Cyan,
    /// 156, 117, 95
    Brown,
    /// 255, 255, 255
    White,
    /// 186, 176, 172
    Gray,
}

impl Color {
    /// Every palette colour.
    pub const ALL: [Color; 11] = [
        Color::Blue,
        Color::Red,
        Color::Green,
        Color::Orange,
        Color::Yellow,
        Color::Purple,
        Color::Pink,
        Color::Cyan,
        Color::Brown,
        Color::White,
        Color::Gray,
    ];

    /// The colour's word in instructions.
    pub fn name(self) -> &'static str {
        match self {
            Color::Blue => "blue",
            Color::Red => "red",
            Color::Green => "green",
            Color::Orange => "orange",
            Color::Yellow => "yellow",
            Color::Purple => "purple",
            Color::Pink => "pink",
            Color::Cyan => "cyan",
            Color::Brown => "brown",
            Color::White => "white",
            Color::Gray => "gray",
        }
    }

    /// RGB, 0-255.
    pub fn rgb(self) -> Rgb {
        match self {
            Color::Blue => [78, 121, 167],
            Color::Red => [255, 87, 89],
            Color::Green => [89, 169, 79],
            Color::Orange => [242, 142, 43],
            Color::Yellow => [237, 201, 72],
            Color::Purple => [176, 122, 161],
            Color::Pink => [255, 157, 167],
            Color::Cyan => [118, 183, 178],
            Color::Brown => [156, 117, 95],
            Color::White => [255, 255, 255],
            Color::Gray => [186, 176, 172],
        }
    }

    /// The colour with this instruction word, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// Which colours a scene may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ColorSplit {
    /// blue, red, green, yellow, brown, gray, cyan (training always uses these).
    Seen,
    /// blue, red, green, orange, purple, pink, white.
    Unseen,
}

impl ColorSplit {
    /// The split's seven colours.
    pub fn colors(self) -> [Color; 7] {
        use Color::*;
        match self {
            ColorSplit::Seen => [Blue, Red, Green, Yellow, Brown, Gray, Cyan],
            ColorSplit::Unseen => [Blue, Red, Green, Orange, Purple, Pink, White],
        }
    }

    /// `"seen"` or `"unseen"`.
    pub fn name(self) -> &'static str {
        match self {
            ColorSplit::Seen => "seen",
            ColorSplit::Unseen => "unseen",
        }
    }
}

impl std::str::FromStr for ColorSplit {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "seen" => Ok(ColorSplit::Seen),
            "unseen" => Ok(ColorSplit::Unseen),
            other => Err(format!(
                "unknown colour split `{other}` (expected `seen` or `unseen`)"
            )),
        }
    }
}
