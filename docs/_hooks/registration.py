"""mkdocs hook: a page line ``<!-- registration: ENV_ID -->`` becomes that environment's
registration, read from Gymnasium's registry at build time, so that the pages cannot drift
from the code.

For a preset object (Scissors, Glasses) the table also gives the object's structure, constants
and joint limits; for ``Linkage-v0`` the structures its generator draws from; for a tier also
its distribution: the linkage's ranges, the hidden dynamics and the sensors' noise.
"""

from __future__ import annotations

import math
import re

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.exceptions import PluginError
from mkdocs.structure.files import Files
from mkdocs.structure.pages import Page

MARKER = re.compile(r"^<!-- registration: (?P<env_id>\S+) -->$", re.M)


def _registration_table(env_id: str) -> str:
    import gymnasium as gym

    import kinexplore  # noqa: F401  (registers the environments)
    from kinexplore.envs.linkage import PRESETS
    from kinexplore.identification import chain_model, display_name

    if env_id not in gym.registry:
        raise PluginError(f"registration marker names {env_id!r}, which is not registered")
    spec = gym.registry[env_id]
    kwargs = ", ".join(f"`{k}={v!r}`" for k, v in sorted(spec.kwargs.items())) or "none"
    rows = [
        ("id", f"`{spec.id}`"),
        ("entry point", f"`{spec.entry_point}`"),
        ("registration kwargs", kwargs),
        ("max_episode_steps", f"{spec.max_episode_steps}"),
    ]
    name = spec.kwargs.get("linkage")
    if name in PRESETS:
        linkage = PRESETS[name]()
        constants = ", ".join(
            f"{k} = {math.degrees(v):.4g}°" if k.startswith("theta") else f"{k} = {v:.4g} m"
            for k, v in linkage.params.items())
        model = chain_model(linkage.structure)
        limits = ", ".join(
            f"{joint} in [{math.degrees(lo):.4g}°, {math.degrees(hi):.4g}°]" if revolute
            else f"{joint} in [{lo:.4g} m, {hi:.4g} m]"
            for joint, revolute, (lo, hi) in zip(model.joint_names, model.angle_joints,
                                                 linkage.joint_limits, strict=True))
        rows += [("object structure", f"`{display_name(linkage.structure)}` "
                                      f"({linkage.p} hidden joint{'s' * (linkage.p != 1)})"),
                 ("true constants (hidden from the agent)", constants),
                 ("joint limits (hidden from the agent)", limits)]
    elif name == "random":
        env = gym.make(env_id)
        try:
            drawn = ", ".join(f"`{display_name(s)}`" for s in env.unwrapped.structures)
            rows.append(("structures drawn at each reset", drawn))
            rows += _distribution_rows(env_id, env.unwrapped)
        finally:
            env.close()
    lines = ["| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows)]
    return "\n".join(lines)


def _span(lo: float, hi: float, unit: str, scale: float = 1.0) -> str:
    """A range in ``unit`` (one value when it is fixed)."""
    lo, hi = lo * scale, hi * scale
    return f"{lo:.4g} {unit}" if lo == hi else f"{lo:.4g} to {hi:.4g} {unit}"


def _distribution_rows(env_id: str, env: object) -> list[tuple[str, str]]:
    """What a random-linkage id draws beyond its structures: the linkage's ranges when they
    are not Linkage-v0's, each hidden-dynamics part that is on, and the sensors' noise (read
    from the made env, so that the page states the distribution the registration gives)."""
    from kinexplore.envs.linkage import LinkageRanges
    from kinexplore.envs.registration import TIERS
    from kinexplore.envs.sensors import SensorNoise

    rows = [("distribution", TIERS[env_id])] if env_id in TIERS else []
    ranges = env.linkage_ranges  # type: ignore[attr-defined]
    if ranges != LinkageRanges():
        def union(intervals: tuple[tuple[float, float], ...], unit: str) -> str:
            return " or ".join(_span(lo, hi, unit) for lo, hi in intervals)

        rows.append(("link lengths and slide extensions", union(ranges.lengths, "m")))
        rows.append(("slide offsets", union(ranges.offsets, "m")))
        rows.append(("first grasp angle theta0", union(ranges.first_grasp, "°")))
        rows.append(("last grasp angle, from a half-turn", union(ranges.last_grasp, "°")))
    spec = env.dynamics_spec  # type: ignore[attr-defined]
    if spec.friction is not None:
        f = spec.friction
        rows.append(("dry friction, per joint (hidden)",
                     f"revolute {_span(*f.revolute, 'N m')}, sliding {_span(*f.slide, 'N')}; "
                     f"stiction {_span(*f.stiction, '×')} the friction"))
    if spec.stops is not None:
        rows.append(("travel stops, per joint (hidden)",
                     f"revolute half-travel {_span(*spec.stops.revolute, '°', 180 / math.pi)}, "
                     f"sliding travel {_span(*spec.stops.slide, 'm')}"))
    if spec.fragility is not None:
        rows.append(("damage thresholds, per object (hidden)",
                     f"{_span(*spec.fragility.force, 'N')}, "
                     f"{_span(*spec.fragility.torque, 'N m')}"))
    noise = env.noise  # type: ignore[attr-defined]
    if noise != SensorNoise():
        rows.append(("sensor noise (std)", f"{noise.position:g} rad, {noise.velocity:g} rad/s, "
                                           f"{noise.effort:g} N m"))
    return rows


def on_page_markdown(markdown: str, page: Page | None, config: MkDocsConfig | None,
                     files: Files | None) -> str:
    """Replace every registration marker of a page by its table."""
    return MARKER.sub(lambda m: _registration_table(m.group("env_id")), markdown)
