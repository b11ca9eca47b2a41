"""The learners: MAPPO with its variants (mappohr, mappoh, mappo, ppohr) and MADDPG, by name
in :data:`LEARNERS` (see :mod:`.registry`)."""

from .registry import LEARNERS, LearnerSpec, learner, register_learner, shipped_policy, train_algo

__all__ = ["LEARNERS", "LearnerSpec", "learner", "register_learner", "shipped_policy", "train_algo"]
