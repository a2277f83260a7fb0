"""The depth encoder: one ``(H, W)`` side-view depth image in metres -> the 512-d state. Torch only.

A small strided CNN. With the default ``head="spatial"`` the state *is* its last feature map,
2 channels on a 16 x 16 grid (= 512), so every state dimension is tied to a ~2 cm patch of the
workspace image: cheap on the CPU, and object locations stay linearly readable (it probed
better than 8 channels on 8 x 8, see the encoder issue's note). ``head="linear"`` flattens the
map through a fully connected layer instead. By default a per-pixel background depth (the
empty cell) is subtracted first, so the CNN sees only what stands on the table.

Inputs are normalised with dataset statistics (mean and std of depth in metres) kept as buffers,
so they are saved with the weights. A folder holds ``config.json``, ``model.safetensors`` and
``normalization.json``; :meth:`DepthEncoder.from_pretrained` checks all three.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from grasp_mars.geometry import CameraConfig, camera_from_dict

STATE_DIM = 512
CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
NORMALIZATION_FILE = "normalization.json"


@dataclass
class EncoderConfig:
    """Architecture of the depth CNN."""

    height: int = 64
    """Depth image height in pixels (must match the dataset)."""
    width: int = 64
    """Depth image width in pixels."""
    channels: list[int] = field(default_factory=lambda: [32, 64])
    """Channels of the strided (stride-2) conv layers; each halves the resolution."""
    head: str = "spatial"
    """spatial (a 1x1 conv to state_dim / grid-cells channels, so the state is the feature map)
    | linear (flatten + fully connected layer)."""
    state_dim: int = STATE_DIM
    """Size of the state vector."""
    subtract_background: bool = True
    """Subtract a per-pixel background depth (the empty cell, estimated from the training
    frames and saved with the weights) before the CNN, so it sees only what stands on it."""
    clip_unseen: bool = True
    """Read a pixel farther than the empty cell as the empty cell, with subtract_background (depth
    minus background clipped at 0). The self filter's pixels, where the arm stood, lie on the far
    plane; unclipped, their ~1.3 m dominate the input's statistics and drown the objects' few
    centimetres. A folder saved before this field has it false (its pixels are read as they are)."""

    def grid(self) -> tuple[int, int]:
        f = 2 ** len(self.channels)
        return self.height // f, self.width // f

    def validate(self) -> None:
        gh, gw = self.grid()
        if (
            gh * (2 ** len(self.channels)) != self.height
            or gw * (2 ** len(self.channels)) != self.width
        ):
            raise ValueError(
                f"image {self.height}x{self.width} is not divisible by 2^{len(self.channels)}"
            )
        if self.head not in ("spatial", "linear"):
            raise ValueError(f"encoder.head must be spatial or linear, got {self.head!r}")
        if self.head == "spatial" and self.state_dim % (gh * gw):
            raise ValueError(f"state_dim {self.state_dim} is not a multiple of the {gh}x{gw} grid")


class DepthEncoder(nn.Module):
    """``forward(depth_m (B, H, W)) -> state (B, state_dim)``; deterministic (no dropout)."""

    def __init__(self, config: EncoderConfig | None = None):
        super().__init__()
        self.config = cfg = config or EncoderConfig()
        cfg.validate()
        self.camera = CameraConfig(height=cfg.height, width=cfg.width)
        """The camera of the images it was trained on (recorded in config.json; the default
        camera for an encoder that records none)."""
        layers: list[nn.Module] = []
        c_in = 1
        for i, c in enumerate(cfg.channels):
            layers += [
                nn.Conv2d(c_in, c, 5 if i == 0 else 3, stride=2, padding=2 if i == 0 else 1),
                nn.ReLU(),
            ]
            c_in = c
        self.trunk = nn.Sequential(*layers)
        gh, gw = cfg.grid()
        if cfg.head == "spatial":
            self.head = nn.Conv2d(c_in, cfg.state_dim // (gh * gw), 1)
        else:
            self.head = nn.Sequential(nn.Flatten(), nn.Linear(c_in * gh * gw, cfg.state_dim))
        self.register_buffer("depth_mean_m", torch.tensor(0.0))
        self.register_buffer("depth_std_m", torch.tensor(1.0))
        self.register_buffer("background_m", torch.zeros(cfg.height, cfg.width))

    def set_normalization(self, mean_m: float, std_m: float) -> None:
        """Mean and std of the CNN's input (depth, or depth minus background)."""
        self.depth_mean_m.fill_(float(mean_m))
        self.depth_std_m.fill_(max(float(std_m), 1e-6))

    def set_background(self, background_m: np.ndarray) -> None:
        self.background_m.copy_(torch.as_tensor(background_m, dtype=torch.float32))

    def relative(self, depth_m: torch.Tensor) -> torch.Tensor:
        """``(B, H, W)`` metres -> the CNN's input before normalisation: depth, or depth minus the
        background (clipped at 0 with ``clip_unseen``)."""
        if self.config.subtract_background:
            depth_m = depth_m - self.background_m
            if self.config.clip_unseen:
                depth_m = depth_m.clamp(max=0.0)
        return depth_m

    def preprocess(self, depth_m: torch.Tensor) -> torch.Tensor:
        """``(B, H, W)`` metres -> the normalised CNN input (also the autoencoder's target)."""
        return (self.relative(depth_m) - self.depth_mean_m) / self.depth_std_m

    def forward(self, depth_m: torch.Tensor) -> torch.Tensor:
        return self.head(self.trunk(self.preprocess(depth_m).unsqueeze(1))).flatten(1)

    @torch.no_grad()
    def encode(self, depth_m: np.ndarray, batch_size: int = 256) -> np.ndarray:
        """``(N, H, W)`` metres -> ``(N, state_dim)`` float32, in eval mode. Raises ValueError
        on a wrong shape or non-finite depth."""
        depth_m = np.asarray(depth_m)
        expected = (self.config.height, self.config.width)
        if depth_m.ndim != 3 or depth_m.shape[1:] != expected:
            raise ValueError(
                f"depth must be (N, {expected[0]}, {expected[1]}), got {depth_m.shape}"
            )
        if not np.all(np.isfinite(depth_m)):
            raise ValueError("depth contains NaN or infinite values")
        was_training = self.training
        self.eval()
        out = [
            self(torch.as_tensor(depth_m[i : i + batch_size], dtype=torch.float32)).numpy()
            for i in range(0, len(depth_m), batch_size)
        ]
        self.train(was_training)
        return np.concatenate(out) if out else np.zeros((0, self.config.state_dim), np.float32)

    def set_camera(self, camera: CameraConfig) -> None:
        """Record the camera of the training images (its image size must be the encoder's)."""
        if (camera.height, camera.width) != (self.config.height, self.config.width):
            raise ValueError(
                f"the camera gives {camera.height}x{camera.width} images, the encoder expects "
                f"{self.config.height}x{self.config.width}"
            )
        self.camera = camera

    # -- folders ---------------------------------------------------------------------------
    def save_pretrained(self, path: str | Path, extra: dict | None = None) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        (path / CONFIG_FILE).write_text(
            json.dumps(
                {
                    "type": "grasp_mars_depth_encoder",
                    **asdict(self.config),
                    "camera": asdict(self.camera),
                    **(extra or {}),
                },
                indent=2,
            )
            + "\n"
        )
        save_file({k: v.contiguous() for k, v in self.state_dict().items()}, path / WEIGHTS_FILE)
        (path / NORMALIZATION_FILE).write_text(
            json.dumps(
                {"depth_mean_m": float(self.depth_mean_m), "depth_std_m": float(self.depth_std_m)},
                indent=2,
            )
            + "\n"
        )

    @classmethod
    def from_pretrained(cls, path: str | Path) -> DepthEncoder:
        """Load a folder written by :meth:`save_pretrained`. Raises ValueError when a file or
        tensor is missing."""
        path = Path(path)
        missing = [
            f for f in (CONFIG_FILE, WEIGHTS_FILE, NORMALIZATION_FILE) if not (path / f).is_file()
        ]
        if missing:
            raise ValueError(f"encoder folder {path} is missing {', '.join(missing)}")
        try:
            raw = json.loads((path / CONFIG_FILE).read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise ValueError(f"{path / CONFIG_FILE} is not valid JSON ({e})") from None
        if not isinstance(raw, dict) or raw.get("type") != "grasp_mars_depth_encoder":
            raise ValueError(f"{path / CONFIG_FILE} is not a grasp_mars depth encoder config")
        fields = EncoderConfig.__dataclass_fields__
        unknown = sorted(set(raw) - set(fields) - {"type", "training", "camera"})
        if unknown:
            raise ValueError(f"{path / CONFIG_FILE} has unknown fields {unknown}")
        raw.setdefault("clip_unseen", False)  # saved before the field: read as they were
        config = EncoderConfig(**{k: v for k, v in raw.items() if k in fields})
        defaults = EncoderConfig()
        for name in fields:
            default = getattr(defaults, name)
            value = getattr(config, name)
            if type(default) is not type(value) and not (
                isinstance(default, float) and isinstance(value, int)
            ):
                raise ValueError(
                    f"{path / CONFIG_FILE}: {name} should be a {type(default).__name__}, "
                    f"got {value!r}"
                )
        try:
            config.validate()
            model = cls(config)
        except (ValueError, TypeError, RuntimeError) as e:
            raise ValueError(f"{path / CONFIG_FILE} does not describe an encoder ({e})") from None
        if raw.get("camera") is not None:
            model.set_camera(camera_from_dict(raw["camera"], path / CONFIG_FILE))
        try:
            state = load_file(path / WEIGHTS_FILE)
        except (SafetensorError, OSError) as e:
            raise ValueError(f"{path / WEIGHTS_FILE} cannot be read ({e})") from None
        absent = sorted(set(model.state_dict()) - set(state))
        if absent:
            raise ValueError(f"{path / WEIGHTS_FILE} lacks tensors: {', '.join(absent)}")
        model.load_state_dict(state)
        model.eval()
        return model


class DepthDecoder(nn.Module):
    """Mirror of the encoder for the self-supervised objective: state -> depth (normalised)."""

    def __init__(self, config: EncoderConfig):
        super().__init__()
        gh, gw = config.grid()
        self.config = config
        chans = list(reversed(config.channels))
        if config.head == "spatial":
            self.inp = nn.Conv2d(config.state_dim // (gh * gw), chans[0], 1)
        else:
            self.inp = nn.Sequential(
                nn.Linear(config.state_dim, chans[0] * gh * gw), nn.Unflatten(1, (chans[0], gh, gw))
            )
        layers: list[nn.Module] = [nn.ReLU()]
        for i, c in enumerate(chans):
            c_out = chans[i + 1] if i + 1 < len(chans) else 16
            layers += [nn.ConvTranspose2d(c, c_out, 4, stride=2, padding=1), nn.ReLU()]
        layers.append(nn.Conv2d(16, 1, 3, padding=1))
        self.body = nn.Sequential(*layers)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        gh, gw = self.config.grid()
        x = state.view(len(state), -1, gh, gw) if self.config.head == "spatial" else state
        return self.body(self.inp(x)).squeeze(1)
