"""torch ports of the thesis's Keras classifiers (layer by layer, same parameter counts)."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from .features import ASPECT, SIZE, canonical, features
from .temporal import GraspGRU


class GraspCNN(nn.Module):
    """21x3 -> Conv1D 64 k3 ReLU -> Conv1D 64 k3 ReLU -> flatten (17x64) -> dropout 0.5 -> 128 ReLU
    -> dropout 0.5 -> 32 ReLU -> 4 (softmax in the loss). 156,644 parameters, as reported."""

    def __init__(self, classes: int = 4) -> None:
        super().__init__()
        self.features = nn.Sequential(nn.Conv1d(3, 64, 3), nn.ReLU(), nn.Conv1d(64, 64, 3), nn.ReLU())
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Dropout(0.5),
            nn.Linear(17 * 64, 128),
            nn.ReLU(),
            nn.Dropout(0.5),
            nn.Linear(128, 32),
            nn.ReLU(),
            nn.Linear(32, classes),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Keras Conv1D is channels-last: (batch, 21 steps, 3 channels); torch wants (batch, 3, 21).
        h = self.features(x.transpose(1, 2))
        out: torch.Tensor = self.head(h.transpose(1, 2))  # flatten in Keras order (step, channel)
        return out


class KerasAttention(nn.Module):
    """Keras MultiHeadAttention(num_heads, key_dim) on a d-dimensional sequence: q, k, v project
    d -> heads*key_dim, the output projects back to d (this is why 3-D tokens get 1,923 weights)."""

    def __init__(self, d: int, heads: int, key_dim: int, dropout: float) -> None:
        super().__init__()
        self.heads, self.key_dim = heads, key_dim
        self.q, self.k, self.v = (nn.Linear(d, heads * key_dim) for _ in range(3))
        self.out = nn.Linear(heads * key_dim, d)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, _ = x.shape

        def split(t: torch.Tensor) -> torch.Tensor:
            return t.view(b, n, self.heads, self.key_dim).transpose(1, 2)

        q, k, v = split(self.q(x)), split(self.k(x)), split(self.v(x))
        att = self.drop(torch.softmax(q @ k.transpose(-2, -1) / self.key_dim**0.5, dim=-1))
        out: torch.Tensor = self.out((att @ v).transpose(1, 2).reshape(b, n, -1))
        return out


class EncoderBlock(nn.Module):
    def __init__(self, d: int = 3) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(d, eps=1e-6)
        self.att = KerasAttention(d, heads=4, key_dim=32, dropout=0.5)
        self.drop = nn.Dropout(0.5)
        self.norm2 = nn.LayerNorm(d, eps=1e-6)
        self.ff1 = nn.Conv1d(d, 4, 1)
        self.ff_drop = nn.Dropout(0.5)
        self.ff2 = nn.Conv1d(4, d, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.drop(self.att(self.norm1(x)))
        h = self.norm2(x).transpose(1, 2)
        h = self.ff2(self.ff_drop(torch.relu(self.ff1(h))))
        out: torch.Tensor = x + h.transpose(1, 2)
        return out


class GraspTransformer(nn.Module):
    """Two encoder blocks on the 21 keypoints as 3-D tokens (no positional encoding), then
    flatten 63 -> 128 ReLU -> dropout 0.1 -> 32 ReLU -> dropout 0.1 -> 4. 16,384 parameters."""

    def __init__(self, classes: int = 4) -> None:
        super().__init__()
        self.blocks = nn.Sequential(EncoderBlock(), EncoderBlock())
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Linear(63, 128),
            nn.ReLU(),
            nn.Dropout(0.1),
            nn.Linear(128, 32),
            nn.ReLU(),
            nn.Dropout(0.1),
            nn.Linear(32, classes),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.head(self.blocks(x))
        return out


class GraspMLP(nn.Module):
    """Viewpoint-invariant hand features (:mod:`cellbrain.grasp.features`), standardised, ->
    128 ReLU -> dropout 0.3 -> 128 ReLU -> dropout 0.3 -> classes. Built for operators it has
    never seen: the features drop the camera's view and the hand's size."""

    aspect: torch.Tensor
    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, classes: int = 4) -> None:
        super().__init__()
        self.register_buffer("aspect", torch.tensor(ASPECT))
        self.register_buffer("mean", torch.zeros(SIZE))
        self.register_buffer("std", torch.ones(SIZE))
        self.net = nn.Sequential(
            nn.Linear(SIZE, 128),
            nn.ReLU(),
            nn.Dropout(0.3),
            nn.Linear(128, 128),
            nn.ReLU(),
            nn.Dropout(0.3),
            nn.Linear(128, classes),
        )

    def prepare(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised landmarks (N, 21, 3) -> canonical hands, the input of :meth:`classify`."""
        return canonical(x, self.aspect)

    def fit_standardisation(self, q: torch.Tensor) -> None:
        f = features(q)
        self.mean.copy_(f.mean(0))
        self.std.copy_(f.std(0) + 1e-6)

    def classify(self, q: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.net((features(q) - self.mean) / self.std)
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.classify(self.prepare(x))


ARCHITECTURES: dict[str, Any] = {
    "cnn": GraspCNN,
    "gru": GraspGRU,
    "mlp": GraspMLP,
    "transformer": GraspTransformer,
}
THESIS_PARAMETERS = {"cnn": 156_644, "transformer": 16_384}


def parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
