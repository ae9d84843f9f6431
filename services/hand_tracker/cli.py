"""The hand tracker's commands: `train gesture|force`, `eval force|gesture`, `bench hand`."""

from __future__ import annotations

import argparse
import json
import random
import time
from pathlib import Path

import numpy as np

from common import streams
from common.cli import CommandLine
from common.dataset import list_recordings, load_recording
from common.errors import UserError
from services.hand_tracker.augment import DEFAULT_AUGMENTATION, NO_AUGMENTATION, Augmentation
from services.hand_tracker.features import GESTURE_FEATURE_SETS
from services.hand_tracker.training import DECISION_WINDOW_S, DEFAULT_GESTURE_FEATURES, HIDDEN_PER_CLASS


def train_gesture(args: argparse.Namespace) -> dict:
    from services.hand_tracker.training import Session, fit_gesture, synthetic_session

    if args.data:
        recs = [load_recording(p) for p in list_recordings(args.data)]
        recs = [r for r in recs if r.label and "_test_" not in r.name]
        if not recs:
            raise UserError(f"{args.data}: no labelled training recordings")
        emg = np.concatenate([r.emg.astype(np.float64) for r in recs])
        labels = np.concatenate([[r.label] * len(r.emg) for r in recs])
        settled = np.concatenate([np.arange(len(r.emg)) >= 0.3 * r.fs for r in recs])
        session = Session(emg, recs[0].fs, labels, np.full(len(emg), np.nan), settled)
    elif args.live:
        session = live_session(args)
    else:
        session = synthetic_session(seed=args.seed, n_channels=args.channels)
    model = fit_gesture(session, window_s=args.window_ms / 1e3, hidden_per_class=args.hidden_per_class,
                        seed=args.seed, features=args.features, augmentation=_augmentation(args))  # fmt: skip
    path = model.save(args.out)
    return {
        "model": str(path),
        "classes": model.elm.classes,
        "n_channels": model.n_channels,
        "rate_hz": model.rate_hz,
    }


def live_session(args: argparse.Namespace):
    """The cued protocol against a live or replayed `sensors/emg` stream, cues on the terminal."""
    from tqdm import tqdm

    from common.bus import Bus, BusConfig
    from common.config import load_tree, section
    from services.hand_tracker.training import Session, cued_protocol

    tree = load_tree(args.config, args.set)
    cues = cued_protocol(seed=args.seed)
    blocks: list[tuple[float, np.ndarray, float]] = []
    with Bus(section(tree, "bus", BusConfig), rig=str(tree.get("rig", "default")), service="trainer") as bus:
        t0 = time.monotonic()
        bus.subscribe(streams.EMG, lambda m: blocks.append((time.monotonic() - t0, m.array(), m.rate_hz)))
        total = cues[-1].start_s + cues[-1].hold_s + 3.0
        with tqdm(total=round(total), unit="s", desc="cued session") as bar:
            while (now := time.monotonic() - t0) < total:
                cue = next((c for c in cues if c.start_s <= now < c.start_s + c.hold_s), None)
                bar.set_postfix_str(f"HOLD {cue.gesture.upper()}" if cue else "rest")
                bar.update(round(now) - bar.n)
                time.sleep(0.1)
    if not blocks:
        raise UserError("no sEMG arrived during the session: is acquisition running on this rig?")
    emg = np.concatenate([b for _, b, _ in blocks])
    t = np.concatenate([np.full(len(b), ts) for ts, b, _ in blocks])
    labels = np.array(["rest"] * len(emg), dtype=object)
    settled = np.ones(len(emg), bool)
    for c in cues:
        sel = (t >= c.start_s) & (t < c.start_s + c.hold_s)
        labels[sel] = c.gesture
        settled &= ~((t >= c.start_s) & (t < c.start_s + 0.3)) & ~(
            (t >= c.start_s + c.hold_s) & (t < c.start_s + c.hold_s + 0.3)
        )
    return Session(emg, blocks[0][2], labels.astype(str), np.full(len(emg), np.nan), settled)


