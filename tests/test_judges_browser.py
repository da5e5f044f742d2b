"""The review page's judge and server without a browser: the log, idempotence, guards, queue, resume."""

from __future__ import annotations

import copy
import dataclasses
import json
import logging
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from magaisil.algorithms.gail import MAGAISIL
from magaisil.algorithms.pool import JudgedPool
from magaisil.data.demos import DemoStore
from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.envs.config import env_config
from magaisil.envs.geometry import task_from_dict
from magaisil.envs.torchrl_env import FormationEnv
from magaisil.judges import Decision, DecisionLog, OfferDesk, make_judge, make_offers
from magaisil.judges.browser import TOKEN_HEADER, BrowserJudge
from magaisil.train import CONF_DIR
from magaisil.training.checkpoint import load_checkpoint
from magaisil.training.interrupt import StopOnSignals

DEMOS = Path(CONF_DIR).parent / "datasets" / "task1_suboptimal.pt"
TOKEN = "test-token-0123456789abcdef"
PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 32  # enough for the server, which never decodes it


def trajectory(agent: str, steps: int, reward: float) -> AgentTrajectory:
    follower = agent.startswith("follower")
    return AgentTrajectory(
        agent=agent,
        group="follower" if follower else "leader",
        observations=np.zeros((steps, 8 if follower else 6), np.float32),
        actions=np.zeros(steps, np.int64),
        eval_rewards=np.full(steps, reward, np.float32),
        positions=np.zeros((steps + 1, 2), np.float32),
        headings=np.zeros(steps + 1, np.float32),
        wall_distance=np.full(steps, 15.0, np.float32),
        leader_distance=np.full(steps, 18.0, np.float32) if follower else None,
        heading_deviation=np.zeros(steps, np.float32) if follower else None,
    )


def episode(number: int, steps: int = 5, followers: int = 1, reward: float = 1.0) -> Episode:
    agents = {"leader_0": trajectory("leader_0", steps, reward)}
    agents |= {f"follower_{i}": trajectory(f"follower_{i}", steps, reward) for i in range(followers)}
    return Episode(number, "task1", "success", True, agents)


def store() -> DemoStore:
    return DemoStore.from_episodes(
        [episode(0, steps=4, reward=0.5)],
        task="task1",
        expert="suboptimal",
        obs_dims={"leader": 6, "follower": 8},
    )


@dataclass
class Wired:
    """A real MAGAISIL and the offer desk between it and its judge, stepped as the training loop does."""

    algo: MAGAISIL
    desk: OfferDesk

    @property
    def pool(self) -> JudgedPool:
        """The solo run's pool (its only seed's)."""
        return self.algo.slots[0].pool

    def on_episodes(self, episodes: list[Episode]) -> None:
        self.desk.exchange(episodes, self.pool.accept)
        self.algo.on_episodes(episodes, self.algo.slots[0])


def make_magaisil(judge: BrowserJudge, plot_offer=None) -> Wired:
    """A real MAGAISIL (2 environments, Task I sub-optimal demonstrations) with ``judge`` at its desk."""
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=["num_envs=2", "algo=magaisil"])
    task = task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), "task1")
    env = FormationEnv(task, env_config(OmegaConf.to_container(cfg.env, resolve=True)), num_envs=2, seed=0)
    demos = DemoStore.load(DEMOS, device="cpu")
    algo = MAGAISIL([cfg], env, [demos], torch.device("cpu"))
    return Wired(algo, OfferDesk(judge, demos, plot=plot_offer))


@pytest.fixture
def judge(tmp_path):
    j = BrowserJudge(token=TOKEN, decision_log=tmp_path / "decisions.jsonl")
    yield j
    j.close()


def offers_of(*numbers: int, first_id: int = 0, plot: str | None = None, followers: int = 1):
    out, next_id, s = [], first_id, store()
    for n in numbers:
        made = make_offers(episode(n, followers=followers), s, next_id, plot)
        next_id += len(made)
        out.append(made)
    return out


def post(client, offer_id: int, decision: str, **headers):
    base = {TOKEN_HEADER: TOKEN, "Origin": "http://localhost", "Sec-Fetch-Site": "same-origin"}
    return client.post(
        "/api/decide", json={"offer_id": offer_id, "decision": decision}, headers=base | headers
    )


def state(client) -> dict:
    response = client.get("/api/state", headers={TOKEN_HEADER: TOKEN})
    assert response.status_code == 200
    return response.get_json()


def log_lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def untimed(lines: list[dict]) -> list[dict]:
    """Decisions without the wall-clock times a person's answers carry (shown_at, answered_at)."""
    return [{k: v for k, v in d.items() if k not in ("shown_at", "answered_at")} for d in lines]


# -------------------------------------------------------------------------------------- decisions and log


def test_decision_is_logged_before_training_sees_it(judge, tmp_path):
    (ep0,) = offers_of(0)
    judge.offer(ep0)
    client = judge.app.test_client()
    assert post(client, 1, "reject").status_code == 200
    assert post(client, 0, "accept").status_code == 200
    # on disk, in click order, before any poll
    assert [(d["offer_id"], d["accepted"], d["source"]) for d in log_lines(tmp_path / "decisions.jsonl")] == [
        (1, False, "browser"),
        (0, True, "browser"),
    ]
    decisions = judge.poll()
    assert [(d.offer_id, d.accepted) for d in decisions] == [(1, False), (0, True)]
    assert len(log_lines(tmp_path / "decisions.jsonl")) == 2  # poll does not write them again
    assert judge.poll() == [] and judge.pending() == 0


