//! The log's topics and their messages, from the format crate ([`shearcell_format::messages`]):
//! re-exported here so the station's paths stay as they were.

pub use shearcell_format::messages::*;
pub use shearcell_format::scene::SceneUpdate;
