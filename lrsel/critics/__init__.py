"""Critics: V(s), ∂V/∂s and learning updates (see :mod:`lrsel.critics.base` for conventions)."""

from lrsel.critics.base import Critic, LinearCritic, trace_factor
from lrsel.critics.llr_critic import LlrCritic
from lrsel.critics.lstd import IllConditionedWarning, LstdCritic, LstdSystem
from lrsel.critics.lstd_factored import FactoredLstdSystem
from lrsel.critics.lstdq import LstdQCritic
from lrsel.critics.td import TdCritic
from lrsel.critics.tdq import TdQCritic

__all__ = [
    "Critic",
    "LinearCritic",
    "trace_factor",
    "TdCritic",
    "LstdCritic",
    "LstdSystem",
    "FactoredLstdSystem",
    "LstdQCritic",
    "TdQCritic",
    "LlrCritic",
    "IllConditionedWarning",
]
