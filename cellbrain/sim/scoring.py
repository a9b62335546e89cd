"""Scoring camera perception against the simulator's truth (kept apart from the perception)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .operator import Operator
from .world import SimWorld


@dataclass
class PerceptionScore:
    """Block detections, the operator's side and hover gestures, judged every tick."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    side_ok: int = 0
    side_n: int = 0

    def tick(self, world: SimWorld, operator: Operator, seen: set[tuple[str, str]], side: str | None) -> None:
        """Compare this tick's (place, colour) detections and side with the scene."""
        truth: set[tuple[str, str]] = set()
        for name, block in world.blocks.items():
            if world.in_stock(name):
                truth.add((name, block.color))
            elif (mat := world.handover_side(world.position(block.body))) is not None:
                truth.add((f"handover_{mat}", block.color))
        self.tp += len(seen & truth)
        self.fp += len(seen - truth)
        self.fn += len(truth - seen)
        true_side = min(
            world.layout.operator, key=lambda s: math.dist(world.layout.operator[s], operator.body[:2])
        )
        self.side_n += 1
        self.side_ok += int(side == true_side)

    def report(
        self, gestures: list[tuple[float, str]], detected: list[tuple[float, str]]
    ) -> dict[str, float]:
        """Counts, precision and recall of hovers (a detection 0.3 s before to 1.5 s after its gesture),
        side accuracy and block-detection F1."""
        matched_true, matched_det = set(), set()
        for i, (td, cd) in enumerate(detected):
            for j, (tg, cg) in enumerate(gestures):
                if j not in matched_true and cd == cg and -0.3 <= td - tg <= 1.5:
                    matched_true.add(j)
                    matched_det.add(i)
                    break
        f1_den = 2 * self.tp + self.fp + self.fn
        counts = {  # per episode, so that figures over many can be pooled
            "hovers_detected": len(detected),
            "hovers_true": len(gestures),
            "hovers_matched": len(matched_det),
            "blocks_tp": self.tp,
            "blocks_fp": self.fp,
            "blocks_fn": self.fn,
            "side_ok": self.side_ok,
            "side_n": self.side_n,
        }
        return {
            **counts,
            "hover_precision": round(len(matched_det) / len(detected), 4) if detected else 1.0,
            "hover_recall": round(len(matched_true) / len(gestures), 4) if gestures else 1.0,
            "side_accuracy": round(self.side_ok / self.side_n, 4) if self.side_n else 1.0,
            "block_detection_f1": round(2 * self.tp / f1_den, 4) if f1_den else 1.0,
        }
