//! Export one topic of a log as CSV or JSON lines.

use std::io::Write;

use super::reader::Log;
use crate::error::{DaqError, Result};

/// Output formats of [`export`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// A header, then one row per message (one row per sample for displacement batches).
    Csv,
    /// One JSON object per line, as logged.
    Json,
}

/// Write the messages of `topic` to `out`. `path` names the log in errors.
pub fn export(
    log: &Log,
    path: &str,
    topic: &str,
    format: Format,
    out: &mut impl Write,
) -> Result<u64> {
    if !log.channels.contains_key(topic) {
        return Err(DaqError::NoSuchTopic {
            path: path.to_string(),
            topic: topic.to_string(),
            available: log.channels.keys().cloned().collect::<Vec<_>>().join(", "),
        });
    }
    let io = |source| DaqError::Io {
        path: "<output>".to_string(),
        source,
    };
    let bad = |message: String| DaqError::Message {
        path: path.to_string(),
        topic: topic.to_string(),
        message,
    };
    let mut rows = 0;
    let mut header: Option<Vec<String>> = None;
    for m in log.topic(topic) {
        if format == Format::Json {
            out.write_all(&m.data).map_err(io)?;
            out.write_all(b"\n").map_err(io)?;
            rows += 1;
            continue;
        }
        let value: serde_json::Value =
            serde_json::from_slice(&m.data).map_err(|e| bad(e.to_string()))?;
        let Some(object) = value.as_object() else {
            return Err(bad("message is not a JSON object".to_string()));
        };
        // A displacement batch becomes one row per sample: t_s, displacement_m.
        if let (Some(t0), Some(rate), Some(samples)) = (
            object.get("t_s").and_then(|v| v.as_f64()),
            object.get("sample_rate_hz").and_then(|v| v.as_f64()),
            object.get("displacement_m").and_then(|v| v.as_array()),
        ) {
            if header.is_none() {
                writeln!(out, "t_s,displacement_m").map_err(io)?;
                header = Some(vec![]);
            }
            for (k, s) in samples.iter().enumerate() {
                writeln!(out, "{},{}", t0 + k as f64 / rate, s).map_err(io)?;
                rows += 1;
            }
            continue;
        }
        let columns = header.get_or_insert_with(|| {
            // t_s first, then the other fields in name order.
            let mut c: Vec<String> = object.keys().filter(|k| *k != "t_s").cloned().collect();
            c.insert(0, "t_s".to_string());
            c
        });
        if rows == 0 {
            writeln!(out, "{}", columns.join(",")).map_err(io)?;
        }
        let cells: Vec<String> = columns
            .iter()
            .map(|c| object.get(c).map(|v| v.to_string()).unwrap_or_default())
            .collect();
        writeln!(out, "{}", cells.join(",")).map_err(io)?;
        rows += 1;
    }
    Ok(rows)
}
