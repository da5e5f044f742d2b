// The review page: polls the training process for the episode on screen and sends one decision per agent.
// Plain DOM code without a build step or third-party files; text goes in through textContent only.
"use strict";

(() => {
  const TOKEN = document.querySelector('meta[name="magaisil-token"]').content;
  const POLL_MS = 1000;
  const CURVE_MIN_MS = 5000; // the server redraws at most this often as well
  // key -> choice, the console trainer's keys too (magaisil/judges/keys.py, put in the page by the server)
  const KEYS = JSON.parse(document.querySelector('meta[name="magaisil-keys"]').content);
  const KEY_TEXT = { accept: "accept the selected agent", reject: "reject the selected agent", skip: "skip it (no answer)" };
  const OUTCOME_TEXT = {
    accepted: "accepted", rejected: "rejected", skipped: "skipped", timeout: "timed out", dropped: "dropped",
    closed: "not decided", sending: "sending…",
  };

  let state = null;
  let version = -1;
  let selected = null; // offer id of the selected agent
  let shownPlot = null; // offer id whose picture is shown
  let busy = false;
  let curveShown = -1;
  let curveAt = 0;
  let toastTimer = null;

  const $ = (id) => document.getElementById(id);
  const withToken = (url) => `${url}${url.includes("?") ? "&" : "?"}token=${encodeURIComponent(TOKEN)}`;
  const fmt = (x, digits = 1) => (x === null || x === undefined ? "–" : Number(x).toFixed(digits));

  function el(tag, className, text) {
    const node = document.createElement(tag);
    if (className) node.className = className;
    if (text !== undefined) node.textContent = text;
    return node;
  }

  function toast(message, kind) {
    const box = $("toast");
    box.textContent = message;
    box.className = `toast ${kind}`;
    box.hidden = false;
    clearTimeout(toastTimer);
    toastTimer = setTimeout(() => { box.hidden = true; }, kind === "ok" ? 2500 : 6000);
  }

  function setConnection(message) {
    const pill = $("connection");
    pill.hidden = !message;
    pill.textContent = message || "";
    document.body.classList.toggle("offline", Boolean(message));
  }

  // --------------------------------------------------------------------------------------------- talking
  async function refresh() {
    let response;
    try {
      response = await fetch("api/state", { headers: { "X-Magaisil-Token": TOKEN }, cache: "no-store" });
    } catch (err) {
      setConnection("cannot reach the training process; retrying");
      return;
    }
    if (response.status === 503) {
      setConnection("training has ended");
      return;
    }
    if (!response.ok) {
      const body = await response.json().catch(() => ({}));
      setConnection(body.message || `the server answered ${response.status}`);
      return;
    }
    const next = await response.json();
    setConnection(null);
    if (next.version !== version) {
      version = next.version;
      state = next;
      for (const a of shownAgents()) if (sent.has(a.offer_id) && a.outcome === "pending") a.outcome = "sending";
      render();
    } else if (next.head && state && state.head) {
      state.head.seconds_left = next.head.seconds_left;
    }
    renderCountdown();
    renderCurve();
  }

  // One request at a time, in the order pressed, and one per offer: a double press sends once, and keys
  // typed faster than the server answers are neither lost nor sent for the wrong agent.
  const sent = new Set();
  let chain = Promise.resolve();

  function decide(offerId, choice) {
    if (sent.has(offerId)) return Promise.resolve(null);
    sent.add(offerId);
    markSending(offerId);
    const request = chain.then(() => send(offerId, choice));
    chain = request.catch(() => null);
    return request;
  }

  // the selection moves on at the key press, before the server's answer comes back
  function markSending(offerId) {
    const agent = shownAgents().find((a) => a.offer_id === offerId);
    if (!agent || agent.outcome !== "pending") return;
    agent.outcome = "sending";
    chooseSelection();
    renderCandidate();
  }

  async function send(offerId, choice) {
    busy = true;
    document.body.classList.add("busy");
    let result = null;
    try {
      const response = await fetch("api/decide", {
        method: "POST",
        headers: { "X-Magaisil-Token": TOKEN, "Content-Type": "application/json" },
        body: JSON.stringify({ offer_id: offerId, decision: choice }),
        cache: "no-store",
      });
      const body = await response.json().catch(() => ({ message: `the server answered ${response.status}` }));
      result = { status: response.status, body };
      if (response.ok) {
        const d = body.decision;
        toast(`${d.agent} of episode ${d.episode}: ${OUTCOME_TEXT[body.outcome]}`, "ok");
      } else {
        toast(body.message || `the server answered ${response.status}`, response.status === 409 ? "info" : "error");
      }
    } catch (err) {
      sent.delete(offerId); // not sent: it may be pressed again
      version = -1; // show it as pending again
      toast("Could not reach the training process: the decision was not sent.", "error");
    } finally {
      busy = false;
      document.body.classList.remove("busy");
    }
    await refresh();
    return result;
  }

  // ------------------------------------------------------------------------------------------- rendering
  // every agent of every episode on screen, oldest episode first: one key press each
  function shownAgents() {
    return state && state.shown ? state.shown.flatMap((ep) => ep.agents) : [];
  }

  function pendingAgents() {
    return shownAgents().filter((a) => a.outcome === "pending");
  }

  function chooseSelection() {
    const agents = shownAgents();
    const pending = pendingAgents();
    if (pending.some((a) => a.offer_id === selected)) return;
    const at = agents.findIndex((a) => a.offer_id === selected);
    const after = agents.slice(at + 1).find((a) => a.outcome === "pending");
    selected = after ? after.offer_id : pending.length ? pending[0].offer_id : null;
  }

  function render() {
    renderTraining();
    renderCandidate();
    renderPools();
    renderQueue();
    renderDecisions();
  }

  function renderTraining() {
    const p = state.progress;
    if (!p) return;
    // episodes_finished counts the episodes already queued here, which training reports only after its batch
    const finished = Math.max(p.episodes, p.episodes_finished || 0);
    $("training-text").textContent = `training episode ${finished} of ${p.budget}`;
    $("training-bar").style.width = `${Math.min(100, (100 * finished) / Math.max(1, p.budget))}%`;
    const banner = $("banner");
    banner.hidden = !state.queue.training_waits;
    banner.textContent = `Training waits until you decide: the review queue is full (on_full: ${state.queue.on_full}).`;
  }

  function renderCandidate() {
    const shown = state.shown || [];
    const head = state.head;
    const agentsBox = $("agents");
    agentsBox.replaceChildren();
    $("cand-end").hidden = !head;
    $("cand-countdown").hidden = true;
    if (!head) {
      $("cand-title").textContent = "No candidate waiting";
      $("cand-steps").textContent = "";
      $("cand-question").textContent = state.closed
        ? "Training has ended."
        : "Episodes appear here as training finishes them.";
      $("plot-box").hidden = true;
      $("no-plot").hidden = true;
      shownPlot = null;
      selected = null;
      return;
    }
    chooseSelection();
    const several = shown.length > 1;
    $("cand-title").textContent = several
      ? `Episodes ${shown.map((ep) => ep.episode).join(", ")}`
      : `Episode ${head.episode}`;
    const badge = $("cand-end");
    badge.hidden = several; // each column has its own
    badge.textContent = endText(head);
    badge.className = `badge ${head.success ? "good" : "bad"}`;
    $("cand-steps").textContent = several ? "" : `${head.steps} steps`;
    $("cand-question").textContent = several
      ? "Is each trajectory better than the demonstration (red)? One key per agent: the selection moves on."
      : "Is each agent's trajectory better than the demonstrations? Accepted ones go to the pool.";
    agentsBox.classList.toggle("several", several);
    if (several) {
      for (const ep of shown) agentsBox.append(episodeColumn(ep));
    } else {
      head.agents.forEach((agent) => agentsBox.append(agentCard(agent)));
    }

    // the selected agent's picture, full width; agents drawn together share one, which then stays put
    const all = shownAgents();
    const chosen = all.find((a) => a.offer_id === selected && a.plot_id !== null);
    const any = all.find((a) => a.plot_id !== null);
    const plotId = chosen ? chosen.plot_id : any ? any.plot_id : null;
    $("plot-box").hidden = plotId === null;
    $("no-plot").hidden = plotId !== null;
    if (plotId !== shownPlot) {
      shownPlot = plotId;
      if (plotId === null) {
        $("plot").removeAttribute("src");
      } else {
        const url = withToken(`api/plot/${plotId}`);
        $("plot").src = url;
        $("plot-link").href = url;
      }
    }
  }

  function endText(ep) {
    return ep.success ? "reached the goal" : `ended: ${ep.end_reason.replaceAll("_", " ")}`;
  }

  // one episode of several on screen: its end, its picture (small) and its agents' cards
  function episodeColumn(ep) {
    const column = el("div", "episode");
    column.dataset.episode = String(ep.episode);
    const head = el("div", "episode-head");
    head.append(el("b", "", `Episode ${ep.episode}`), el("span", `badge ${ep.success ? "good" : "bad"}`, endText(ep)));
    head.append(el("span", "muted", `${ep.steps} steps`));
    column.append(head);
    const plotId = (ep.agents.find((a) => a.plot_id !== null) || {}).plot_id;
    if (plotId !== undefined && plotId !== null) {
      const thumb = el("img", "thumb");
      thumb.alt = `episode ${ep.episode}: trajectories and time series against the demonstration`;
      thumb.src = withToken(`api/plot/${plotId}`);
      column.append(thumb);
    }
    ep.agents.forEach((agent) => column.append(agentCard(agent)));
    return column;
  }

  function agentCard(agent) {
    const pending = agent.outcome === "pending";
    const card = el("div", `agent ${pending ? "pending" : `done ${agent.outcome}`}`);
    card.dataset.offer = agent.offer_id;
    card.dataset.outcome = agent.outcome;
    card.dataset.agent = agent.agent;
    card.setAttribute("role", "option");
    const isSelected = agent.offer_id === selected;
    card.setAttribute("aria-selected", String(isSelected));
    if (isSelected) card.classList.add("selected");
    card.addEventListener("click", () => {
      if (agent.outcome !== "pending") return;
      selected = agent.offer_id;
      renderCandidate();
    });

    const name = el("div", "agent-name", agent.agent);
    name.append(el("span", "group", agent.group));
    card.append(name);

    if (state.show_returns) { // only with trainer.show_returns=true: the paper's test metric
      const numbers = el("div", "numbers");
      const diff = agent.eval_return !== null && agent.demo_return !== null ? agent.eval_return - agent.demo_return : null;
      numbers.append(el("span", "muted", "evaluation return "), el("b", "", fmt(agent.eval_return)));
      numbers.append(el("span", "muted", ` vs demonstrations ${fmt(agent.demo_return)} `));
      if (diff !== null) numbers.append(el("span", `diff ${diff > 0 ? "up" : "down"}`, `${diff > 0 ? "+" : ""}${fmt(diff)}`));
      card.append(numbers);
    }

    const facts = [`${agent.steps} steps`, `closest wall ${fmt(agent.min_wall_distance)} m`];
    if (agent.mean_leader_distance !== undefined) facts.push(`mean distance to leader ${fmt(agent.mean_leader_distance)} m`);
    if (agent.max_heading_deviation_deg !== undefined) facts.push(`max heading deviation ${fmt(agent.max_heading_deviation_deg, 0)}°`);
    card.append(el("div", "agent-facts", facts.join(" · ")));

    if (pending) {
      const buttons = el("div", "buttons");
      for (const [key, choice] of Object.entries(KEYS)) {
        const button = el("button", `btn ${choice}`);
        button.type = "button";
        button.dataset.choice = choice;
        button.setAttribute("aria-keyshortcuts", key);
        button.append(`${choice[0].toUpperCase()}${choice.slice(1)} `, el("kbd", "", key));
        button.addEventListener("click", (ev) => {
          ev.stopPropagation();
          selected = agent.offer_id;
          decide(agent.offer_id, choice);
        });
        buttons.append(button);
      }
      card.append(buttons);
    } else {
      card.append(el("div", `verdict ${agent.outcome}`, OUTCOME_TEXT[agent.outcome] || agent.outcome));
    }
    return card;
  }

  function renderCountdown() {
    const head = state && state.head;
    const box = $("cand-countdown");
    if (!head || head.seconds_left === null || head.seconds_left === undefined) {
      box.hidden = true;
      return;
    }
    box.hidden = false;
    box.textContent = `skipped in ${Math.ceil(head.seconds_left)} s`;
  }

  function renderPools() {
    const p = state.progress;
    if (!p) return;
    const box = $("pools");
    box.replaceChildren();
    for (const [group, fill] of Object.entries(p.pool_fill || {})) {
      const row = el("div", "pool");
      const label = el("div", "pool-label");
      label.append(el("span", "", group), el("span", "muted", `${Math.round(fill)} / ${p.pool_capacity} pairs`));
      const bar = el("div", "bar");
      const inner = el("div", "fill");
      inner.style.width = `${Math.min(100, (100 * fill) / Math.max(1, p.pool_capacity))}%`;
      bar.append(inner);
      row.append(label, bar);
      row.dataset.group = group;
      row.dataset.fill = String(Math.round(fill));
      box.append(row);
    }
    const facts = $("pool-facts");
    facts.replaceChildren();
    const add = (term, value) => facts.append(el("dt", "", term), el("dd", "", value));
    add("swaps into the demonstrations", String(Math.round(p.swaps)));
    add("accepted by training", String(Math.round(p.accepted)));
    for (const [group, value] of Object.entries(p.demo_returns || {})) add(`demonstration return, ${group}`, fmt(value));
  }

  function renderQueue() {
    const q = state.queue;
    const n = q.waiting_episodes.length;
    const list = q.waiting_episodes.slice(0, 8).join(", ") + (n > 8 ? ", …" : "");
    const these = (state.shown || []).length > 1 ? "these episodes" : "this episode";
    $("queue-text").textContent = n
      ? `${n} episode${n > 1 ? "s" : ""} (${q.waiting_offers} offers) wait behind ${these}: ${list}`
      : state.head ? `nothing waits behind ${these}` : "empty";
    const full = q.on_full === "wait"
      ? "training waits until you decide"
      : "the oldest waiting episode is dropped unseen";
    const timeout = q.timeout_s ? ` An episode without an answer is skipped after ${q.timeout_s} s.` : "";
    $("queue-policy").textContent = `At most ${q.max_pending} offers wait; when full, ${full}.${timeout}`;
  }

  function renderDecisions() {
    const counts = state.decisions.counts;
    const box = $("counts");
    box.replaceChildren();
    for (const key of ["accepted", "rejected", "skipped", "timeout", "dropped"]) {
      const chip = el("span", `count ${key}`);
      chip.append(el("b", "", String(counts[key] || 0)), ` ${OUTCOME_TEXT[key]}`);
      chip.dataset.outcome = key;
      box.append(chip);
    }
    // pacing: what a person has done and what waits; what the offer desk settled without asking
    const pace = $("pace");
    pace.replaceChildren();
    const p = state.decisions.pace || {};
    const judging = (state.progress && state.progress.judging) || {};
    const items = [
      ["answered", p.answered, "answered"],
      ["pending", p.pending, "pending"],
      ["dropped", p.dropped, "dropped (queue full)"],
      ["timeout", p.timeout, "timed out"],
      ["not_asked", judging.not_asked, "not asked (budget)"],
      ["rejected_unseen", judging.rejected_unseen, "failed, rejected unseen"],
    ];
    if (judging.learned_decisions !== undefined) {
      // the learned judge (trainer.learned): what it decided itself, and how often it agreed with you on
      // the audited ones (marked "audit" in the list below)
      items.push(["learned_decisions", judging.learned_decisions, "decided by the learned judge"]);
      items.push(["learned_agreed", judging.learned_agreed, `of ${judging.learned_audited || 0} audits agreed`]);
    }
    for (const [key, value, text] of items) {
      const item = el("span", `pace-item ${key}`);
      item.dataset.count = key;
      item.append(el("b", "", String(value || 0)), ` ${text}`);
      pace.append(item);
    }
    const list = $("history");
    list.replaceChildren();
    for (const d of state.decisions.recent) {
      const item = el("li", `history-item ${d.outcome}`);
      item.append(el("span", "muted", `episode ${d.episode}`), ` ${d.agent} `, el("b", "", OUTCOME_TEXT[d.outcome] || d.outcome));
      if (d.source === "learned") {
        // decided by the learned judge, not by you (its probability that you would accept)
        item.dataset.learned = "1";
        item.append(" ", el("span", "muted", `by the learned judge (p ${d.probability.toFixed(2)})`));
      } else if (d.probability !== null && d.probability !== undefined) {
        // an audit: the learned judge decided this offer too; its guess is shown only after your answer
        item.dataset.audit = "1";
        item.append(" ", el("span", "muted", `audit (learned judge: ${d.probability >= 0.5 ? "accept" : "reject"})`));
      }
      list.append(item);
    }
    if (!state.decisions.recent.length) list.append(el("li", "muted", "nothing yet"));
  }

  function renderCurve() {
    const p = state && state.progress;
    $("curve-panel").hidden = !(state && state.show_returns);
    if (!p || !p.has_curve || !state.show_returns) return;
    const now = Date.now();
    if (state.curve_version === curveShown || now - curveAt < CURVE_MIN_MS) return;
    curveShown = state.curve_version;
    curveAt = now;
    const img = $("curve");
    img.src = withToken(`api/curve.png?v=${state.curve_version}`);
    img.hidden = false;
    $("no-curve").hidden = true;
  }

  // ------------------------------------------------------------------------------------------- keyboard
  function move(step) {
    const pending = pendingAgents();
    if (!pending.length) return;
    const at = pending.findIndex((a) => a.offer_id === selected);
    selected = pending[(at + step + pending.length) % pending.length].offer_id;
    renderCandidate();
  }

  document.addEventListener("keydown", (ev) => {
    if (ev.ctrlKey || ev.metaKey || ev.altKey || ev.repeat) return;
    if (ev.target instanceof HTMLElement && ev.target.closest("input, textarea, select")) return;
    if (ev.key >= "1" && ev.key <= "9") { // jump to the n-th episode on screen
      const ep = (state && state.shown ? state.shown : [])[Number(ev.key) - 1];
      const first = ep && ep.agents.find((a) => a.outcome === "pending");
      if (first) {
        ev.preventDefault();
        selected = first.offer_id;
        renderCandidate();
      }
    } else if (ev.key in KEYS) {
      if (selected !== null && pendingAgents().some((a) => a.offer_id === selected)) {
        ev.preventDefault();
        decide(selected, KEYS[ev.key]);
      }
    } else if (ev.key === "ArrowRight" || ev.key === "ArrowLeft") {
      ev.preventDefault();
      move(ev.key === "ArrowRight" ? 1 : -1);
    }
  });

  function renderKeys() {
    const list = $("keys-list");
    const arrows = [...list.children];
    list.replaceChildren();
    for (const [key, choice] of Object.entries(KEYS)) {
      const term = el("dt");
      term.append(el("kbd", "", key));
      list.append(term, el("dd", "", KEY_TEXT[choice] || choice));
    }
    list.append(...arrows);
  }

  window.magaisil = { decide, refresh }; // for the browser tests and the developer console
  renderKeys();
  refresh();
  setInterval(refresh, POLL_MS);
})();