def test_the_learned_judges_decisions_are_listed_beside_the_persons(judge, tmp_path):
    """The desk shows the page what the learned judge decided; an audited offer the person answers
    carries its guess; neither enters the person's counts, and neither is logged by the page."""
    (ep0,) = offers_of(0)
    ep0[1] = dataclasses.replace(ep0[1], audit=0.8)  # an audit: the person answers it
    judge.offer(ep0)
    judge.observe([Decision(7, 3, "leader_0", "leader", True, "learned", probability=0.96)])
    client = judge.app.test_client()
    assert post(client, 1, "reject").status_code == 200
    recent = state(client)["decisions"]["recent"]  # newest first
    assert [(d["offer_id"], d["source"], d["outcome"], d["probability"]) for d in recent] == [
        (1, "browser", "rejected", 0.8),
        (7, "learned", "accepted", 0.96),
    ]
    assert state(client)["decisions"]["counts"] == {"rejected": 1}
    assert [d["offer_id"] for d in log_lines(tmp_path / "decisions.jsonl")] == [1]


def test_double_press_and_reload_apply_once(judge, tmp_path):
    wired = make_magaisil(judge)
    wired.on_episodes([episode(0)])
    client = judge.app.test_client()
    first = post(client, 0, "accept")
    second = post(client, 0, "accept")
    assert first.status_code == 200 and first.get_json()["outcome"] == "accepted"
    assert second.status_code == 409
    body = second.get_json()
    assert body["error"] == "already_decided" and "already accepted" in body["message"]
    assert body["decision"]["accepted"] is True
    assert post(client, 0, "reject").status_code == 409  # a changed mind on a stale page changes nothing
    wired.on_episodes([])
    assert wired.pool.fill("leader") == 5 and wired.desk.accepted == 1
    # a reload: the page is served again and shows the offer as decided, and a press is refused
    assert client.get(f"/?token={TOKEN}").status_code == 200
    head = state(client)["head"]
    assert [(a["offer_id"], a["outcome"]) for a in head["agents"]] == [(0, "accepted"), (1, "pending")]
    assert post(client, 0, "accept").status_code == 409
    wired.on_episodes([])
    assert wired.pool.fill("leader") == 5 and wired.desk.accepted == 1
    assert [d["offer_id"] for d in log_lines(tmp_path / "decisions.jsonl")] == [0]


def test_unknown_offer_and_bad_bodies(judge):
    client = judge.app.test_client()
    response = post(client, 99, "accept")
    assert response.status_code == 409 and response.get_json()["error"] == "not_pending"
    bad = {TOKEN_HEADER: TOKEN}
    assert (
        client.post("/api/decide", json={"offer_id": "0", "decision": "accept"}, headers=bad).status_code
        == 400
    )
    assert (
        client.post("/api/decide", json={"offer_id": 0, "decision": "maybe"}, headers=bad).status_code == 400
    )
    assert client.post("/api/decide", json=[0], headers=bad).status_code == 400
    response = client.post("/api/decide", data="{", content_type="application/json", headers=bad)
    assert response.status_code == 400 and response.is_json


# ---------------------------------------------------------------------------------------- token and origin


EMPTY_JUDGE_ANSWERS = {  # path -> (status, what the body holds) with the token, before any offer or report
    "/": (200, 'content="test-token-0123456789abcdef"'),
    "/api/state": (200, '"head": null'),
    "/api/plot/0": (404, '"error": "no_plot"'),
    "/api/curve.png": (404, '"error": "hidden"'),  # trainer.show_returns=false
    "/static/app.js": (200, "window.magaisil = { decide, refresh }"),
}


@pytest.mark.parametrize("path", sorted(EMPTY_JUDGE_ANSWERS))
def test_every_get_needs_the_token(judge, path):
    client = judge.app.test_client()
    assert client.get(path).status_code == 401
    assert client.get(f"{path}?token=wrong-token-0123456789").status_code == 401
    assert client.get(path, headers={TOKEN_HEADER: "x" * 30}).status_code == 401
    status, holds = EMPTY_JUDGE_ANSWERS[path]
    for response in (client.get(f"{path}?token={TOKEN}"), client.get(path, headers={TOKEN_HEADER: TOKEN})):
        body = response.get_data(as_text=True)
        if response.is_json:
            body = json.dumps(response.get_json())
        assert response.status_code == status and holds in body, (path, response.status_code, body[:200])


def test_post_needs_the_token_header(judge):
    (ep0,) = offers_of(0)
    judge.offer(ep0)
    client = judge.app.test_client()
    body = {"offer_id": 0, "decision": "accept"}
    assert client.post("/api/decide", json=body).status_code == 401
    assert client.post(f"/api/decide?token={TOKEN}", json=body).status_code == 401  # the query is not enough
    assert client.post("/api/decide", json=body, headers={TOKEN_HEADER: "y" * 30}).status_code == 401
    assert judge.pending() == 2


@pytest.mark.parametrize(
    "headers, status",
    [
        ({"Origin": "http://evil.example"}, 403),
        ({"Origin": "http://localhost:9999"}, 403),  # another port is another origin
        ({"Origin": "null"}, 403),
        ({"Sec-Fetch-Site": "cross-site"}, 403),
        ({"Sec-Fetch-Site": "same-site"}, 403),
        ({"Sec-Fetch-Site": "none"}, 403),
    ],
)
def test_cross_origin_post_is_refused(judge, headers, status):
    (ep0,) = offers_of(0)
    judge.offer(ep0)
    client = judge.app.test_client()
    base = {TOKEN_HEADER: TOKEN}
    response = client.post("/api/decide", json={"offer_id": 0, "decision": "accept"}, headers=base | headers)
    assert response.status_code == status and response.is_json
    assert judge.pending() == 2 and judge.poll() == []