def train_force(args: argparse.Namespace) -> dict:
    from services.hand_tracker.training import fit_force, synthetic_session

    if args.model == "tcn":
        from services.hand_tracker import tcn

        if not args.data:
            raise UserError("the TCN trains on recordings: --data DIR (interchange format with force)")
        recs = [r for r in (load_recording(p) for p in list_recordings(args.data)) if r.force is not None]
        model = tcn.train([tcn.tcn_inputs(r) for r in recs], epochs=args.epochs, progress=True)
        weights = tcn.export(model)
        path = tcn.save_model(Path(args.out).with_suffix(".npz"), weights, recs[0].n_channels)
        return {"model": str(path), "kind": "tcn", "timing": tcn.time_inference(weights, model)}
    session = synthetic_session(seed=args.seed, n_channels=args.channels)
    model = fit_force(session)
    path = model.save(args.out)
    return {"model": str(path), "kind": model.kind, "grasps": sorted(model.per_grasp)}


def train_chain(args: argparse.Namespace) -> dict:
    """The hand tracker's models for the chain: a power-only gesture model and a TCN trained on
    every recording outside the held-out one's group (no leakage)."""
    from services.hand_tracker import tcn
    from services.hand_tracker.chain import power_gesture, split_held_out

    recs = [load_recording(p) for p in list_recordings(args.data)]
    held, train = split_held_out(recs, args.hold_out)
    out = Path(args.out_dir)
    gesture = power_gesture(train).save(out / "gesture.json")
    model = tcn.train([tcn.tcn_inputs(r) for r in train], epochs=args.epochs, progress=True)
    force = tcn.save_model(out / "force.npz", tcn.export(model), train[0].n_channels)
    return {"gesture_model": str(gesture), "force_model": str(force), "held_out": held.name,
            "held_out_group": held.group, "held_out_fs": held.fs,
            "trained_on": sorted(r.name for r in train)}  # fmt: skip


def eval_force(args: argparse.Namespace) -> dict:
    if args.synthetic:
        from services.hand_tracker.evaluate_synthetic import evaluate_synthetic

        return evaluate_synthetic()
    from services.hand_tracker.evaluate import evaluate_force, plot_force

    random.seed(0)
    result, sample = evaluate_force(
        args.data,
        with_tcn=not args.no_tcn,
        tcn_epochs=args.tcn_epochs,
        protocol=args.protocol,
        force_offset=args.add_offset,
        resample_hz=args.resample_hz,
    )
    out = Path(args.out)
    result["plot"] = str(plot_force(sample, out.with_suffix(".png")))
    if not args.no_tcn:
        from services.hand_tracker import tcn

        recs = [r for r in (load_recording(p) for p in list_recordings(args.data)) if r.force is not None]
        model = tcn.train([tcn.tcn_inputs(r) for r in recs[:4]], epochs=1)
        result["tcn_inference"] = tcn.time_inference(tcn.export(model), model)
    return result


def eval_gesture(args: argparse.Namespace) -> dict:
    if args.synthetic:
        from services.hand_tracker.evaluate_synthetic import evaluate_synthetic

        r = evaluate_synthetic(adaptive_window=not args.fixed_window)
        return {k: r[k] for k in ("accuracy", "accuracy_note", "decision_delay_ms")}
    from services.hand_tracker.evaluate import evaluate_gesture

    return evaluate_gesture(
        args.data,
        window_s=args.window_ms / 1e3,
        train_fraction=args.train_fraction,
        features=args.features,
        hidden_per_class=args.hidden_per_class,
        adaptive_window=not args.fixed_window,
        augmentation=_augmentation(args),
        classes=args.classes.split(",") if args.classes else None,
        vote=args.vote,
        vote_changing=args.vote_changing,
        decision_hop_s=args.decision_hop_ms / 1e3 if args.decision_hop_ms else None,
    )


def _augmentation(args: argparse.Namespace) -> Augmentation:
    return NO_AUGMENTATION if args.no_augment else DEFAULT_AUGMENTATION


def _add_augment_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--no-augment",
        action="store_true",
        help="train on the rows alone, without the gain / electrode-shift copies (the model before 2026-12-18, late)",
    )


def write(result: dict, args: argparse.Namespace) -> None:
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2) if getattr(args, "json", False) else _brief(result))


