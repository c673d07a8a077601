"""Counterbalancing (Williams design, Latin square) and the session's trial schedule.

A Williams design (Williams 1949) orders n conditions so that across its rows each condition stands in each position
equally often AND follows each other condition equally often (first-order carry-over balanced): n rows for even n,
2n (the rows and their mirror images) for odd n. A complete set of participants is a multiple of that row count.
"""

from __future__ import annotations

import re
import zlib
from dataclasses import dataclass

import numpy as np

from origami_haptics.errors import StudyFileError

__all__ = ["williams", "latin_square", "orders", "participant_index", "Trial", "schedule", "trial_rng", "participant_z"]


def latin_square(n: int) -> list[list[int]]:
    """Cyclic Latin square: row r is (r, r+1, …) mod n; each condition once in each position.

    Parameters
    ----------
    n : int
        Number of conditions.

    Returns
    -------
    list of list of int
        ``n`` rows, each an order of the condition indices 0 … n−1.
    """
    return [[(r + i) % n for i in range(n)] for r in range(n)]


def williams(n: int) -> list[list[int]]:
    """Williams design of ``n`` conditions (module docstring): ``n`` rows (even ``n``) or ``2n`` (odd ``n``).

    The first row is 0, 1, n−1, 2, n−2, …; row r adds r mod n to it; for odd n the mirrored rows follow.

    Parameters
    ----------
    n : int
        Number of conditions (≥ 1).

    Returns
    -------
    list of list of int
        The rows, each an order of the condition indices 0 … n−1.

    Raises
    ------
    StudyFileError
        ``n`` < 1.
    """
    if n < 1:
        raise StudyFileError(f"a Williams design needs at least one condition, got {n}")
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2:
        rows += [row[::-1] for row in rows]
    return rows


def orders(n: int, counterbalance: str) -> list[list[int]]:
    """The condition orders of a complete set of participants for the study file's ``design.counterbalance``.

    Parameters
    ----------
    n : int
        Number of conditions.
    counterbalance : {"williams", "latin", "none"}
        :func:`williams`, :func:`latin_square`, or the one order of the study file ("none").

    Returns
    -------
    list of list of int
        Orders of the condition indices; participant k gets row k mod their count.
    """
    if counterbalance == "williams":
        return williams(n)
    if counterbalance == "latin":
        return latin_square(n)
    return [list(range(n))]


def participant_index(code: str) -> int:
    """Zero-based participant number from a code's last digits (``P01`` → 0, ``sim:7`` → 6).

    Parameters
    ----------
    code : str

    Returns
    -------
    int

    Raises
    ------
    StudyFileError
        A code without a number ≥ 1 (the number picks the participant's row of the design).
    """
    m = re.search(r"(\d+)$", code)
    if m is None or int(m.group(1)) < 1:
        raise StudyFileError(f"participant code {code!r} must end in a number ≥ 1 (it picks the counterbalanced order)")
    return int(m.group(1)) - 1


@dataclass(frozen=True)
class Trial:
    """One trial of a session: 1-based number, block (1-based), condition, practice or not, trial within its
    condition's main trials (0-based; −1 for practice), and whether a break comes before it.

    Attributes
    ----------
    number, block : int
        1-based, over the session.
    condition : str
        The condition's name.
    practice : bool
    index : int
        0-based among the condition's main trials; −1 for a practice trial.
    break_before : bool
    """

    number: int
    block: int
    condition: str
    practice: bool
    index: int
    break_before: bool


def schedule(condition_names: list[str], order: list[int], trials: int, practice: int, break_every: int) -> list[Trial]:
    """Blocked schedule: per condition of ``order``, ``practice`` practice trials then ``trials`` main trials; a
    break before every ``break_every``-th main trial (counted over the session; 0: none) and never before the first.

    Parameters
    ----------
    condition_names : list of str
        The study's conditions, in the study file's order.
    order : list of int
        The participant's order of indices into ``condition_names`` (a row of :func:`orders`).
    trials, practice : int
        Main and practice trials per condition.
    break_every : int

    Returns
    -------
    list of Trial
        The session's trials in order, numbered from 1.
    """
    out: list[Trial] = []
    n_main = 0
    for b, ci in enumerate(order, start=1):
        name = condition_names[ci]
        for _ in range(practice):
            out.append(Trial(len(out) + 1, b, name, True, -1, False))
        for k in range(trials):
            brk = bool(break_every) and n_main > 0 and n_main % break_every == 0
            out.append(Trial(len(out) + 1, b, name, False, k, brk))
            n_main += 1
    return out


def trial_rng(seed: int, participant: str, session: int, number: int) -> np.random.Generator:
    """The random stream of one trial, from the study's seed, participant, session and trial number alone, so a
    resumed session draws exactly what an uninterrupted one would.

    Parameters
    ----------
    seed : int
        The study's seed.
    participant : str
        The participant's code.
    session, number : int
        Session and 1-based trial number.

    Returns
    -------
    numpy.random.Generator
    """
    key = zlib.crc32(f"{participant}/{session}".encode())
    return np.random.default_rng([int(seed), key, int(session), int(number)])


def participant_z(seed: int, index: int) -> float:
    """The standard-normal draw that makes simulated participant ``index`` (0-based) differ from the others (its
    threshold or its grip), from the study's seed and the index alone.

    Parameters
    ----------
    seed : int
        The study's seed.
    index : int
        0-based participant number.

    Returns
    -------
    float
    """
    return float(np.random.default_rng([int(seed), 7919, int(index)]).standard_normal())
