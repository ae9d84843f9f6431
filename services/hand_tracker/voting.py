"""Majority voting over the last few classifier decisions (ties go to the newest).

`changing_n`: while the onset rule says the sEMG pattern is changing (onset.py: the decision read
the fast window), the vote counts only the newest `changing_n` decisions, so a change passes the
vote sooner while steady holding keeps the full vote against flicker.
"""

from __future__ import annotations

from collections import Counter, deque
from itertools import islice


class MajorityVote:
    def __init__(self, n: int = 5, changing_n: int | None = None) -> None:
        self._last: deque[str] = deque(maxlen=max(1, n))
        self.changing_n = (
            self._last.maxlen if changing_n is None else max(1, min(changing_n, self._last.maxlen))
        )

    def __call__(self, decision: str, changing: bool = False) -> str:
        self._last.append(decision)
        n = self.changing_n if changing else len(self._last)
        newest = list(islice(reversed(self._last), n))  # newest first
        counts = Counter(newest)
        top = max(counts.values())
        return next(d for d in newest if counts[d] == top)
