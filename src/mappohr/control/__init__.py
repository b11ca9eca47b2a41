"""Controllers: what chooses each agent's action, behind one small interface.

A controller has ``settings`` (the :class:`EnvSettings` fields it runs under; see
docs/model.md#controllers-and-their-settings), ``reset(env, seed)`` at the start of each
episode, and ``act(env, observations, infos)`` returning an action per agent. Classic
controllers may read ``env.view()``, a read-only snapshot of the tick; learned ones use only
the observations; offline ones (``cbs``, ``pp``) solve the whole case at ``reset`` and keep the
answer in ``solution``, whose seconds the metrics report apart.

Every controller by name, with its settings and options, is in :mod:`.registry`.
"""

from .base import Controller
from .registry import CONTROLLERS, ControllerSpec, Options, controller_spec, make_controller, register

__all__ = ["CONTROLLERS", "Controller", "ControllerSpec", "Options", "controller_spec", "make_controller", "register"]