def test_post_must_be_json(judge):
    (ep0,) = offers_of(0)
    judge.offer(ep0)
    client = judge.app.test_client()
    headers = {TOKEN_HEADER: TOKEN}
    # the two encodings a cross-site <form> can send without a preflight
    form = client.post("/api/decide", data={"offer_id": "0", "decision": "accept"}, headers=headers)
    text = client.post(
        "/api/decide",
        data='{"offer_id": 0, "decision": "accept"}',
        content_type="text/plain",
        headers=headers,
    )
    assert form.status_code == 415 and text.status_code == 415
    assert judge.pending() == 2


def test_foreign_host_header_is_refused(judge):
    """DNS rebinding: a name that resolves to 127.0.0.1 but is not a loopback name."""
    client = judge.app.test_client()
    response = client.get("/api/state", headers={TOKEN_HEADER: TOKEN, "Host": "evil.example:8000"})
    assert response.status_code == 403
    assert (
        client.get("/api/state", headers={TOKEN_HEADER: TOKEN, "Host": "127.0.0.1:1234"}).status_code == 200
    )


def test_cross_site_get_of_the_api_is_refused_but_navigation_is_not(judge):
    client = judge.app.test_client()
    cross = {TOKEN_HEADER: TOKEN, "Sec-Fetch-Site": "cross-site"}
    assert client.get("/api/state", headers=cross).status_code == 403
    assert client.get(f"/?token={TOKEN}", headers={"Sec-Fetch-Site": "cross-site"}).status_code == 200


def test_responses_are_hardened(judge):
    response = judge.app.test_client().get(f"/?token={TOKEN}")
    assert "frame-ancestors 'none'" in response.headers["Content-Security-Policy"]
    assert response.headers["X-Frame-Options"] == "DENY"
    assert response.headers["Referrer-Policy"] == "no-referrer"
    assert response.headers["Cache-Control"] == "no-store"
    assert TOKEN in response.get_data(as_text=True)  # the page's scripts and assets carry it
    assert "http" not in response.get_data(as_text=True)  # nothing from elsewhere


def test_no_cors_preflight_is_granted(judge):
    response = judge.app.test_client().options(
        "/api/decide",
        headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"},
    )
    assert response.status_code in (401, 403, 405)
    assert "Access-Control-Allow-Origin" not in response.headers


# ------------------------------------------------------------------------------------------- plot files


def test_plots_are_served_only_from_the_offers_dir(tmp_path):
    offers_dir = tmp_path / "run" / "offers"
    offers_dir.mkdir(parents=True)
    (offers_dir / "episode_000000.png").write_bytes(PNG)
    secret = tmp_path / "secret.png"
    secret.write_bytes(PNG)
    judge = BrowserJudge(token=TOKEN, decision_log=tmp_path / "run" / "decisions.jsonl")
    try:
        assert judge.offers_dir == offers_dir.resolve()
        (inside,) = offers_of(0, plot=str(offers_dir / "episode_000000.png"))
        (outside,) = offers_of(1, first_id=2, plot=str(offers_dir / ".." / ".." / "secret.png"))
        judge.offer(inside + outside)
        client = judge.app.test_client()
        response = client.get(f"/api/plot/0?token={TOKEN}")
        assert response.status_code == 200 and response.mimetype == "image/png" and response.data == PNG
        assert [a["plot_id"] for a in state(client)["head"]["agents"]] == [0, 0]  # one picture for both
        assert client.get(f"/api/plot/1?token={TOKEN}").status_code == 200
        assert client.get(f"/api/plot/2?token={TOKEN}").status_code == 404  # outside the offers dir
        assert client.get(f"/api/plot/9?token={TOKEN}").status_code == 404  # no such offer
        post(client, 0, "accept")
        post(client, 1, "accept")
        assert client.get(f"/api/plot/0?token={TOKEN}").status_code == 404  # decided: no longer served
        for path in (
            "/api/plot/..%2F..%2Fsecret.png",
            "/api/plot/-1",
            "/static/..%2Fjudge.py",
            "/static/index.html",
        ):
            assert client.get(f"{path}?token={TOKEN}").status_code == 404, path
        assert client.get(f"/static/app.js?token={TOKEN}").mimetype == "text/javascript"
    finally:
        judge.close()


def test_agents_drawn_apart_get_their_own_picture(tmp_path):
    offers_dir = tmp_path / "offers"
    offers_dir.mkdir()
    judge = BrowserJudge(token=TOKEN, offers_dir=offers_dir)
    try:
        (ep0,) = offers_of(0)
        for o in ep0:
            o.plot_path = str(offers_dir / f"episode_000000_{o.agent}.png")
            Path(o.plot_path).write_bytes(PNG + o.agent.encode())
        judge.offer(ep0)
        client = judge.app.test_client()
        assert [a["plot_id"] for a in state(client)["head"]["agents"]] == [0, 1]
        assert client.get(f"/api/plot/1?token={TOKEN}").data.endswith(b"follower_0")
    finally:
        judge.close()


REPORT = {
    "episodes": 3,
    "budget": 10,
    "pool_capacity": 2000,
    "pool_fill": {"leader": 5.0, "follower": 0.0},
    "swaps": 0.0,
    "accepted": 1.0,
    "demo_returns": {"leader": 2.5, "follower": 1.75},
    "learning_curve": {"leader_0": [1.25, 2.0, 3.0], "follower_0": [0.5, 1.0, 1.5]},
}


