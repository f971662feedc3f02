"""Beliefs: typed, versioned records perception writes to the blackboard and every other part reads.

The generic ones live here (:mod:`groundling.beliefs.objects`); a plugin's own
belief types live in its public ``api`` module and are announced through the
``groundling_beliefs`` hook. :mod:`groundling.beliefs.keys` names the
blackboard keys the shipped plugins use.
"""

from groundling.beliefs.base import Belief, BeliefError, from_any_dict, known_kinds, register
from groundling.beliefs.objects import ContainerHypothesis, ObjectHypothesis, ObjectsBelief

__all__ = ["Belief", "BeliefError", "ContainerHypothesis", "ObjectHypothesis", "ObjectsBelief", "from_any_dict", "known_kinds", "register"]
