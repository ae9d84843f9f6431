"""The router's audit log: access-control denials and failed logins, rate-limited.

zenoh reports a denial only in its own `trace` log of the access-control interceptor, where every
allowed message is logged too, and a failed login only at `debug` (zenoh 1.x). So `myolink router
--audit` turns those two targets on, points zenoh's log (written to our process's stdout) into a
pipe, and a thread keeps only what an operator needs: each kind of denial (who, what, on which
key) logged the first time at WARNING, and how many more of it every `period_s`; each failed
login likewise. Anything else written to stdout goes on to the real one. The cost is zenoh formatting one trace line per
routed message (docs/deployment.md has the figure), so it is opt-in.
"""

from __future__ import annotations

import collections
import logging
import os
import re
import threading

import zenoh

ZENOH_LOG_FILTER = "zenoh::net::routing::interceptor::access_control=trace,zenoh_transport::unicast::establishment::accept=debug"
ANSI = re.compile(r"\x1b\[[0-9;]*m")
DENIED = re.compile(r" is unauthorized to (?P<action>\w+) \((?P<flow>\w+)\) on (?P<key>\S+)")
USER = re.compile(r"Username\((?P<user>[^)]*)\)")
FAILED_LOGIN = re.compile(r"UsrPwd extension.*?(?P<why>Invalid \w+|Unknown \w+|[Uu]nauthorized \w+)")

log = logging.getLogger("myolink.router.audit")


class RouterAudit:
    """Rate-limited reports of what zenoh's log says was refused (see the module doc)."""

    def __init__(self, period_s: float = 10.0) -> None:
        self.period_s = period_s
        self.counts: collections.Counter[str] = collections.Counter()  # every refusal seen, by kind
        self._pending: collections.Counter[str] = collections.Counter()  # since the last report
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self) -> None:
        """Before zenoh.open: our stdout becomes a pipe this object reads (Python's logging
        writes to stderr, untouched)."""
        import sys

        sys.stdout.flush()
        real = os.dup(1)
        read_fd, write_fd = os.pipe()
        os.dup2(write_fd, 1)
        os.close(write_fd)
        self._real = os.fdopen(real, "w", buffering=1)
        sys.stdout = self._real
        os.environ["RUST_LOG"] = ZENOH_LOG_FILTER
        zenoh.init_log_from_env_or(ZENOH_LOG_FILTER)
        self._threads = [threading.Thread(target=self._read, args=(read_fd,), daemon=True, name="audit-read"),
                         threading.Thread(target=self._report, daemon=True, name="audit-report")]  # fmt: skip
        for t in self._threads:
            t.start()

    def stop(self) -> None:
        self._stop.set()
        self._flush()

    def line(self, text: str) -> None:
        """One line of zenoh's log: a refusal is counted (and reported the first time), an
        allowed message's trace is dropped, anything else goes on to the real stdout."""
        plain = ANSI.sub("", text).rstrip("\n")
        denied = DENIED.search(plain)
        if denied:
            user = USER.search(plain)
            kind = (f"ACL denied {user.group('user') if user else 'an unnamed client'} "
                    f"{denied['action']} ({denied['flow']}) on {denied['key']}")  # fmt: skip
        elif " is authorized to " in plain or "Msg intercepted" in plain:
            return
        elif failed := FAILED_LOGIN.search(plain):
            kind = f"failed login: {failed['why']}"
        else:
            if "TRACE" not in plain and "DEBUG" not in plain:
                self._real.write(text if text.endswith("\n") else text + "\n")
            return
        with self._lock:
            first = kind not in self.counts
            self.counts[kind] += 1
            if not first:
                self._pending[kind] += 1
        if first:
            log.warning("%s", kind)

    def _read(self, fd: int) -> None:
        with os.fdopen(fd, "r", errors="replace") as pipe:
            for text in pipe:
                self.line(text)

    def _report(self) -> None:
        while not self._stop.wait(self.period_s):
            self._flush()

    def _flush(self) -> None:
        with self._lock:
            pending, self._pending = self._pending, collections.Counter()
        for kind, n in pending.items():
            log.warning("%s: %d more in the last %.0f s", kind, n, self.period_s)
