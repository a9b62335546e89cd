"""Operator enrolment: adapt a trained model to one operator from a few seconds per object."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from .dataset import GraspDataset

# fine-tune every layer at half the training rate, on the enrolment frames and restyled copies
EPOCHS, LR = 30, 5e-4
METHOD = (
    f"fine-tune all layers on the enrolment frames (4 restyled copies of each for the mlp; the "
    f"windows ending at them for the gru), Adam lr {LR}, {EPOCHS} epochs, from the base model's weights"
)


@dataclass
class Enrolment:
    """Which frames of a dataset enrol an operator and which judge the result."""

    operator: str
    session: int
    seconds: float
    enrol: NDArray[np.int64]
    test: NDArray[np.int64]


def first_seconds(ds: GraspDataset, seconds: float) -> NDArray[np.bool_]:
    """Mask of the frames within the first ``seconds`` of their recording."""
    assert ds.file_ids is not None and ds.times is not None
    start = {int(f): float(ds.times[ds.file_ids == f].min()) for f in np.unique(ds.file_ids)}
    offset = np.array([start[int(f)] for f in ds.file_ids])
    out: NDArray[np.bool_] = ds.times - offset < seconds
    return out


def choose(
    ds: GraspDataset,
    operator: str | None,
    session: int | str | None,
    seconds: float,
    *,
    source: str | Path = "<input>",
) -> Enrolment:
    """The enrolment frames (``seconds`` of each object in one session) and the operator's others.

    ``source`` (the dataset's folder) places the errors."""
    if operator is None:
        if len(ds.user_names) != 1:
            raise ConfigError(
                f"the data holds {len(ds.user_names)} operators ({', '.join(ds.user_names)}); "
                "choose one with --operator",
                path=source,
            )
        operator = ds.user_names[0]
    if operator not in ds.user_names:
        raise ConfigError(
            f"no operator {operator!r} in the data; it has {', '.join(ds.user_names)}", path=source
        )
    own = ds.user(operator)
    sessions = sorted(set(ds.sessions[own].tolist()))
    if session is None:
        number: int | None = sessions[0]
    else:
        number = ds.session_number(session) if isinstance(session, str) else session
    if number is None or number not in sessions:
        raise ConfigError(
            f"operator {operator} has no session {session}; found "
            f"{', '.join(ds.session_name(s) for s in sessions)}",
            path=source,
        )
    chosen = own & (ds.sessions == number) & first_seconds(ds, seconds)
    missing = [c for i, c in enumerate(ds.classes) if not np.any(chosen & (ds.labels == i))]
    if missing:
        raise ConfigError(
            f"session {ds.session_name(number)} of {operator} has no frames of {', '.join(missing)}; "
            "enrolment needs every object",
            path=source,
        )
    return Enrolment(
        operator, number, seconds, np.flatnonzero(chosen), np.flatnonzero(own & (ds.sessions != number))
    )


def enroll(model: Any, arch: str, ds: GraspDataset, frames: NDArray[np.int64], *, seed: int = 0) -> Any:
    """A copy of ``model`` fine-tuned on ``frames`` of ``ds`` (``METHOD``); the base is left as it was.

    A temporal model (``gru``) is fine-tuned on the windows ending at the enrolment frames, so it
    learns the operator's own motion and dropouts as well as their hand; its temperature is kept."""
    from .temporal import GraspGRU, train_temporal
    from .train import train

    if arch == "gru" or isinstance(model, GraspGRU):
        adapted, _ = train_temporal(ds, frames, seed=seed, model=copy.deepcopy(model), epochs=EPOCHS, lr=LR)
        return adapted

    fit = train(
        arch,
        ds.x[frames],
        ds.labels[frames],
        ds.x[frames[:0]],
        ds.labels[frames[:0]],
        seed=seed,
        model=copy.deepcopy(model),
        max_epochs=EPOCHS,
        lr=LR,
        classes=len(ds.classes),
    )
    return fit.model
