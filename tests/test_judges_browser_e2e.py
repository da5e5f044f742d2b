"""The review page in a real headless Chromium (Selenium + Debian's chromium and chromium-driver).

A BrowserJudge is attached to a real MAGAISIL (and so its self-imitation pool); the test sees
the candidate's plot, accepts the leader by button and rejects the follower by keyboard, checks the pool
and the decision log, then reloads, presses again and double-clicks, and checks nothing happened twice.
Skipped, with the reason, when selenium or the browser binaries are missing.
"""

from __future__ import annotations

import json
from contextlib import ExitStack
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
from magaisil.envs.geometry import load_task
from magaisil.envs.torchrl_env import FormationEnv
from magaisil.judges import OfferDesk
from magaisil.judges.asking import AskPolicy
from magaisil.judges.browser import BrowserJudge
from magaisil.judges.browser.headless import headless_chromium, missing_binaries
from magaisil.plotting import plot_episode_panel, save_figure
from magaisil.train import CONF_DIR

webdriver = pytest.importorskip(
    "selenium.webdriver", reason="selenium is not installed (pip install selenium)"
)
from selenium.common.exceptions import StaleElementReferenceException  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

STEPS = 30
DEMOS = Path(CONF_DIR).parent / "datasets" / "task1_suboptimal.pt"

missing = missing_binaries()
if missing:
    pytest.skip(
        f"browser binaries missing: {missing} (apt-get install chromium chromium-driver)",
        allow_module_level=True,
    )


def trajectory(agent: str, x0: float) -> AgentTrajectory:
    """A straight run along task1's first pipe section."""
    follower = agent.startswith("follower")
    t = np.arange(STEPS + 1, dtype=np.float32)
    return AgentTrajectory(
        agent=agent,
        group="follower" if follower else "leader",
        observations=np.zeros((STEPS, 8 if follower else 6), np.float32),
        actions=np.full(STEPS, 2, np.int64),
        eval_rewards=np.full(STEPS, 0.9, np.float32),
        positions=np.stack([x0 + 1.5 * t, np.zeros_like(t)], axis=1),
        headings=np.zeros(STEPS + 1, np.float32),
        wall_distance=np.full(STEPS, 15.0, np.float32),
        leader_distance=np.full(STEPS, 18.0, np.float32) if follower else None,
        heading_deviation=np.full(STEPS, 0.05, np.float32) if follower else None,
    )


def episode(number: int, success: bool = False) -> Episode:
    agents = {"leader_0": trajectory("leader_0", 18.0), "follower_0": trajectory("follower_0", 0.0)}
    return Episode(number, "task1", "success" if success else "truncated", success, agents)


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


def report(wired: Wired) -> None:
    """What the training loop reports to the judge after each batch."""
    algo = wired.algo
    wired.desk.judge.report_progress(
        {
            "episodes": 2,
            "budget": 10,
            **wired.pool.status(),  # capacity, fill, swaps
            "accepted": float(wired.desk.accepted),
            "demo_returns": {g: wired.pool.store.mean_episode_return(g) for g in algo.groups},
            "learning_curve": {"leader_0": [20.0, 27.0], "follower_0": [19.0, 27.0]},
        }
    )


@pytest.fixture(scope="module")
def driver():
    with ExitStack() as stack:
        try:
            browser = stack.enter_context(headless_chromium(1400, 1200))
        except Exception as err:  # a browser that cannot start is an environment problem, reported as such
            pytest.skip(f"headless Chromium did not start: {err}")
        browser.set_page_load_timeout(20)
        browser.set_script_timeout(10)
        yield browser


@pytest.fixture(params=[1], ids=["one-at-once"])
def show_at_once(request) -> int:
    return request.param


@pytest.fixture
def run(tmp_path, show_at_once):
    """A real MAGAISIL (2 environments, Task I sub-optimal demonstrations) judged on the page; failed
    episodes are offered too (trainer.offer_failed=true), so these truncated ones reach the page."""
    task = load_task("task1")
    reference = episode(0)

    def plot_offer(ep: Episode) -> Path:
        fig = plot_episode_panel(task, ep, reference=reference)
        return save_figure(fig, tmp_path / "offers" / f"episode_{ep.episode:06d}.png", dpi=50)

    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=["num_envs=2", "algo=magaisil"])
    env = FormationEnv(task, env_config(OmegaConf.to_container(cfg.env, resolve=True)), num_envs=2, seed=0)
    store = DemoStore.load(DEMOS, device="cpu")
    algo = MAGAISIL([cfg], env, [store], torch.device("cpu"))
    judge = BrowserJudge(decision_log=tmp_path / "decisions.jsonl", show_at_once=show_at_once)
    desk = OfferDesk(judge, store, plot=plot_offer, policy=AskPolicy(offer_failed=True))
    yield Wired(algo, desk), tmp_path / "decisions.jsonl"
    judge.close()


