//! Statistics of the workspace in one place: means, variances, standard errors, medians,
//! block averages of correlated time series, and the ways several error bars are combined.
//!
//! Conventions: x̄ = (1/n) Σ xᵢ is the sample mean, s² = Σ (xᵢ − x̄)² / (n − 1) the unbiased
//! sample variance and s/√n the standard error of the mean of n independent values. Values of
//! a correlated time series are not independent: their error comes from the scatter of means
//! (or of any estimator) over consecutive blocks that are long compared with the correlation
//! time ([`BlockAverage`], [`block_values`], [`block_mean`]).

/// A value with its standard error (None when it cannot be estimated, e.g. from one value).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub value: f64,
    pub stderr: Option<f64>,
}

/// The sample mean x̄ = (1/n) Σ xᵢ, summed in order; 0 for an empty slice.
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

/// The unbiased sample variance s² = Σ (xᵢ − x̄)² / (n − 1); None for fewer than two values.
pub fn variance(x: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 2 {
        return None;
    }
    let m = mean(x);
    Some(x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64)
}

/// Mean and standard error of the mean of independent values: x̄ ± s/√n, with s² from
/// [`variance`]; the error is None for fewer than two values.
pub fn mean_and_stderr(x: &[f64]) -> Estimate {
    Estimate {
        value: mean(x),
        stderr: variance(x).map(|v| (v / x.len() as f64).sqrt()),
    }
}

/// The median: the middle value of the sorted values, or the mean of the two middle ones for
/// an even count; NaN for an empty slice. Insensitive to a few outliers (timings disturbed by
/// other load); for normal data its standard error is √(π/2) s/√n.
pub fn median(x: &[f64]) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Applies `estimator` to `blocks` equal consecutive blocks of a series, of ⌊n / blocks⌋
/// values each (the remainder at the end is left out); empty if a block would be empty.
pub fn block_values<F: Fn(&[f64]) -> f64>(x: &[f64], blocks: usize, estimator: F) -> Vec<f64> {
    let b = x.len() / blocks.max(1);
    if b == 0 {
        return Vec::new();
    }
    (0..blocks)
        .map(|k| estimator(&x[k * b..(k + 1) * b]))
        .collect()
}

/// The means of `blocks` equal consecutive blocks ([`block_values`] with [`mean`]).
pub fn block_means(x: &[f64], blocks: usize) -> Vec<f64> {
    block_values(x, blocks, mean)
}

/// Block average of a correlated series: the mean of the `blocks` block means and its
/// standard error s_B/√B from their scatter ([`mean_and_stderr`] of [`block_means`]). With
/// blocks much longer than the integrated correlation time τ_int (in samples) the block means
/// are independent, and the error tends to √(2τ_int · Var x / n), √(2τ_int) times the
/// error of n independent values.
pub fn block_mean(x: &[f64], blocks: usize) -> Estimate {
    mean_and_stderr(&block_means(x, blocks))
}

/// Within-run values of a multi-component estimator: the K series are cut into `blocks`
/// consecutive pieces of ⌊n / blocks⌋ samples and the estimator applied to each piece. Empty
/// when a piece would be shorter than 4 samples (too short for any estimator of a series).
/// The error of the whole-run estimate is then [`mean_and_stderr`] of these values.
pub fn block_estimate<const K: usize, F: Fn([&[f64]; K]) -> f64>(
    x: [&[f64]; K],
    blocks: usize,
    estimator: F,
) -> Vec<f64> {
    let n = x.first().map_or(0, |c| c.len());
    let b = n / blocks.max(1);
    if b < 4 {
        return Vec::new();
    }
    (0..blocks)
        .map(|k| estimator(std::array::from_fn(|a| &x[a][k * b..(k + 1) * b])))
        .collect()
}

/// Standard error of the mean of n independent estimates with standard errors sᵢ:
/// √(Σ sᵢ²) / n (the "pooled within-run" error of a mean over runs). None if any sᵢ is
/// missing or there are none.
pub fn pooled_stderr(stderrs: &[Option<f64>]) -> Option<f64> {
    if stderrs.is_empty() {
        return None;
    }
    let mut sum = 0.0;
    for s in stderrs {
        sum += (*s)?.powi(2);
    }
    Some(sum.sqrt() / stderrs.len() as f64)
}

