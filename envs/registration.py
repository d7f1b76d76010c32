"""Registers the environments with Gymnasium, without importing Gymnasium before it is used.

``import kinexplore`` calls :func:`register_when_gymnasium_loads`: if Gymnasium is already
imported the environments are registered at once, otherwise the moment Gymnasium's import
finishes.  So ``import kinexplore; import gymnasium as gym; gym.make("kinexplore/Scissors-v0")``
works, while the commands that need no environment (``kinexplore identify``, ``kinexplore
reproduce``) never load Gymnasium.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # importlib.abc loads importlib.resources, tempfile and more at start-up
    import importlib.abc

    from gymnasium.envs.registration import EnvSpec

ENTRY_POINT = "kinexplore.envs.flat:make_env"
"""A ``LinkageEnv``, or with ``flat=True`` the same in flat Box spaces (:mod:`.flat`)."""
VECTOR_ENTRY_POINT = "kinexplore.envs.flat:make_vector_env"
"""What ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` builds: N
environments with their physics batched (a ``LinkageVectorEnv``; flat with ``flat=True``)."""
MAX_EPISODE_STEPS = 500
"""Default episode length: 500 steps of 0.04 s (20 s)."""

ENV_IDS = ("kinexplore/Scissors-v0", "kinexplore/Glasses-v0", "kinexplore/Linkage-v0")
TIER_IDS = ("kinexplore/LinkageFriction-v1", "kinexplore/LinkageFragile-v0",
            "kinexplore/LinkageHard-v1", "kinexplore/LinkageOOD-v0")
"""The tiers: ``Linkage-v0``'s random objects with hidden dynamics, or outside its ranges."""
TIERS = {
    "kinexplore/LinkageFriction-v1": (
        "Linkage-v0's objects with dry friction and stiction in every hidden joint (drawn per "
        "joint): a joint the agent does not drive stays put, so a loose chain no longer "
        "drifts, and a joint moves only once its stiction is overcome.  A joint that never "
        "gave is not taken for absent until the chain has held loads that would have broken "
        "it loose (v1; v0 claimed it absent on the complexity penalty alone)."),
    "kinexplore/LinkageFragile-v0": (
        "Linkage-v0's objects with travel stops drawn from narrow to wide and damage "
        "thresholds drawn per object (never disclosed): how far a joint goes and how hard the "
        "object may be pushed are unknown."),
    "kinexplore/LinkageHard-v1": (
        "Everything at once: friction and stiction, narrow-to-wide stops, fragility, and "
        "noisier sensors (kinexplore.envs.sensors.NOISY_SENSORS); judged as LinkageFriction-v1 "
        "(v1)."),
    "kinexplore/LinkageOOD-v0": (
        "Frictionless like Linkage-v0, but every link length, slide offset and grasp angle is "
        "drawn outside Linkage-v0's ranges (kinexplore.envs.linkage.OOD_RANGES), still within "
        "both arms' reach: for scoring trained policies out of distribution."),
}
"""Each tier's distribution in words; its registration kwargs (:func:`tier_kwargs`) give the
ranges."""
GYMNASIUM = "gymnasium"
FLAT = "Flat"
"""What a flat variant's name adds before the version: ``LinkageFlat-v0``."""


def flat_id(env_id: str) -> str:
    """The id of ``env_id``'s flat variant (``gym.make(env_id, flat=True)``):
    ``kinexplore/Linkage-v0`` -> ``kinexplore/LinkageFlat-v0``."""
    name, sep, version = env_id.rpartition("-v")
    if not sep or not name:
        raise ValueError(f"not a versioned environment id: {env_id!r}")
    return f"{name}{FLAT}-v{version}"


FLAT_ENV_IDS = tuple(flat_id(env_id) for env_id in ENV_IDS)
"""The flat variants of :data:`ENV_IDS`, for tools that pass only an id."""


def kinexplore_specs() -> list[EnvSpec]:
    """Every kinexplore environment in Gymnasium's registry, in the order registered: the base
    ids, the tiers, their flat variants and any registered since with this package's entry
    point.  The one source of the ids the tools accept."""
    from gymnasium.envs.registration import registry

    return [spec for spec in registry.values() if spec.entry_point == ENTRY_POINT]


def dict_id(env_id: str) -> str:
    """The id of the Dict-space environment of the registered ``env_id``: the id a flat variant
    flattens (``kinexplore/LinkageFlat-v0`` -> ``kinexplore/Linkage-v0``), else ``env_id``."""
    from gymnasium.envs.registration import registry

    if not registry[env_id].kwargs.get("flat"):
        return env_id
    name, _, version = env_id.rpartition("-v")
    return f"{name.removesuffix(FLAT)}-v{version}"


def check_env_id(env_id: str) -> str:
    """``env_id`` if it is a registered kinexplore id (:func:`kinexplore_specs`), else a
    ValueError of one line: Gymnasium's own for a deprecated version (it names the successor),
    otherwise the ids there are."""
    import gymnasium as gym

    ids = [spec.id for spec in kinexplore_specs()]
    if env_id in ids:
        return env_id
    try:
        gym.spec(env_id)
    except gym.error.DeprecatedEnv as err:
        raise ValueError(str(err)) from err
    except gym.error.Error:
        pass
    raise ValueError(f"unknown environment {env_id!r}; expected one of {', '.join(ids)}")


def tier_kwargs(env_id: str) -> dict[str, object]:
    """The registration kwargs of tier ``env_id``: the hidden-dynamics parts at their
    documented ranges (:mod:`kinexplore.envs.dynamics`), the sensors, the linkage ranges."""
    from .dynamics import Fragility, Friction, HiddenDynamics, Stops
    from .linkage import OOD_RANGES
    from .sensors import NOISY_SENSORS

    kwargs: dict[str, object] = {"linkage": "random"}
    if env_id == "kinexplore/LinkageFriction-v1":
        kwargs["dynamics"] = HiddenDynamics(friction=Friction())
    elif env_id == "kinexplore/LinkageFragile-v0":
        kwargs["dynamics"] = HiddenDynamics(stops=Stops(), fragility=Fragility())
    elif env_id == "kinexplore/LinkageHard-v1":
        kwargs["dynamics"] = HiddenDynamics(friction=Friction(), stops=Stops(),
                                            fragility=Fragility())
        kwargs["noise"] = NOISY_SENSORS
    elif env_id == "kinexplore/LinkageOOD-v0":
        kwargs["linkage_ranges"] = OOD_RANGES
    else:
        raise KeyError(f"{env_id!r} is not a tier; the tiers are {', '.join(TIER_IDS)}")
    return kwargs


def register_envs() -> None:
    """Register Scissors-v0 (Example 1), Glasses-v0 (Example 2), Linkage-v0 (random) and the
    tiers (:data:`TIERS`)."""
    from gymnasium.envs.registration import register, registry

    for env_id, linkage in zip(ENV_IDS, ("scissors", "glasses", "random"), strict=True):
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                     kwargs={"linkage": linkage}, max_episode_steps=MAX_EPISODE_STEPS)
    for env_id in TIER_IDS:
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                     kwargs=tier_kwargs(env_id), max_episode_steps=MAX_EPISODE_STEPS)
    register_flat_variants()


def register_flat_variants() -> None:
    """For every kinexplore id registered, its flat variant (:func:`flat_id`): the same
    environment with ``flat=True``."""
    from gymnasium.envs.registration import register, registry

    for spec in kinexplore_specs():
        if spec.kwargs.get("flat") or flat_id(spec.id) in registry:
            continue
        register(id=flat_id(spec.id), entry_point=spec.entry_point,
                 vector_entry_point=spec.vector_entry_point,
                 kwargs={**spec.kwargs, "flat": True}, max_episode_steps=spec.max_episode_steps)


def register_when_gymnasium_loads() -> None:
    """:func:`register_envs` now if Gymnasium is imported, else right after its import."""
    if GYMNASIUM in sys.modules:
        register_envs()
    elif not any(isinstance(finder, _AfterGymnasium) for finder in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())


class _AfterGymnasium:
    """A one-shot import hook: finds Gymnasium as Python would, and has its loader register
    our environments once Gymnasium's package has run (before any caller can use it)."""

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> ModuleSpec | None:
        if fullname != GYMNASIUM:
            return None
        sys.meta_path.remove(self)  # once only; the regular finders answer the lookup below
        spec = importlib.util.find_spec(GYMNASIUM)
        if spec is not None and spec.loader is not None:
            spec.loader = _RegisteringLoader(spec.loader)  # type: ignore[assignment]
        return spec


class _RegisteringLoader:
    """Gymnasium's own loader, plus :func:`register_envs` after the package has executed."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        register_envs()

    def __getattr__(self, name: str) -> object:
        # resources, source and code queries: the real loader's
        return getattr(self._loader, name)
