//! Small statistics: percentiles (used for plan times, clearances, path metrics), sample
//! summaries, and the interval estimates and tests for comparing planners' success rates over
//! the same seeded problems (Wilson interval, exact McNemar test, paired difference).

/// The `p`-th percentile (0..=100) of `values` by linear interpolation between closest ranks
/// (NumPy's default). `None` for an empty slice. NaNs sort last.
pub fn percentile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    Some(percentile_sorted(&v, p))
}

/// [`percentile`] of an already sorted, non-empty slice.
pub fn percentile_sorted(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 1 {
        return sorted[0];
    }
    let rank = (p / 100.0).clamp(0.0, 1.0) * (n - 1) as f64;
    let lo = rank.floor() as usize;
    let hi = rank.ceil() as usize;
    let w = rank - lo as f64;
    sorted[lo] * (1.0 - w) + sorted[hi] * w
}

/// The median of `values`.
pub fn median(values: &[f64]) -> Option<f64> {
    percentile(values, 50.0)
}

// ---------------------------------------------------------------------------------------------
// Proportions, paired comparisons, summaries (success rates of planners over seeded runs)
// ---------------------------------------------------------------------------------------------

/// The 97.5 % quantile of the standard normal distribution: the `z` of a two-sided 95 %
/// interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// The Wilson score interval for a binomial proportion: `successes` out of `n` trials, with
/// `z` the normal quantile (1.96 or [`Z_95`] for 95 %).
///
/// `(c - h, c + h)` with `c = (p + z^2 / 2n) / (1 + z^2 / n)` and
/// `h = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2)`, `p = successes / n`
/// (Wilson 1927; Newcombe 1998, method 3). Both ends lie in `[0, 1]`; 0 successes give a lower
/// end of exactly 0 and `n` successes an upper end of exactly 1.
///
/// `n = 0` gives `(0, 1)` (nothing is known). `successes` above `n` is taken as `n`; a
/// negative `z` as its absolute value.
pub fn wilson_interval(successes: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let k = successes.min(n);
    let nf = n as f64;
    let p = k as f64 / nf;
    let z = z.abs();
    let z2 = z * z;
    let denom = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / denom;
    let half = z / denom * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    let lo = if k == 0 {
        0.0
    } else {
        (centre - half).clamp(0.0, 1.0)
    };
    let hi = if k == n {
        1.0
    } else {
        (centre + half).clamp(0.0, 1.0)
    };
    (lo, hi)
}

/// McNemar's test of two paired proportions: see [`mcnemar`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct McNemar {
    /// Discordant pairs where the first method succeeded and the second failed.
    pub b: u64,
    /// Discordant pairs where the second method succeeded and the first failed.
    pub c: u64,
    /// The exact two-sided p-value: `min(1, 2 P(X <= min(b, c)))` for
    /// `X ~ Binomial(b + c, 1/2)`; 1 when there are no discordant pairs. (Above 2^32
    /// discordant pairs, the normal approximation: see [`mcnemar`].)
    pub p_value_exact: f64,
    /// The chi-squared statistic with Edwards' continuity correction,
    /// `max(|b - c| - 1, 0)^2 / (b + c)` (1 degree of freedom); 0 when `b + c = 0`.
    pub statistic: f64,
}

/// McNemar's test on the discordant pairs `b` (first succeeded, second failed) and `c`
/// (second succeeded, first failed) of a paired comparison.
///
/// The exact p-value is the two-sided binomial ("exact McNemar") test of `b` against
/// `Binomial(b + c, 1/2)`: the probabilities are evaluated in log space (no overflow or
/// underflow for large counts) and summed outward from `min(b, c)` until the terms stop
/// mattering, so the cost grows as `sqrt(b + c)` at most. Above 2^32 discordant pairs the
/// normal approximation with continuity correction stands in for the sum (absolute error
/// below 1e-9). The statistic is the continuity-corrected chi-squared value; the
/// correction is clamped at zero so that `b = c` gives 0 (the uncorrected formula gives
/// `1 / (b + c)` there).
pub fn mcnemar(b: u64, c: u64) -> McNemar {
    let n = b as f64 + c as f64;
    let statistic = if b == 0 && c == 0 {
        0.0
    } else {
        let d = (b.abs_diff(c) as f64 - 1.0).max(0.0);
        d * d / n
    };
    McNemar {
        b,
        c,
        p_value_exact: exact_two_sided(b.min(c), b.saturating_add(c)),
        statistic,
    }
}