/// Inverse-variance weighted mean of independent estimates of one quantity:
/// x = Σ wᵢ xᵢ / Σ wᵢ with wᵢ = 1/sᵢ², and error 1/√(Σ wᵢ). Estimates without a positive
/// error are left out; if none has one, the plain [`mean_and_stderr`] of the values.
pub fn inverse_variance_mean(estimates: &[Estimate]) -> Estimate {
    let with: Vec<(f64, f64)> = estimates
        .iter()
        .filter_map(|e| e.stderr.filter(|s| *s > 0.0).map(|s| (e.value, s)))
        .collect();
    if with.is_empty() {
        return mean_and_stderr(&estimates.iter().map(|e| e.value).collect::<Vec<_>>());
    }
    let w: f64 = with.iter().map(|(_, s)| 1.0 / (s * s)).sum();
    let v = with.iter().map(|(x, s)| x / (s * s)).sum::<f64>() / w;
    Estimate {
        value: v,
        stderr: Some(1.0 / w.sqrt()),
    }
}

/// The difference a − b of two independent estimates, with error √(s_a² + s_b²) (None unless
/// both have one). Its value over its error is the deviation in standard errors.
pub fn difference(a: &Estimate, b: &Estimate) -> Estimate {
    Estimate {
        value: a.value - b.value,
        stderr: a.stderr.zip(b.stderr).map(|(x, y)| (x * x + y * y).sqrt()),
    }
}

/// Running block average of a series pushed one value at a time (a run's temperatures):
/// values are summed into blocks of a fixed length, and each complete block's mean kept.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockAverage {
    block: u64,
    sum: f64,
    count: u64,
    means: Vec<f64>,
}

impl BlockAverage {
    /// Blocks of `block` samples (at least 1).
    pub fn new(block: u64) -> BlockAverage {
        BlockAverage::from_parts(block, 0.0, 0, Vec::new())
    }

    /// The state saved by [`BlockAverage::parts`]: block length, sum and count of the open
    /// block, means of the complete blocks.
    pub fn from_parts(block: u64, sum: f64, count: u64, means: Vec<f64>) -> BlockAverage {
        BlockAverage {
            block: block.max(1),
            sum,
            count,
            means,
        }
    }

    /// (block length, sum and count of the open block, means of the complete blocks).
    pub fn parts(&self) -> (u64, f64, u64, Vec<f64>) {
        (self.block, self.sum, self.count, self.means.clone())
    }

    pub fn push(&mut self, x: f64) {
        self.sum += x;
        self.count += 1;
        if self.count == self.block {
            self.means.push(self.sum / self.block as f64);
            self.sum = 0.0;
            self.count = 0;
        }
    }

    /// (mean, standard error) over the complete blocks ([`mean_and_stderr`] of the block
    /// means). Never NaN: the error is 0 with fewer than two blocks, and with no complete block
    /// the mean is that of the open block (0 without any value).
    pub fn result(&self) -> (f64, f64) {
        if self.means.is_empty() {
            let m = if self.count > 0 {
                self.sum / self.count as f64
            } else {
                0.0
            };
            return (m, 0.0);
        }
        let e = mean_and_stderr(&self.means);
        (e.value, e.stderr.unwrap_or(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::philox::PhiloxRng;

    /// n standard normal numbers of marble's Philox test stream.
    fn sample(g: &mut PhiloxRng, n: usize) -> Vec<f64> {
        (0..n).map(|_| g.gaussian()).collect()
    }

    /// AR(1) series of unit variance, x' = φx + √(1 − φ²) ε: its correlation is φ^|k|, so the
    /// variance of the mean of n values is (1 + φ)/(1 − φ) / n for n ≫ 1/(1 − φ).
    fn ar1(phi: f64, n: usize, seed: u64) -> Vec<f64> {
        let mut g = PhiloxRng::seeded(seed);
        let c = (1.0 - phi * phi).sqrt();
        let mut x = g.gaussian();
        (0..n)
            .map(|_| {
                let v = x;
                x = phi * x + c * g.gaussian();
                v
            })
            .collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn mean_variance_and_stderr_by_hand() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert!(close(mean(&x), 2.5));
        // Σ (x − 2.5)² = 2.25 + 0.25 + 0.25 + 2.25 = 5, over n − 1 = 3.
        assert!(close(variance(&x).unwrap(), 5.0 / 3.0));
        let e = mean_and_stderr(&x);
        assert!(close(e.value, 2.5) && close(e.stderr.unwrap(), (5.0f64 / 12.0).sqrt()));
        assert_eq!(variance(&[7.0]), None);
        assert_eq!(mean_and_stderr(&[7.0]).stderr, None);
        assert_eq!(mean(&[]), 0.0);
    }

    /// For n = 10⁴ iid N(0, 1) values the standard error is 1/√n within the error of a sample
    /// standard deviation, 1/√(2(n − 1)) relative (4 of them), and the mean is within 4
    /// standard errors of 0. Over 400 such samples the scatter of the means is the stderr.
    #[test]
    fn stderr_of_normal_samples_is_one_over_root_n() {
        let n = 10_000;
        let mut g = PhiloxRng::seeded(11);
        let e = mean_and_stderr(&sample(&mut g, n));
        let rel = 1.0 / (2.0 * (n - 1) as f64).sqrt();
        let s = e.stderr.unwrap();
        assert!((s * (n as f64).sqrt() - 1.0).abs() < 4.0 * rel, "{e:?}");
        assert!(e.value.abs() < 4.0 * s, "{e:?}");
        let means: Vec<f64> = (0..400).map(|_| mean(&sample(&mut g, n))).collect();
        let scatter = variance(&means).unwrap().sqrt();
        let rel = 1.0 / (2.0 * 399.0f64).sqrt();
        assert!((scatter / s - 1.0).abs() < 4.0 * rel, "{scatter} vs {s}");
    }

    #[test]
    fn median_by_hand() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[5.0]), 5.0);
        assert!(median(&[]).is_nan());
        // One wild value moves the mean, not the median.
        assert_eq!(median(&[1.0, 2.0, 1e9]), 2.0);
    }

