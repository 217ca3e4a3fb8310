//! Value parsers for the clients' command lines (clap `value_parser`s): they reject NaN, infinities and malformed lists with
//! a message that names the value.

/// A finite number.
pub fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{s}` is not finite"))
    }
}

/// A finite number > 0.
pub fn positive(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("`{s}` must be > 0"))
    }
}

/// A speed scale: a number in (0, 1].
pub fn speed_scale(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!("`{s}` must be in (0, 1]"))
    }
}

/// A finite number ≥ 0.
pub fn non_negative(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("`{s}` must be ≥ 0"))
    }
}

/// Exactly three finite numbers separated by commas.
pub fn triple(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!(
            "`{s}` must be three comma-separated numbers, like 0,3.14,1.57"
        ));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = finite(p)?;
    }
    Ok(out)
}

/// A gain: one value >= 0 for every joint, or three separated by commas.
pub fn gains(s: &str) -> Result<[f64; 3], String> {
    let v = if s.contains(',') {
        triple(s)?
    } else {
        [finite(s)?; 3]
    };
    if v.iter().any(|g| *g < 0.0) {
        return Err(format!("`{s}`: gains must be >= 0"));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers_accept_good_and_name_bad_values() {
        assert_eq!(gains("60").unwrap(), [60.0; 3]);
        assert_eq!(gains("60,50,40").unwrap(), [60.0, 50.0, 40.0]);
        assert!(gains("-1").unwrap_err().contains(">= 0"));
        assert!(gains("nan").unwrap_err().contains("not finite"));
        assert!(triple("1,2").unwrap_err().contains("three"));
        assert!(finite("inf").is_err());
        assert!(positive("0").is_err());
    }
}
