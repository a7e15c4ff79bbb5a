//! shearcell-replay: playback of logs on a clock and the ratatui dashboard. Not yet built: see
//! the replay issue.