    /// The median of 10⁴ + 1 N(0, 1) values is within 4 of its standard errors √(π/2)/√n of 0.
    #[test]
    fn median_of_normal_samples_has_its_asymptotic_error() {
        let n = 10_001;
        let m = median(&sample(&mut PhiloxRng::seeded(5), n));
        let se = (std::f64::consts::PI / 2.0).sqrt() / (n as f64).sqrt();
        assert!(m.abs() < 4.0 * se, "median {m}, stderr {se}");
    }

    #[test]
    fn block_values_and_means_by_hand() {
        let x: Vec<f64> = (1..=10).map(f64::from).collect();
        // Blocks of 3: [1, 2, 3], [4, 5, 6], [7, 8, 9]; 10 is left out.
        assert_eq!(block_means(&x, 3), vec![2.0, 5.0, 8.0]);
        assert_eq!(block_values(&x, 2, |b| b.len() as f64), vec![5.0, 5.0]);
        assert!(block_values(&x, 11, mean).is_empty());
        let e = block_mean(&x, 3);
        // Means 2, 5, 8: mean 5, s² = (9 + 0 + 9)/2 = 9, stderr 3/√3.
        assert!(close(e.value, 5.0) && close(e.stderr.unwrap(), 3.0f64.sqrt()));
        let y: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
        let sums = block_estimate([&x[..], &y[..]], 2, |[a, b]| {
            a.iter().sum::<f64>() + b.iter().sum::<f64>()
        });
        // Pieces of 5: 3 × (1 + … + 5) = 45 and 3 × (6 + … + 10) = 120.
        assert_eq!(sums, vec![45.0, 120.0]);
        assert!(
            block_estimate([&x[..]], 3, |[a]| a[0]).is_empty(),
            "pieces of 3 < 4"
        );
    }

    /// Block averages of AR(1) data (φ = 0.9, τ_int factor (1 + φ)/(1 − φ) = 19) give the
    /// correlation-corrected error √(19/n) within the error of an error from 40 blocks
    /// (1/√78 relative; 3 of them, plus the 2 % bias of blocks of 2500), while the naive iid
    /// error is √19 ≈ 4.4 times too small; the running [`BlockAverage`] gives the same result.
    #[test]
    fn block_average_of_ar1_data_has_the_correlation_corrected_error() {
        let (phi, n, blocks) = (0.9, 100_000, 40);
        let x = ar1(phi, n, 3);
        let exact = ((1.0 + phi) / (1.0 - phi) / n as f64).sqrt();
        let e = block_mean(&x, blocks);
        let s = e.stderr.unwrap();
        let rel = 1.0 / (2.0 * (blocks - 1) as f64).sqrt();
        assert!((s / exact - 1.0).abs() < 3.0 * rel + 0.02, "{s} vs {exact}");
        assert!(e.value.abs() < 4.0 * exact, "{e:?}");
        let naive = mean_and_stderr(&x).stderr.unwrap();
        assert!(naive < 0.3 * exact, "iid error {naive} vs {exact}");
        let mut running = BlockAverage::new((n / blocks) as u64);
        for &v in &x {
            running.push(v);
        }
        let (m, r) = running.result();
        assert!(close(m, e.value) && close(r, s), "{m} ± {r} vs {e:?}");
    }

