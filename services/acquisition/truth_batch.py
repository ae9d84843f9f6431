"""Truth samples gathered into one message per `truth_batch` samples (common/messages/truth.py)."""

from __future__ import annotations

import msgspec

from common.messages import ArmTruth, HandTruth

TruthMessage = ArmTruth | HandTruth


class TruthBatcher:
    """Per stream: hold samples until `size` have come, then give one message that carries the
    newest in its own fields and the rest in `earlier`. Size 1 passes every sample through."""

    def __init__(self, size: int) -> None:
        if size < 1:
            raise ValueError(f"truth_batch must be at least 1, got {size}")
        self.size = size
        self._pending: dict[str, list[TruthMessage]] = {}

    def add(self, stream: str, msg: TruthMessage) -> TruthMessage | None:
        """The batched message once this stream's batch is full, else None (held)."""
        if self.size == 1:
            return msg
        pending = self._pending.setdefault(stream, [])
        pending.append(msg)
        if len(pending) < self.size:
            return None
        self._pending[stream] = []
        return _join(pending)

    def flush(self) -> list[tuple[str, TruthMessage]]:
        """What is held, one message per stream (at the end of a run: nothing is lost)."""
        out = [(stream, _join(held)) for stream, held in self._pending.items() if held]
        self._pending.clear()
        return out


def _join(samples: list[TruthMessage]) -> TruthMessage:
    newest = samples[-1]
    return msgspec.structs.replace(newest, earlier=[m.sample() for m in samples[:-1]])
