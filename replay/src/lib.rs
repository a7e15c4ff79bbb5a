//! shearcell-replay: playback of logs on a clock and the ratatui dashboard (the replay issue),
//! and recorded runs as the analysis reads them ([`runs`]).

pub mod runs;
