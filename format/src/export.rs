//! Export one topic of a log as CSV or JSON lines.

use std::io::Write;

use crate::error::{LogError, Result};
use crate::messages::{DisplacementBatch, Topic};
use crate::reader::Log;

/// Output formats of [`export`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// A header, then one row per message (one row per sample for displacement batches).
    Csv,
    /// One JSON object per line, as logged.
    Json,
}

/// Write the messages of `topic` to `out`. `path` names the log in errors. CSV columns are the
/// fields of the topic's schema, `t_s` first; a displacement batch becomes one row per sample.
pub fn export(
    log: &Log,
    path: &str,
    topic: &str,
    format: Format,
    out: &mut impl Write,
) -> Result<u64> {
    let Some(channel) = log.channels.get(topic) else {
        return Err(LogError::NoSuchTopic {
            path: path.to_string(),
            topic: topic.to_string(),
            available: log.channels.keys().cloned().collect::<Vec<_>>().join(", "),
        });
    };
    let io = |source| LogError::Io {
        path: "<output>".to_string(),
        source,
    };
    let bad = |message: String| LogError::Message {
        path: path.to_string(),
        topic: topic.to_string(),
        message,
    };
    let mut rows = 0;
    if format == Format::Json {
        for m in log.topic(topic) {
            out.write_all(&m.data).map_err(io)?;
            out.write_all(b"\n").map_err(io)?;
            rows += 1;
        }
        return Ok(rows);
    }
    let batches = channel.schema_name == DisplacementBatch::SCHEMA_NAME;
    let columns: Vec<String> = if batches {
        vec!["t_s".to_string(), "displacement_m".to_string()]
    } else {
        let schema: serde_json::Value =
            serde_json::from_slice(&channel.schema).map_err(|e| bad(format!("schema: {e}")))?;
        let mut c: Vec<String> = schema["properties"]
            .as_object()
            .map(|p| p.keys().cloned().collect())
            .unwrap_or_default();
        c.retain(|k| k != "t_s");
        c.insert(0, "t_s".to_string());
        c
    };
    writeln!(out, "{}", columns.join(",")).map_err(io)?;
    for m in log.topic(topic) {
        if batches {
            let b: DisplacementBatch =
                serde_json::from_slice(&m.data).map_err(|e| bad(e.to_string()))?;
            for (k, d) in b.displacement_m.iter().enumerate() {
                writeln!(out, "{},{d}", b.t_s + k as f64 / b.sample_rate_hz).map_err(io)?;
                rows += 1;
            }
            continue;
        }
        let value: serde_json::Value =
            serde_json::from_slice(&m.data).map_err(|e| bad(e.to_string()))?;
        let cells: Vec<String> = columns
            .iter()
            .map(|c| csv_cell(&value[c.as_str()]))
            .collect();
        writeln!(out, "{}", cells.join(",")).map_err(io)?;
        rows += 1;
    }
    Ok(rows)
}

/// One CSV cell: numbers and booleans as written, strings quoted when needed, absent fields
/// empty, arrays and objects as quoted JSON.
fn csv_cell(v: &serde_json::Value) -> String {
    let quote = |s: &str| {
        if s.contains([',', '"', '\n', '\r']) {
            format!("\"{}\"", s.replace('"', "\"\""))
        } else {
            s.to_string()
        }
    };
    match v {
        serde_json::Value::Null => String::new(),
        serde_json::Value::Number(n) => n.to_string(),
        serde_json::Value::Bool(b) => b.to_string(),
        serde_json::Value::String(s) => quote(s),
        other => quote(&other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::csv_cell;
    use serde_json::json;

    #[test]
    fn cells_are_quoted_as_csv_wants() {
        assert_eq!(csv_cell(&json!(1.5)), "1.5");
        assert_eq!(csv_cell(&json!(null)), "");
        assert_eq!(csv_cell(&json!("a,b")), "\"a,b\"");
        assert_eq!(csv_cell(&json!("say \"hi\"")), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_cell(&json!([1, 2])), "\"[1,2]\"");
    }
}
