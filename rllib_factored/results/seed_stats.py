"""Statistics over seeds that hold with few of them (Agarwal et al. 2021, "Deep RL at the edge of the statistical
precipice"; what rliable computes), from scipy's maintained estimators rather than hand-written ones:

- the interquartile mean (IQM): the mean of the middle half of the runs, ``scipy.stats.trim_mean(x, 0.25)``;
- its 95% interval by the stratified bootstrap: each task's runs resampled on their own,
  ``scipy.stats.bootstrap`` given one sample per task (``paired=False``), ``method="percentile"``;
- the probability of improvement P(X > Y): per task, the chance that a run of X beats a run of Y (ties count a
  half: the Mann-Whitney U statistic over the pairs, ``scipy.stats.mannwhitneyu``), averaged over the tasks.

rliable itself does not install beside pandas 3 (its ``arch<8`` pin fails to import), which is why these come from
scipy; on the same scores they give rliable's IQM and probability of improvement, and its interval to the
bootstrap's resampling noise.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy import stats

#: resamples of the bootstrap, and the seed that makes its interval repeatable
RESAMPLES, SEED = 2000, 0


def iqm(scores) -> float:
    """The interquartile mean of the runs' scores."""
    return float(stats.trim_mean(np.asarray(scores, float), 0.25))


def iqm_interval(tasks: Sequence, confidence: float = 0.95, seed: int = SEED) -> tuple[float, float, float]:
    """``(IQM, low, high)`` over the runs of every task pooled, the interval by the stratified bootstrap (each
    task's runs resampled on their own). ``tasks`` holds one array of run scores per task; scores of different tasks
    pool only where they share a scale (normalised ones)."""
    samples = [np.asarray(t, float) for t in tasks]
    if not samples or any(len(s) == 0 for s in samples):
        raise ValueError("iqm_interval needs at least one run in every task")
    point = iqm(np.concatenate(samples))
    if sum(len(s) for s in samples) < 2 or all(len(s) < 2 for s in samples):
        return point, point, point  # one run: no spread to resample
    def pooled_iqm(*resampled, axis=-1):  # vectorized: every resample of every task at once, the same draws
        return stats.trim_mean(np.concatenate(resampled, axis=axis), 0.25, axis=axis)

    result = stats.bootstrap(samples, pooled_iqm, vectorized=True,
                             paired=False, confidence_level=confidence, n_resamples=RESAMPLES, method="percentile",
                             rng=np.random.default_rng(seed))
    return point, float(result.confidence_interval.low), float(result.confidence_interval.high)


def probability_of_improvement(x_tasks: Sequence, y_tasks: Sequence) -> float:
    """P(X > Y): per task, the fraction of (run of X, run of Y) pairs where X's score is higher (a tie a half),
    averaged over the tasks."""
    if len(x_tasks) != len(y_tasks) or not len(x_tasks):
        raise ValueError("probability_of_improvement needs the same tasks, at least one, for both")
    per_task = []
    for x, y in zip(x_tasks, y_tasks):
        x, y = np.asarray(x, float), np.asarray(y, float)
        per_task.append(stats.mannwhitneyu(x, y).statistic / (len(x) * len(y)))
    return float(np.mean(per_task))
