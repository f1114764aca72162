"""Frames: msgpack-numpy as upstream OpenPI writes it, nothing unpickled, malformed input refused."""

from __future__ import annotations

import dataclasses

import msgpack
import numpy as np
import pytest
from openpi_client import msgpack_numpy as upstream

from remote.codec import FrameError, packb, unpackb
from remote.world import decode_world, encode_world


def test_arrays_and_scalars_round_trip_with_the_upstream_codec() -> None:
    obs = {
        "observation/state": np.arange(8, dtype=np.float32),
        "observation/image": np.zeros((4, 4, 3), np.uint8),
        "prompt": "lift the brick",
        "scale": np.float32(0.5),
        "esk/request_id": 7,
    }
    for encode, decode in ((packb, upstream.unpackb), (upstream.packb, unpackb), (packb, unpackb)):
        back = decode(encode(obs))
        assert back["prompt"] == "lift the brick" and back["esk/request_id"] == 7
        np.testing.assert_array_equal(back["observation/state"], obs["observation/state"])
        assert back["observation/image"].dtype == np.uint8 and back["observation/image"].shape == (4, 4, 3)
        assert back["scale"] == 0.5 and isinstance(back["scale"], np.float32)


@pytest.mark.parametrize(
    ("frame", "says"),
    [
        (b"\xc1\xc1 not msgpack", "not a msgpack frame"),
        (msgpack.packb({b"__ndarray__": True, b"data": b"\0" * 8, b"dtype": "|O", b"shape": [1]}), "refused dtype"),
        (msgpack.packb({b"__ndarray__": True, b"data": b"\0" * 7, b"dtype": "<f8", b"shape": [1]}), "does not hold 7 bytes"),
        (msgpack.packb({b"__npgeneric__": True, b"data": 1, b"dtype": "|V8"}), "refused dtype"),
        (msgpack.packb(msgpack.ExtType(1, b"x")), "extension type"),
        ("a text frame", "expected a binary frame"),
    ],
)
def test_malformed_frames_are_refused_never_unpickled(frame: object, says: str) -> None:
    with pytest.raises(FrameError, match=says):
        unpackb(frame)  # type: ignore[arg-type]


def test_object_arrays_are_not_sent() -> None:
    with pytest.raises(FrameError, match="dtype object"):
        packb({"x": np.array([object()])})


def test_the_world_state_crosses_the_wire_exactly(world_state: object) -> None:
    back = decode_world(unpackb(packb(encode_world(world_state))))
    assert type(back) is type(world_state)
    for f in dataclasses.fields(world_state):  # type: ignore[arg-type]
        mine, theirs = getattr(back, f.name), getattr(world_state, f.name)
        assert type(mine) is type(theirs), f.name
        if isinstance(theirs, dict):
            assert mine.keys() == theirs.keys() and all(type(mine[k]) is type(theirs[k]) for k in theirs), f.name
            for k in theirs:
                np.testing.assert_array_equal(
                    np.asarray(mine[k] if not hasattr(mine[k], "center") else mine[k].center),
                    np.asarray(theirs[k] if not hasattr(theirs[k], "center") else theirs[k].center),
                )
        else:
            np.testing.assert_array_equal(mine, theirs)


def test_a_world_naming_another_type_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown type 'Popen'"):
        decode_world({"__esk_type__": "Popen", "args": ["rm", "-rf", "/"]})
    with pytest.raises(TypeError, match="cannot send a object"):
        encode_world(object())


@pytest.fixture
def world_state(toy_actor: tuple[object, object]) -> object:
    env, _ = toy_actor
    env.reset(3)  # type: ignore[attr-defined]
    return env.world()  # type: ignore[attr-defined]
