"""Parameter groups of the learning-parameter-free options (our extensions, chapter 9).

``q=auto`` on ``vgbp-lstd`` (feature F3, ``lrsel.critics.overfit``) and ``model_k=auto`` /
``model_scaling=auto`` on agents with an LLR process model (feature F4,
``lrsel.process_model``).
"""

from __future__ import annotations

import numpy as np

from lrsel.agents.params import Choice, Float
from lrsel.critics.overfit import AutoPrior, feasible_value_range

__all__ = ["AUTO_Q_PARAMS", "make_auto_prior"]


AUTO_Q_PARAMS = {
    "q_auto_start": Float(1e-3, "q=auto: the first A0 = q I (a small q, as usual for LSTD)",
                          0.0, above=True),
    "q_auto_bounds": Choice("returns", "q=auto: value range the weights are checked "
                            "against (lowest observed return, or the task's reward bounds)",
                            ("returns", "task")),
    "q_auto_restart": Choice("keep", "q=auto: on overfitting keep the LSTD statistics "
                             "(A += (q'-q) I) or reset the critic", ("keep", "reset")),
}  # fmt: skip


def make_auto_prior(task, p: dict) -> AutoPrior:
    """The ``AutoPrior`` of an RBF LSTD critic with parameters ``p`` (``AUTO_Q_PARAMS``)."""
    low, high = np.asarray(p["rbf_low"], float), np.asarray(p["rbf_high"], float)
    return AutoPrior(
        task.discount, feasible_value_range(task, low, high), q=p["q_auto_start"],
        bounds=p["q_auto_bounds"], restart=p["q_auto_restart"],
    )  # fmt: skip
