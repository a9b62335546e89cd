"""Record one episode of the pybullet cell as an animated GIF (the picture in the README).

python examples/cell_gif.py [OUT.gif] [--policy oracle] [--flag Peru]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.sim import SimConfig, Simulation
from cellbrain.sim.record import render


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", nargs="?", default="docs/cell.gif")
    ap.add_argument("--policy", default="probability")
    ap.add_argument("--flag", default="France")
    ap.add_argument("--max-time", type=float, default=240.0)
    ap.add_argument("--every", type=int, default=5, help="ticks per frame")
    args = ap.parse_args(argv)
    if not args.out.endswith(".gif"):
        ap.error(f"the animation is written as a GIF: give a path ending in .gif, not {args.out!r}")
    from PIL import Image

    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    frames = []
    with Simulation(SimConfig(flags=flags, rules=rules, policy=args.policy, max_time=args.max_time)) as sim:
        ep = sim.start(0, 1, target=args.flag)
        n = 0
        while ep.failure is None and ep.finished_at is None and sim.world.t < args.max_time:
            sim.step(ep)
            if n % args.every == 0:
                frames.append(Image.fromarray(render(sim, (320, 240))).quantize(colors=128))
            n += 1
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(out, save_all=True, append_images=frames[1:], duration=int(100 * args.every / 2), loop=0)
    print(f"wrote {out} ({len(frames)} frames, {sim.world.t:.0f} simulated seconds at 2x speed)")
    return out


if __name__ == "__main__":
    main()
