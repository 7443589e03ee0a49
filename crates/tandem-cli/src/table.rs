//! Plain-text tables for the terminal.

/// Format an optional number with `prec` decimals, `-` when absent; in scientific notation
/// (`prec` digits after the point) when fixed notation would hide it: a non-zero value that
/// rounds to zero, or one of 1e7 or more.
pub fn num(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) if x.is_finite() => fixed_or_sci(x, prec),
        _ => "-".to_string(),
    }
}

/// `x` with `prec` decimals, or `{:.prec$e}` when that would print it as zero or with more
/// than seven integer digits.
pub fn fixed_or_sci(x: f64, prec: usize) -> String {
    let tiny = x != 0.0 && x.abs() < 0.5 * 10f64.powi(-(prec.min(300) as i32));
    if tiny || x.abs() >= 1e7 || !x.is_finite() {
        format!("{x:.prec$e}")
    } else {
        format!("{x:.prec$}")
    }
}

/// `v` to 7 significant digits without trailing zeros (1.0646 stays 1.0646, an identified
/// 1.063262089560803 becomes 1.063262).
pub fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if !(1e-4..1e9).contains(&v.abs()) {
        return format!("{v:.6e}");
    }
    let digits = (6 - v.abs().log10().floor() as i32).clamp(0, 15) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Render rows under a header with right-aligned columns (the first left-aligned).
pub fn render(header: &[&str], rows: &[Vec<String>]) -> String {
    let n = header.len();
    let mut w: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (i, c) in r.iter().enumerate().take(n) {
            w[i] = w[i].max(c.chars().count());
        }
    }
    let line = |cells: Vec<&str>| {
        cells
            .iter()
            .enumerate()
            .map(|(i, c)| {
                if i == 0 {
                    format!("{c:<width$}", width = w[i])
                } else {
                    format!("{c:>width$}", width = w[i])
                }
            })
            .collect::<Vec<_>>()
            .join("  ")
    };
    let mut out = line(header.to_vec());
    out.push('\n');
    out.push_str(&"-".repeat(w.iter().sum::<usize>() + 2 * (n - 1)));
    out.push('\n');
    for r in rows {
        out.push_str(&line(r.iter().map(String::as_str).collect()));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{fixed_or_sci, num, sig};

    #[test]
    fn regression_issue7_extreme_numbers_in_scientific_notation() {
        assert_eq!(num(Some(1e300), 4), "1.0000e300");
        assert_eq!(num(Some(1e-300), 4), "1.0000e-300");
        assert_eq!(num(Some(0.0), 4), "0.0000");
        assert_eq!(num(Some(0.2384), 4), "0.2384");
        assert_eq!(num(Some(-3.2e-5), 4), "-3.2000e-5");
        assert_eq!(num(Some(f64::NAN), 4), "-");
        assert_eq!(fixed_or_sci(12_345_678.0, 1), "1.2e7");
        assert_eq!(sig(1e300), "1.000000e300");
        assert_eq!(sig(-2.5e-300), "-2.500000e-300");
    }

    #[test]
    fn significant_digits() {
        assert_eq!(sig(1.0646), "1.0646");
        assert_eq!(sig(1.063262089560803), "1.063262");
        assert_eq!(sig(0.08386809386035944), "0.08386809");
        assert_eq!(sig(0.084), "0.084");
        assert_eq!(sig(-12.5), "-12.5");
        assert_eq!(sig(123456789.0), "123456789");
    }
}
