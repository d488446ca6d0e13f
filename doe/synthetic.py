"""A known polynomial response law with seeded noise: the stand-in for a DEM rig in tests and demos.

The law is written in coded units of its factors, y = sum_t b_t * term_t(x) + N(0, noise_sd^2),
with the noise drawn from each run's `seed`, so replicates differ and reruns repeat exactly.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pandas as pd

from doe.anova import predict
from doe.factors import Factor, as_factors
from doe.terms import INTERCEPT, parse_term


@dataclass(frozen=True)
class PolynomialLaw:
    factors: tuple[Factor, ...]
    coefficients: tuple[tuple[str, float], ...]  # (("Intercept", 30.0), ("A", 2.0), ("A:B", 0.5), ("A^2", -1.0))
    noise_sd: float = 0.0
    response: str = "response"

    def __post_init__(self):
        fs = as_factors(self.factors)
        object.__setattr__(self, "factors", fs)
        names = {f.name for f in fs}
        for t, _ in self.coefficients:
            if t != INTERCEPT and not set(parse_term(t).factors) <= names:
                raise ValueError(f"law term {t!r} uses factors outside {sorted(names)}")
        if self.noise_sd < 0:
            raise ValueError(f"noise_sd must be >= 0, got {self.noise_sd}")

    @classmethod
    def from_mapping(cls, factors, coefficients: Mapping[str, float], noise_sd: float = 0.0,
                     response: str = "response") -> "PolynomialLaw":
        return cls(factors=as_factors(factors), coefficients=tuple((str(k), float(v)) for k, v in coefficients.items()),
                   noise_sd=float(noise_sd), response=response)

    def coefficient_table(self) -> pd.DataFrame:
        return pd.DataFrame(list(self.coefficients), columns=["term", "coefficient"])

    def mean(self, runs: pd.DataFrame) -> np.ndarray:
        """The noise-free response at runs given in actual units."""
        coded = pd.DataFrame({f.name: f.to_coded(runs[f.name].to_numpy(dtype=float)) for f in self.factors},
                             index=runs.index)
        return predict(self.coefficient_table(), coded)

    def __call__(self, runs: pd.DataFrame) -> pd.Series:
        missing = [f.name for f in self.factors if f.name not in runs.columns]
        if missing:
            raise ValueError(f"runs lack the law's factor columns {missing}")
        y = self.mean(runs)
        if self.noise_sd > 0:
            if "seed" not in runs.columns:
                raise ValueError("a noisy law needs a `seed` column in the runs table")
            y = y + np.array([np.random.default_rng(int(s)).normal(0.0, self.noise_sd) for s in runs["seed"]])
        return pd.Series(y, index=runs.index, name=self.response)
