"""The registry of controllers: every name ``mappohr evaluate --controller`` (and ``compare``,
the tools, the coming ``benchmark``) knows, with what it runs under and what it takes.

A registration is a :class:`ControllerSpec`: the name, a help line, the environment it runs in
(``make_env`` fields: action mode, mask, decision cap; the table of ``docs/model.md``), a
factory, and which of ``--checkpoint``, ``--time-limit`` and ``--sample`` it takes. Adding a
controller is its module and one :func:`register` call below; nothing else lists names. Every
learner of :mod:`mappohr.learn.registry` is a controller of the same name, playing its
checkpoint (or the shipped policy).

Factories import their module when called, so listing the controllers (``--help``) loads
neither torch nor the planners.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Callable, Mapping

from ..env.settings import DECISION_CAP
from ..errors import InputError
from ..learn.registry import LEARNERS, LearnerSpec, shipped_policy
from ..registry import Registry
from .base import Controller

# The environments of the table in docs/model.md (every controller has the tick limit too).
VALIDITY = MappingProxyType({"mode": "guided", "rule_mask": False, "decision_cap": None})
RULES = MappingProxyType({"mode": "guided", "rule_mask": True, "decision_cap": DECISION_CAP})
PLAN = VALIDITY  # an offline plan is played as given: the environment only checks it
GRID = MappingProxyType({"mode": "grid", "rule_mask": False, "decision_cap": None})  # a move of one's own choosing
PLAN_TIME_LIMIT = 60.0  # seconds per case for cbs and pp, unless --time-limit
# lacam's: what a user waits for a plan; it stops sooner once its plan is proved optimal or
# LaCAM* has run out of patience (planning/lacam.py).
LACAM_TIME_LIMIT = 10.0
# pibt-pp's, for each planning of everybody. Tuned on lax-24-train: 10 s solved 5 of its 10
# cases (the first plan not found in time), 30 s all 10 (lax-16-train: 10 of 10 at 10 s).
PIBT_PP_TIME_LIMIT = 30.0


@dataclass(frozen=True)
class Options:
    """What a caller may ask of a controller beside its name (None: the default)."""

    checkpoint: str | None = None   # a learned controller's policy file
    time_limit: float | None = None  # seconds per case for one that plans within a limit
    sample: bool = False            # a stochastic policy draws its actions instead of the greedy ones


@dataclass(frozen=True)
class ControllerSpec:
    """One controller: what ``--controller NAME`` builds and how."""

    name: str
    help: str                           # one line for --help
    settings: Mapping[str, object]      # the make_env fields it runs under
    make: Callable[[Options], Controller]
    takes_checkpoint: bool = False
    time_limit: float | None = None     # its default seconds per case; None: takes no --time-limit
    sampleable: bool = False
    learner: str | None = None          # the learner whose checkpoints it plays

    @property
    def takes_time_limit(self) -> bool:
        """Whether it plans within a time limit (``--time-limit``)."""
        return self.time_limit is not None

    def environment(self) -> str:
        """Its action mode, mask and cap in a few words, for --help."""
        mask = f"rule mask, cap {self.settings['decision_cap']}" if self.settings["rule_mask"] else "validity only"
        return f"{self.settings['mode']}, {mask}"

    def build(self, options: Options = Options()) -> Controller:
        """The controller, after checking that it takes what ``options`` asks."""
        for asked, property_, flag in ((options.checkpoint is not None, "takes_checkpoint", "--checkpoint"),
                                       (options.time_limit is not None, "takes_time_limit", "--time-limit"),
                                       (options.sample, "sampleable", "--sample")):
            if asked and not getattr(self, property_):
                names = ", ".join(controllers_taking(property_)) or "none"
                raise ValueError(f"controller {self.name!r} takes no {flag} (only {names} do)")
        if options.time_limit is not None and not options.time_limit > 0:
            raise ValueError(f"--time-limit must be a number of seconds > 0, got {options.time_limit:g}")
        if self.takes_time_limit and options.time_limit is None:
            options = replace(options, time_limit=self.time_limit)  # the registration's default
        controller = self.make(options)
        controller.settings = self.settings  # one truth for the environment: the registration's
        return controller


CONTROLLERS: Registry[ControllerSpec] = Registry("controller")
register = CONTROLLERS.register


SAMPLED = "-sampled"  # a stochastic policy's name with it: the same controller drawing its actions


def controller_spec(name: str) -> ControllerSpec:
    """The registration of ``name`` (``<name>-sampled``: of ``name``, if it samples); an unknown
    name fails naming the known ones."""
    base = sampled_base(name)
    return CONTROLLERS[base or name]


def sampled_base(name: str) -> str | None:
    """The controller ``name`` is the sampled form of (``mappo-n-first-sampled``: ``mappo-n-first``), or None."""
    base = name[:-len(SAMPLED)]
    if name.endswith(SAMPLED) and name not in CONTROLLERS and base in CONTROLLERS and CONTROLLERS[base].sampleable:
        return base
    return None


def make_controller(name: str, checkpoint: str | None = None, time_limit: float | None = None,
                    sample: bool = False) -> Controller:
    """A controller by name: a learned one loads ``checkpoint`` (or the shipped policy) and acts
    greedily unless ``sample`` (or its name ends in ``-sampled``); an offline one plans within
    ``time_limit`` seconds per case."""
    return controller_spec(name).build(Options(checkpoint, time_limit, sample or sampled_base(name) is not None))


def learned_controller(algo: str) -> ControllerSpec:
    """The controller that plays the checkpoints of learner ``algo``."""
    for spec in CONTROLLERS.values():
        if spec.learner == algo:
            return spec
    raise ValueError(f"no controller plays {algo!r} checkpoints: expected one of "
                     f"{', '.join(s.learner for s in CONTROLLERS.values() if s.learner)}")


def time_limit_defaults() -> str:
    """The controllers that take ``--time-limit``, each with its default, for --help."""
    return ", ".join(f"{s.name} {s.time_limit:g} s" for s in CONTROLLERS.values() if s.takes_time_limit)


def controllers_taking(flag: str) -> list[str]:
    """The controllers whose registration has ``flag`` set (those taking an option)."""
    return CONTROLLERS.names(lambda spec: getattr(spec, flag))


# --- the built-in controllers -----------------------------------------------------------------

def _classic(cls_name: str) -> Callable[[Options], Controller]:
    def make(options: Options) -> Controller:
        from . import classic
        return getattr(classic, cls_name)()
    return make


def _plan_first(name: str, solve: Callable) -> Callable[[Options], Controller]:
    """An offline solver (a :class:`~mappohr.planning.problem.Planner`), played by OfflineController."""
    def make(options: Options) -> Controller:
        from .offline import OfflineController
        return OfflineController(name, solve, options.time_limit)
    return make


def _cbs(problem, deadline, seed=0):
    from ..planning.cbs import cbs
    return cbs(problem, deadline)


def _pp(problem, deadline, seed=0):
    from ..planning.cbs import prioritized
    return prioritized(problem, deadline, seed=seed or 0)


def _lacam(problem, deadline, seed=0):
    from ..planning.lacam import lacam
    return lacam(problem, deadline, seed=seed or 0)


def _rhcr(options: Options) -> Controller:
    from .rolling import RollingHorizonController
    return RollingHorizonController()


def _pibt(options: Options) -> Controller:
    from .pibt import PibtController
    return PibtController()


def _pibt_pp(options: Options) -> Controller:
    from .pibt import OnlinePibt, PibtController
    return PibtController("pibt-pp", OnlinePibt(planner="pp", plan_ahead=True, plan_time_limit=options.time_limit))


def _pibt_cautious(options: Options) -> Controller:
    from .pibt import OnlinePibt, PibtController
    return PibtController("pibt-cautious", OnlinePibt(cautious=True))


def _shielded(learner: str, choice: str) -> Callable[[Options], Controller]:
    def make(options: Options) -> Controller:
        from .shield import ShieldedController  # torch or onnxruntime: only when one is built
        shipped = shipped_policy(learner)
        checkpoint = options.checkpoint or (str(shipped) if shipped.exists() else None)
        controller = ShieldedController(checkpoint, choice, sample=options.sample)
        if controller.layout["algo"] != learner:  # its name says which: use that controller
            raise InputError.one(options.checkpoint, "checkpoint", f"a {controller.layout['algo']} checkpoint, not "
                                 f"{learner}: use --controller {controller.name}")
        return controller
    return make


def _mappo_policy(name: str) -> Callable[[Options], Controller]:
    def make(options: Options) -> Controller:
        from .learned import LearnedController  # torch: only when a learned controller is built
        return LearnedController(name, options.checkpoint, options.sample)
    return make


def _maddpg_policy(name: str) -> Callable[[Options], Controller]:
    def make(options: Options) -> Controller:
        from .learned import MADDPGController
        return MADDPGController(options.checkpoint)
    return make


def _onnx(options: Options) -> Controller:
    from .onnx import OnnxController  # onnxruntime, not torch

    if options.checkpoint is None:
        raise ValueError("controller 'onnx' needs --checkpoint FILE.onnx (written by mappohr export)")
    controller = OnnxController(options.checkpoint)
    if dict(controller.settings) != dict(ONNX):  # the registration's environment is MAPPOHR's
        raise ValueError(f"{options.checkpoint}: a {controller.layout['algo']} policy, which runs under other "
                         f"settings than --controller onnx (MAPPOHR's); play it from Python with OnnxController")
    return controller


# How each family of learners' policies is played, and whether the player can sample: MAPPO's
# actors are stochastic, MADDPG's deterministic.
PLAYERS = {"mappo": (_mappo_policy, True), "maddpg": (_maddpg_policy, False)}


def playing(learner: LearnerSpec) -> ControllerSpec:
    """The registration of the controller that plays a learner's checkpoints (same name). The
    built-in learners get theirs below; one registered later needs ``register(playing(spec))``."""
    player, sampleable = PLAYERS[learner.family]
    shipped = "the shipped policy unless --checkpoint" if shipped_policy(learner.name).exists() else "needs --checkpoint"
    return ControllerSpec(learner.name, f"{learner.help} ({shipped})", MappingProxyType(learner.variant.env_settings()),
                          player(learner.name), takes_checkpoint=True, sampleable=sampleable, learner=learner.name)


register(ControllerSpec("follow", "always Move along the guide path: shows where the guide paths conflict",
                        VALIDITY, _classic("FollowController")))
register(ControllerSpec("dstar", "the paper's D* Lite baseline: follow the guide path, Replan at a risk, "
                                 "the higher index yields", VALIDITY, _classic("DStarController")))
register(ControllerSpec("rules", "the rule mask, then the first allowed of Move, Wait, Replan, Back",
                        RULES, _classic("RulesController")))
register(ControllerSpec("random", "a uniformly random allowed action, seeded: the floor",
                        VALIDITY, _classic("RandomController")))
register(ControllerSpec("cbs", "conflict-based search: the optimal plan, solved before the first tick, then played",
                        PLAN, _plan_first("cbs", _cbs), time_limit=PLAN_TIME_LIMIT))
register(ControllerSpec("pp", "prioritized planning: a fast suboptimal plan, solved first, then played",
                        PLAN, _plan_first("pp", _pp), time_limit=PLAN_TIME_LIMIT))
register(ControllerSpec("lacam", "LaCAM* for large agents: a first plan fast (LaCAM, prioritized planning or "
                                 "independent subproblems), improved until proved optimal, out of patience or the "
                                 "time limit, then played",
                        PLAN, _plan_first("lacam", _lacam), time_limit=LACAM_TIME_LIMIT))
register(ControllerSpec("rhcr", "rolling-horizon collision resolution: every 5 ticks a conflict-free window of "
                                "20 ticks for everyone, played online", VALIDITY, _rhcr))
register(ControllerSpec("pibt", "footprint PIBT every tick: everybody's next move at once, collision-free by "
                                "construction; those about to meet head-on are planned together", GRID, _pibt))
register(ControllerSpec("pibt-pp", "pibt with a plan of everybody by prioritized planning, made at the first tick "
                                   "and again whenever the world leaves it; PIBT checks it and moves the rest",
                        GRID, _pibt_pp, time_limit=PIBT_PP_TIME_LIMIT))
register(ControllerSpec("pibt-cautious", "pibt that never moves an aircraft into space another occupies at the "
                                         "start of the tick: whoever does not move as told is run into by nobody",
                        GRID, _pibt_cautious))
for _learner in LEARNERS.values():
    register(playing(_learner))
# The shields (docs/model.md#the-shield): every grid-mode MAPPO learner's policy, made safe by pibt's step.
for _learner in LEARNERS.values():
    if _learner.family == "mappo" and _learner.variant.mode == "grid":
        _settings = MappingProxyType(_learner.variant.env_settings())
        _policy = ("the shipped policy unless --checkpoint" if shipped_policy(_learner.name).exists()
                   else "needs --checkpoint") + ", a .pt or its .onnx export"
        register(ControllerSpec(f"{_learner.name}-shield", f"{_learner.name}'s ranking of each aircraft's moves, made "
                                f"collision-free by pibt's step (a shield; {_policy})", _settings,
                                _shielded(_learner.name, "rank"), takes_checkpoint=True, learner=_learner.name))
        register(ControllerSpec(f"{_learner.name}-first", f"{_learner.name}'s first choice (--sample: a drawn one) "
                                f"for each aircraft, then pibt's order, made collision-free by pibt's step ({_policy})",
                                _settings, _shielded(_learner.name, "first"), takes_checkpoint=True, sampleable=True,
                                learner=_learner.name))
# An exported actor runs in the environment it was trained in; one registration has one
# environment, so this one plays the policies of MAPPOHR's (mappohr, ppohr).
ONNX = MappingProxyType(LEARNERS["mappohr"].variant.env_settings())
register(ControllerSpec("onnx", "an actor exported by mappohr export (mappohr or ppohr), played greedily by "
                                "onnxruntime, without torch (needs --checkpoint FILE.onnx)", ONNX, _onnx,
                        takes_checkpoint=True))
