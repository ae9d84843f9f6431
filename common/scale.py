"""`myolink study scale`: how many rigs one zenoh router carries, and what each more costs.

Per rig count N: a fresh router (`myolink router`, plain TCP on loopback; with `--secure` TLS,
passwords, client certificates and the per-rig ACL) and N rigs, each its own
`myolink up` on its own `myolink/<rig>/` prefix with the synthetic acquisition, both trackers and
the actuator stand-in (services/actuator_stub: the robot's latency stamps, no MuJoCo), every
service a zenoh client of the router, so every message of every rig passes through it. Once each
rig's stand-in applies both kinds of command, a window of `window_s` is measured: both paths'
latency (command applied − oldest sensor stamp behind it, pooled over the rigs), the messages the
rigs' services published and received per second, the router's CPU and the whole study's (% of
one core, from /proc over the window), and holes in the sequence numbers the stand-ins saw.
The sweep stops at the first rig count that saturates (`saturation`: which rule, is in the row).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from common import streams
from common.errors import UserError
from common.latency import IMU_TO_JOINT, SEMG_TO_FINGER
from common.supervisor import cpu_seconds, die_with_parent, free_loopback_port

REPO = Path(__file__).resolve().parent.parent
PATHS = (SEMG_TO_FINGER, IMU_TO_JOINT)
RIG_SERVICES = ("actuator_stub", "arm_tracker", "hand_tracker", "acquisition")  # start order: consumers first
STUB = "actuator_stub"
COMMANDS = (streams.HAND_INTENT.name, streams.JOINT_TARGET.name)  # what the stand-in receives


@dataclass(frozen=True)
class Limits:
    """When a rig count counts as saturated (any one rule is enough)."""

    # lost / (received + lost): holes in the numbers of the intents and joint targets
    max_loss_frac: float = 0.01
    # either path's pooled p99: the robot's joint-target watchdog (robot.max_target_age_ms), past
    # which a command is too old to apply and the arm holds
    max_p99_ms: float = 100.0
    # either path's pooled p50: queues building up (10× the 2 ms sEMG → finger goal of issue 21)
    max_p50_ms: float = 20.0
    max_cpu_frac: float = 0.9  # the study's processes together, of all this machine's cores


def parse_rig_counts(text: str) -> list[int]:
    try:
        rigs = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        rigs = []
    if not rigs or any(n < 1 for n in rigs) or rigs != sorted(set(rigs)):
        raise UserError(f"--rigs {text!r} must be increasing whole numbers ≥ 1, e.g. 1,2,4,8,16")
    return rigs


def saturation(row: dict[str, Any], limits: Limits, cores: int) -> list[str]:
    """The rules this row breaks, each as one line; empty when the router still keeps up."""
    reasons = []
    if row["flowing"] < row["rigs"]:
        reasons.append(f"only {row['flowing']} of {row['rigs']} rigs reached steady flow")
    if row["lost"]["fraction"] > limits.max_loss_frac:
        reasons.append(f"loss {100 * row['lost']['fraction']:.2f} % > {100 * limits.max_loss_frac:.2f} %")
    for path in PATHS:
        st = row["latency_ms"].get(path, {})
        if not st.get("n"):
            reasons.append(f"{path}: no samples")
            continue
        for key, bound in (("p50", limits.max_p50_ms), ("p99", limits.max_p99_ms)):
            if st[key] > bound:
                reasons.append(f"{path} {key} {st[key]:.1f} ms > {bound:.0f} ms")
    cap = limits.max_cpu_frac * cores * 100.0
    if row["cpu_pct"]["total"] >= cap:
        reasons.append(f"CPU {row['cpu_pct']['total']:.0f} % ≥ {cap:.0f} % ({cores} cores)")
    return reasons


def make_row(rigs: int, windows: list[dict[str, Any]], cpu_pct: dict[str, float]) -> dict[str, Any]:
    """One rig count's figures from each flowing rig's window (the differences of two snapshots:
    `dt_s`, `samples_ms` per path, `streams` {name: {received, lost}}, `published`, `received`)."""
    from common.stats import summary

    latency = {p: summary([x for w in windows for x in w["samples_ms"].get(p, [])]) for p in PATHS}
    by_stream: dict[str, dict[str, int]] = {}
    for w in windows:
        for name, st in w["streams"].items():
            acc = by_stream.setdefault(name, {"received": 0, "lost": 0})
            acc["received"] += st["received"]
            acc["lost"] += st["lost"]
    # loss: holes in the commands' own numbers (sent by a tracker, never reached the stand-in).
    # A hole in a sensor stream behind them is no loss: the hand tracker sends intents on change
    # (send-on-delta), the arm tracker skips an IMU tick whose four samples are out of sync
    carried = [st for n, st in by_stream.items() if n in COMMANDS]
    received = sum(st["received"] for st in carried)
    lost = sum(st["lost"] for st in carried)
    imu = [st for n, st in by_stream.items() if streams.IMU.matches(n) or streams.IMU_FRAME.matches(n)]
    ticks = max(imu, key=lambda st: st["lost"], default={"received": 0, "lost": 0})
    return {
        "rigs": rigs,
        "flowing": len(windows),
        "window_s": round(sum(w["dt_s"] for w in windows) / max(len(windows), 1), 2),
        "latency_ms": latency,
        "msgs_per_s": {
            "published": round(sum(w["published"] / w["dt_s"] for w in windows)),
            "received": round(sum(w["received"] / w["dt_s"] for w in windows)),
        },
        "cpu_pct": cpu_pct,
        # the synthetic sources' samples dropped to keep real time when starved of CPU (not sent)
        "source_samples_skipped_per_s": round(sum(w["skipped"] / w["dt_s"] for w in windows)),
        "lost": {
            "messages": lost,
            "fraction": round(lost / max(received + lost, 1), 6),
            "by_stream": by_stream,
        },
        "imu_ticks_without_target": {
            "ticks": ticks["lost"],
            "fraction": round(ticks["lost"] / max(ticks["received"] + ticks["lost"], 1), 6),
        },
    }


def window_of(before: dict[str, Any], after: dict[str, Any]) -> dict[str, Any]:
    """What one rig did between two snapshots; the samples are those the second query returned
    (the first one emptied the stand-in's buffer)."""
    per_stream = {
        name: {k: st[k] - before["streams"].get(name, {}).get(k, 0) for k in ("received", "lost")}
        for name, st in after["streams"].items()
    }
    return {"dt_s": (after["t_ns"] - before["t_ns"]) / 1e9, "samples_ms": after["samples_ms"], "streams": per_stream,
            "published": after["published"] - before["published"],
            "received": after["received"] - before["received"],
            "skipped": after["skipped"] - before["skipped"]}  # fmt: skip


# -- processes -------------------------------------------------------------------------------------
def _descendants(roots: list[int]) -> list[int]:
    """`roots` and every process below them (from /proc's parent links)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rpartition(")")[2].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], list(roots)
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo.extend(children.get(pid, []))
    return out


def _cpu_by_pid(pids: list[int]) -> dict[int, float]:
    return {pid: s for pid in pids if (s := cpu_seconds(pid)) is not None}


def _machine_jiffies() -> tuple[int, int]:
    """(busy, all) CPU time of the whole machine so far (/proc/stat), every core together."""
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0)  # idle + iowait
    return sum(fields) - idle, sum(fields)


def _spent(before: dict[int, float], after: dict[int, float]) -> float:
    return sum(s - before[pid] for pid, s in after.items() if pid in before)


class _Step:
    """One rig count: the router, the rigs' supervisors, and one study session per rig."""

    def __init__(self, rigs: int, out: Path, extra: list[str], secure: bool = False) -> None:
        self.rigs = rigs
        self.out = out / f"rigs-{rigs}"
        self.out.mkdir(parents=True, exist_ok=True)
        self.secure = secure
        scheme = "tls" if secure else "tcp"
        self.endpoint = f"{scheme}/127.0.0.1:{free_loopback_port()}"
        self.credentials = self.out / "credentials"
        self.extra = extra
        if secure:  # one secured router for all the rigs: each rig's services are users of their own
            from common.security import init_credentials

            init_credentials(self.credentials, ["127.0.0.1"], users=[*RIG_SERVICES, "supervisor", "ctl"],
                             days=1, rigs=[self.rig_name(i) for i in range(rigs)])  # fmt: skip
            self.extra = [*extra, "--set", f"bus.credentials_dir={json.dumps(str(self.credentials))}"]
        self.router: subprocess.Popen | None = None
        self.ups: dict[str, subprocess.Popen] = {}
        self.buses: dict[str, Any] = {}
        self.applied: dict[str, set[str]] = {}  # per rig, the paths its stand-in has applied

    def rig_name(self, i: int) -> str:
        return f"scale{i:02d}"

    def _study_bus(self, rig: str) -> Any:
        """The study's own session on `rig`: it asks the stand-in and every service (as `ctl`
        there when the router is secured)."""
        from common.bus import Bus, BusConfig
        from common.security import rig_user

        secured = (
            {"credentials_dir": str(self.credentials), "user": rig_user("ctl", rig)} if self.secure else {}
        )
        return Bus(
            BusConfig(mode="client", connect=[self.endpoint], listen=[], **secured),
            rig=rig,
            service="scale_study",
        )

    def start_router(self, timeout_s: float = 20.0) -> None:
        argv = [sys.executable, "-m", "common.cli", "router", "--listen", self.endpoint]
        if self.secure:
            argv += ["--credentials", str(self.credentials),
                     "--rig", ",".join(self.rig_name(i) for i in range(self.rigs))]  # fmt: skip
        log = open(self.out / "router.log", "wb")  # noqa: SIM115  (the child keeps it)
        self.router = subprocess.Popen(argv, cwd=REPO, stdout=log, stderr=subprocess.STDOUT,
                                       preexec_fn=die_with_parent)  # fmt: skip
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.buses[self.rig_name(0)] = self._study_bus(self.rig_name(0))
                return
            except ConnectionError:
                if time.monotonic() > deadline or self.router.poll() is not None:
                    raise UserError(f"the router did not start: see {self.out / 'router.log'}") from None
                time.sleep(0.2)

    def start_rig(self, i: int, max_s: float) -> None:
        rig = self.rig_name(i)
        argv = [sys.executable, "-m", "common.cli", "up", "--json", "--no-progress", "--no-floor",
                "--duration", str(max_s), "--rig", rig, "--services", ",".join(RIG_SERVICES),
                "--mode", "client", "--connect", self.endpoint, "--set", 'up.topology="configured"',
                "--set", f"up.run_dir={json.dumps(str(self.out / rig))}", *self.extra]  # fmt: skip
        with open(self.out / f"{rig}.stderr", "wb") as err:
            self.ups[rig] = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.PIPE, stderr=err,
                                             preexec_fn=die_with_parent)  # fmt: skip
        if rig not in self.buses:
            self.buses[rig] = self._study_bus(rig)

    def flowing(self, rig: str) -> bool:
        """Whether this rig's stand-in has applied both kinds of command (at least once each)."""
        answers = self.buses[rig].ask(STUB, "latency", timeout_s=2.0)
        samples = answers[0].get("samples_ms", {}) if answers else {}
        seen = self.applied.setdefault(rig, set())
        seen |= {p for p in PATHS if samples.get(p)}
        return len(seen) == len(PATHS)

    def snapshot(self, rig: str) -> dict[str, Any] | None:
        bus = self.buses[rig]
        stub = bus.ask(STUB, "latency", timeout_s=3.0)
        # each by name: a secured router's rules refuse a wildcard query (wider than any rule)
        statuses = [
            a for name in RIG_SERVICES for a in bus.ask(name, "status", timeout_s=3.0) if "counters" in a
        ]
        if not stub or "samples_ms" not in stub[0]:
            return None
        return {"t_ns": time.monotonic_ns(), "samples_ms": stub[0]["samples_ms"], "streams": stub[0]["streams"],
                "published": sum(s["counters"].get("published", 0) for s in statuses),
                "received": sum(s["counters"].get("received", 0) for s in statuses),
                "skipped": sum(s["counters"].get("samples_skipped", 0) for s in statuses)}  # fmt: skip

    def pids(self) -> list[int]:
        roots = [p.pid for p in self.ups.values() if p.poll() is None]
        return _descendants(roots)

    def stop(self) -> dict[str, Any]:
        """SIGTERM every rig's supervisor (each stops its services), then the router; each
        supervisor's own summary (restarts, per-service CPU) comes back."""
        for bus in self.buses.values():
            with contextlib.suppress(Exception):
                bus.close()
        for proc in self.ups.values():
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGTERM)
        summaries = {}
        for rig, proc in self.ups.items():
            try:
                stdout, _ = proc.communicate(timeout=60)
                summaries[rig] = json.loads(stdout) if stdout.strip() else {}
            except (subprocess.TimeoutExpired, ValueError):
                proc.kill()
                proc.communicate()
                summaries[rig] = {}
        if self.router is not None:
            self.router.terminate()
            try:
                self.router.wait(10)
            except subprocess.TimeoutExpired:
                self.router.kill()
                self.router.wait()
        return summaries