/// Above this many discordant pairs the exact p-value is taken from the normal approximation
/// with continuity correction, whose absolute error is of order `1 / n` (below 1e-9) there;
/// the exact sum would take up to `4.5 sqrt(n)` terms.
const EXACT_MAX_PAIRS: u64 = 1 << 32;

/// `min(1, 2 P(X <= k))` for `X ~ Binomial(n, 1/2)`, `k <= n / 2`.
fn exact_two_sided(k: u64, n: u64) -> f64 {
    if n > EXACT_MAX_PAIRS {
        let (kf, nf) = (k as f64, n as f64);
        return erfc((nf - 2.0 * kf - 1.0) / (2.0 * nf).sqrt()).min(1.0);
    }
    (2.0 * binomial_half_cdf(k, n)).min(1.0)
}

/// The complementary error function, to about 1e-12 relative: the everywhere-positive series
/// `erf(x) = 2/sqrt(pi) exp(-x^2) sum 2^j x^(2j+1) / (1 3 5 ... (2j+1))` below 2.5, the
/// continued fraction `erfc(x) = exp(-x^2)/sqrt(pi) / (x + (1/2)/(x + 1/(x + (3/2)/(x + ...))))`
/// above.
fn erfc(x: f64) -> f64 {
    const FRAC_1_SQRT_PI: f64 = 0.564_189_583_547_756_3;
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.5 {
        let x2 = x * x;
        let mut term = x;
        let mut sum = x;
        let mut j = 0.0;
        while term > 1e-17 * sum {
            j += 1.0;
            term *= 2.0 * x2 / (2.0 * j + 1.0);
            sum += term;
        }
        return 1.0 - 2.0 * FRAC_1_SQRT_PI * (-x2).exp() * sum;
    }
    // backward evaluation of the continued fraction (converges fast for x >= 2.5)
    let mut f = x;
    for n in (1..=60).rev() {
        f = x + (n as f64 / 2.0) / f;
    }
    FRAC_1_SQRT_PI * (-x * x).exp() / f
}

/// `P(X <= k)` for `X ~ Binomial(n, 1/2)` with `k <= n / 2`, summing pmf(k), pmf(k-1), ...
/// (a decreasing sequence there) until the remaining terms are below 1e-17 of the sum.
fn binomial_half_cdf(k: u64, n: u64) -> f64 {
    if n == 0 {
        return 1.0;
    }
    // sum of pmf(i) / pmf(k), i = k, k-1, ..., 0; pmf(i-1)/pmf(i) = i / (n - i + 1)
    let mut sum = 1.0;
    let mut term = 1.0;
    let mut i = k;
    while i > 0 {
        term *= i as f64 / (n - i + 1) as f64;
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
        i -= 1;
    }
    (ln_binomial_half_pmf(k, n).exp() * sum).min(1.0)
}

/// `ln P(X = k)` for `X ~ Binomial(n, 1/2)`, `k <= n`, in Loader's saddle-point form
/// ("Fast and accurate computation of binomial probabilities", 2000):
/// `stirlerr(n) - stirlerr(k) - stirlerr(n - k) - D + ln(n / (2 pi k (n - k))) / 2` with the
/// deviance `D = k ln(2k / n) + (n - k) ln(2(n - k) / n)` taken through `ln_1p`. Unlike
/// `ln n! - ln k! - ln (n - k)!` it loses no precision to cancellation for large `n`.
fn ln_binomial_half_pmf(k: u64, n: u64) -> f64 {
    let nf = n as f64;
    if k == 0 || k == n {
        return -nf * std::f64::consts::LN_2;
    }
    let (kf, mf) = (k as f64, (n - k) as f64);
    let x = (kf - mf) / nf; // 2k/n - 1
    let deviance = kf * x.ln_1p() + mf * (-x).ln_1p();
    stirling_error(n) - stirling_error(k) - stirling_error(n - k) - deviance
        + 0.5 * (nf / (std::f64::consts::TAU * kf * mf)).ln()
}

