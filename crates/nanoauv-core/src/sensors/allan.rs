//! Overlapping Allan deviation (IEEE Std 952-1997 annex C; Riley, NIST SP 1065, eq. 11).
//!
//! For rate samples `y_k` (k = 0..N) taken every `dt` and a cluster of `m = round(tau / dt)`
//! samples, with cluster averages `ybar_k = (1/m) sum_{i=k}^{k+m-1} y_i`,
//!
//! `sigma^2(tau) = 1 / (2 (N - 2m + 1)) sum_{k=0}^{N-2m} (ybar_{k+m} - ybar_k)^2`.
//!
//! For white noise of PSD `N^2` this gives `sigma(tau) = N / sqrt(tau)`; for a rate random walk
//! `K sqrt(tau / 3)`; for a bias-instability floor about `0.664 B`.
//!
//! [`allan_deviation_table`] is the form the Python package plots (`plots.plot_allan`): the
//! default logarithmic grid of [`allan_deviation_curve`] or given averaging times, with errors
//! that name the input.

use crate::error::{NanoauvError, Result};

/// Overlapping Allan deviation of `samples` (a rate signal sampled every `dt` seconds) at
/// averaging time `tau` (rounded to a whole number `m` of samples).
///
/// Returns `None` if `dt` or `tau` is not positive and finite, `m < 1`, there are fewer than
/// `2m + 1` samples, or a sample is not finite.
pub fn allan_deviation(samples: &[f64], dt: f64, tau: f64) -> Option<f64> {
    if !(dt > 0.0 && dt.is_finite() && tau > 0.0 && tau.is_finite()) {
        return None;
    }
    let m = (tau / dt).round();
    if m < 1.0 || m > samples.len() as f64 {
        return None;
    }
    let m = m as usize;
    let n = samples.len();
    if n < 2 * m + 1 {
        return None;
    }
    if samples.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // Remove the mean before forming prefix sums to limit cancellation.
    let mean = samples.iter().sum::<f64>() / n as f64;
    let mut prefix = Vec::with_capacity(n + 1);
    let mut acc = 0.0;
    prefix.push(0.0);
    for v in samples {
        acc += v - mean;
        prefix.push(acc);
    }
    let count = n - 2 * m + 1;
    let mut sum = 0.0;
    for k in 0..count {
        // m * (ybar_{k+m} - ybar_k) = (S_{k+2m} - S_{k+m}) - (S_{k+m} - S_k)
        let d = prefix[k + 2 * m] - 2.0 * prefix[k + m] + prefix[k];
        sum += d * d;
    }
    let mf = m as f64;
    let avar = sum / (2.0 * count as f64 * mf * mf);
    Some(avar.sqrt())
}

/// Overlapping Allan deviation on a logarithmic grid of averaging times from `dt` up to
/// `T / 3` (T = record length), `points_per_decade` points per decade. Returns `(tau, adev)` pairs
/// with distinct cluster sizes.
pub fn allan_deviation_curve(
    samples: &[f64],
    dt: f64,
    points_per_decade: usize,
) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    if !(dt > 0.0 && dt.is_finite()) || points_per_decade == 0 || samples.len() < 3 {
        return out;
    }
    let max_m = (samples.len() - 1) / 3;
    let mut last_m = 0usize;
    let mut i = 0usize;
    loop {
        let m = 10f64.powf(i as f64 / points_per_decade as f64).round() as usize;
        i += 1;
        if m > max_m.max(1) {
            break;
        }
        if m == last_m {
            continue;
        }
        last_m = m;
        let tau = m as f64 * dt;
        if let Some(a) = allan_deviation(samples, dt, tau) {
            out.push((tau, a));
        }
    }
    out
}