def run_step(rigs: int, window_s: float, out: Path, extra: list[str], settle_s: float = 2.0,
             start_timeout_s: float | None = None, models_ready: bool = False,
             say=lambda _text: None, secure: bool = False) -> dict[str, Any]:  # fmt: skip
    """One rig count, from nothing running to nothing running."""
    start_timeout_s = start_timeout_s if start_timeout_s is not None else 30.0 + 6.0 * rigs
    max_s = start_timeout_s + settle_s + window_s + 60.0  # the supervisors' own end, should we die
    step = _Step(rigs, out, extra, secure=secure)
    started = time.monotonic()
    try:
        say("router")
        step.start_router()
        step.start_rig(0, max_s)
        deadline = time.monotonic() + start_timeout_s
        flowing: set[str] = set()
        # without models the first rig's hand tracker trains them alone, and the others then
        # load them instead of training side by side
        while not models_ready and time.monotonic() < deadline and not flowing:
            flowing |= {r for r in list(step.ups)[:1] if step.flowing(r)}
            time.sleep(0.5)
        for i in range(1, rigs):
            step.start_rig(i, max_s)
        while time.monotonic() < deadline and len(flowing) < rigs:
            say(f"{len(flowing)}/{rigs} rigs flowing")
            flowing |= {r for r in step.ups if r not in flowing and step.flowing(r)}
            time.sleep(0.5)
        flow_after_s = time.monotonic() - started
        say(f"{len(flowing)}/{rigs} rigs flowing, settling")
        time.sleep(settle_s)
        order = [r for r in step.ups if r in flowing]
        pids = [step.router.pid, *step.pids()]
        cpu0, machine0, own0 = _cpu_by_pid(pids), _machine_jiffies(), os.times()
        t0 = time.monotonic()
        before = {r: step.snapshot(r) for r in order}
        say(f"measuring {window_s:.0f} s")
        time.sleep(window_s)
        after = {r: step.snapshot(r) for r in order}
        wall_s = time.monotonic() - t0
        cpu1, machine1, own1 = _cpu_by_pid(pids), _machine_jiffies(), os.times()
    finally:
        say("stopping")
        summaries = step.stop()
    windows = [window_of(before[r], after[r]) for r in order if before.get(r) and after.get(r)]
    router_s = cpu1.get(step.router.pid, 0.0) - cpu0.get(step.router.pid, 0.0)
    own_s = (own1.user + own1.system) - (own0.user + own0.system)  # this process: the study's sessions
    busy, total = machine1[0] - machine0[0], machine1[1] - machine0[1]
    cores = os.cpu_count() or 1
    cpu_pct = {"router": round(100 * router_s / wall_s, 1),
               "rigs": round(100 * (_spent(cpu0, cpu1) - router_s) / wall_s, 1),
               "study": round(100 * own_s / wall_s, 1),
               "machine": round(100 * cores * busy / max(total, 1), 1)}  # fmt: skip
    cpu_pct["total"] = round(cpu_pct["router"] + cpu_pct["rigs"] + cpu_pct["study"], 1)
    row = make_row(rigs, windows, cpu_pct)
    row["restarts"] = sum(
        s.get("restarts", 0) for summ in summaries.values() for s in summ.get("services", {}).values()
    )
    row["service_cpu_pct"] = _service_cpu(summaries)
    row["flow_after_s"] = round(
        flow_after_s, 1
    )  # from the router's start to every rig flowing (or giving up)
    row["step_s"] = round(time.monotonic() - started, 1)
    return row