def test_page_shows_no_returns_by_default(judge):
    """The person judges by eye: no evaluation return, no demonstrations' return, no learning curve."""
    (ep0,) = offers_of(0)
    judge.offer(ep0)
    judge.report_progress(copy.deepcopy(REPORT))
    client = judge.app.test_client()
    s = state(client)
    assert s["show_returns"] is False
    assert sorted(s["head"]["agents"][0]) == [
        "agent",
        "group",
        "min_wall_distance",
        "offer_id",
        "outcome",
        "plot_id",
        "steps",
    ]
    assert s["progress"] == {
        "episodes": 3,
        "episodes_finished": 3,
        "budget": 10,
        "pool_capacity": 2000,
        "pool_fill": {"leader": 5.0, "follower": 0.0},
        "swaps": 0.0,
        "accepted": 1.0,
        "has_curve": False,
    }
    assert "return" not in json.dumps({k: v for k, v in s.items() if k != "show_returns"})
    response = client.get(f"/api/curve.png?token={TOKEN}")
    assert response.status_code == 404 and response.get_json()["error"] == "hidden"


def test_page_shows_returns_with_the_option(tmp_path):
    judge = make_judge("browser", token=TOKEN, show_returns=True)
    try:
        (ep0,) = offers_of(0)  # 5 steps of reward 1 against demonstrations of 4 steps of 0.5
        judge.offer(ep0)
        judge.report_progress(copy.deepcopy(REPORT))
        s = state(judge.app.test_client())
        assert s["show_returns"] is True
        agent = s["head"]["agents"][0]
        assert (agent["eval_return"], agent["demo_return"]) == (5.0, 2.0)
        assert (
            s["progress"]["demo_returns"] == {"leader": 2.5, "follower": 1.75} and s["progress"]["has_curve"]
        )
    finally:
        judge.close()


def test_learning_curve_is_drawn_from_the_last_report_and_cached(tmp_path):
    judge = BrowserJudge(token=TOKEN, show_returns=True)
    try:
        _check_learning_curve(judge)
    finally:
        judge.close()


def _check_learning_curve(judge):
    client = judge.app.test_client()
    assert client.get(f"/api/curve.png?token={TOKEN}").status_code == 404
    report = {
        "episodes": 3,
        "budget": 10,
        "pool_capacity": 2000,
        "pool_fill": {"leader": 5.0, "follower": 0.0},
        "swaps": 0.0,
        "accepted": 1.0,
        "demo_returns": {"leader": 2.0, "follower": float("nan")},
        "learning_curve": {"leader_0": [1.0, 2.0, 3.0], "follower_0": [0.5, 1.0, 1.5]},
    }
    judge.report_progress(report)
    report["learning_curve"]["leader_0"].append(99.0)  # the judge keeps its own copy
    first = client.get(f"/api/curve.png?token={TOKEN}")
    assert first.status_code == 200 and first.data.startswith(b"\x89PNG")
    judge.report_progress(report)
    assert client.get(f"/api/curve.png?token={TOKEN}").data == first.data  # redrawn at most every few s
    progress = state(client)["progress"]
    assert progress["pool_fill"] == {"leader": 5.0, "follower": 0.0} and progress["has_curve"]
    assert progress["demo_returns"]["follower"] is None  # NaN is not JSON


# ------------------------------------------------------------------------------------------------- queue


def test_drop_oldest_drops_whole_waiting_episodes_never_the_one_on_screen(tmp_path, caplog):
    judge = BrowserJudge(
        token=TOKEN,
        max_pending=2,
        show_at_once=1,
        on_full="drop_oldest",
        decision_log=tmp_path / "decisions.jsonl",
    )
    try:
        ep0, ep1, ep2, ep3 = offers_of(0, 1, 2, 3)
        with caplog.at_level(logging.WARNING, logger="magaisil.judges.browser.judge"):
            for offers in (ep0, ep1, ep2, ep3):
                judge.offer(offers)
        assert "dropped episode 1" in caplog.text and "dropped episode 2" in caplog.text
        client = judge.app.test_client()
        s = state(client)
        assert s["head"]["episode"] == 0 and s["queue"]["waiting_episodes"] == [3]
        dropped = [(d.offer_id, d.source) for d in judge.poll()]
        assert dropped == [(2, "dropped"), (3, "dropped"), (4, "dropped"), (5, "dropped")]
        assert [d["source"] for d in log_lines(tmp_path / "decisions.jsonl")] == ["dropped"] * 4
        assert post(client, 2, "accept").get_json()["error"] == "already_decided"
    finally:
        judge.close()


def test_an_episode_is_never_split_by_the_bound(judge):
    small = BrowserJudge(token=TOKEN, max_pending=2, show_at_once=1)
    try:
        ep0, ep1 = offers_of(0, 1, followers=3)  # 4 offers each
        small.offer(ep0)
        small.offer(ep1)  # nothing older waits: admitted whole although it exceeds max_pending
        assert state(small.app.test_client())["queue"]["waiting_offers"] == 4
        assert small.poll() == []
    finally:
        small.close()


def test_wait_blocks_offer_until_the_person_decides(tmp_path, caplog):
    judge = BrowserJudge(token=TOKEN, max_pending=2, on_full="wait", show_at_once=1)
    try:
        ep0, ep1, ep2 = offers_of(0, 1, 2)
        judge.offer(ep0)
        judge.offer(ep1)
        done = threading.Event()
        with caplog.at_level(logging.WARNING, logger="magaisil.judges.browser.judge"):
            worker = threading.Thread(target=lambda: (judge.offer(ep2), done.set()), daemon=True)
            worker.start()
            client = judge.app.test_client()
            time.sleep(0.3)
            assert not done.is_set() and state(client)["queue"]["training_waits"]
            assert post(client, 0, "accept").status_code == 200
            time.sleep(0.2)
            assert not done.is_set()  # episode 0 is still on screen: its follower is undecided
            assert post(client, 1, "skip").status_code == 200
            assert done.wait(2.0)
        assert "training waits for the trainer (on_full=wait)" in caplog.text
        s = state(client)
        assert s["head"]["episode"] == 1 and s["queue"]["waiting_episodes"] == [2]
        assert not s["queue"]["training_waits"]
        assert [(d.offer_id, d.accepted, d.source) for d in judge.poll()] == [
            (0, True, "browser"),
            (1, None, "browser"),
        ]
    finally:
        judge.close()


