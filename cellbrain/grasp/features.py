"""Viewpoint-invariant hand features, and grasp-style augmentation, in torch.

Image landmarks mix three scales: x is a fraction of the image width, y of its height and z
is MediaPipe's relative depth. ``ASPECT`` brings them to one scale (a 4:3 camera; MediaPipe's
z about half of x's scale); it was chosen as the factors that keep the palm's rigid bone
lengths most constant across real frames of any view (coefficient of variation 0.23 -> 0.14).

The hand is then put in its own frame: origin at the wrist, y toward the middle finger's
MCP, z the palm normal (index MCP - pinky MCP crossed with y), unit = wrist-to-middle-MCP
length. Features are the 21 points in that frame, the 15 joint bend cosines and the 15
fingertip-to-fingertip and fingertip-to-wrist distances (93 numbers); none depend on where
the camera is, and none on the hand's size.
"""

from __future__ import annotations

import torch

ASPECT = (1.0, 0.75, 2.0)
CHAINS = ((0, 1, 2, 3, 4), (0, 5, 6, 7, 8), (0, 9, 10, 11, 12), (0, 13, 14, 15, 16), (0, 17, 18, 19, 20))
TIPS = (4, 8, 12, 16, 20)
SIZE = 63 + 15 + 15
_EPS = 1e-9


def canonical(x: torch.Tensor, aspect: torch.Tensor | None = None) -> torch.Tensor:
    """(N, 21, 3) landmarks in the hand's own frame, in units of the wrist-to-middle-MCP length."""
    scale = torch.tensor(ASPECT, dtype=x.dtype) if aspect is None else aspect
    p = x * scale
    p = p - p[:, :1]
    size = p[:, 9].norm(dim=-1, keepdim=True).clamp_min(_EPS)
    y = p[:, 9] / size
    z = torch.linalg.cross(p[:, 5] - p[:, 17], y, dim=-1)
    z = z / z.norm(dim=-1, keepdim=True).clamp_min(_EPS)
    across = torch.linalg.cross(y, z, dim=-1)
    frame = torch.stack([across, y, z], dim=1)  # rows are the hand's axes
    out: torch.Tensor = torch.einsum("nij,nkj->nki", frame, p) / size[:, :, None]
    return out


def features(q: torch.Tensor) -> torch.Tensor:
    """(N, 93) features of canonical hands: points, joint bend cosines, fingertip distances."""
    bends = []
    for chain in CHAINS:
        for a, b, c in zip(chain, chain[1:], chain[2:], strict=False):
            u, v = q[:, b] - q[:, a], q[:, c] - q[:, b]
            bends.append((u * v).sum(-1) / (u.norm(dim=-1) * v.norm(dim=-1)).clamp_min(_EPS))
    dists = [(q[:, i] - q[:, j]).norm(dim=-1) for k, i in enumerate(TIPS) for j in TIPS[k + 1 :]]
    dists += [q[:, i].norm(dim=-1) for i in TIPS]
    return torch.cat([q.reshape(len(q), -1), torch.stack(bends, 1), torch.stack(dists, 1)], 1)


def _about_x(angle: torch.Tensor) -> torch.Tensor:
    c, s = angle.cos(), angle.sin()
    one, zero = torch.ones_like(c), torch.zeros_like(c)
    return torch.stack([one, zero, zero, zero, c, -s, zero, s, c], -1).reshape(-1, 3, 3)


def restyle(
    q: torch.Tensor, generator: torch.Generator, *, bend: float = 0.1, length: float = 0.08
) -> torch.Tensor:
    """Canonical hands as another operator might hold the same object: every finger joint bent
    by N(0, ``bend``) rad and every finger's length scaled by N(1, ``length``)."""
    q = q.clone()
    n = len(q)
    for chain in CHAINS:
        for k in (1, 2, 3):
            pivot, rest = chain[k], list(chain[k + 1 :])
            angle = torch.randn(n, generator=generator, dtype=q.dtype) * bend
            rel = q[:, rest] - q[:, pivot : pivot + 1]
            q[:, rest] = torch.einsum("nij,nkj->nki", _about_x(angle), rel) + q[:, pivot : pivot + 1]
        base = q[:, chain[1] : chain[1] + 1]
        stretch = 1 + torch.randn(n, 1, 1, generator=generator, dtype=q.dtype) * length
        q[:, list(chain[2:])] = base + (q[:, list(chain[2:])] - base) * stretch
    return q
