//! shearcell-replay: playback of recorded runs on a clock ([`timeline`], [`clock`], [`player`]),
//! the terminal dashboard over them ([`state`], [`dashboard`], [`app`]), and recorded runs as the
//! analysis reads them ([`runs`]).

pub mod app;
pub mod clock;
pub mod dashboard;
pub mod live;
pub mod player;
pub mod runs;
pub mod state;
pub mod timeline;