def test_a_stop_request_ends_the_wait_for_the_page():
    """Training blocked in offer() (on_full=wait) by a page nobody answers: SIGTERM ends the wait (the
    episode goes in over the limit), so the loop can checkpoint and exit 143."""
    judge = BrowserJudge(token=TOKEN, max_pending=2, on_full="wait", show_at_once=1)
    try:
        ep0, ep1, ep2 = offers_of(0, 1, 2)
        judge.offer(ep0)
        judge.offer(ep1)
        timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM))
        with StopOnSignals() as stop:
            timer.start()
            t0 = time.monotonic()
            judge.offer(ep2)
            waited = time.monotonic() - t0
            assert stop.received == "SIGTERM" and stop.exit_code == 143
        timer.join()
        assert 0.25 < waited < 3.0
        s = state(judge.app.test_client())
        assert s["queue"]["waiting_episodes"] == [1, 2] and not s["queue"]["training_waits"]
    finally:
        judge.close()


def test_sigterm_while_training_waits_for_the_page_checkpoints_and_exits_143(tmp_path, empty_db):
    """The command line: training waits for a page nobody answers (on_full=wait, no timeout); SIGTERM then
    stops it with a checkpoint, one line and exit code 143, as it does while training runs."""
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    run_dir = tmp_path / "run"
    args = [o for o in LOOP if not o.startswith(("trainer.timeout_s", "episodes", "progress"))]
    args += ["trainer.timeout_s=null", "trainer.offer_failed=true", "episodes=100000", "progress=false"]
    args += [f"run_dir={run_dir}", f"mlflow.tracking_uri=sqlite:///{tmp_path}/mlflow.db"]
    env = {**os.environ, "PYTHONPATH": str(Path(CONF_DIR).parent)}
    env.pop("HYDRA_FULL_ERROR", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "magaisil.train", *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines: list[str] = []
    try:
        for line in proc.stdout:  # until training waits for the page
            lines.append(line)
            if "training waits for the trainer (on_full=wait)" in line:
                break
        assert proc.poll() is None, "".join(lines)
        time.sleep(1.0)  # blocked in offer(): before the fix, SIGTERM changed nothing here
        proc.send_signal(signal.SIGTERM)
        rest, _ = proc.communicate(timeout=120)
    finally:
        proc.kill()
    out = "".join(lines) + rest
    assert proc.returncode == 143, out[-3000:]
    state_ = load_checkpoint(run_dir)
    n = state_["counters"]["episodes"]
    assert out.strip().splitlines()[-1] == f"interrupted after {n} episodes; resume={run_dir}"
    assert "Traceback" not in out and state_["closed"] is False


def test_wait_gives_up_when_the_judge_closes(tmp_path):
    judge = BrowserJudge(token=TOKEN, max_pending=2, on_full="wait", show_at_once=1)
    ep0, ep1, ep2 = offers_of(0, 1, 2)
    judge.offer(ep0)
    judge.offer(ep1)
    errors: list[BaseException] = []

    def blocked() -> None:
        try:
            judge.offer(ep2)
        except RuntimeError as err:
            errors.append(err)

    worker = threading.Thread(target=blocked, daemon=True)
    worker.start()
    time.sleep(0.2)
    judge.close()
    worker.join(2.0)
    assert not worker.is_alive() and "closed" in str(errors[0])


def test_timeout_turns_the_episode_on_screen_into_no_answer(tmp_path):
    judge = BrowserJudge(
        token=TOKEN, timeout_s=0.2, show_at_once=1, decision_log=tmp_path / "decisions.jsonl"
    )
    try:
        ep0, ep1 = offers_of(0, 1)
        judge.offer(ep0 + ep1)
        client = judge.app.test_client()
        assert post(client, 0, "accept").status_code == 200
        assert 0 < state(client)["head"]["seconds_left"] <= 0.2
        time.sleep(0.25)
        assert state(client)["head"]["episode"] == 1  # episode 1 got a fresh deadline
        assert [(d.offer_id, d.accepted, d.source) for d in judge.poll()] == [
            (0, True, "browser"),
            (1, None, "timeout"),
        ]
        assert post(client, 1, "accept").get_json()["error"] == "already_decided"
        assert [d["source"] for d in log_lines(tmp_path / "decisions.jsonl")] == ["browser", "timeout"]
    finally:
        judge.close()


def test_several_followers_are_one_episode(judge):
    (ep0,) = offers_of(0, followers=3)
    judge.offer(ep0)
    client = judge.app.test_client()
    head = state(client)["head"]
    assert [a["agent"] for a in head["agents"]] == ["leader_0", "follower_0", "follower_1", "follower_2"]
    assert head["agents"][2]["mean_leader_distance"] == 18.0
    for offer_id, choice in ((2, "accept"), (0, "reject"), (3, "skip"), (1, "accept")):
        assert post(client, offer_id, choice).status_code == 200
    assert state(client)["head"] is None
    assert [(d.agent, d.accepted) for d in judge.poll()] == [
        ("follower_1", True),
        ("leader_0", False),
        ("follower_2", None),
        ("follower_0", True),
    ]


def test_offering_a_decided_offer_again_returns_the_same_answer(judge, tmp_path):
    (ep0,) = offers_of(0)
    judge.offer(ep0)
    client = judge.app.test_client()
    post(client, 0, "accept")
    post(client, 1, "reject")
    judge.poll()
    judge.offer(ep0)
    assert [(d.offer_id, d.accepted) for d in judge.poll()] == [(0, True), (1, False)]
    assert state(client)["head"] is None and len(log_lines(tmp_path / "decisions.jsonl")) == 2


# ------------------------------------------------------------------------------------------------ resume


def test_resume_loses_no_label_and_replays_none(tmp_path):
    """Decisions made after the checkpoint are replayed once after a crash; nothing is asked again."""
    log_path = tmp_path / "decisions.jsonl"
    first = BrowserJudge(token=TOKEN, decision_log=log_path, show_at_once=1)
    wired = make_magaisil(first)
    wired.on_episodes([episode(0), episode(1)])  # offers 0-3
    checkpoint = copy.deepcopy(
        {
            "algorithm": wired.algo.seed_state_dict(0),
            "desk": wired.desk.state_dict(),
            "store": wired.algo.slots[0].store.state_dict(),
        }
    )
    client = first.app.test_client()
    assert post(client, 0, "accept").status_code == 200  # a pending offer of the checkpoint
    wired.on_episodes([episode(2)])  # offers 4, 5: made after the checkpoint
    assert post(client, 1, "reject").status_code == 200
    assert post(client, 4, "accept").status_code == 200
    wired.on_episodes([])
    assert wired.pool.fill("leader") == 10  # applied before the crash, then lost with it
    first.close()  # the crash: nothing after the checkpoint survives but the decision log

    second = BrowserJudge(token=TOKEN, decision_log=log_path, show_at_once=1)
    try:
        resumed = make_magaisil(second)  # as TrainingLoop._load: store, algorithm, desk, then the log
        resumed.algo.slots[0].store.load_state_dict(checkpoint["store"])
        resumed.algo.load_seed_state_dict(0, checkpoint["algorithm"])
        resumed.desk.load_state_dict(checkpoint["desk"])
        resumed.desk.resume()
        assert resumed.pool.fill("leader") == 0  # the log's decisions wait for the poll, as live ones
        resumed.on_episodes([episode(2)])  # regenerates episode 2: offers 0 and 4 settled from the log
        assert resumed.pool.fill("leader") == 10
        client = second.app.test_client()
        s = state(client)
        assert s["head"]["episode"] == 1 and s["queue"]["waiting_episodes"] == [2]  # offers 2, 3 and 5
        assert [a["offer_id"] for a in s["head"]["agents"]] == [2, 3]
        for offer_id in (0, 1, 4):
            assert post(client, offer_id, "accept").get_json()["error"] == "not_pending"
        assert post(client, 2, "accept").status_code == 200
        resumed.on_episodes([])
        assert resumed.pool.fill("leader") == 15
        assert resumed.desk.accepted == 3 and resumed.desk.decided == 4
        assert [d.offer_id for d in DecisionLog(log_path).read()] == [0, 1, 4, 2]
    finally:
        second.close()


def test_closed_offers_are_not_logged(tmp_path):
    judge = BrowserJudge(token=TOKEN, decision_log=tmp_path / "decisions.jsonl")
    (ep0,) = offers_of(0)
    judge.offer(ep0)
    judge.close()
    assert [(d.offer_id, d.source) for d in judge.poll()] == [(0, "closed"), (1, "closed")]
    assert not (tmp_path / "decisions.jsonl").exists() or log_lines(tmp_path / "decisions.jsonl") == []
    with pytest.raises(RuntimeError, match="closed"):
        judge.offer(ep0)


# --------------------------------------------------------------------------------------- real HTTP, close


def http(url: str, token: str | None = None, data: bytes | None = None) -> tuple[int, dict]:
    headers = {"Content-Type": "application/json"} if data is not None else {}
    if token is not None:
        headers[TOKEN_HEADER] = token
    try:
        with urllib.request.urlopen(urllib.request.Request(url, data=data, headers=headers), timeout=5) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


def test_real_server_on_loopback_and_close_stops_it(capsys):
    judge = BrowserJudge(token=TOKEN)
    assert judge.url == f"http://127.0.0.1:{judge.port}/?token={TOKEN}"
    assert judge.url in capsys.readouterr().out
    base = f"http://127.0.0.1:{judge.port}"
    (ep0,) = offers_of(0)
    judge.offer(ep0)
    assert http(f"{base}/api/state")[0] == 401
    assert http(f"{base}/api/state", TOKEN)[1]["head"]["episode"] == 0
    body = json.dumps({"offer_id": 0, "decision": "accept"}).encode()
    assert http(f"{base}/api/decide", TOKEN, body)[0] == 200
    assert http(f"{base}/api/decide", TOKEN, body)[0] == 409
    start = time.monotonic()
    judge.close()
    judge.close()  # twice is harmless
    assert time.monotonic() - start < 3.0
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", judge.port), timeout=1).close()
    assert [d.offer_id for d in judge.poll()] == [0, 1]


def test_binding_beyond_loopback_needs_allow_remote(caplog):
    with pytest.raises(ValueError, match="allow_remote"):
        BrowserJudge(host="0.0.0.0")
    with caplog.at_level(logging.WARNING, logger="magaisil.judges.browser.judge"):
        judge = BrowserJudge(host="0.0.0.0", allow_remote=True)
    judge.close()
    assert "reachable from the network" in caplog.text


def test_arguments_are_validated():
    for kwargs, match in [
        ({"max_pending": 0}, "max_pending"),
        ({"on_full": "block"}, "on_full"),
        ({"timeout_s": 0}, "timeout_s"),
        ({"token": "short"}, "token"),
        ({"token": "has spaces in it and more"}, "token"),
        ({"port": 70000}, "port"),
    ]:
        with pytest.raises(ValueError, match=match):
            BrowserJudge(**kwargs)


def test_busy_port_raises_naming_it():
    taken = BrowserJudge(token=TOKEN)
    try:
        with pytest.raises(OSError, match=f"127.0.0.1:{taken.port}"):
            BrowserJudge(port=taken.port)
    finally:
        taken.close()


def test_make_judge_builds_the_browser_judge(tmp_path):
    judge = make_judge("browser", max_pending=4, decision_log=str(tmp_path / "d.jsonl"))
    try:
        assert isinstance(judge, BrowserJudge) and judge.max_pending == 4 and judge.show_returns is False
        assert judge.offers_dir == (tmp_path / "offers").resolve()
        assert judge.url == f"http://127.0.0.1:{judge.port}/?token={judge.token}" and len(judge.token) >= 16
        assert judge.poll() == [] and judge.pending() == 0
    finally:
        judge.close()


# ------------------------------------------------------------------------------ through the training loop
# A real ``train(cfg)`` with ``trainer=browser`` runs in a thread; this test is the person, reaching the page
# over HTTP only. With ``on_full=wait`` and two waiting offers at most, training waits for the person, and
# the person answers only while it waits: every answer is then given before the loop's next poll, so where
# in the loop it is applied is fixed, and the run is as reproducible as one with a simulated trainer.

LOOP = [
    "algo=magaisil",
    "trainer=browser",
    f"trainer.token={TOKEN}",
    "trainer.max_pending=2",
    "trainer.on_full=wait",
    "trainer.show_at_once=1",  # the person answers the one episode on screen whenever training waits
    "trainer.timeout_s=30",  # a test that stops answering fails instead of hanging the loop
    "num_envs=4",
    "rollout_steps=16",
    "checkpoint_every=2",
    "torch_threads=1",
    "progress=false",
    "task.goal=[40.0,0.0]",
    "algo.pool_capacity=40",
    "algo.discriminator.batch_size=64",
    "algo.bc_batch_size=64",
    "algo.bc_warmstart_steps=10",
    "algo.bc_on_swap_steps=5",
    "plot_every=0",
    "episodes=16",
]


def choose(offer_id: int, agent: str) -> str:
    """The person's rule: every leader accepted (the pool fills and swaps), followers mixed."""
    if agent.startswith("leader"):
        return "accept"
    return ("accept", "reject", "skip")[offer_id % 3]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Person:
    """Watches the page of a training run and answers the episode on screen while training waits."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.base = f"http://127.0.0.1:{port}"
        self.shown: dict[int, dict] = {}  # offer id -> the agent's facts as the page showed them
        self.heads: list[int] = []  # offer ids in the order they were on screen
        self.progress: list[dict] = []  # every distinct progress report seen
        self.plots: dict[int, bytes] = {}  # plot id -> the served image
        self.states: list[dict] = []
        self.errors: list[BaseException] = []
        self.stop = threading.Event()

    def run(self) -> None:
        try:
            self._run()
        except BaseException as err:  # surfaced by the test
            self.errors.append(err)

    def _run(self) -> None:
        while not self.stop.is_set():
            try:
                status, s = http(f"{self.base}/api/state", TOKEN)
            except (urllib.error.URLError, ConnectionError):
                time.sleep(0.02)  # the page is not up yet, or already down
                continue
            if status != 200:
                time.sleep(0.02)
                continue
            self.states.append(s)
            if s["progress"] is not None and (not self.progress or self.progress[-1] != s["progress"]):
                self.progress.append(s["progress"])
            head = s["head"]
            if head is None or not s["queue"]["training_waits"]:
                time.sleep(0.01)
                continue
            for agent in head["agents"]:
                facts = {k: v for k, v in agent.items() if k != "outcome"}
                self.shown.setdefault(agent["offer_id"], facts)
                if agent["plot_id"] is not None and agent["plot_id"] not in self.plots:
                    with urllib.request.urlopen(
                        f"{self.base}/api/plot/{agent['plot_id']}?token={TOKEN}"
                    ) as r:
                        self.plots[agent["plot_id"]] = r.read()
            for agent in head["agents"]:
                if agent["outcome"] != "pending":
                    continue
                self.heads.append(agent["offer_id"])
                body = json.dumps({"offer_id": agent["offer_id"], "decision": choose(**agent_args(agent))})
                code, answer = http(f"{self.base}/api/decide", TOKEN, body.encode())
                assert code == 200, answer


def agent_args(agent: dict) -> dict:
    return {"offer_id": agent["offer_id"], "agent": agent["agent"]}


def train_with_person(root: Path, name: str, *overrides: str, port: int | None = None) -> tuple[dict, Person]:
    """``port``: the crashed run's when resuming (a resumed run serves the page on its saved config's)."""
    from magaisil.train import train

    port = free_port() if port is None else port
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose(
            "train",
            overrides=[
                *LOOP,
                f"trainer.port={port}",
                f"run_dir={root / name}",
                f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
                *overrides,
            ],
        )
    person = Person(port)
    watcher = threading.Thread(target=person.run, daemon=True)
    watcher.start()
    old = Path.cwd()
    os.chdir(root)  # MLflow's artifact root is relative to the working directory
    try:
        (result,) = train(cfg)
    finally:
        os.chdir(old)
        person.stop.set()
        watcher.join(5)
    assert not person.errors, person.errors
    return result, person


def metric(root: Path, run_id: str, key: str) -> dict[int, float]:
    from mlflow.tracking import MlflowClient

    return {
        m.step: m.value for m in MlflowClient(f"sqlite:///{root}/mlflow.db").get_metric_history(run_id, key)
    }


LOOP_METRICS = (
    "pool.fill_leader",
    "pool.fill_follower",
    "pool.swaps",
    "judge.accepted",
    "eval_return.leader_0",
)


@pytest.fixture(scope="module")
def person_run(tmp_path_factory, empty_db):
    """A training run judged on the default page; ``person.panel_titles``: the title of every figure the
    loop saved, by the path of its PNG."""
    from magaisil import plotting

    root = tmp_path_factory.mktemp("person")
    shutil.copy(empty_db, root / "mlflow.db")
    titles: dict[Path, str] = {}
    save = plotting.save_figure

    def saving_title(fig, path, **kwargs):
        titles[Path(path).resolve()] = fig.get_suptitle()
        return save(fig, path, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(plotting, "save_figure", saving_title)  # the loop imports it when it draws
        result, person = train_with_person(root, "A")
    person.panel_titles = titles
    return root, result, person


def test_the_default_pages_panels_show_no_evaluation_return(person_run):
    """The README's screenshot showed "evaluation return: ..." in the panel's title, which the
    default page (trainer.show_returns=false) must not. Every PNG the page served is one the loop drew,
    and each of those has a one-line title without the returns."""
    root, _, person = person_run
    drawn = {p.resolve(): p.read_bytes() for p in (root / "A" / "offers").glob("*.png")}
    assert drawn and set(drawn) <= set(person.panel_titles)
    assert person.plots and set(person.plots.values()) <= set(drawn.values())
    for path in drawn:
        title = person.panel_titles[path]
        assert "return" not in title and re.fullmatch(r"task1, [^\n]+ after \d+ steps", title), title


def test_browser_judge_in_the_training_loop(person_run):
    """Offers' plots are served, the page's pool equals the algorithm's after every batch, a swap happens."""
    root, result, person = person_run
    assert result["status"] == "FINISHED"
    log = log_lines(root / "A" / "decisions.jsonl")
    assert [d["offer_id"] for d in log] == person.heads  # one logged decision per answer, in order
    assert all(d["source"] == "browser" for d in log)
    assert [d["accepted"] for d in log] == [
        {"accept": True, "reject": False, "skip": None}[choose(d["offer_id"], d["agent"])] for d in log
    ]
    assert person.plots and all(png.startswith(b"\x89PNG\r\n\x1a\n") for png in person.plots.values())
    drawn = sorted(p.name for p in (root / "A" / "offers").glob("*.png"))
    assert len(drawn) >= result["episodes"] - 1  # one per finished episode, drawn by the loop
    run_id = result["mlflow_run_id"]
    fills = {g: metric(root, run_id, f"pool.fill_{g}") for g in ("leader", "follower")}
    swaps = metric(root, run_id, "pool.swaps")
    episodes_at = metric(root, run_id, "progress.episodes")  # a batch's frames step -> episodes by then

    def held(series: dict[int, float], frames: int) -> float:
        """A run-state series (logged at each batch's last frame) at the end of the batch holding
        ``frames`` (an episode's metrics are logged at the frame it ended)."""
        return [v for s, v in sorted(series.items()) if s >= frames][0]

    checked = 0
    for p in person.progress:  # the page's report after a batch vs what the algorithm logged for a batch
        logged = [
            ({g: held(fills[g], f) for g in fills}, held(swaps, f))
            for f, episodes in episodes_at.items()
            if episodes == p["episodes"]
        ]
        assert (p["pool_fill"], p["swaps"]) in logged, p["episodes"]
        assert p["pool_capacity"] == 40
        checked += 1
    assert checked >= 2
    assert max(p["swaps"] for p in person.progress) >= 1  # accepted leaders filled the pool and swapped
    assert max(swaps.values()) >= 1
    # shown by default: no evaluation return, no demonstrations' return, no learning curve
    for s in person.states:
        assert s["show_returns"] is False
        assert "return" not in json.dumps({k: v for k, v in s.items() if k != "show_returns"})