/// `ln(m!) - ((m + 1/2) ln(m) - m + ln(2 pi) / 2)` for `m >= 1`: exact sums of logarithms
/// below 256, the Stirling series above (truncation error below 1e-19).
fn stirling_error(m: u64) -> f64 {
    let x = m as f64;
    if m < 256 {
        let ln_fact: f64 = (2..=m).map(|i| (i as f64).ln()).sum();
        return ln_fact - ((x + 0.5) * x.ln() - x + 0.5 * std::f64::consts::TAU.ln());
    }
    let inv = 1.0 / x;
    let inv2 = inv * inv;
    inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 / 1260.0))
}

/// The difference of two paired proportions: see [`paired_difference`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PairedDiff {
    /// `p_a - p_b = (b - c) / n`: success rate of the first method minus that of the second.
    pub diff: f64,
    /// The 95 % confidence interval of `diff` (Newcombe 1998, method 10), within `[-1, 1]`.
    pub ci95: (f64, f64),
    /// Pairs where only the first method succeeded.
    pub b: u64,
    /// Pairs where only the second method succeeded.
    pub c: u64,
    /// Number of pairs.
    pub n: u64,
}

/// The difference of the success rates of two methods run on the same `n` problems
/// (`a_success[i]` and `b_success[i]` are the two outcomes on problem `i`), with a 95 %
/// interval.
///
/// The interval is Newcombe's method 10 (Newcombe, "Improved confidence intervals for the
/// difference between binomial proportions based on paired data", Stat. Med. 17, 1998; the
/// "square-and-add" interval of Fagerland, Lydersen and Laake's *Statistical Analysis of
/// Contingency Tables*, ch. 8): the Wilson intervals `(l1, u1)`, `(l2, u2)` of the two
/// marginal rates `p1`, `p2` combined as
/// `lo = d - sqrt((p1 - l1)^2 - 2 phi (p1 - l1)(u2 - p2) + (u2 - p2)^2)`,
/// `hi = d + sqrt((p2 - l2)^2 - 2 phi (p2 - l2)(u1 - p1) + (u1 - p1)^2)`, where `phi` is the
/// continuity-corrected correlation of the 2x2 table (`(AD - BC - n/2) / sqrt(product of the
/// margins)` when `AD - BC > n/2`, 0 when `0 <= AD - BC <= n/2`, `(AD - BC) / sqrt(..)` when
/// negative, 0 when a margin is empty). It stays inside `[-1, 1]` and behaves at 0 and n,
/// unlike the Wald interval.
///
/// `None` when the two slices differ in length. No pairs give `diff = 0` and `(-1, 1)`.
pub fn paired_difference(a_success: &[bool], b_success: &[bool]) -> Option<PairedDiff> {
    if a_success.len() != b_success.len() {
        return None;
    }
    let (mut both, mut only_a, mut only_b, mut neither) = (0u64, 0u64, 0u64, 0u64);
    for (&a, &b) in a_success.iter().zip(b_success) {
        match (a, b) {
            (true, true) => both += 1,
            (true, false) => only_a += 1,
            (false, true) => only_b += 1,
            (false, false) => neither += 1,
        }
    }
    Some(paired_difference_counts(both, only_a, only_b, neither))
}

/// [`paired_difference`] from the four cells of the paired 2x2 table: pairs where both
/// methods succeeded, only the first, only the second, neither.
pub fn paired_difference_counts(both: u64, only_a: u64, only_b: u64, neither: u64) -> PairedDiff {
    let n = both + only_a + only_b + neither;
    if n == 0 {
        return PairedDiff {
            diff: 0.0,
            ci95: (-1.0, 1.0),
            b: 0,
            c: 0,
            n: 0,
        };
    }
    let nf = n as f64;
    let (a, b, c, d) = (both as f64, only_a as f64, only_b as f64, neither as f64);
    let p1 = (a + b) / nf;
    let p2 = (a + c) / nf;
    let diff = (b - c) / nf;
    let (l1, u1) = wilson_interval(both + only_a, n, Z_95);
    let (l2, u2) = wilson_interval(both + only_b, n, Z_95);
    let margins = (a + b) * (c + d) * (a + c) * (b + d);
    let det = a * d - b * c;
    let phi = if margins <= 0.0 {
        0.0
    } else if det > nf / 2.0 {
        (det - nf / 2.0) / margins.sqrt()
    } else if det < 0.0 {
        det / margins.sqrt()
    } else {
        0.0
    };
    let lo = diff
        - ((p1 - l1).powi(2) - 2.0 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2).powi(2))
            .max(0.0)
            .sqrt();
    let hi = diff
        + ((p2 - l2).powi(2) - 2.0 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1).powi(2))
            .max(0.0)
            .sqrt();
    PairedDiff {
        diff,
        ci95: (lo.max(-1.0), hi.min(1.0)),
        b: only_a,
        c: only_b,
        n,
    }
}

