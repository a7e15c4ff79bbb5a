//! The checks every part of a scene uses: a number is finite, positive, a row of glued particles
//! is well formed. Each error names the file and the field.

use super::spec::RowSpec;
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
    /// A row of glued particles: positive diameters in order, a spacing in (0, 1].
    pub fn row(&self, field: &str, row: &RowSpec) -> Result<()> {
        self.positive(&format!("{field}.row.diameter_min"), row.diameter_min)?;
        self.positive(&format!("{field}.row.diameter_max"), row.diameter_max)?;
        if row.diameter_max < row.diameter_min {
            return Err(self.err(
                format!("{field}.row.diameter_max"),
                format!(
                    "expected ≥ diameter_min = {}, got {}",
                    row.diameter_min, row.diameter_max
                ),
            ));
        }
        if !(row.spacing > 0.0 && row.spacing <= 1.0) {
            return Err(self.err(
                format!("{field}.row.spacing"),
                format!(
                    "expected a fraction of the touching distance in (0, 1], got {}",
                    row.spacing
                ),
            ));
        }
        Ok(())
    }
}
