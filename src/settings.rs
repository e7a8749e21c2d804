//! Value checks shared by every settings table; each failure names the field and says why.

/// A refused settings value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct Invalid {
    /// The field, relative to its table (e.g. `admm.rho`).
    pub field: String,
    /// Why the value was refused.
    pub reason: String,
}

impl Invalid {
    /// A refusal of `field` for `reason`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// `v` must be finite and satisfy `ok`; `what` says what is required.
pub fn require(field: &str, v: f64, ok: bool, what: &str) -> Result<(), Invalid> {
    if v.is_finite() && ok {
        Ok(())
    } else {
        Err(Invalid::new(field, format!("{v}: {what}")))
    }
}

/// `v` must be a finite positive number.
pub fn positive(field: &str, v: f64) -> Result<(), Invalid> {
    require(field, v, v > 0.0, "must be a positive number")
}

/// `v` must be finite and not negative.
pub fn non_negative(field: &str, v: f64) -> Result<(), Invalid> {
    require(field, v, v >= 0.0, "must not be negative")
}

/// `v` must be a finite number in [0, 1].
pub fn unit_interval(field: &str, v: f64) -> Result<(), Invalid> {
    require(field, v, (0.0..=1.0).contains(&v), "must be in [0, 1]")
}

/// A count that must be at least 1.
pub fn at_least_one(field: &str, n: usize) -> Result<(), Invalid> {
    if n >= 1 {
        Ok(())
    } else {
        Err(Invalid::new(field, "must be at least 1"))
    }
}

/// Prefixes the field of a refusal with its table, e.g. `admm.` + `rho`.
pub fn within(table: &str, r: Result<(), Invalid>) -> Result<(), Invalid> {
    r.map_err(|e| Invalid::new(format!("{table}.{}", e.field), e.reason))
}