def _brief(result: dict) -> str:
    if "models" in result:
        lines = [f"{n:<16} r² mean {m['r2_mean']:.3f}  median {m['r2_median']:.3f}  %RMSE {m['prmse_mean']:.1f}"
                 for n, m in result["models"].items()]  # fmt: skip
        c = result.get("compensation_vs_log")
        if c:
            lines.append(f"log_compensated vs log: improves {len(c['improves'])}, hurts {len(c['hurts'])}, "
                         f"same {len(c['same'])} recordings (Δr² mean {c['delta_r2_mean']:+.3f}); "
                         f"compensation on in {len(c.get('switched_on', []))}")  # fmt: skip
        return "\n".join([*lines, f"best: {result['best']}   plot: {result.get('plot')}"])
    return json.dumps(result, indent=2)


def add_commands(sub) -> None:
    train = sub.add_parser("train", help="train hand-tracker models").add_subparsers(
        dest="train", required=True
    )
    p = train.add_parser(
        "gesture", help="ELM gesture model: synthetic cued session (default), --data or --live"
    )
    p.add_argument("--data", help="labelled recordings (interchange format); *_test_* files are left out")
    p.add_argument("--live", action="store_true", help="cued session against sensors/emg on the bus")
    p.add_argument("--config", "-c")
    p.add_argument("--set", "-s", action="append", default=[])
    p.add_argument(
        "--window-ms", type=float, default=DECISION_WINDOW_S * 1e3, help="MAV/WL window of the model"
    )
    p.add_argument("--features", choices=GESTURE_FEATURE_SETS, default=DEFAULT_GESTURE_FEATURES,
                   help="log-MAV + log-WL (default) or log-MAV (the paper's; the decoder before 2026-12-18)")  # fmt: skip
    p.add_argument("--hidden-per-class", type=int, default=HIDDEN_PER_CLASS, help="ELM RBF units per class")
    p.add_argument("--channels", type=int, default=8)
    p.add_argument("--seed", type=int, default=1)
    _add_augment_option(p)
    p.add_argument("--out", default="runs/models/gesture.json")
    p.set_defaults(func=lambda a: (print(json.dumps(train_gesture(a), indent=2)), 0)[1])
    p = train.add_parser(
        "force", help="force model: compensated log per grasp (synthetic) or the TCN (--model tcn --data)"
    )
    p.add_argument("--data")
    p.add_argument("--model", default="log_compensated", choices=["log_compensated", "tcn"])
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--channels", type=int, default=8)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default="runs/models/force.json")
    p.set_defaults(func=lambda a: (print(json.dumps(train_force(a), indent=2)), 0)[1])
    p = train.add_parser(
        "chain", help="models for the live chain on one held-out Myo + FSR recording (deploy/chain_myo.toml)"
    )
    p.add_argument("--data", required=True, help="an imported grip-force-myo-fsr folder")
    p.add_argument("--hold-out", required=True, help="the recording replayed live; its group is left out")
    p.add_argument("--epochs", type=int, help="TCN epochs (default: the model's own)")
    p.add_argument("--out-dir", default="runs/models/chain", help="gesture.json and force.npz go here")
    p.set_defaults(func=lambda a: (print(json.dumps(train_chain(a), indent=2)), 0)[1])


def add_bench_commands(bench) -> None:
    p = bench.add_parser("hand", help="hand tracker compute per intent update (decoder, TCN paths)")
    p.add_argument("--n", type=int, default=4000)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=lambda a: (print(json.dumps(bench_hand(a), indent=2)), 0)[1])
    p = bench.add_parser("features", help="the live feature path's CPU per 5-sample sEMG block")
    p.add_argument("--blocks", type=int, default=4000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_features)
    p = bench.add_parser(
        "hand-service", help="the hand tracker's CPU per sEMG block (the service on a fake bus)"
    )
    p.add_argument("--blocks", type=int, default=6000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_hand_service)


def cmd_bench_hand_service(args: argparse.Namespace) -> int:
    from services.hand_tracker.bench_service import main

    if args.blocks < 1 or args.repeats < 1:
        raise UserError("--blocks and --repeats must be ≥ 1")
    return main([f"--blocks={args.blocks}", f"--repeats={args.repeats}"] + (["--json"] if args.json else []))


def cmd_bench_features(args: argparse.Namespace) -> int:
    from services.hand_tracker.bench_features import main

    if args.blocks < 1 or args.repeats < 1:
        raise UserError("--blocks and --repeats must be ≥ 1")
    return main([f"--blocks={args.blocks}", f"--repeats={args.repeats}"] + (["--json"] if args.json else []))