def wait(driver, condition, timeout: float = 30.0):  # generous: make test runs two workers on 2 cores
    """Until ``condition`` holds; the page re-renders as it polls, so an element may go stale meanwhile."""
    waiter = WebDriverWait(
        driver, timeout, poll_frequency=0.05, ignored_exceptions=[StaleElementReferenceException]
    )
    return waiter.until(condition)


def attr(driver, selector: str, name: str) -> str | None:
    """An attribute read in one step, immune to a re-render between finding and reading."""
    return driver.execute_script(
        "const e = document.querySelector(arguments[0]); return e ? e.getAttribute(arguments[1]) : null;",
        selector,
        name,
    )


def button(driver, agent: str, choice: str):
    return wait(
        driver,
        lambda d: d.find_element(
            By.CSS_SELECTOR, f'.agent[data-agent="{agent}"] button[data-choice="{choice}"]'
        ),
    )


def plot_loaded(driver) -> bool:
    return driver.execute_script(
        "const i = document.getElementById('plot'); return i.complete && i.naturalWidth > 0"
    )


def title(driver) -> str:
    return driver.find_element(By.ID, "cand-title").text


def log_entries(path: Path) -> list[tuple[int, bool | None]]:
    return [(d["offer_id"], d["accepted"]) for d in map(json.loads, path.read_text().splitlines())]


def test_review_page_in_chromium(driver, run):
    wired, log_path = run
    wired.on_episodes([episode(5), episode(6)])  # offers 0, 1 (episode 5) and 2, 3 (episode 6), with plots
    report(wired)

    driver.get(wired.desk.judge.url)
    wait(driver, lambda d: title(d) == "Episode 5" and plot_loaded(d))
    assert driver.execute_script("return document.getElementById('plot').naturalWidth") > 300
    cards = driver.find_elements(By.CSS_SELECTOR, ".agent")
    assert [c.get_attribute("data-agent") for c in cards] == ["leader_0", "follower_0"]
    assert "ended: truncated" in driver.find_element(By.ID, "cand-end").text
    assert attr(driver, ".agent.selected", "data-agent") == "leader_0"

    # accept the leader with its button, reject the follower with the keyboard
    button(driver, "leader_0", "accept").click()
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, '.agent.done.accepted[data-agent="leader_0"]'))
    assert attr(driver, ".agent.selected", "data-agent") == "follower_0"
    ActionChains(driver).send_keys("r").perform()
    wait(driver, lambda d: title(d) == "Episode 6" and plot_loaded(d))
    assert log_entries(log_path) == [(0, True), (1, False)]  # logged before training applies it

    wired.on_episodes([])  # the next batch polls and fills the pool
    report(wired)
    assert wired.pool.fill("leader") == STEPS and wired.pool.fill("follower") == 0
    wait(driver, lambda d: attr(d, '.pool[data-group="leader"]', "data-fill") == str(STEPS))
    assert attr(driver, '.pool[data-group="follower"]', "data-fill") == "0"
    # by default the person judges by eye: no returns, no learning curve (trainer.show_returns=false)
    assert driver.execute_script("return document.getElementById('curve-panel').hidden")
    page_text = driver.find_element(By.TAG_NAME, "body").text
    assert "return" not in page_text.lower()
    keys = driver.execute_script("return document.getElementById('keys-list').innerText")
    assert [line for line in keys.split("\n") if line.strip()][:6] == [
        "a",
        "accept the selected agent",
        "r",
        "reject the selected agent",
        "s",
        "skip it (no answer)",
    ]

    # reload, then press again for the decided leader as a stale page would: a clear answer, no change
    driver.refresh()
    wait(driver, lambda d: title(d) == "Episode 6" and plot_loaded(d))
    history = driver.execute_script("return document.getElementById('history').innerText")
    assert "episode 5 leader_0 accepted" in history and "episode 5 follower_0 rejected" in history
    result = driver.execute_async_script(
        "const done = arguments[arguments.length - 1]; window.magaisil.decide(0, 'reject').then(done);"
    )
    assert result["status"] == 409 and result["body"]["error"] == "already_decided"
    toast = driver.execute_script("return document.getElementById('toast').textContent")
    assert "already accepted" in toast and "nothing changed" in toast

    # a double click on episode 6's leader is one decision; the arrow key reaches the follower
    ActionChains(driver).double_click(button(driver, "leader_0", "accept")).perform()
    wait(driver, lambda d: d.find_elements(By.CSS_SELECTOR, '.agent.done.accepted[data-agent="leader_0"]'))
    ActionChains(driver).send_keys(Keys.ARROW_LEFT).send_keys("s").perform()
    wait(driver, lambda d: title(d) == "No candidate waiting")

    wired.on_episodes([])
    assert log_entries(log_path) == [(0, True), (1, False), (2, True), (3, None)]
    assert wired.pool.fill("leader") == 2 * STEPS and wired.pool.fill("follower") == 0
    assert wired.desk.accepted == 2 and wired.desk.decided == 3 and not wired.desk.pending
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE" and "409" not in e["message"]]
    assert errors == []