def _service_cpu(summaries: dict[str, dict]) -> dict[str, float]:
    """Per service, its mean over the rigs of `up`'s own cpu_pct (a whole run, start-up included)."""
    per: dict[str, list[float]] = {}
    for summ in summaries.values():
        for name, s in summ.get("services", {}).items():
            if s.get("cpu_pct") is not None:
                per.setdefault(name, []).append(s["cpu_pct"])
    return {name: round(sum(v) / len(v), 1) for name, v in sorted(per.items())}


def models_exist(extra: list[str]) -> bool:
    """Whether the rigs' hand trackers will find their models (the config and --set in `extra`)."""
    from common.config import DEFAULT_SYSTEM_CONFIG, load_tree

    config = extra[extra.index("--config") + 1] if "--config" in extra else DEFAULT_SYSTEM_CONFIG
    sets = [extra[i + 1] for i, arg in enumerate(extra[:-1]) if arg == "--set"]
    tracker = load_tree(config, sets).get("hand_tracker", {})
    files = [tracker.get("gesture_model"), tracker.get("force_model")]
    return all(f and (REPO / f).exists() for f in files)  # relative to the rigs' working folder


def run_scale(rigs: list[int], window_s: float, out: Path, extra: list[str], limits: Limits,
              progress: bool = True, settle_s: float = 2.0, start_timeout_s: float | None = None,
              secure: bool = False) -> dict[str, Any]:  # fmt: skip
    """Every rig count in turn until one saturates; writes scale.json, scale.md, scale.png.
    `secure`: the router with TLS, passwords, client certificates and per-rig ACL (its users
    made for each rig count in the step's folder)."""
    from tqdm import tqdm

    if window_s <= 0:
        raise UserError("--window must be > 0 seconds")
    out.mkdir(parents=True, exist_ok=True)
    cores = os.cpu_count() or 1
    load = os.getloadavg()
    rows: list[dict[str, Any]] = []
    stopped_by: dict[str, Any] | None = None
    started = time.monotonic()
    with tqdm(total=len(rigs), desc="study scale", unit="step", disable=not progress) as bar:
        for n in rigs:
            bar.set_postfix_str(f"{n} rigs")
            row = run_step(n, window_s, out, extra, settle_s=settle_s, models_ready=models_exist(extra),
                           start_timeout_s=start_timeout_s, secure=secure,
                           say=lambda text, n=n: bar.set_postfix_str(f"{n} rigs: {text}"))  # fmt: skip
            row["saturated"] = saturation(row, limits, cores)
            rows.append(row)
            bar.update()
            if row["saturated"]:
                stopped_by = {"rigs": n, "reasons": row["saturated"]}
                break
    result = {"rigs_asked": rigs, "window_s": window_s, "secure": secure, "limits": asdict(limits), "cores": cores,
              "loadavg_at_start": [round(x, 2) for x in load], "loadavg_at_end": [round(x, 2) for x in os.getloadavg()],
              "services_per_rig": list(RIG_SERVICES), "wall_s": round(time.monotonic() - started, 1),
              "rows": rows, "stopped_by": stopped_by}  # fmt: skip
    (out / "scale.json").write_text(json.dumps(result, indent=2))
    (out / "scale.md").write_text(markdown(result))
    result["plots"] = [str(plot(result, out / "scale.png"))]
    (out / "scale.json").write_text(json.dumps(result, indent=2))
    return result


