"""Our policy server against our client and against upstream ``openpi-client``, on loopback: the protocol,
request/reply pairing, reconnects, and the security defaults."""

from __future__ import annotations

import http.client
import time
from typing import Any

import numpy as np
import pytest
import websockets.sync.client
from openpi_client.websocket_client_policy import WebsocketClientPolicy

from engine import ActRequest, InfraFailure, Subgoal
from remote import protocol as P
from remote.openpi import OpenPIActor, numpy_chunk
from remote.params import OpenPIParams
from remote.server import PolicyServer, metadata_for
from remote.world import encode_world
from tests.remote.conftest import toy_server

FAST = {"timeout_s": 0.3, "connect_timeout_s": 0.5, "retries": 1, "backoff_s": 0.01}


def client(port: int, **kwargs: Any) -> OpenPIActor:
    return OpenPIActor(OpenPIParams(port=port, horizon=8, **{**FAST, **kwargs}), action_dim=3)


def toy_request(env: Any, seed: int = 0, step: int = 0) -> ActRequest:
    env.reset(seed)
    for _ in range(step):
        env.step(np.array([1.0, 0.0, 0.0]))
    return ActRequest("put the red disc in the green zone", Subgoal.parse(env.plan_template[0]), env.observe().data, 8, world=env.world())


def test_our_client_gets_what_the_in_process_actor_computes(toy_actor: tuple[Any, Any]) -> None:
    env, expert = toy_actor
    with toy_server() as server:
        c = client(server.port)
        assert c.available() and c.needs_world  # the metadata asks for the world state
        assert c.metadata[P.ACTION_DIM] == 3 and c.metadata[P.META_SERVER] == "embodiedskills"
        for seed in range(3):
            request = toy_request(env, seed, step=seed)
            np.testing.assert_array_equal(numpy_chunk(c.act(request)), expert.act(request))
        assert server.served == 3
        call = c.calls[-1]
        assert call["error"] is None and call["request"]["horizon"] == 8 and call["reply"]["server_timing"]["infer_ms"] > 0
        c.close()


@pytest.mark.filterwarnings("ignore:connect\\(\\) must be used:DeprecationWarning")  # upstream's own call
def test_the_upstream_openpi_client_works_against_esk_serve_unchanged(toy_actor: tuple[Any, Any]) -> None:
    env, expert = toy_actor
    request = toy_request(env, 1)
    with toy_server() as server:
        policy = WebsocketClientPolicy(host="127.0.0.1", port=server.port)
        assert policy.get_server_metadata()[P.ACTION_DIM] == 3
        obs = {
            "observation/state": np.zeros(3, np.float32),
            "prompt": request.subgoal.text,
            P.WORLD: encode_world(request.world),
            P.HORIZON: 8,
        }
        reply = policy.infer(obs)
        np.testing.assert_array_equal(reply["actions"], expert.act(request))
        assert set(reply) == {"actions", "server_timing"}  # no request id sent, none echoed
        with pytest.raises(RuntimeError, match="plans from privileged state"):  # errors come back as a text frame
            policy.infer({"prompt": "approach red_disc"})


def test_health_endpoint_and_loopback_default() -> None:
    with toy_server() as server:
        assert server.host == "127.0.0.1"
        conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=2)
        conn.request("GET", "/healthz")
        response = conn.getresponse()
        assert (response.status, response.read()) == (200, b"OK\n")


def test_the_api_key_is_required_and_checked(toy_actor: tuple[Any, Any], monkeypatch: pytest.MonkeyPatch) -> None:
    env, expert = toy_actor
    server = PolicyServer(expert, metadata_for(expert, env.action_spec), port=0, api_key="s3cret", horizon=8)
    with server:
        for kwargs in ({}, {"api_key": "wrong"}):
            c = client(server.port, **kwargs)
            assert not c.available()
            assert c.calls[-1]["error"] == "remote_auth"
        monkeypatch.setenv("ESK_TEST_KEY", "s3cret")
        c = client(server.port, api_key_env="ESK_TEST_KEY")
        assert c.available()
        assert "s3cret" not in repr(list(c.calls))  # the key never lands in a record
        c.close()


