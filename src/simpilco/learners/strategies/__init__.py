"""The learners, registered by name: each a small strategy over the one learning loop.

:data:`STRATEGIES` is the one table of them; nothing else in simpilco
branches on a learner's name. A new learner implements
:class:`~simpilco.learners.strategies.protocol.Learner`, adds its options
record to :data:`~simpilco.learners.options.LEARNER_OPTIONS` and its
instance here.
"""

from simpilco.learners.strategies.difference import Difference
from simpilco.learners.strategies.pilco import Pilco
from simpilco.learners.strategies.protocol import FirstPolicy, Improvement, LearnedModel, Learner
from simpilco.learners.strategies.residual import Residual

__all__ = [
    "FirstPolicy",
    "Improvement",
    "LearnedModel",
    "Learner",
    "STRATEGIES",
    "strategy",
]

STRATEGIES: dict[str, Learner] = {s.name: s for s in (Pilco(), Difference(), Residual())}
"""Every learner, by name (the names of :data:`~simpilco.learners.options.LEARNERS`)."""


def strategy(name: str) -> Learner:
    """The learner called ``name``."""
    return STRATEGIES[name]