/// A summary of a sample (plan times, clearances, tracking errors), in the sample's unit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Median ([`percentile`] 50, linear interpolation).
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest value.
    pub max: f64,
    /// Arithmetic mean.
    pub mean: f64,
    /// Number of values summarised (the finite ones).
    pub n: usize,
}

impl Summary {
    /// The summary of the finite values of `values` (NaN and infinities are left out, and
    /// not counted in `n`). `None` when no value is finite.
    pub fn of(values: &[f64]) -> Option<Summary> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        // a running mean: no overflow for values near f64::MAX
        let mean = v
            .iter()
            .enumerate()
            .fold(0.0, |m, (i, x)| m + (x - m) / (i + 1) as f64);
        Some(Summary {
            p50: percentile_sorted(&v, 50.0),
            p95: percentile_sorted(&v, 95.0),
            p99: percentile_sorted(&v, 99.0),
            max: v[n - 1],
            mean,
            n,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_match_numpy_linear() {
        let v = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(median(&v), Some(2.5));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 100.0), Some(4.0));
        // numpy.percentile([1,2,3,4], 95) = 3.85
        assert!((percentile(&v, 95.0).unwrap() - 3.85).abs() < 1e-12);
        assert_eq!(percentile(&[], 50.0), None);
        assert_eq!(percentile(&[7.0], 99.0), Some(7.0));
    }

    const P_49500_50500: f64 = 0.0015823598788515956;

    /// `(x, math.erfc(x))` from Python.
    const ERFC_REFERENCE: [(f64, f64); 10] = [
        (-1.5, 1.9661051464753108),
        (0.0, 1.0),
        (0.1, 0.8875370839817152),
        (1.0, 0.15729920705028513),
        (2.4, 0.0006885138966450789),
        (2.5, 0.0004069520174449589),
        (2.6, 0.00023603441652934908),
        (5.0, 1.5374597944280351e-12),
        (10.0, 2.088487583762545e-45),
        (26.0, 5.663192408856143e-296),
    ];

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn wilson_matches_published_values() {
        // Reference: Python, with p = k/n, d = 1 + z*z/n, c = (p + z*z/(2n))/d,
        // h = z/d*sqrt(p(1-p)/n + z*z/(4n*n)), clamped to [0, 1]; to 4 decimals 8/10 gives
        // (0.4902, 0.9433), 0/10 (0, 0.2775), 50/100 (0.4038, 0.5962).
        let cases = [
            (8, 10, 0.4901568467, 0.9433190520),
            (0, 10, 0.0, 0.2775401688),
            (10, 10, 0.7224598312, 1.0),
            (50, 100, 0.4038298286, 0.5961701714),
            (1, 3, 0.0614903153, 0.7923450449),
        ];
        for (k, n, lo, hi) in cases {
            let (l, h) = wilson_interval(k, n, 1.96);
            assert!(
                close(l, lo, 1e-9) && close(h, hi, 1e-9),
                "{k}/{n}: ({l}, {h})"
            );
        }
        assert_eq!(wilson_interval(0, 10, 1.96).0, 0.0);
        assert_eq!(wilson_interval(10, 10, 1.96).1, 1.0);
        assert_eq!(wilson_interval(0, 0, 1.96), (0.0, 1.0));
        // more successes than trials is read as n; the interval is symmetric under k -> n - k
        assert_eq!(wilson_interval(12, 10, 1.96), wilson_interval(10, 10, 1.96));
        let (l, h) = wilson_interval(3, 17, Z_95);
        let (l2, h2) = wilson_interval(14, 17, Z_95);
        assert!(close(l, 1.0 - h2, 1e-12) && close(h, 1.0 - l2, 1e-12));
        // wider for larger z, and always containing p
        let (l99, h99) = wilson_interval(3, 17, 2.5758);
        assert!(l99 < l && h99 > h && l < 3.0 / 17.0 && h > 3.0 / 17.0);
    }

