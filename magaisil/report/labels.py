"""The report's rows: each training run's ``label`` (config field, MLflow tag), its title and its figure.

The order is the paper experiment's (conf/experiment/paper.yaml): the paper's three faithful rows, the
additions and baselines, then
the trainer-noise study of faithful MAGAISIL. A label not listed here still gets a row, titled by itself.
"""

from __future__ import annotations

from collections.abc import Iterable

TASKS = ("task1", "task2", "task3")
TASK_LABELS = {"task1": "Task I", "task2": "Task II", "task3": "Task III"}
DEMOS = ("optimal", "suboptimal")
# The sub-optimal experts whose demonstrations the paper's comparison is run with:
# conf/expert/suboptimal.yaml and the safe one, conf/expert/suboptimal_safe.yaml.
SUBOPTIMAL_EXPERTS = ("suboptimal", "suboptimal_safe")
DEMOS_TITLES = {"optimal": "optimal", "suboptimal": "sub-optimal", "suboptimal_safe": "safe sub-optimal"}
GROUPS = ("leader", "follower")

SIL, SIL_SUB, SIL_OPT = "magaisil-suboptimal", "magail-suboptimal", "magail-optimal"
BC_ASSIST, BC_WARMSTART = "magaisil_bc_assist-suboptimal", "magaisil_bc_warmstart-suboptimal"
FILTERED_BC = "filtered_bc-suboptimal"
NOISE = ("magaisil-suboptimal-eps0.1", "magaisil-suboptimal-eps0.25", "magaisil-suboptimal-stochastic")

TITLES = {
    SIL: "MAGAISIL, sub-optimal demos",
    SIL_SUB: "MAGAIL, sub-optimal demos",
    SIL_OPT: "MAGAIL, optimal demos",
    BC_ASSIST: "MAGAISIL + BC warm start + refresh",
    BC_WARMSTART: "MAGAISIL + BC warm start",
    FILTERED_BC: "Filtered BC (accepted pool)",
    "gasil-suboptimal": "GASIL, sub-optimal demos",
    "bc-suboptimal": "BC, sub-optimal demos",
    "ippo-suboptimal": "IPPO, evaluation reward",
    NOISE[0]: "MAGAISIL, trainer mistakes ε=0.1",
    NOISE[1]: "MAGAISIL, trainer mistakes ε=0.25",
    NOISE[2]: "MAGAISIL, stochastic trainer",
}
ORDER = tuple(TITLES)  # the paper experiment's rows; the expert study's (below) come after them
TITLES |= {
    "magaisil-suboptimal_safe": "MAGAISIL, safe sub-optimal demos",
    "magail-suboptimal_safe": "MAGAIL, safe sub-optimal demos",
}
# What each row is, for the report's key: faithful = the paper as stated, no behaviour cloning.
DESCRIPTIONS = {
    SIL: "faithful: GAIL rewards only, the trainer-accepted pool replaces demonstrations",
    SIL_SUB: "faithful: GAIL rewards from the sub-optimal demonstrations",
    SIL_OPT: "faithful: GAIL rewards from the optimal demonstrations",
    BC_ASSIST: "departure: BC warm start and BC refresh after each pool swap",
    BC_WARMSTART: "departure: BC warm start only",
    FILTERED_BC: "baseline: BC on the trainer-accepted pool, no PPO, no discriminator",
    "gasil-suboptimal": "baseline: GASIL",
    "bc-suboptimal": "baseline: BC on the sub-optimal demonstrations",
    "ippo-suboptimal": "reference: IPPO on the evaluation reward, from scratch",
    NOISE[0]: "noise study: faithful MAGAISIL, B-Pref mistake epsilon 0.1",
    NOISE[1]: "noise study: faithful MAGAISIL, B-Pref mistake epsilon 0.25",
    NOISE[2]: "noise study: faithful MAGAISIL, B-Pref stochastic trainer (beta)",
    "magaisil-suboptimal_safe": "faithful MAGAISIL from the safe sub-optimal expert's demonstrations",
    "magail-suboptimal_safe": "faithful MAGAIL from the safe sub-optimal expert's demonstrations",
}
# Learning-curve figures: a figure is drawn when one of its rows is in the sweep and in no earlier figure.
CURVE_FIGURES = {
    "paper": (SIL, SIL_SUB, SIL_OPT),
    "ablations": (
        SIL,
        BC_ASSIST,
        BC_WARMSTART,
        FILTERED_BC,
        "gasil-suboptimal",
        "bc-suboptimal",
        "ippo-suboptimal",
    ),
    "noise": (SIL, *NOISE),
}
FEATURED = (SIL, SIL_OPT)  # the paper's trajectory and time-series figures


def title(label: str) -> str:
    """A row's readable name; an unknown label is its own title."""
    return TITLES.get(label, label)


def demos_title(demos: str) -> str:
    return DEMOS_TITLES.get(demos, demos)


def row_label(algo: str, demos: str) -> str:
    """The default ``label`` of a run with the default vehicle model and formation (conf/train.yaml:
    ``${algo.name}-${demos.name}``; other settings add parts, magaisil.rundir.run_label)."""
    return f"{algo}-{demos}"


def ordered(labels: Iterable[str]) -> list[str]:
    """The experiment's order, unknown labels after it, alphabetically."""
    labels = set(labels)
    return [k for k in ORDER if k in labels] + sorted(labels - set(ORDER))


def curve_figures(labels: Iterable[str]) -> dict[str, list[str]]:
    """Figure name -> the present rows it shows; rows of no figure above go to ``other``."""
    present, shown, out = set(labels), set(), {}
    for name, members in CURVE_FIGURES.items():
        rows = [k for k in members if k in present]
        if set(rows) - shown:
            out[name] = rows
            shown |= set(rows)
    rest = ordered(present - shown)
    if rest:
        out["other"] = rest
    return out
