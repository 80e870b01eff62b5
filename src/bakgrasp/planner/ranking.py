"""The paper's choice of grasps from the CNN's scores (Sec. 4.3–4.4), for any set of scored candidates.

* the pool: candidates kept by the checks on the reconstruction with ζ̂ > 0.5 — or, when fewer than
  ``min_candidates`` pass, the ``min_candidates`` with the highest ζ̂ (when no candidate passes the pad
  check, those clear of the table);
* top-k: the pool's k highest ξ̂2 (ties by index) that the robot accepts — or, by ``zeta_xi2``
  (:func:`product_top`), the checked candidates' k highest ζ̂ · ξ̂2, which keeps the task in the order
  when many candidates pass ζ̂ > 0.5;
* BO's first trials: the pool's top candidate by ξ̂1, ξ̂2, ξ̂3 (cycling), each distinct from the earlier ones.
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

Accept = Optional[Callable[[int], bool]]


def candidate_set(keep: np.ndarray, clear: np.ndarray, zeta: np.ndarray, min_candidates: int) -> np.ndarray:
    """Indices of the pool (module docstring)."""
    kept = np.nonzero(keep)[0]
    if len(kept) == 0:
        kept = np.nonzero(clear)[0]
    if len(kept) == 0:
        return kept
    good = kept[zeta[kept] > 0.5]
    if len(good) >= min(min_candidates, len(kept)):
        return good
    return kept[np.argsort(-zeta[kept], kind="stable")[:min_candidates]]


def checked(keep: np.ndarray, clear: np.ndarray) -> np.ndarray:
    """The candidates that pass the checks (those clear of the table when none does)."""
    kept = np.nonzero(keep)[0]
    return kept if len(kept) else np.nonzero(clear)[0]


def product_top(xi: np.ndarray, zeta: np.ndarray, cand: np.ndarray, k: int, accept: Accept = None) -> np.ndarray:
    """The ``k`` of ``cand`` with the highest ζ̂ · ξ̂2 (ties by index), as :func:`first_choices` (accepted
    ones, topped up with the best rejected)."""
    return first_choices((np.asarray(zeta) * np.asarray(xi)[:, 1])[:, None], cand, k, accept, 0)


def top_k(xi: np.ndarray, cand: np.ndarray, k: int, score: int = 1, accept: Accept = None) -> np.ndarray:
    """The ``k`` candidates of ``cand`` with the highest ξ̂_{score+1} (ties by index) for which ``accept(i)``
    holds (all when None); ``accept`` is called in rank order only until ``k`` are found."""
    order = cand[np.argsort(-xi[cand, score], kind="stable")]
    if accept is None:
        return order[:k]
    out = []
    for i in order:
        if len(out) == k:
            break
        if accept(int(i)):
            out.append(int(i))
    return np.asarray(out, dtype=np.int64)


def first_choices(xi: np.ndarray, cand: np.ndarray, k: int, accept: Accept = None, score: int = 1) -> np.ndarray:
    """The top ``k`` by ξ̂_{score+1}, accepted ones only when ``accept`` is given; when fewer than ``k`` are
    accepted the best rejected ones fill the list (a robot scores them No plan)."""
    if accept is None:
        return top_k(xi, cand, k, score)
    good = top_k(xi, cand, k, score, accept)
    if len(good) < k:
        rest = [i for i in top_k(xi, cand, len(cand), score) if i not in set(good.tolist())]
        good = np.concatenate([good, np.asarray(rest[: k - len(good)], dtype=np.int64)])
    return good


def initial_choices(xi: np.ndarray, cand: np.ndarray, n: int, accept: Accept = None) -> list[int]:
    """BO's first ``n`` trials: the top candidate by ξ̂1, ξ̂2, ξ̂3 (cycling), each distinct from the earlier
    picks — where one grasp tops two of the scores, the next-best of the later score is taken (a repeated
    trial tells the GP nothing).  Repeats only when ``cand`` has fewer than ``n`` candidates."""
    out: list[int] = []
    for j in range(n):
        ranked = first_choices(xi, cand, min(len(cand), n), accept, j % 3)
        out.append(next((int(i) for i in ranked if int(i) not in out), int(ranked[0])))
    return out
