//! Value checks shared by every settings table; each failure is the field and why.

/// A refused value: the field (relative to its table) and the reason.
pub type Invalid = (String, String);

/// `v` must be finite and satisfy `ok`; `what` says what is required.
pub fn check(field: &str, v: f64, ok: bool, what: &str) -> Result<(), Invalid> {
    if v.is_finite() && ok {
        Ok(())
    } else {
        Err((field.to_string(), format!("{v}: {what}")))
    }
}

/// `v` must be a finite positive number.
pub fn positive(field: &str, v: f64) -> Result<(), Invalid> {
    check(field, v, v > 0.0, "must be a positive number")
}

/// `v` must be finite and not negative.
pub fn non_negative(field: &str, v: f64) -> Result<(), Invalid> {
    check(field, v, v >= 0.0, "must not be negative")
}

/// A count that must be at least 1.
pub fn at_least_one(field: &str, n: usize) -> Result<(), Invalid> {
    if n >= 1 {
        Ok(())
    } else {
        Err((field.to_string(), "must be at least 1".into()))
    }
}

/// Prefixes the field of a refusal with its table, e.g. `admm.` + `rho`.
pub fn within(table: &str, r: Result<(), Invalid>) -> Result<(), Invalid> {
    r.map_err(|(field, reason)| (format!("{table}.{field}"), reason))
}