    #[test]
    fn wilson_matches_newcombe_1998_table_1() {
        // Published: R. G. Newcombe, "Two-sided confidence intervals for the single
        // proportion: comparison of seven methods", Statistics in Medicine 17 (1998) 857-872,
        // Table I, method 3 (score interval without continuity correction), to 4 decimals.
        let published = [
            (81, 263, 0.2553, 0.3662),
            (15, 148, 0.0624, 0.1605),
            (0, 20, 0.0000, 0.1611),
            (1, 29, 0.0061, 0.1718),
        ];
        for (k, n, lo, hi) in published {
            let (l, h) = wilson_interval(k, n, Z_95);
            assert!(
                close(l, lo, 5e-5) && close(h, hi, 5e-5),
                "{k}/{n}: ({l:.5}, {h:.5}), published ({lo}, {hi})"
            );
        }
    }

    #[test]
    fn mcnemar_exact_p_values() {
        // Reference (Python): n = b + c; k = min(b, c);
        // p = min(1, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n)
        // (3, 12): 2 * (1 + 15 + 105 + 455) / 32768 = 0.03515625 exactly
        let cases: [(u64, u64, f64); 10] = [
            (3, 12, 0.03515625),
            (12, 3, 0.03515625),
            (0, 5, 0.0625),
            (10, 10, 1.0),
            (0, 0, 1.0),
            (1, 0, 1.0),
            (40, 20, 0.0134892937312),
            (100, 140, 0.0116640923177),
            (300, 200, 8.940066542253267e-06),
            (5000, 5200, 4.878796312682245e-02),
        ];
        for (b, c, p) in cases {
            let m = mcnemar(b, c);
            assert!(
                (m.p_value_exact - p).abs() <= 1e-9 * p,
                "({b}, {c}): {} vs {p}",
                m.p_value_exact
            );
            assert_eq!((m.b, m.c), (b, c));
        }
        // deep in the tail: 2.344843506761707e-296 (Python, exact with fractions)
        let tiny = mcnemar(2, 1000).p_value_exact;
        assert!((tiny / 2.344843506761707e-296 - 1.0).abs() < 1e-9, "{tiny}");
        // huge counts: 1 when balanced, and the normal approximation where it is good:
        // math.erfc((abs(b - c) - 1) / math.sqrt(b + c) / math.sqrt(2)) = 0.004677784255149258
        assert_eq!(mcnemar(u64::MAX / 2, u64::MAX / 2).p_value_exact, 1.0);
        let p = mcnemar(1 << 40, (1 << 40) + (1 << 22)).p_value_exact;
        assert!((p / 0.004677784255149258 - 1.0).abs() < 1e-9, "{p}");
        // the exact sum agrees with the approximation near the switch:
        // b = 2**31 - 2**17, c = 2**31 + 2**17 - 1 (n = 2**32 - 1), p about 6.3e-5
        let (b, c) = ((1u64 << 31) - (1 << 17), (1u64 << 31) + (1 << 17) - 1);
        let exact = mcnemar(b, c).p_value_exact;
        let approx = erfc(((c - b - 1) as f64) / (2.0 * (b + c) as f64).sqrt());
        assert!((exact - approx).abs() < 1e-9, "{exact} vs {approx}");
        // Python, exact: 2 * sum(comb(n, i) for i in range(k + 1)) / 2**n, n = 100000, k = 49500
        let p = mcnemar(49_500, 50_500).p_value_exact;
        assert!((p / P_49500_50500 - 1.0).abs() < 1e-9, "{p}");
    }

