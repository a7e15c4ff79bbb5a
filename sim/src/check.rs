//! The checks every part of an input uses: a number is finite, positive, non-negative. Each error
//! names the file and the field.

use crate::error::{Result, SimError};
use crate::toml_input::number;

/// Checks on the scene file `file`.
pub(crate) struct Checker<'a> {
    /// The scene's name in errors.
    pub file: &'a str,
}

impl Checker<'_> {
    /// An invalid-scene error about `field`.
    pub fn err(&self, field: impl Into<String>, message: impl Into<String>) -> SimError {
        SimError::invalid(self.file, field, message)
    }
    /// `value` is finite and > 0.
    pub fn positive(&self, field: &str, value: f64) -> Result<()> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(self.err(
                field,
                format!("expected a finite number > 0, got {}", number(value)),
            ))
        }
    }
    /// `value` is finite and ≥ 0.
    pub fn non_negative(&self, field: &str, value: f64) -> Result<()> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(self.err(
                field,
                format!("expected a finite number ≥ 0, got {}", number(value)),
            ))
        }
    }
    /// `value` is finite.
    pub fn finite(&self, field: &str, value: f64) -> Result<()> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(self.err(
                field,
                format!("expected a finite number, got {}", number(value)),
            ))
        }
    }
}
