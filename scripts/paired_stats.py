"""Small-sample statistics for the result tables, without scipy: Student's t distribution (by
the regularized incomplete beta function), 95% confidence intervals and paired t-tests."""

import math
import statistics


TINY = 1e-300


def _guard(value: float) -> float:
    return value if abs(value) > TINY else TINY


def _beta_fraction(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (Numerical Recipes' betacf)."""
    c, d = 1.0, 1.0 / _guard(1.0 - (a + b) * x / (a + 1.0))
    h = d
    for m in range(1, 400):
        even = m * (b - m) * x / ((a - 1.0 + 2 * m) * (a + 2 * m))
        d, c = 1.0 / _guard(1.0 + even * d), _guard(1.0 + even / c)
        h *= d * c
        odd = -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 1.0 + 2 * m))
        d, c = 1.0 / _guard(1.0 + odd * d), _guard(1.0 + odd / c)
        h *= d * c
        if abs(d * c - 1.0) < 1e-14:
            break
    return h


def _incomplete_beta(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b)."""
    if x <= 0.0 or x >= 1.0:
        return 0.0 if x <= 0.0 else 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log(1.0 - x))
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _beta_fraction(a, b, x) / a
    return 1.0 - front * _beta_fraction(b, a, 1.0 - x) / b


def t_two_sided_p(t: float, df: int) -> float:
    """P(|T| ≥ |t|) for Student's t with df degrees of freedom."""
    return _incomplete_beta(df / 2.0, 0.5, df / (df + t * t))


def t_quantile(df: int, two_sided_p: float) -> float:
    """The t whose two-sided tail is two_sided_p under Student's t, by bisection."""
    low, high = 0.0, 100.0
    for _ in range(200):
        middle = (low + high) / 2.0
        low, high = (middle, high) if t_two_sided_p(middle, df) > two_sided_p else (low, middle)
    return (low + high) / 2.0


def t_quantile_975(df: int) -> float:
    """The two-sided 95% quantile of Student's t."""
    return t_quantile(df, 0.05)


def one_sided_lower_bound_95(differences):
    """The one-sided 95% lower confidence bound of the mean of paired differences (paired t)."""
    n = len(differences)
    return statistics.fmean(differences) - t_quantile(n - 1, 0.10) * statistics.stdev(differences) / math.sqrt(n)


def mean_sd_ci(values):
    """Mean, sample standard deviation (n − 1) and the 95% confidence interval's half-width."""
    mean = statistics.fmean(values)
    if len(values) < 2:
        return mean, float("nan"), float("nan")
    sd = statistics.stdev(values)
    return mean, sd, t_quantile_975(len(values) - 1) * sd / math.sqrt(len(values))


def paired_t(a, b):
    """The paired t-test of a against b (equal-length, paired by position): mean difference,
    t, degrees of freedom and the two-sided p."""
    differences = [x - y for x, y in zip(a, b)]
    n = len(differences)
    mean = statistics.fmean(differences)
    sd = statistics.stdev(differences) if n > 1 else float("nan")
    if n < 2 or sd == 0.0:
        return mean, float("nan"), n - 1, float("nan")
    t = mean / (sd / math.sqrt(n))
    return mean, t, n - 1, t_two_sided_p(t, n - 1)


if __name__ == "__main__":
    # Checks against published table values of Student's t.
    for t, df, p in [(2.776, 4, 0.05), (2.228, 10, 0.05), (4.303, 2, 0.05), (12.706, 1, 0.05), (1.0, 5, 0.3632)]:
        assert abs(t_two_sided_p(t, df) - p) < 5e-4, (t, df, t_two_sided_p(t, df))
    assert abs(t_quantile_975(2) - 4.303) < 1e-3 and abs(t_quantile_975(9) - 2.262) < 1e-3
    assert abs(t_quantile(9, 0.10) - 1.833) < 1e-3  # the one-sided 95% quantile at 9 df
    print("paired_stats: ok")