    #[test]
    fn erfc_matches_python() {
        // math.erfc
        for (x, e) in ERFC_REFERENCE {
            assert!(
                (erfc(x) / e - 1.0).abs() < 1e-12,
                "erfc({x}) = {} vs {e}",
                erfc(x)
            );
        }
        assert!(erfc(f64::NAN).is_nan());
        assert_eq!(erfc(f64::INFINITY), 0.0);
        assert_eq!(erfc(f64::NEG_INFINITY), 2.0);
    }

    #[test]
    fn mcnemar_statistic_has_continuity_correction() {
        // (|3 - 12| - 1)^2 / 15 = 64 / 15
        assert!(close(mcnemar(3, 12).statistic, 64.0 / 15.0, 1e-12));
        assert!(close(mcnemar(0, 5).statistic, 16.0 / 5.0, 1e-12));
        assert_eq!(mcnemar(10, 10).statistic, 0.0);
        assert_eq!(mcnemar(10, 11).statistic, 0.0);
        assert_eq!(mcnemar(0, 0).statistic, 0.0);
    }

    #[test]
    fn paired_difference_newcombe_method_10() {
        // Reference: an independent Python implementation of the documented formula, with
        // z = 1.959963984540054 and the Python Wilson interval of the test above;
        // tables (both, only_a, only_b, neither) -> (diff, lo, hi)
        let cases = [
            // Bentur et al. 2009 and Cavo et al. 2012, the examples of Fagerland et al. ch. 8
            ((1, 1, 7, 12), (-0.2857142857, -0.5069202267, -0.0255591242)),
            (
                (59, 6, 16, 80),
                (-0.0621118012, -0.1186211956, -0.0046251139),
            ),
            ((10, 0, 0, 10), (0.0, -0.0897566594, 0.0897566594)),
            ((0, 5, 0, 0), (1.0, 0.3855490057, 1.0)),
        ];
        for ((a, b, c, d), (diff, lo, hi)) in cases {
            let r = paired_difference_counts(a, b, c, d);
            assert!(close(r.diff, diff, 1e-9), "{r:?}");
            assert!(
                close(r.ci95.0, lo, 1e-9) && close(r.ci95.1, hi, 1e-9),
                "{r:?}"
            );
            assert_eq!((r.b, r.c, r.n), (b, c, a + b + c + d));
        }
    }

    #[test]
    fn paired_difference_from_outcomes() {
        let a = [true, true, false, true, false, true];
        let b = [true, false, false, false, true, true];
        let r = paired_difference(&a, &b).unwrap();
        assert_eq!((r.b, r.c, r.n), (2, 1, 6));
        assert_eq!(r, paired_difference_counts(2, 2, 1, 1));
        assert!(close(r.diff, 1.0 / 6.0, 1e-15));
        assert!(r.ci95.0 < r.diff && r.diff < r.ci95.1);
        assert!(r.ci95.0 >= -1.0 && r.ci95.1 <= 1.0);
        assert_eq!(paired_difference(&a, &b[..5]), None);
        let empty = paired_difference(&[], &[]).unwrap();
        assert_eq!((empty.diff, empty.ci95, empty.n), (0.0, (-1.0, 1.0), 0));
    }

    #[test]
    fn summary_of_a_sample() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = Summary::of(&v).unwrap();
        // numpy.percentile(range(1, 101), [50, 95, 99]) = 50.5, 95.05, 99.01
        assert!(close(s.p50, 50.5, 1e-12) && close(s.p95, 95.05, 1e-12));
        assert!(close(s.p99, 99.01, 1e-12));
        assert_eq!((s.max, s.n), (100.0, 100));
        assert!(close(s.mean, 50.5, 1e-12));
        let with_nan = Summary::of(&[2.0, f64::NAN, 4.0, f64::INFINITY]).unwrap();
        assert_eq!((with_nan.n, with_nan.max, with_nan.mean), (2, 4.0, 3.0));
        assert_eq!(Summary::of(&[]), None);
        assert_eq!(Summary::of(&[f64::NAN]), None);
        let big = Summary::of(&[f64::MAX, f64::MAX]).unwrap();
        assert_eq!(big.mean, f64::MAX);
        let json = serde_json::to_value(Summary::of(&[1.0]).unwrap()).unwrap();
        assert_eq!(json["p99"], 1.0);
        assert_eq!(json["n"], 1);
    }
}
