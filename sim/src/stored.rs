//! The encoding of stored state (the engine's snapshots, the campaign's checkpoints): a 7-byte
//! tag naming what the file is, a version byte, then the body in postcard, a maintained serde
//! format. Files written before postcard (bincode 1.3, which is no longer maintained:
//! RUSTSEC-2025-0141) carry their older version byte and are still read, so that the state a
//! campaign committed under the old encoding resumes; any other version is refused with what
//! it is and what this binary reads.

use serde::de::DeserializeOwned;
use serde::Serialize;

/// What a stored file is and which versions of its body this binary reads.
#[derive(Debug, Clone, Copy)]
pub struct FileKind {
    /// The file's first 7 bytes.
    pub tag: &'static [u8; 7],
    /// Its name in messages ("snapshot", "checkpoint").
    pub name: &'static str,
    /// The version written now: a postcard body.
    pub version: u8,
    /// The last version written in bincode 1.3, still read.
    pub bincode_version: u8,
}

impl FileKind {
    /// The file's bytes: tag, version, body.
    pub fn encode<T: Serialize>(&self, value: &T) -> Result<Vec<u8>, String> {
        let mut bytes = self.tag.to_vec();
        bytes.push(self.version);
        postcard::to_extend(value, bytes)
            .map_err(|e| format!("cannot encode the {}: {e}", self.name))
    }

    /// The value in `bytes`, or why not.
    pub fn decode<T: DeserializeOwned>(&self, bytes: &[u8]) -> Result<T, String> {
        let name = self.name;
        let Some(rest) = bytes.strip_prefix(self.tag.as_slice()) else {
            return Err(format!("not a shearcell {name}"));
        };
        let Some((&version, body)) = rest.split_first() else {
            return Err(format!("a truncated {name}: no version byte"));
        };
        if version == self.version {
            let (value, left) = postcard::take_from_bytes(body)
                .map_err(|e| format!("corrupt {name} (version {version}): {e}"))?;
            if !left.is_empty() {
                return Err(format!(
                    "corrupt {name} (version {version}): {} bytes after its end",
                    left.len()
                ));
            }
            Ok(value)
        } else if version == self.bincode_version {
            bincode::deserialize(body)
                .map_err(|e| format!("corrupt {name} (version {version}, bincode): {e}"))
        } else {
            Err(format!(
                "a {name} of format version {version}; this shearcell reads versions {} \
                 (bincode) and {} (postcard)",
                self.bincode_version, self.version
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const KIND: FileKind = FileKind {
        tag: b"SCTEST\0",
        name: "test file",
        version: 2,
        bincode_version: 1,
    };

    #[derive(Debug, PartialEq, Serialize, serde::Deserialize)]
    struct Stored {
        x: Vec<f64>,
        n: usize,
        label: Option<String>,
    }

    fn value() -> Stored {
        Stored {
            x: vec![0.1, -0.0, f64::MIN_POSITIVE, 1e300],
            n: 123_456_789,
            label: Some("r000".to_string()),
        }
    }

    #[test]
    fn a_value_comes_back_bit_for_bit_from_either_encoding() {
        let v = value();
        let back: Stored = KIND.decode(&KIND.encode(&v).unwrap()).unwrap();
        assert_eq!(back, v);
        assert_eq!(back.x[1].to_bits(), (-0.0f64).to_bits());
        // A file of the bincode era: tag, its version, bincode 1.3's default encoding.
        let mut old = b"SCTEST\0\x01".to_vec();
        bincode::serialize_into(&mut old, &v).unwrap();
        assert_eq!(KIND.decode::<Stored>(&old).unwrap(), v);
    }

    #[test]
    fn other_versions_other_files_and_damage_are_refused_by_name() {
        let good = KIND.encode(&value()).unwrap();
        let mut newer = good.clone();
        newer[7] = 3;
        let e = KIND.decode::<Stored>(&newer).unwrap_err();
        assert!(
            e.contains("format version 3") && e.contains("versions 1 (bincode) and 2"),
            "{e}"
        );
        let e = KIND.decode::<Stored>(b"SCSNAP\0\x02").unwrap_err();
        assert_eq!(e, "not a shearcell test file");
        let e = KIND.decode::<Stored>(b"SCTEST\0").unwrap_err();
        assert!(e.contains("no version byte"), "{e}");
        let e = KIND.decode::<Stored>(&good[..good.len() - 3]).unwrap_err();
        assert!(e.starts_with("corrupt test file (version 2)"), "{e}");
        let mut longer = good;
        longer.push(0);
        let e = KIND.decode::<Stored>(&longer).unwrap_err();
        assert!(e.contains("1 bytes after its end"), "{e}");
    }
}
