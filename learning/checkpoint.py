"""Checkpoints: ``model.safetensors`` (tensors only) plus ``config.json``, each written atomically.

``config.json`` records the SHA-256 of the safetensors file it belongs to, so a pair torn by a kill between
the two renames is detected. Nothing here unpickles: weights load through safetensors; the training state for
resuming (``train_state.pt``: weights, optimizer, RNG and step in one file, so a kill between writes never pairs
the weights of one step with the optimizer of another) loads with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from engine import ConfigError

MODEL = "model.safetensors"
CONFIG = "config.json"
STATE = "train_state.pt"


def _sha(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _is_pickle(path: Path) -> bool:
    """A pickle or torch.save zip, told from safetensors (8-byte header length, then a JSON header: ``{``), whose
    first byte may be 0x80 too (a header of 128 + 256·k bytes)."""
    with path.open("rb") as f:
        head = f.read(9)
    if len(head) == 9 and head[8:9] == b"{" and int.from_bytes(head[:8], "little") < (1 << 27):
        return False
    return head[:1] == b"\x80" or head[:4] == b"PK\x03\x04"


def save(ckpt_dir: Path, tensors: dict[str, torch.Tensor], config: dict[str, Any], train_state: dict[str, Any] | None = None) -> None:
    """Write the checkpoint atomically (tensors, then config naming the tensors' hash, then the training state)."""
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    tmp = ckpt_dir / (MODEL + ".tmp")
    save_file({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, str(tmp))
    digest = _sha(tmp)
    os.replace(tmp, ckpt_dir / MODEL)
    tmpc = ckpt_dir / (CONFIG + ".tmp")
    tmpc.write_text(json.dumps({**config, "sha256": digest}, indent=2) + "\n", encoding="utf-8")
    os.replace(tmpc, ckpt_dir / CONFIG)
    if train_state is not None:
        tmps = ckpt_dir / (STATE + ".tmp")
        torch.save(train_state, tmps)
        os.replace(tmps, ckpt_dir / STATE)


def load(path: str | Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """(tensors, config) of a checkpoint dir (or its model.safetensors); refuse pickles and torn pairs with a one-line error."""
    if str(path) in ("", "???"):
        raise ConfigError("actor.checkpoint", "missing", hint="actor.checkpoint=DIR/checkpoint, the dir `esk train` wrote")
    path = Path(path)
    ckpt_dir = path if path.is_dir() else path.parent
    if not path.exists():
        raise ConfigError(
            "actor.checkpoint", f"no such checkpoint: {path}", hint="pass the checkpoint dir `esk train` wrote (…/checkpoint)"
        )
    model = ckpt_dir / MODEL
    if path.is_file() and path.name != MODEL:
        kind = "a pickle (torch.save)" if _is_pickle(path) else "not a safetensors checkpoint"
        raise ConfigError(
            str(path),
            f"checkpoint: {kind}; only safetensors weights are loaded (pickles can run code)",
            hint="pass the dir with model.safetensors and config.json written by `esk train`",
        )
    if not model.is_file():
        raise ConfigError(str(model), "checkpoint: missing model.safetensors", hint="pass the dir `esk train` wrote (…/checkpoint)")
    cfg_path = ckpt_dir / CONFIG
    try:
        config = json.loads(cfg_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(str(cfg_path), "checkpoint: missing config.json") from None
    except ValueError as e:
        raise ConfigError(str(cfg_path), f"checkpoint: config.json is not valid JSON ({e})") from None
    if _is_pickle(model):
        raise ConfigError(str(model), "checkpoint: the file is a pickle, not safetensors; refusing to load it (pickles can run code)")
    if config.get("sha256") and config["sha256"] != _sha(model):
        raise ConfigError(
            str(cfg_path), "sha256: does not match model.safetensors (a torn write?)", hint="train again or resume the training run"
        )
    try:
        tensors = load_file(str(model))
    except (SafetensorError, OSError, ValueError) as e:
        raise ConfigError(str(model), f"checkpoint: not readable as safetensors ({str(e)[:100]})") from None
    return tensors, config


def load_train_state(ckpt_dir: Path) -> dict[str, Any] | None:
    """The optimizer/RNG state for resuming (``weights_only=True``), or None."""
    path = ckpt_dir / STATE
    if not path.is_file():
        return None
    return torch.load(path, weights_only=True)
