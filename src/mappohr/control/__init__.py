"""Controllers: what chooses each agent's action, behind one small interface.

A :class:`Controller` has ``settings`` (the :class:`EnvSettings` fields it runs under, given
by its registration; see docs/model.md#controllers-and-their-settings), ``reset(env, seed)``
at the start of each episode, and ``act(env, observations, infos)`` returning an action per
agent. Classic controllers may read ``env.view()``, a read-only snapshot of the tick; learned
ones use only the observations; offline ones (``cbs``, ``pp``, ``lacam``) solve the whole case
at ``reset`` and keep the answer in ``solution``, whose seconds the metrics report apart; an
online planner says what it did in ``report``.

Every controller by name, with its settings and options, is in :mod:`.registry`.
"""

from .base import Controller
from .registry import CONTROLLERS, ControllerSpec, Options, controller_spec, make_controller, register

__all__ = ["CONTROLLERS", "Controller", "ControllerSpec", "Options", "controller_spec", "make_controller", "register"]