    #[test]
    fn running_block_average_by_hand_and_through_its_parts() {
        let mut b = BlockAverage::new(2);
        assert_eq!(b.result(), (0.0, 0.0));
        b.push(1.0);
        assert_eq!(
            b.result(),
            (1.0, 0.0),
            "the open block before any is complete"
        );
        for v in [3.0, 5.0, 7.0, 100.0] {
            b.push(v);
        }
        // Blocks (1, 3) and (5, 7): means 2 and 6; 100 is in the open block.
        let (m, s) = b.result();
        assert!(close(m, 4.0) && close(s, 2.0), "{m} ± {s}");
        let (block, sum, count, means) = b.parts();
        assert_eq!(BlockAverage::from_parts(block, sum, count, means), b);
    }

    #[test]
    fn pooled_stderr_by_hand() {
        // √(0.3² + 0.4²) / 2 = 0.25.
        assert!(close(pooled_stderr(&[Some(0.3), Some(0.4)]).unwrap(), 0.25));
        assert_eq!(pooled_stderr(&[Some(0.3), None]), None);
        assert_eq!(pooled_stderr(&[]), None);
    }

    /// The mean of three independent estimates with errors 0.1, 0.2 and 0.4 scatters by their
    /// pooled error √(0.01 + 0.04 + 0.16)/3 over 4000 trials (within 4 errors of a standard
    /// deviation from 4000 values).
    #[test]
    fn pooled_stderr_is_the_scatter_of_a_mean_of_estimates() {
        let s = [0.1, 0.2, 0.4];
        let mut g = PhiloxRng::seeded(21);
        let means: Vec<f64> = (0..4000)
            .map(|_| s.iter().map(|s| s * g.gaussian()).sum::<f64>() / 3.0)
            .collect();
        let pooled = pooled_stderr(&s.map(Some)).unwrap();
        let scatter = variance(&means).unwrap().sqrt();
        let rel = 1.0 / (2.0 * 3999.0f64).sqrt();
        assert!(
            (scatter / pooled - 1.0).abs() < 4.0 * rel,
            "{scatter} vs {pooled}"
        );
    }

    #[test]
    fn inverse_variance_mean_by_hand() {
        let e = |value, s| Estimate {
            value,
            stderr: Some(s),
        };
        // Weights 100 and 25: (100 + 50)/125 = 1.2, error 1/√125.
        let c = inverse_variance_mean(&[e(1.0, 0.1), e(2.0, 0.2)]);
        assert!(close(c.value, 1.2));
        assert!(close(c.stderr.unwrap(), (1.0f64 / 125.0).sqrt()));
        // Without errors: the plain mean and its stderr.
        let none = |value| Estimate {
            value,
            stderr: None,
        };
        assert_eq!(
            inverse_variance_mean(&[none(1.0), none(3.0)]),
            mean_and_stderr(&[1.0, 3.0])
        );
    }

    /// Combining estimates of 0 with errors 0.1, 0.2 and 0.4: the combined value scatters by
    /// its stated error 1/√(100 + 25 + 6.25) over 4000 trials, less than the best single one.
    #[test]
    fn inverse_variance_mean_has_its_stated_scatter() {
        let s = [0.1, 0.2, 0.4];
        let mut g = PhiloxRng::seeded(33);
        let mut stated = 0.0;
        let values: Vec<f64> = (0..4000)
            .map(|_| {
                let est = s.map(|s| Estimate {
                    value: s * g.gaussian(),
                    stderr: Some(s),
                });
                let c = inverse_variance_mean(&est);
                stated = c.stderr.unwrap();
                c.value
            })
            .collect();
        let scatter = variance(&values).unwrap().sqrt();
        let rel = 1.0 / (2.0 * 3999.0f64).sqrt();
        assert!(
            (scatter / stated - 1.0).abs() < 4.0 * rel,
            "{scatter} vs {stated}"
        );
        assert!(close(stated, 1.0 / 131.25f64.sqrt()));
    }

    #[test]
    fn difference_adds_errors_in_quadrature() {
        let a = Estimate {
            value: 1.0,
            stderr: Some(0.3),
        };
        let b = Estimate {
            value: 0.5,
            stderr: Some(0.4),
        };
        let d = difference(&a, &b);
        assert!(close(d.value, 0.5) && close(d.stderr.unwrap(), 0.5));
        let c = Estimate {
            value: 0.0,
            stderr: None,
        };
        assert_eq!(difference(&a, &c).stderr, None);
    }
}
