"""Statistics over replicates: mean, sample standard deviation, Student-t confidence intervals
and paired differences. Pure functions of plain sequences of floats; None marks a missing value
and is left out (the count of values used is returned where it matters)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from scipy import stats as _scipy_stats


def present(values: Sequence[float | None]) -> list[float]:
    """The values that are not None, as floats."""
    return [float(v) for v in values if v is not None]


def mean(values: Sequence[float | None]) -> float | None:
    """Arithmetic mean of the present values; None when there is none."""
    kept = present(values)
    return sum(kept) / len(kept) if kept else None


def sample_std(values: Sequence[float | None]) -> float | None:
    """Standard deviation with n - 1 in the denominator; None for fewer than two values."""
    kept = present(values)
    if len(kept) < 2:
        return None
    centre = sum(kept) / len(kept)
    return math.sqrt(sum((v - centre) ** 2 for v in kept) / (len(kept) - 1))


def t_quantile(probability: float, dof: int) -> float:
    """Quantile of Student's t distribution with `dof` degrees of freedom (t_{0.975, 2} = 4.303)."""
    if dof < 1:
        raise ValueError(f"Student's t needs at least one degree of freedom, got {dof}")
    return float(_scipy_stats.t.ppf(probability, dof))


def confidence_interval(
    values: Sequence[float | None], level: float = 0.95
) -> tuple[float, float] | None:
    """Two-sided Student-t interval for the mean, mean +- t_{(1+level)/2, n-1} s / sqrt(n);
    None for fewer than two values."""
    kept = present(values)
    if len(kept) < 2:
        return None
    centre, spread = mean(kept), sample_std(kept)
    half = t_quantile(0.5 + level / 2.0, len(kept) - 1) * spread / math.sqrt(len(kept))
    return centre - half, centre + half


@dataclass(frozen=True)
class Summary:
    """n present values, their mean, sample std and 95 % interval (None where undefined)."""

    n: int
    mean: float | None
    std: float | None
    ci95: tuple[float, float] | None


def summarize(values: Sequence[float | None], level: float = 0.95) -> Summary:
    kept = present(values)
    return Summary(len(kept), mean(kept), sample_std(kept), confidence_interval(kept, level))


@dataclass(frozen=True)
class PairedDifference:
    """Differences a_r - b_r over the replicates r where both are present: their summary and in
    how many of them a is better (higher_is_better says which direction is better)."""

    differences: list[float]
    summary: Summary
    a_better: int


def paired_difference(
    a: Sequence[float | None],
    b: Sequence[float | None],
    higher_is_better: bool = True,
    level: float = 0.95,
) -> PairedDifference:
    """a_r - b_r per replicate r (pairs with a None are left out)."""
    if len(a) != len(b):
        raise ValueError(f"paired values need equal lengths, got {len(a)} and {len(b)}")
    differences = [
        float(x) - float(y) for x, y in zip(a, b, strict=True) if x is not None and y is not None
    ]
    better = sum(1 for d in differences if (d > 0 if higher_is_better else d < 0))
    return PairedDifference(differences, summarize(differences, level), better)