def test_person_judge_resumed_through_the_training_loop(person_run, tmp_path, empty_db):
    """Crash after batch 3 (checkpoint at batch 2), resume: the decisions logged before the crash are
    applied where the uninterrupted run applied them, to the same trajectories, and none is asked again."""
    root_a, a, person_a = person_run
    root = tmp_path
    shutil.copy(empty_db, root / "mlflow.db")
    crashed, before = train_with_person(root, "B", "stop_after_batches=3")
    assert crashed["status"] == "KILLED"
    logged = log_lines(root / "B" / "decisions.jsonl")
    decided_before = {d["offer_id"] for d in logged}
    at_checkpoint = load_checkpoint(root / "B")["counters"]["episodes"]
    assert max(decided_before) >= 2 * at_checkpoint  # some answers were to offers made after it
    b, after = train_with_person(root, "B", f"resume={root / 'B'}", port=before.port)
    assert b["status"] == "FINISHED" and b["mlflow_run_id"] == crashed["mlflow_run_id"]

    assert not decided_before & set(after.shown)  # no decided offer is shown again
    assert untimed(log_lines(root / "B" / "decisions.jsonl")) == untimed(
        log_lines(root_a / "A" / "decisions.jsonl")
    )
    for key in LOOP_METRICS:  # applied at the same point of the loop: every logged value is the same
        assert metric(root, b["mlflow_run_id"], key) == metric(root_a, a["mlflow_run_id"], key), key
    for offer_id, facts in {**before.shown, **after.shown}.items():  # the same trajectories behind the ids
        assert facts == person_a.shown[offer_id], offer_id
    for key in ("episodes", "batches", "last50", "demo_returns"):
        assert b[key] == a[key], key
