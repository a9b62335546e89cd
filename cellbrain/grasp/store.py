"""Saving and loading trained grasp classifiers: weights plus a JSON model card."""

from __future__ import annotations

import json
import platform
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..files import json_document, write_atomic
from .models import ARCHITECTURES, parameters


def card_path(weights: Path) -> Path:
    return weights.with_suffix(".json")


def save_model(model: Any, path: str | Path, card: dict[str, Any]) -> None:
    """Write ``path`` (torch state dict) and its card ``path.json`` (via temporary files)."""
    import io

    import torch

    path = Path(path)
    buf = io.BytesIO()
    torch.save(
        {
            "format": "cellbrain-grasp/1",
            "arch": card["arch"],
            "classes": card["classes"],
            "state_dict": model.state_dict(),
            "temperature": float(getattr(model, "temperature", 1.0)),
            **({"window": int(model.window)} if hasattr(model, "window") else {}),
        },
        buf,
    )
    write_atomic(path, buf.getvalue())
    versions = {"python": platform.python_version(), "torch": torch.__version__}
    write_atomic(
        card_path(path),
        json.dumps({**card, "parameters": parameters(model), "versions": versions}, indent=2) + "\n",
    )


def load_model(path: str | Path) -> tuple[Any, tuple[str, ...], dict[str, Any]]:
    """(model in eval mode, class names, card); a bad or missing file is a one-line ``ConfigError``."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise ConfigError("model file not found", path=path)
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds for a corrupt file
        raise ConfigError(f"not a readable torch file ({type(exc).__name__})", path=path) from None
    if (
        not isinstance(blob, dict)
        or blob.get("format") != "cellbrain-grasp/1"
        or blob.get("arch") not in ARCHITECTURES
    ):
        raise ConfigError("not a cellbrain grasp model (expected format cellbrain-grasp/1)", path=path)
    names = blob.get("classes")
    if (
        not isinstance(names, list | tuple)
        or not names
        or not all(isinstance(c, str) and c.strip() for c in names)
        or len(set(names)) != len(names)
    ):
        shown = repr(names) if len(repr(names)) <= 60 else repr(names)[:57] + "..."
        raise ConfigError(f"expected 'classes' as a list of distinct object names, found {shown}", path=path)
    classes = tuple(names)
    window = blob.get("window")
    if window is not None and (not isinstance(window, int) or isinstance(window, bool) or window < 1):
        raise ConfigError(f"window must be a whole number of frames, found {window!r}", path=path)
    model = ARCHITECTURES[blob["arch"]](len(classes), *(() if window is None else (window,)))
    try:
        model.load_state_dict(blob["state_dict"])
    except (RuntimeError, KeyError, TypeError) as exc:
        fit = f"the {blob['arch']} architecture of {len(classes)} classes"
        raise ConfigError(f"weights do not fit {fit}: {_first_problem(exc)}", path=path) from None
    if not all(bool(torch.isfinite(v).all()) for v in model.state_dict().values() if v.is_floating_point()):
        raise ConfigError("weights contain NaN or infinity: the model cannot predict; retrain it", path=path)
    temperature = blob.get("temperature", 1.0)
    if (
        isinstance(temperature, bool)
        or not isinstance(temperature, int | float)
        or not 0 < temperature < float("inf")
    ):
        raise ConfigError(f"temperature must be a positive number, found {temperature!r}", path=path)
    model.temperature = float(temperature)
    model.eval()
    card: dict[str, Any] = {}
    if card_path(path).is_file():
        where = card_path(path)
        try:
            card = json_document(
                where, invalid="model card is not valid JSON", fix="a model card is UTF-8 JSON"
            )
        except OSError as exc:
            raise ConfigError(f"model card cannot be read: {exc.strerror or exc}", path=where) from None
        if not isinstance(card, dict):
            raise ConfigError("model card must be a JSON object", path=card_path(path))
    return model, classes, card


def _first_problem(exc: BaseException) -> str:
    """torch's first complaint on one line: its message is a header ("Error(s) in loading
    state_dict for GraspMLP:") and then one tab-indented line per problem."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    details = lines[1:] if len(lines) > 1 and lines[0].endswith(":") else lines
    more = f" (and {len(details) - 1} more)" if len(details) > 1 else ""
    return (details[0] if details else type(exc).__name__) + more