def test_frames_over_the_limit_are_refused(toy_actor: tuple[Any, Any]) -> None:
    env, expert = toy_actor
    server = PolicyServer(expert, metadata_for(expert, env.action_spec), port=0, max_frame_bytes=4096, horizon=8)
    with server:
        c = client(server.port, retries=0)
        request = toy_request(env)
        big = ActRequest(request.instruction, request.subgoal, {"pad": np.zeros(10_000)}, 8, world=request.world)
        with pytest.raises(InfraFailure) as err:
            c.act(big)
        assert err.value.evidence["cause"] == "remote_protocol" and "1009" in str(err.value) and server.served == 0
        np.testing.assert_array_equal(numpy_chunk(c.act(request)), expert.act(request))  # a fresh connection serves the next
    with toy_server() as server:  # and the client refuses replies over its own limit
        c = client(server.port, max_frame_mb=0.0001)
        with pytest.raises(InfraFailure) as err:
            c.act(toy_request(env))
        assert err.value.evidence["cause"] == "remote_protocol"


def test_a_late_reply_to_an_earlier_request_is_dropped(toy_actor: tuple[Any, Any]) -> None:
    env, expert = toy_actor
    with toy_server("stale_first") as server:
        c = client(server.port)
        request = toy_request(env)
        chunk = numpy_chunk(c.act(request))  # the server first sends a NaN chunk labelled with the previous id
        np.testing.assert_array_equal(chunk, expert.act(request))
        assert c.stale_replies == 1 and any(r["error"] == "remote_stale_reply" for r in c.calls)


def test_without_an_echo_a_timeout_reconnects_so_the_late_reply_is_never_read(toy_actor: tuple[Any, Any]) -> None:
    env, expert = toy_actor
    with toy_server("no_echo", times=None) as server:  # upstream-like: replies carry no request id
        server.fault, slow = "slow", server  # the first reply comes after the client's timeout…
        slow.left, slow.delay = 1, 0.6
        c = client(server.port, retries=0)
        first = toy_request(env, 0)
        with pytest.raises(InfraFailure) as err:
            c.act(first)
        assert err.value.evidence["cause"] == "remote_timeout"
        second = toy_request(env, 5, step=3)
        server.fault = "no_echo"
        chunk = numpy_chunk(c.act(second))  # …and the next request, on a fresh connection, gets its own answer
        np.testing.assert_array_equal(chunk, expert.act(second))
        assert not np.array_equal(chunk, expert.act(first))


def test_a_dropped_connection_is_retried_on_a_fresh_one(toy_actor: tuple[Any, Any]) -> None:
    env, expert = toy_actor
    with toy_server("drop", times=1) as server:
        c = client(server.port)
        request = toy_request(env)
        np.testing.assert_array_equal(numpy_chunk(c.act(request)), expert.act(request))
        assert c.calls[-1]["attempts"] == 2 and c.calls[-1]["reply"]["retried"] == ["remote_closed"]


@pytest.mark.parametrize(
    ("fault", "cause"),
    [("garbage", "remote_protocol"), ("error", "remote_error"), ("drop", "remote_closed"), ("slow", "remote_timeout")],
)
def test_a_broken_server_is_an_infra_failure_with_its_cause(toy_actor: tuple[Any, Any], fault: str, cause: str) -> None:
    env, _ = toy_actor
    with toy_server(fault, delay=0.5) as server:
        c = client(server.port)
        t0 = time.perf_counter()
        with pytest.raises(InfraFailure) as err:
            c.act(toy_request(env))
        assert err.value.code == "actor_unavailable" and err.value.evidence["cause"] == cause
        assert c.calls[-1]["error"] == cause
        assert time.perf_counter() - t0 < 2.0  # bounded: (1 + retries) × timeout at most


def test_nothing_listening_is_unavailable_not_a_hang() -> None:
    with toy_server() as server:
        port = server.port
    c = client(port)
    t0 = time.perf_counter()
    assert not c.available()
    with pytest.raises(InfraFailure) as err:
        c.act(ActRequest("x", None, {}, 8))
    assert err.value.evidence["cause"] == "remote_unreachable" and time.perf_counter() - t0 < 2.0


def test_the_metadata_check_refuses_a_server_with_other_actions(toy_actor: tuple[Any, Any]) -> None:
    env, expert = toy_actor
    meta = {**metadata_for(expert, env.action_spec), P.ACTION_DIM: 7}
    with PolicyServer(expert, meta, port=0, horizon=8) as server:
        c = client(server.port)
        assert not c.available()
        assert c.calls[-1]["error"] == "remote_metadata" and "7 dims" in c.calls[-1]["reply"]
        assert client(server.port, action={"dims": [0, 1, 2]}).available()  # mapping the columns fixes it


def test_a_raw_websocket_peer_gets_the_metadata_first() -> None:
    with toy_server() as server, websockets.sync.client.connect(f"ws://127.0.0.1:{server.port}", proxy=None) as ws:
        from remote.codec import unpackb

        assert unpackb(ws.recv(timeout=2))["esk/actor"] == "expert"