def add_eval_commands(ev) -> None:
    p = ev.add_parser("force", help="force estimators: r², %%RMSE per model (+ PNG)")
    p.add_argument("--data", help="interchange folder with force (e.g. an imported grip-force-myo-fsr)")
    p.add_argument(
        "--synthetic", action="store_true", help="the synthetic operator: fatigue hold, steady error"
    )
    p.add_argument(
        "--protocol",
        choices=["within", "logo"],
        default="within",
        help="within: each recording's first 60 %% trains, last 40 %% tests; logo: leave one group out",
    )
    p.add_argument(
        "--add-offset", type=float, default=0.0, help="robustness check: add this to every force value"
    )
    p.add_argument(
        "--resample-hz", type=float, help="robustness check: resample every recording to this rate"
    )
    p.add_argument("--no-tcn", action="store_true")
    p.add_argument("--tcn-epochs", type=int, help="TCN training epochs (default: the model's own)")
    p.add_argument("--out", default="runs/eval/force.json")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=lambda a: (_need_data(a), write(eval_force(a), a), 0)[2])
    p = ev.add_parser("gesture", help="ELM classifier: balanced accuracy, confusion, decision delay")
    p.add_argument("--data")
    p.add_argument("--synthetic", action="store_true")
    p.add_argument(
        "--window-ms",
        type=float,
        default=50.0,
        help="50: the issue's measure and the live model's (with --vote 4 --decision-hop-ms 5, as it decides)",
    )
    p.add_argument(
        "--train-fraction",
        type=float,
        help="files without _train_/_test_ in their names: the first F of each (group, label)'s `rep`s train",
    )
    p.add_argument(
        "--features",
        choices=(*GESTURE_FEATURE_SETS, "td"),
        default=DEFAULT_GESTURE_FEATURES,
        help="log-MAV + log-WL (the decoder's default), log-MAV (the paper's) or Hudgins' TD set",
    )
    p.add_argument("--hidden-per-class", type=int, default=HIDDEN_PER_CLASS, help="ELM RBF units per class")
    p.add_argument(
        "--vote", type=int, default=5, help="majority vote over this many decisions (the live decoder's)"
    )
    p.add_argument(
        "--vote-changing",
        type=int,
        help="while the pattern changes (the fast window is read), vote over only this many (default: --vote)",
    )
    p.add_argument(
        "--decision-hop-ms",
        type=float,
        help="decide on the test trials every this many ms (default: the 10 ms training hop; live: 5, one sEMG block)",
    )
    p.add_argument(
        "--fixed-window",
        action="store_true",
        help="decide on the window only, never the half-length one while the pattern changes (the decoder before 2026-12-18)",
    )
    _add_augment_option(p)
    p.add_argument(
        "--classes",
        help="comma-separated labels to score, e.g. rest,power,open,pinch (the live decoder's classes); default all",
    )
    p.add_argument("--out", default="runs/eval/gesture.json")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=lambda a: (_need_data(a), write(eval_gesture(a), a), 0)[2])


def bench_hand(args: argparse.Namespace) -> dict:
    """Compute per intent update: the decoder (ELM + compensated log) per 5-sample block, and
    the TCN's inference paths (numpy forward on the last 61 rows, TorchScript, eager)."""
    from services.hand_tracker import tcn
    from services.hand_tracker.decoder import IntentDecoder
    from services.hand_tracker.training import fit_force, fit_gesture, synthetic_session

    s = synthetic_session(seed=1)
    dec = IntentDecoder(fit_gesture(s), fit_force(s))
    times = []
    for i in range(0, min(len(s.emg), args.n * 5), 5):
        t0 = time.perf_counter_ns()
        dec(s.emg[i : i + 5])
        times.append((time.perf_counter_ns() - t0) / 1e3)
    from common.stats import summary

    out = {"decoder_log_compensated": summary(times, "us")}
    try:
        model = tcn.build(8)
        model.eval()
        out["tcn"] = tcn.time_inference(tcn.export(model), model, n=args.n // 4)
    except ImportError:
        out["tcn"] = "torch not installed (pip install -e '.[ml]')"
    return out


def _need_data(args: argparse.Namespace) -> None:
    if not args.synthetic and not args.data:
        raise UserError("give --data DIR (interchange format) or --synthetic")


def register(cli: CommandLine) -> None:
    add_commands(cli.top)
    add_eval_commands(cli.eval)
    add_bench_commands(cli.bench)
