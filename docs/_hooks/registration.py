"""mkdocs hook: a page line ``<!-- registration: ENV_ID -->`` becomes that environment's
registration, read from Gymnasium's registry at build time, so that the pages cannot drift
from the code.

For a preset object (Scissors, Glasses) the table also gives the object's structure, constants
and joint limits; for ``Linkage-v0`` the structures its generator draws from.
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
        finally:
            env.close()
        rows.append(("structures drawn at each reset", drawn))
    lines = ["| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows)]
    return "\n".join(lines)


def on_page_markdown(markdown: str, page: Page | None, config: MkDocsConfig | None,
                     files: Files | None) -> str:
    """Replace every registration marker of a page by its table."""
    return MARKER.sub(lambda m: _registration_table(m.group("env_id")), markdown)
