"""The smallest main effect (high level less low level) the mixture screening could see: a
16-run Plackett-Burman design of 9 factors leaves 6 residual df; with a pile's sd sigma, an
effect's standard error is 2 sigma / sqrt(16), and a two-sided t-test at alpha 0.05 finds an
effect of size d with probability P(|T'| > t_crit), T' noncentral t with 6 df and noncentrality
d / SE.

usage: python detectable.py SIGMA_DEG   (prints the effect found with 50% and 80% power)"""
import sys

from scipy import optimize, stats

sigma = float(sys.argv[1])
n, df, alpha = 16, 6, 0.05
se = 2 * sigma / n**0.5
crit = stats.t.isf(alpha / 2, df)


def power(d):
    nc = d / se
    return stats.nct.sf(crit, df, nc) + stats.nct.cdf(-crit, df, nc)


for target in (0.5, 0.8):
    d = optimize.brentq(lambda x: power(x) - target, 1e-6, 8 * se)
    print(f"pile sd {sigma:.2f} deg: an effect's SE {se:.2f} deg; found with {target:.0%} power at {d:.2f} deg "
          f"(t_crit {crit:.3f}, {df} df)")
