//! Parameter validation errors. Failure belongs at construction; an update
//! on the real-time path never fails.

/// A parameter that failed validation: which one, and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamError {
    /// Name of the offending field, as spelled in the parameter struct.
    pub field: &'static str,
    /// What the field must satisfy.
    pub requirement: &'static str,
    /// The value that was given.
    pub value: f64,
}

impl core::fmt::Display for ParamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "parameter `{}` = {} must be {}", self.field, self.value, self.requirement)
    }
}

/// Checks shared by every constructor.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64, ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ParamError { field, requirement: "finite and > 0", value })
    }
}

pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<f64, ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ParamError { field, requirement: "finite and >= 0", value })
    }
}

pub(crate) fn in_range(field: &'static str, value: f64, lo: f64, hi: f64, requirement: &'static str) -> Result<f64, ParamError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(ParamError { field, requirement, value })
    }
}