/// Overlapping Allan deviation of `samples` (sample period `dt`, s) as `(tau, adev)` pairs in
/// increasing tau: at the averaging times `taus` (each rounded to a whole number of samples;
/// duplicates and those without `2m + 1` samples dropped), or, without `taus`, on the grid of
/// [`allan_deviation_curve`] with `points_per_decade` points per decade up to a third of the
/// record. Errors name `dt`, `samples` or `points_per_decade`; no averaging time at all is an
/// error (too few samples).
pub fn allan_deviation_table(
    samples: &[f64],
    dt: f64,
    taus: Option<&[f64]>,
    points_per_decade: usize,
) -> Result<Vec<(f64, f64)>> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(NanoauvError::param(
            "dt",
            format!("must be finite and > 0 s, got {dt}"),
        ));
    }
    if samples.iter().any(|v| !v.is_finite()) {
        return Err(NanoauvError::param("samples", "must be finite"));
    }
    let out = match taus {
        None => {
            if points_per_decade == 0 {
                return Err(NanoauvError::param("points_per_decade", "must be >= 1"));
            }
            allan_deviation_curve(samples, dt, points_per_decade)
        }
        Some(taus) => {
            let mut ms: Vec<f64> = taus
                .iter()
                .map(|tau| (tau / dt).round())
                .filter(|m| *m >= 1.0)
                .collect();
            ms.sort_by(f64::total_cmp);
            ms.dedup();
            ms.iter()
                .filter_map(|m| {
                    let tau = m * dt;
                    allan_deviation(samples, dt, tau).map(|a| (tau, a))
                })
                .collect()
        }
    };
    if out.is_empty() {
        return Err(NanoauvError::param(
            "samples",
            format!(
                "{} samples are too few for any averaging time (a cluster of m samples needs 2m + 1)",
                samples.len()
            ),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    #[test]
    fn white_noise_slope_and_level() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let dt: f64 = 0.01;
        let nd = 2e-3;
        let x: Vec<f64> = (0..200_000)
            .map(|_| nd / dt.sqrt() * rng.sample::<f64, _>(StandardNormal))
            .collect();
        for &tau in &[0.01, 0.1, 1.0, 10.0] {
            let a = allan_deviation(&x, dt, tau).unwrap();
            let expected = nd / f64::sqrt(tau);
            assert!(
                (a / expected - 1.0).abs() < 0.1,
                "tau {tau}: {a} vs {expected}"
            );
        }
    }

    #[test]
    fn known_small_case() {
        // y = [0, 1, 0, 1, 0] with m = 1: differences all +-1 -> avar = 1/2.
        let y = [0.0, 1.0, 0.0, 1.0, 0.0];
        let a = allan_deviation(&y, 1.0, 1.0).unwrap();
        assert!((a - f64::sqrt(0.5)).abs() < 1e-12);
        // A constant or a linear drift removed? A constant gives zero.
        assert_eq!(allan_deviation(&[3.0; 10], 1.0, 2.0), Some(0.0));
    }

    #[test]
    fn rejects_bad_input() {
        let y = [1.0; 10];
        assert_eq!(allan_deviation(&y, 1.0, 5.0), None); // needs 2m+1 = 11 samples
        assert_eq!(allan_deviation(&y, 0.0, 1.0), None);
        assert_eq!(allan_deviation(&y, 1.0, 0.2), None);
        assert_eq!(allan_deviation(&[1.0, f64::NAN, 2.0], 1.0, 1.0), None);
        let c = allan_deviation_curve(&[0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0], 1.0, 10);
        assert_eq!(c.len(), 2);
    }

    #[test]
    fn table_on_the_grid_or_at_given_taus() {
        let y: Vec<f64> = (0..100).map(|i| (i % 2) as f64).collect();
        let grid = allan_deviation_table(&y, 0.5, None, 10).unwrap();
        assert_eq!(grid, allan_deviation_curve(&y, 0.5, 10));
        let at = allan_deviation_table(&y, 0.5, Some(&[2.0, 0.5, 0.6, 1000.0]), 10).unwrap();
        assert_eq!(
            at.len(),
            2,
            "0.6 s rounds to 0.5 s; 1000 s has too few samples"
        );
        assert_eq!(at[0], (0.5, allan_deviation(&y, 0.5, 0.5).unwrap()));
        assert_eq!(at[1].0, 2.0);
        for (e, name) in [
            (allan_deviation_table(&y, 0.0, None, 10), "`dt`"),
            (
                allan_deviation_table(&[1.0, 2.0], 0.1, None, 10),
                "`samples`",
            ),
            (
                allan_deviation_table(&[f64::NAN; 9], 0.1, None, 10),
                "`samples`",
            ),
            (
                allan_deviation_table(&y, 0.1, None, 0),
                "`points_per_decade`",
            ),
        ] {
            assert!(e.unwrap_err().to_string().contains(name));
        }
    }
}