def pace(driver) -> dict[str, str]:
    return driver.execute_script(
        "const out = {}; for (const e of document.querySelectorAll('#pace [data-count]'))"
        " out[e.dataset.count] = e.querySelector('b').textContent; return out;"
    )


@pytest.mark.parametrize("show_at_once", [3], ids=["three-at-once"], indirect=True)
def test_several_episodes_judged_at_once_with_the_keyboard_only(driver, run):
    """Three episodes side by side, six trajectories: six key presses, each logged with its times."""
    wired, log_path = run
    wired.on_episodes([episode(1), episode(2), episode(3), episode(4)])  # the 4th waits off screen
    report(wired)
    driver.get(wired.desk.judge.url)
    wait(driver, lambda d: title(d) == "Episodes 1, 2, 3" and plot_loaded(d))
    columns = driver.find_elements(By.CSS_SELECTOR, ".episode")
    assert [c.get_attribute("data-episode") for c in columns] == ["1", "2", "3"]
    assert len(driver.find_elements(By.CSS_SELECTOR, ".episode img.thumb")) == 3
    assert attr(driver, ".agent.selected", "data-offer") == "0"
    # the page's header counts the queued episodes, not only what training reported (2)
    assert driver.find_element(By.ID, "training-text").text == "training episode 5 of 10"
    assert pace(driver)["pending"] == "8"

    keys = "arsa"  # episode 1: leader a, follower r; episode 2: leader s, follower a
    for i, key in enumerate(keys):
        ActionChains(driver).send_keys(key).perform()
        # the selection moves on at the key press: no waiting for the server before the next key
        wait(driver, lambda d, n=i + 1: attr(d, ".agent.selected", "data-offer") == str(n))
    wait(driver, lambda d: log_path.exists() and len(log_entries(log_path)) == 4)
    # episodes 1 and 2 are decided: the one waiting came on screen behind episode 3. The page must show
    # that before a digit is pressed, since a digit names a column of what is on screen.
    wait(driver, lambda d: title(d) == "Episodes 3, 4")
    ActionChains(driver).send_keys("2").perform()  # jump to the second column's leader, then reject both
    ActionChains(driver).send_keys("r").perform()
    wait(driver, lambda d: len(log_entries(log_path)) == 5)
    ActionChains(driver).send_keys("r").perform()
    wait(driver, lambda d: title(d) == "Episode 3")
    assert log_entries(log_path) == [(0, True), (1, False), (2, None), (3, True), (6, False), (7, False)]
    logged = [json.loads(line) for line in log_path.read_text().splitlines()]
    assert all(d["shown_at"] <= d["answered_at"] for d in logged)
    wait(driver, lambda d: pace(d)["answered"] == "6" and pace(d)["pending"] == "2")
    assert pace(driver)["dropped"] == "0"
    port = f":{wired.desk.judge.port}/"  # the module's browser also saw the previous test's page go away
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE" and port in e["message"]]
    assert errors == []  # no 409: no key went to an agent already decided
