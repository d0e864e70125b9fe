"""GPD's LeNet grasp classifier (torch): the network and its training (LeNet, train_lenet), its
weights (save_lenet, load_lenet, default_classifier) and a fast inference path for scoring grasp
images (LeNetScorer: bfloat16 where the CPU has it natively, sparse images in, float32 margins
out)."""

from __future__ import annotations

import dataclasses
import itertools
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, cast

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from grasping.images import SparseGraspImages


class LeNet(nn.Module):
    """conv c1@5x5, max-pool 2, conv c2@5x5, max-pool 2, FC hidden + ReLU, FC 2: GPD's network
    with widths (20, 50, 500) by default; `LeNet.SMALL` is the benchmark's narrower one.

    Output logits (B, 2): index 1 = graspable (positive), index 0 = not graspable.
    """

    GPD: tuple[int, int, int] = (20, 50, 500)
    SMALL: tuple[int, int, int] = (8, 16, 64)

    def __init__(
        self, in_channels: int = 15, image_size: int = 60, widths: tuple[int, int, int] = GPD
    ):
        super().__init__()
        c1, c2, hidden = widths
        flat = c2 * (((image_size - 4) // 2 - 4) // 2) ** 2
        self.in_channels = in_channels
        self.image_size = image_size
        self.widths = (int(c1), int(c2), int(hidden))
        self.features = nn.Sequential(
            nn.Conv2d(in_channels, c1, 5),
            nn.MaxPool2d(2),
            nn.Conv2d(c1, c2, 5),
            nn.MaxPool2d(2),
        )
        self.head = nn.Sequential(
            nn.Flatten(), nn.Linear(flat, hidden), nn.ReLU(), nn.Linear(hidden, 2)
        )

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(images))


def margin_scores(logits: torch.Tensor) -> torch.Tensor:
    """GPD's score: positive logit minus negative logit (> 0 means graspable)."""
    return logits[:, 1] - logits[:, 0]


CnnDtype = Literal["auto", "float32", "bfloat16"]
CNN_DTYPES: tuple[str, ...] = ("auto", "float32", "bfloat16")


def native_bfloat16() -> bool:
    """Whether this CPU has native bfloat16 matrix instructions (AMX or AVX512-BF16). Without them
    torch emulates bfloat16 convolutions, several times slower than float32."""
    checks = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")  # private: may go away
    return any(getattr(torch.cpu, name, lambda: False)() for name in checks)


def resolve_cnn_dtype(name: str) -> torch.dtype:
    """torch dtype of a CnnDtype name: "auto" is float32 on every CPU, so that a seed gives the
    same outcomes whatever the CPU's features (bfloat16 moves margins by up to 0.05, which can
    reorder near-tied hands); bfloat16 only when named (faster where native_bfloat16())."""
    if name not in CNN_DTYPES:
        raise ValueError(f"cnn dtype must be one of {', '.join(CNN_DTYPES)}, got {name!r}")
    return torch.bfloat16 if name == "bfloat16" else torch.float32


def _max_pool2(x_nhwc: torch.Tensor) -> torch.Tensor:
    """2x2 max-pool (stride 2, floor) of a (B, H, W, C) tensor: bit-identical to F.max_pool2d and
    ~2.5x faster on channels-last memory, where max_pool2d's kernel is slow."""
    h, w = x_nhwc.shape[1] // 2 * 2, x_nhwc.shape[2] // 2 * 2
    rows = torch.maximum(x_nhwc[:, 0:h:2, :w], x_nhwc[:, 1:h:2, :w])
    return torch.maximum(rows[:, :, 0::2], rows[:, :, 1::2])


def _space_to_depth_weight(weight: torch.Tensor) -> torch.Tensor:
    """Weights (O, C, k, k), k odd, of a convolution whose output is 2x2 max-pooled -> weights
    (4 O, 4 C, K, K), K = k // 2 + 1, of the same convolution on the space-to-depth input.

    Space-to-depth input: block (i, j) has channel (2 a + b) C + c = pixel (2 i + a, 2 j + b),
    channel c. Output channel (2 a + b) O + o at block (i, j) = original output o at pixel
    (2 i + a, 2 j + b), so the max-pool becomes a max over the 4 channel groups.
    """
    o, c, k, _ = weight.shape
    taps = 2 * torch.arange(k // 2 + 1)
    padded = F.pad(weight, (1, 1, 1, 1))  # original tap d at index d + 1; taps -1 and k are 0
    out = weight.new_zeros(2, 2, o, len(taps), len(taps), 2, 2, c)
    for a, b, a_in, b_in in itertools.product((0, 1), repeat=4):
        rows, cols = taps + a_in - a + 1, taps + b_in - b + 1
        out[a, b, :, :, :, a_in, b_in] = padded[:, :, rows][:, :, :, cols].permute(0, 2, 3, 1)
    return out.reshape(4 * o, len(taps), len(taps), 4 * c).permute(0, 3, 1, 2)


def space_to_depth_rows(size: int) -> np.ndarray:
    """(size * size,) int64: for pixel row * size + col of an image, its row in the
    space-to-depth pixel order of LeNetScorer (2x2 blocks row-major, pixels within a block
    row-major)."""
    row, col = np.divmod(np.arange(size * size), size)
    return ((row // 2) * (size // 2) + col // 2) * 4 + (row % 2) * 2 + col % 2


class LeNetScorer:
    """Margins of a LeNet for inference only: the same maths as margin_scores(net(images)), faster.

    - conv1 + its 2x2 max-pool run as a convolution on the space-to-depth image (60 channels of
      30 x 30 instead of 15 of 60 x 60; a wider, shorter problem that oneDNN runs ~1.7x faster)
      followed by a max over 4 channel groups;
    - convolutions, max-pools and FC1 in `dtype` on channels-last (NHWC) tensors (bfloat16: ~4x
      faster than float32 on CPUs with AMX / AVX512-BF16), pools as strided maxima (max_pool2d is
      slow on NHWC), FC1 reading the NHWC features through reordered weights;
    - FC1's output upcast: FC2 and the margin are float32.
    A snapshot of the net's weights at construction, stateless afterwards (one scorer may serve
    several threads). Needs an even image size.
    """

    def __init__(self, net: LeNet, dtype: CnnDtype = "float32") -> None:
        if net.image_size % 2:
            raise ValueError(f"LeNetScorer needs an even image size, got {net.image_size}")
        self.dtype = resolve_cnn_dtype(dtype)
        self.in_channels, self.image_size = net.in_channels, net.image_size
        self._rows_delta = space_to_depth_rows(net.image_size) - np.arange(net.image_size**2)
        conv1, conv2 = cast(nn.Conv2d, net.features[0]), cast(nn.Conv2d, net.features[2])
        fc1, fc2 = cast(nn.Linear, net.head[1]), cast(nn.Linear, net.head[3])
        # LeNet's convolutions have biases (nn.Conv2d's default).
        b1, b2 = cast(torch.Tensor, conv1.bias), cast(torch.Tensor, conv2.bias)
        cl = torch.channels_last
        with torch.no_grad():
            w1 = _space_to_depth_weight(conv1.weight.detach())
            self._w1 = w1.to(self.dtype).contiguous(memory_format=cl)
            self._b1 = b1.repeat(4).to(self.dtype)
            self._w2 = conv2.weight.to(self.dtype).contiguous(memory_format=cl)
            self._b2 = b2.to(self.dtype)
            side = int(round((fc1.in_features // conv2.out_channels) ** 0.5))
            # FC1 columns from (channel, row, col) to the NHWC features' (row, col, channel) order.
            nhwc = fc1.weight.view(fc1.out_features, conv2.out_channels, side, side)
            self._fc1_w = nhwc.permute(0, 2, 3, 1).reshape(fc1.out_features, -1).to(self.dtype)
            self._fc1_b = fc1.bias.to(self.dtype)
            self._fc2_w, self._fc2_b = fc2.weight.detach().clone(), fc2.bias.detach().clone()

    def _check_shape(self, channels: int, size: int) -> None:
        if channels != self.in_channels or size != self.image_size:
            raise ValueError(
                f"images must be (B, {self.in_channels}, {self.image_size}, {self.image_size}), "
                f"got {channels} channels of {size} x {size}"
            )

    @torch.inference_mode()
    def margins(self, images: torch.Tensor) -> torch.Tensor:
        """Margins (B,) float32 of images (B, C, H, W) of any float dtype and memory layout."""
        if images.ndim != 4 or images.shape[2] != images.shape[3]:
            raise ValueError(f"images must be (B, C, H, H), got {tuple(images.shape)}")
        self._check_shape(images.shape[1], images.shape[2])
        n, c, h, _ = images.shape
        blocks = images.view(n, c, h // 2, 2, h // 2, 2).permute(0, 2, 4, 3, 5, 1)
        s2d = torch.empty(blocks.shape, dtype=self.dtype).copy_(blocks)  # one converting copy
        return self._margins_s2d(s2d.view(n, h // 2, h // 2, 4 * c))

    @torch.inference_mode()
    def sparse_margins(self, images: SparseGraspImages, batch_size: int) -> torch.Tensor:
        """Margins (images.count,) float32 of sparse images, densified straight into self.dtype
        and the space-to-depth layout (no float32 image, no layout copy), scored in batches of
        exactly batch_size images (the last one padded with blank images) so that a candidate's
        score does not depend on which others share its batch."""
        self._check_shape(images.channels, images.size)
        if batch_size < 1:
            raise ValueError(f"batch_size must be at least 1, got {batch_size}")
        per_image, half = images.size * images.size, images.size // 2
        n_batches = -(-images.count // batch_size)
        pixels = torch.zeros(n_batches * batch_size * per_image, images.channels, dtype=self.dtype)
        for part in images.parts:
            rows = part.pixel + self._rows_delta[part.pixel % per_image]
            channels = slice(part.channel, part.channel + part.values.shape[1])
            pixels[torch.from_numpy(rows), channels] = torch.from_numpy(part.values).to(self.dtype)
        batched = pixels.view(n_batches, batch_size, half, half, 4 * images.channels)
        out = [self._margins_s2d(batch) for batch in batched]
        return torch.cat(out)[: images.count] if out else torch.zeros(0)

    def _margins_s2d(self, s2d: torch.Tensor) -> torch.Tensor:
        """Margins of space-to-depth images (B, H/2, W/2, 4 C) (contiguous, self.dtype)."""
        x = F.conv2d(s2d.permute(0, 3, 1, 2), self._w1, self._b1).permute(0, 2, 3, 1)
        o = x.shape[3] // 4
        x = torch.maximum(
            torch.maximum(x[..., :o], x[..., o : 2 * o]),
            torch.maximum(x[..., 2 * o : 3 * o], x[..., 3 * o :]),
        )
        x = _max_pool2(F.conv2d(x.permute(0, 3, 1, 2), self._w2, self._b2).permute(0, 2, 3, 1))
        hidden = F.linear(x.reshape(len(x), -1), self._fc1_w, self._fc1_b).float()
        return margin_scores(F.linear(F.relu(hidden), self._fc2_w, self._fc2_b))


# Per net: per dtype, (the parameters' version counters when built, the scorer).
_ScorerCache = dict[torch.dtype, tuple[tuple[int, ...], LeNetScorer]]
_SCORERS: weakref.WeakKeyDictionary[LeNet, _ScorerCache] = weakref.WeakKeyDictionary()


def cached_scorer(net: LeNet, dtype: CnnDtype = "float32") -> LeNetScorer:
    """LeNetScorer(net, dtype), built once (~10 ms) and rebuilt when net's weights change, as their
    version counters tell (any in-place update: optimizer steps, load_state_dict; edits through
    .data are not seen)."""
    versions = tuple(p._version for p in net.parameters())
    per_dtype = _SCORERS.setdefault(net, {})
    key = resolve_cnn_dtype(dtype)
    if key not in per_dtype or per_dtype[key][0] != versions:
        per_dtype[key] = (versions, LeNetScorer(net, dtype))
    return per_dtype[key][1]


def score_images(
    net: LeNet, images: np.ndarray, batch_size: int = 256, dtype: CnnDtype = "float32"
) -> np.ndarray:
    """Scores (B,) of grasp images (B, C, H, W) as float64 numpy (LeNetScorer in dtype: float32,
    the default, is the net's own maths up to float rounding)."""
    if images.ndim != 4 or images.shape[1] != net.in_channels:
        raise ValueError(
            f"images must be (B, {net.in_channels}, {net.image_size}, {net.image_size}), "
            f"got {images.shape}"
        )
    scorer = LeNetScorer(net, dtype)
    out = [
        scorer.margins(torch.from_numpy(np.asarray(images[i : i + batch_size], np.float32)))
        for i in range(0, len(images), batch_size)
    ]
    return torch.cat(out).double().numpy() if out else np.zeros(0)


@dataclass(frozen=True)
class TrainSettings:
    """GPD's training recipe: Adam, lr 1e-3, weight decay 5e-4, cross-entropy, 10 epochs; widths
    of the LeNet (LeNet.GPD or LeNet.SMALL)."""

    epochs: int = 10
    lr: float = 1e-3
    weight_decay: float = 5e-4
    batch_size: int = 64
    seed: int = 0
    widths: tuple[int, int, int] = LeNet.GPD


def train_lenet(
    images: np.ndarray,
    labels: np.ndarray,
    settings: TrainSettings = TrainSettings(),
    checkpoint: Path | None = None,
    log: Callable[[int, float], None] | None = None,
) -> tuple[LeNet, list[float]]:
    """Train a LeNet on images (N, C, H, W) (float32, or uint8 scaled by 1/255 per batch, which
    keeps a large set in a quarter of the memory) and labels (N,) in {0, 1}.

    checkpoint: a file written after every epoch (weights, optimiser, sampler state, losses); a
    run that finds it continues after its last epoch, with the same result as an unbroken run.
    log(epoch, loss) is called after each epoch. Returns the network and the mean training loss of
    each epoch. Deterministic for a seed on CPU.
    """
    if len(images) != len(labels) or images.ndim != 4:
        raise ValueError(
            f"need images (N, C, H, W) and labels (N,), got {images.shape}, {labels.shape}"
        )
    if images.shape[2] != images.shape[3]:
        raise ValueError(f"grasp images must be square, got {images.shape[2:]}")
    torch.manual_seed(settings.seed)
    net = LeNet(images.shape[1], images.shape[2], settings.widths)
    # channels_last: faster oneDNN convolutions on CPU (~30% per step), same maths (the stub of
    # Module.to lacks memory_format).
    net = net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
    opt = torch.optim.Adam(net.parameters(), lr=settings.lr, weight_decay=settings.weight_decay)
    loss_fn = nn.CrossEntropyLoss()
    scale = 1.0 / 255.0 if images.dtype == np.uint8 else 1.0
    x = torch.from_numpy(np.ascontiguousarray(images))
    y = torch.from_numpy(np.asarray(labels, dtype=np.int64))
    gen = torch.Generator().manual_seed(settings.seed)
    losses: list[float] = []
    if checkpoint is not None and Path(checkpoint).is_file():
        state = torch.load(Path(checkpoint), map_location="cpu", weights_only=False)
        # More epochs continue a run; anything else would mix two recipes.
        same = dataclasses.replace(state["settings"], epochs=settings.epochs) == settings
        if not same or state["n"] != len(x) or len(state["losses"]) > settings.epochs:
            raise ValueError(
                f"{checkpoint} was made with other settings or data ({state['settings']}, "
                f"{state['n']} images): remove it to start again"
            )
        net.load_state_dict(state["net"])
        opt.load_state_dict(state["opt"])
        gen.set_state(state["gen"])
        losses = list(state["losses"])
    net.train()
    for epoch in range(len(losses), settings.epochs):
        order = torch.randperm(len(x), generator=gen)
        total = 0.0
        for i in range(0, len(x), settings.batch_size):
            idx = order[i : i + settings.batch_size]
            batch = (x[idx].float() * scale).contiguous(memory_format=torch.channels_last)
            opt.zero_grad()
            loss = loss_fn(net(batch), y[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        losses.append(total / len(x))
        if checkpoint is not None:
            state = {
                "settings": settings,
                "n": len(x),
                "net": net.state_dict(),
                "opt": opt.state_dict(),
                "gen": gen.get_state(),
                "losses": losses,
            }
            tmp = Path(checkpoint).with_suffix(".tmp")
            torch.save(state, tmp)
            tmp.replace(checkpoint)
        if log is not None:
            log(epoch, losses[-1])
    net.eval()
    return net, losses


def save_lenet(net: LeNet, path: str | Path, dtype: torch.dtype = torch.float32) -> None:
    """Write the weights (as dtype: float16 halves the file), the input shape and the widths to
    path (.pt)."""
    state = {k: v.detach().to(dtype).contiguous() for k, v in net.state_dict().items()}
    torch.save(
        {
            "in_channels": net.in_channels,
            "image_size": net.image_size,
            "widths": list(net.widths),
            "state": state,
        },
        Path(path),
    )


def load_lenet(path: str | Path) -> LeNet:
    """Read a LeNet written by save_lenet (float32 in memory whatever the stored dtype)."""
    blob = torch.load(Path(path), map_location="cpu", weights_only=True)
    widths = tuple(blob.get("widths", LeNet.GPD))
    net = LeNet(blob["in_channels"], blob["image_size"], widths)
    net.load_state_dict({k: v.float() for k, v in blob["state"].items()})
    net.eval()
    return net


# The shipped classifiers, trained on simulated YCB views (grasping/weights/README.md).
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "lenet15_small_ycb_sim.pt"


def weights_path(weights: str | Path) -> Path:
    """The LeNet file `weights` names: a bare file name is one of the shipped ones (WEIGHTS_DIR),
    so a record of it holds no path of a machine; anything else is a path."""
    path = Path(weights)
    return WEIGHTS_DIR / path if str(path) == path.name else path


def default_classifier() -> LeNet:
    """The shipped 15-channel LeNet (DEFAULT_WEIGHTS)."""
    if not DEFAULT_WEIGHTS.is_file():
        raise FileNotFoundError(
            f"shipped grasp classifier {DEFAULT_WEIGHTS} is missing: reinstall the package or "
            "retrain it with bench classifier train (grasping/weights/README.md)"
        )
    return load_lenet(DEFAULT_WEIGHTS)