# -- reporting -------------------------------------------------------------------------------------
def _ms(st: dict, key: str) -> str:
    return f"{st[key]:.1f}" if st.get("n") else "–"


def markdown(result: dict[str, Any]) -> str:
    la = result["loadavg_at_start"]
    lines = [f"# Study: rigs through one router ({result['window_s']:.0f} s window per rig count, "
             f"{result['cores']} cores, load average {la[0]:.2f} / {la[1]:.2f} / {la[2]:.2f} at start)", "",
             "| rigs | sEMG→finger p50 / p99 ms | IMU→joint p50 / p99 ms | msgs/s published / received | "
             "router CPU % | total CPU % | machine CPU % | lost | IMU ticks skipped | samples skipped /s | restarts | saturated |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in result["rows"]:
        semg, imu = (r["latency_ms"].get(p, {}) for p in PATHS)
        c, m = r["cpu_pct"], r["msgs_per_s"]
        lines.append(f"| {r['rigs']} | {_ms(semg, 'p50')} / {_ms(semg, 'p99')} | {_ms(imu, 'p50')} / {_ms(imu, 'p99')} | "
                     f"{m['published']} / {m['received']} | {c['router']:.0f} | {c['total']:.0f} | {c['machine']:.0f} | "
                     f"{r['lost']['messages']} ({100 * r['lost']['fraction']:.2f} %) | "
                     f"{100 * r['imu_ticks_without_target']['fraction']:.1f} % | {r['source_samples_skipped_per_s']} | {r['restarts']} | "
                     f"{'; '.join(r['saturated']) or 'no'} |")  # fmt: skip
    stop = result.get("stopped_by")
    lines += ["", f"Stopped at {stop['rigs']} rigs: {'; '.join(stop['reasons'])}." if stop
              else "No rig count saturated: the sweep ran out of rig counts."]  # fmt: skip
    return "\n".join(lines) + "\n"


def plot(result: dict[str, Any], path: Path) -> Path:
    from common.plots import figure, save

    rows = result["rows"]
    x = [r["rigs"] for r in rows]
    fig, axes = figure(1, 2, size=(12, 4))
    ax = axes[0][0]
    for p, colour in zip(PATHS, ("tab:blue", "tab:orange"), strict=True):
        for key, style in (("p50", "o-"), ("p99", "s--")):
            ax.plot(x, [r["latency_ms"].get(p, {}).get(key, float("nan")) for r in rows], style, color=colour,
                    label=f"{p} {key}")  # fmt: skip
    ax.axhline(result["limits"]["max_p99_ms"], color="grey", lw=0.8, ls=":", label="p99 bound")
    ax.axhline(result["limits"]["max_p50_ms"], color="grey", lw=0.8, ls="-.", label="p50 bound")
    ax.set_xscale("log", base=2)
    ax.set_xticks(x, [str(n) for n in x])
    ax.set_xlim(min(x) / 1.4, max(x) * 1.4)  # rows without samples give the log axis no limits
    if any(r["latency_ms"].get(p, {}).get("n") for r in rows for p in PATHS):  # log of nothing fails
        ax.set_yscale("log")
    ax.set_xlabel("rigs through one router")
    ax.set_ylabel("ms")
    ax.set_title("command applied − sensor stamp")
    ax.legend(fontsize=7)
    ax = axes[0][1]
    for key, style in (("router", "o-"), ("total", "s-"), ("machine", "^:")):
        ax.plot(x, [r["cpu_pct"][key] for r in rows], style, label=f"{key} CPU")
    ax.axhline(100 * result["cores"], color="grey", lw=0.8, ls=":", label=f"{result['cores']} cores")
    ax.set_xscale("log", base=2)
    ax.set_xticks(x, [str(n) for n in x])
    ax.set_xlim(min(x) / 1.4, max(x) * 1.4)  # rows without samples give the log axis no limits
    ax.set_xlabel("rigs through one router")
    ax.set_ylabel("% of one core")
    ax2 = ax.twinx()
    ax2.plot(
        x, [r["msgs_per_s"]["received"] for r in rows], "d--", color="tab:purple", label="msgs/s received"
    )
    ax2.set_ylabel("messages / s")
    lines = ax.get_legend_handles_labels(), ax2.get_legend_handles_labels()
    ax.legend(lines[0][0] + lines[1][0], lines[0][1] + lines[1][1], fontsize=7)
    ax.set_title("CPU and traffic")
    return save(fig, path)
