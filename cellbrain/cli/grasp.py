"""`cellbrain grasp`: synthetic keypoints, training, prediction, enrolment and evaluation."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .. import __version__
from ..arguments import SEED, bounded_float, whole_number
from ..errors import CellbrainError
from ..files import check_output_dir, check_output_file, write_atomic
from .cell_options import positive_float
from .parsing import CommandParser, positive_int


def _grasp_data(spec: str, seed: int, layout: str = "auto", classes: tuple[str, ...] | None = None) -> Any:
    from ..grasp import OBJECTS, load_dataset

    if spec == "synthetic":
        import tempfile

        from ..grasp import write_dataset
        from ..grasp.synth import generate

        with tempfile.TemporaryDirectory() as tmp:
            write_dataset(tmp, generate(seed=seed))
            return load_dataset(tmp)
    return load_dataset(spec, classes or OBJECTS, layout=layout)


def _need_torch() -> None:
    """A one-line error naming the extra when torch is not installed."""
    import importlib.util

    if importlib.util.find_spec("torch") is None:
        raise CellbrainError(
            "grasp models need torch, which is not installed: pip install 'cellbrain[grasp]' "
            "(for a CPU-only build, install torch from its CPU index first)"
        )


SYNTH_MANIFEST = "synth.json"  # how `grasp synth` made a folder; copied into model cards


def cmd_grasp_synth(args: argparse.Namespace) -> int:
    from ..grasp import write_dataset
    from ..grasp.synth import generate

    settings = {"users": args.users, "sessions": args.sessions, "frames": args.frames, "seed": args.seed}
    check_output_dir(args.out, "--out")
    write_dataset(args.out, generate(**settings))
    manifest = {"generator": "cellbrain.grasp.synth", "version": __version__, **settings}
    write_atomic(Path(args.out) / SYNTH_MANIFEST, json.dumps(manifest, indent=2) + "\n")
    print(f"wrote {args.users * args.sessions * 4} files to {args.out}/hands_keypoints", file=sys.stderr)
    return 0


def cmd_grasp_evaluate(args: argparse.Namespace) -> int:
    _need_torch()
    from ..grasp.evaluate import check_protocol, evaluate, plot, splits, table
    from ..progress import Progress

    if args.plot:
        check_output_dir(args.plot, "--plot")  # before the models are trained, not after
    ds = _grasp_data(args.data, args.seed, args.layout)
    check_protocol(ds, args.protocol, args.data)
    curves: dict[str, list[tuple[float, float]]] = {}
    total = args.runs * sum(1 for _ in splits(ds, args.protocol, 0))
    with Progress(total, "model", enabled=not args.json) as bar:
        doc = evaluate(
            ds,
            args.arch,
            args.protocol,
            args.runs,
            max_epochs=args.max_epochs,
            patience=args.patience,
            curves=curves,
            on_split=lambda name: bar.update(split=name),
        )
    if args.plot:
        for png in plot(curves, doc, Path(args.plot)):
            print(f"wrote {png}", file=sys.stderr)
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    s = doc["summary"]
    print(table(doc))
    print("confusion (rows: truth) " + " ".join(f"{c[:6]:>6}" for c in s["classes"]))
    for name, row in zip(s["classes"], s["confusion"], strict=True):
        print(f"{name:>23} " + " ".join(f"{v:>6}" for v in row))
    return 0


def _generator(data: str) -> dict[str, Any] | None:
    """How ``grasp synth`` made the data folder (its ``synth.json``), for the model card; ``None``
    for recordings. A manifest that is not a JSON object is a one-line ``ConfigError``."""
    from ..errors import ConfigError
    from ..files import json_document

    if data == "synthetic":
        return {"generator": "cellbrain.grasp.synth", "users": 3, "sessions": 4}
    manifest = Path(data) / SYNTH_MANIFEST
    if not manifest.is_file():
        return None
    found = json_document(manifest)
    if not isinstance(found, dict):
        raise ConfigError(
            f"expected a JSON object (how `grasp synth` made the folder), found {found!r}", path=manifest
        )
    return found


def cmd_grasp_train(args: argparse.Namespace) -> int:
    _need_torch()
    from ..grasp.calibration import METHOD as CALIBRATION
    from ..grasp.calibration import session_temperature
    from ..grasp.inference import probabilities
    from ..grasp.models import THESIS_PARAMETERS, parameters
    from ..grasp.store import save_model
    from ..grasp.stream import THRESHOLD
    from ..grasp.temporal import SETTINGS as TEMPORAL
    from ..grasp.train import SETTINGS, fit, scores, stratified_split

    check_output_file(args.out, "--out")
    if args.window is not None and args.arch != "gru":
        raise CellbrainError(f"--window is the gru's; --arch {args.arch} reads one frame at a time")
    ds = _grasp_data(args.data, args.seed, args.layout)
    evals = [_grasp_data(d, args.seed, args.layout, ds.classes) for d in args.eval or ()]
    generator = _generator(args.data)  # read before training: a broken one must not cost the model
    from ..progress import Progress

    tr, va, te = stratified_split(ds.labels, args.seed)
    conf = TEMPORAL if args.arch == "gru" else SETTINGS[args.arch]
    epochs = args.max_epochs or int(conf["epochs"])
    shown = "loss" if args.arch == "gru" else "val_loss"  # the gru has no validation split
    with Progress(epochs, "epoch") as bar:  # early stopping may end it before the total
        got = fit(
            args.arch,
            ds,
            tr,
            va,
            seed=args.seed,
            max_epochs=args.max_epochs,
            patience=args.patience,
            window=args.window,
            on_epoch=lambda epoch, loss: bar.update(1, **{shown: f"{loss:.3f}"}),
        )
    model: Any = got.model
    model.temperature = (
        session_temperature(
            args.arch,
            ds,
            tr,
            seed=args.seed,
            window=args.window,
            max_epochs=args.max_epochs,
            patience=args.patience,
        )
        if args.calibrate
        else 1.0
    )
    test = scores(ds.labels[te], probabilities(model, ds, te).argmax(axis=1), len(ds.classes))
    card: dict[str, Any] = {
        "arch": args.arch,
        "classes": list(ds.classes),
        "data": {
            "source": args.data,
            "seed": args.seed,
            "frames": len(ds),
            "operators": list(ds.user_names),
            "skipped": dict(ds.skipped),
        },
        "split": {"train": len(tr), "val": len(va), "test": len(te), "kind": "stratified 60/20/20"},
        "training": {
            "epochs": got.epochs,
            "best_epoch": got.best_epoch,
            "seconds": round(got.seconds, 1),
            "max_epochs": epochs,
            "patience": args.patience or int(conf.get("patience", epochs)),
            "restyled_copies": int(conf.get("augment", 0)),
        },
        "commit": {"threshold": THRESHOLD, "chosen_by": "benchmarks/grasp_real.py (nested protocol)"},
        "calibration": {
            "temperature": float(model.temperature),
            "method": CALIBRATION if args.calibrate else "none (--no-calibrate)",
        },
        "test": test,
    }
    if generator is not None:
        card["data"]["generator"] = generator
    if args.arch in THESIS_PARAMETERS:
        card["thesis_parameters"] = THESIS_PARAMETERS[args.arch]
    if evals:
        card["evaluations"] = []
    for path, ev in zip(args.eval or (), evals, strict=True):
        found = scores(ev.labels, probabilities(model, ev).argmax(axis=1), len(ds.classes))
        card["evaluations"].append(
            {"data": Path(path).name, "operators": list(ev.user_names), "frames": len(ev), **found}
        )
    save_model(model, args.out, card)
    thesis = f" (thesis {THESIS_PARAMETERS[args.arch]})" if args.arch in THESIS_PARAMETERS else ""
    print(
        f"{args.arch}: {parameters(model)} parameters{thesis}, test accuracy {test['accuracy']:.3f}, "
        f"temperature {model.temperature:g}, {got.epochs} epochs in {got.seconds:.0f} s -> {args.out}"
    )
    for e in card.get("evaluations", ()):
        print(f"  on {e['data']} ({', '.join(e['operators'])}): accuracy {e['accuracy']:.3f}")
    return 0


def _judge(
    model: Any, classes: tuple[str, ...], ds: Any, stream: bool, threshold: float | None = None
) -> dict[str, Any]:
    """The ``grasp predict --json`` document of a model on a labelled dataset."""
    import numpy as np

    from ..grasp.inference import probabilities
    from ..grasp.stream import THRESHOLD, commit_summary, replay, stream_accuracy
    from ..grasp.train import scores

    probs = probabilities(model, ds)
    pred = probs.argmax(axis=1)
    overall = scores(ds.labels, pred, len(classes))
    per_file = []
    for idx in ds.recordings():
        per_file.append(
            {
                "file": ds.files[int(ds.file_ids[idx[0]])],
                "object": classes[int(ds.labels[idx[0]])],
                "frames": len(idx),
                "accuracy": round(float(np.mean(pred[idx] == ds.labels[idx])), 4),
            }
        )
    doc: dict[str, Any] = {
        "frames": len(ds),
        "accuracy": overall["accuracy"],
        "f1": overall["f1"],
        "per_file": per_file,
    }
    if stream:
        threshold = THRESHOLD if threshold is None else threshold
        judged = replay(model, classes, ds, probabilities=probs, threshold=threshold)
        keys = ("stream_accuracy", "first_correct_s", "commit_precision", "commit_coverage", "first_commit_s")
        for entry, got in zip(per_file, judged, strict=True):
            entry |= {k: got[k] for k in keys}
        doc["threshold"] = threshold
        doc["stream_accuracy"] = stream_accuracy(judged)
        doc |= commit_summary(judged)
    return doc


def cmd_grasp_predict(args: argparse.Namespace) -> int:
    _need_torch()
    from ..grasp.inference import probabilities
    from ..grasp.store import load_model

    if args.threshold is not None and not args.stream:
        raise CellbrainError("--threshold is the stream's commit threshold; give --stream too")
    model, classes, card = load_model(args.model)
    ds = _grasp_data(args.data, 0, args.layout, classes)
    if args.json or args.stream:
        threshold = args.threshold if args.threshold is not None else card.get("commit", {}).get("threshold")
        doc = _judge(model, classes, ds, args.stream, threshold)
        if args.json:
            print(json.dumps(doc, indent=2))
            return 0
        for f in doc["per_file"]:
            extra = (
                f"  stream {f['stream_accuracy']:.3f}  committed-right {f['commit_precision'] or 0:.3f}"
                f"  coverage {f['commit_coverage']:.3f}"
                if args.stream
                else ""
            )
            print(f"{f['file']:<32} {f['object']:<12} {f['frames']:>5} frames  {f['accuracy']:.3f}{extra}")
        print(f"{'all':<32} {'':<12} {doc['frames']:>5} frames  {doc['accuracy']:.3f}")
        return 0
    for row in probabilities(model, ds):  # a gru reads the window ending at each frame
        best = int(row.argmax())
        print(f"{classes[best]} {row[best]:.3f}")
    return 0


def cmd_grasp_enroll(args: argparse.Namespace) -> int:
    _need_torch()
    from ..grasp.enroll import METHOD, choose, enroll
    from ..grasp.inference import probabilities
    from ..grasp.store import load_model, save_model
    from ..grasp.train import scores

    check_output_file(args.out, "--out")
    model, classes, base_card = load_model(args.model)
    ds = _grasp_data(args.data, 0, args.layout, classes)
    plan = choose(ds, args.operator, args.session, args.seconds, source=args.data)
    adapted = enroll(model, base_card.get("arch", "mlp"), ds, plan.enrol, seed=args.seed)
    card: dict[str, Any] = {
        **{k: v for k, v in base_card.items() if k not in ("parameters", "versions")},
        "arch": base_card.get("arch", "mlp"),
        "classes": list(classes),
        "base": {"model": Path(args.model).name, "data": base_card.get("data", {})},
        "enrolment": {
            "method": METHOD,
            "operator": plan.operator,
            "session": ds.session_name(plan.session),
            "seconds_per_object": plan.seconds,
            "frames": len(plan.enrol),
            "seed": args.seed,
        },
    }
    doc: dict[str, Any] = {"operator": plan.operator, "enrolment_frames": len(plan.enrol)}
    if len(plan.test):
        y = ds.labels[plan.test]
        before = scores(y, probabilities(model, ds, plan.test).argmax(axis=1), len(classes))
        after = scores(y, probabilities(adapted, ds, plan.test).argmax(axis=1), len(classes))
        sessions = sorted(set(ds.sessions[plan.test].tolist()))
        card["enrolment"]["other_sessions"] = {
            "sessions": [ds.session_name(n) for n in sessions] if ds.session_names else sessions,
            "frames": len(plan.test),
            "accuracy_before": before["accuracy"],
            "accuracy_after": after["accuracy"],
            "f1_after": after["f1"],
        }
        doc |= card["enrolment"]["other_sessions"]
    save_model(adapted, args.out, card)
    if args.json:
        print(json.dumps(doc, indent=2))
    elif "accuracy_after" in doc:
        print(
            f"enrolled {plan.operator} from {len(plan.enrol)} frames ({args.seconds:g} s per object, "
            f"session {ds.session_name(plan.session)}): accuracy on sessions "
            f"{', '.join(map(str, doc['sessions']))} "
            f"{doc['accuracy_before']:.3f} -> {doc['accuracy_after']:.3f}; wrote {args.out}"
        )
    else:
        print(f"enrolled {plan.operator} from {len(plan.enrol)} frames; wrote {args.out}")
    return 0


def add_parser(sub: Any) -> None:
    """Add the command to the subparsers ``sub``."""
    gr = sub.add_parser("grasp", help="grasp recognition from hand keypoints")
    gsub = gr.add_subparsers(dest="grasp_command", required=True, parser_class=CommandParser)
    g = gsub.add_parser("synth", help="write a synthetic keypoint dataset in the thesis layout")
    g.add_argument("--out", required=True, metavar="DIR")
    g.add_argument("--users", type=whole_number(1, most=100), default=3, help="1 to 100")
    g.add_argument("--sessions", type=whole_number(1, most=20), default=4, help="1 to 20")
    g.add_argument(
        "--frames",
        type=whole_number(1, most=2000),
        default=60,
        help="frames per object and session (to 2000)",
    )
    g.add_argument("--seed", type=SEED, default=0)
    g.set_defaults(func=cmd_grasp_synth)
    layouts = ("auto", "thesis", "larcc", "larcc-raw")
    layout_help = "dataset layout (default: auto-detected)"
    g = gsub.add_parser("train", help="train a classifier and save weights with a JSON model card")
    g.add_argument(
        "--arch",
        choices=("cnn", "gru", "mlp", "transformer"),
        default="gru",
        help="gru (default: hand features over the last 0.67 s), mlp (hand features per frame) "
        "or the thesis's cnn/transformer",
    )
    g.add_argument(
        "--window",
        type=whole_number(2, most=300),
        metavar="N",
        help="frames the gru reads (default 20: 0.67 s at 30 Hz)",
    )
    g.add_argument(
        "--no-calibrate",
        dest="calibrate",
        action="store_false",
        help="keep temperature 1 (default: fitted on each operator's last session by a twin model)",
    )
    g.add_argument("--data", default="synthetic", metavar="synthetic|DIR")
    g.add_argument("--layout", choices=layouts, default="auto", help=layout_help)
    g.add_argument("--out", required=True, metavar="FILE.pt")
    g.add_argument("--seed", type=SEED, default=0)
    g.add_argument("--max-epochs", type=positive_int, metavar="N", help="default: the architecture's")
    g.add_argument("--patience", type=positive_int, metavar="N", help="default: the architecture's")
    g.add_argument(
        "--eval", action="append", metavar="DIR", help="also score the model on DIR and record it in the card"
    )
    g.set_defaults(func=cmd_grasp_train)
    g = gsub.add_parser("predict", help="recognise the object of every frame of a dataset folder")
    g.add_argument("--model", required=True, metavar="FILE.pt")
    g.add_argument("--data", required=True, metavar="DIR")
    g.add_argument("--layout", choices=layouts, default="auto", help=layout_help)
    g.add_argument("--json", action="store_true", help="accuracy and F1 overall and per file, as JSON")
    g.add_argument(
        "--stream",
        action="store_true",
        help="also judge the streaming decision per file: stream accuracy, commit precision and "
        "coverage, time to the first commit",
    )
    g.add_argument(
        "--threshold",
        type=bounded_float(0.0, 1.0, "a probability"),
        metavar="P",
        help="with --stream: the commit threshold (default: the model card's, else 0.8)",
    )
    g.set_defaults(func=cmd_grasp_predict)
    g = gsub.add_parser("enroll", help="adapt a model to one operator from a few seconds per object")
    g.add_argument("--model", required=True, metavar="BASE.pt")
    g.add_argument("--data", required=True, metavar="DIR", help="the operator's recordings")
    g.add_argument("--layout", choices=layouts, default="auto", help=layout_help)
    g.add_argument("--out", required=True, metavar="NEW.pt")
    g.add_argument("--operator", metavar="NAME", help="the operator to enrol (needed if DIR holds several)")
    g.add_argument(
        "--session",
        metavar="S",
        help="session to enrol from, as its files name it (3, rt1, 2024-04-09; default: the first)",
    )
    g.add_argument(
        "--seconds", type=positive_float, default=10.0, metavar="S", help="seconds per object (default 10)"
    )
    g.add_argument("--seed", type=SEED, default=0)
    g.add_argument("--json", action="store_true")
    g.set_defaults(func=cmd_grasp_enroll)
    g = gsub.add_parser("evaluate", help="train and test with one of the thesis's protocols")
    g.add_argument("--arch", choices=("cnn", "gru", "mlp", "transformer"), default="cnn")
    g.add_argument("--protocol", choices=("full", "session", "user", "louo"), default="full")
    g.add_argument("--runs", type=positive_int, default=1)
    g.add_argument("--data", default="synthetic", metavar="synthetic|DIR")
    g.add_argument("--layout", choices=layouts, default="auto", help=layout_help)
    g.add_argument("--seed", type=SEED, default=0, help="seed of the synthetic data")
    g.add_argument("--max-epochs", type=positive_int, metavar="N", help="default: the architecture's")
    g.add_argument("--patience", type=positive_int, metavar="N", help="default: the architecture's")
    g.add_argument("--json", action="store_true")
    g.add_argument("--plot", metavar="DIR", help="write learning curves and the confusion matrix as PNGs")
    g.set_defaults(func=cmd_grasp_evaluate)
