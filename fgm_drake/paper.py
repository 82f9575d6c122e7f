"""Figures the paper publishes, for tables that set our results beside them."""

from __future__ import annotations

from typing import NamedTuple


class PaperSuccess(NamedTuple):
    """One object's row of the paper's Table 2: grasp success [%] over 10
    trials on the real Baxter."""

    # Lenz et al.'s deep-learning grasp detector [%].
    lenz_pct: float
    # The paper's adaptive fuzzy GMM planner [%].
    paper_pct: float


# The paper's Table 2, per object.
PAPER_TABLE2: dict[str, PaperSuccess] = {
    "tape": PaperSuccess(80, 90), "screwdriver": PaperSuccess(90, 90),
    "glue": PaperSuccess(100, 100), "mouse": PaperSuccess(100, 90),
    "pliers": PaperSuccess(80, 90), "scissors": PaperSuccess(70, 80),
    "stapler": PaperSuccess(70, 80), "flashlight": PaperSuccess(90, 100),
    "clip": PaperSuccess(80, 80), "pen": PaperSuccess(100, 100),
    "wrench": PaperSuccess(90, 90),
}
