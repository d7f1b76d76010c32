"""``kinexplore list``: the registered environment ids (with their tier, version and flat
variant) and the agents ``kinexplore evaluate`` takes by name (with their kind)."""

from __future__ import annotations

import argparse
from typing import Any

from ..agents.records import dump_json
from .common import Subcommands

KINDS = ("scripted", "learned", "privileged")
"""The kinds of agent: a scripted procedure, a shipped trained policy (the train extra), and
the privileged oracle that reads the hidden object (the measured limit, not a baseline)."""
BASE_TIER = "base"
"""The tier of the three base environments (Scissors, Glasses, Linkage)."""


def add_parser(sub: Subcommands) -> None:
    p = sub.add_parser(
        "list",
        help="list the environment ids and the agents by name",
        description="List every registered kinexplore environment id with its tier, version "
        "and flat variant (Box spaces for generic RL code), and every agent that "
        "kinexplore evaluate --agent takes by name with its kind: scripted, learned (a "
        "shipped policy, the train extra) or privileged (the oracle, which reads the hidden "
        "object). Every agent but the privileged one also plays behind the safety shield "
        "with the suffix +shield.",
    )
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(func=run)


def environments() -> list[dict[str, Any]]:
    """Every kinexplore id in Gymnasium's registry: ``id``, ``tier`` (``base`` or the tier's
    name, e.g. ``hard``), ``version``, ``flat`` (whether it is a flat variant) and ``of`` (the
    id a flat variant flattens, else its own flat variant's id as ``flat_id``)."""
    import gymnasium as gym

    from ..envs.registration import ENV_IDS, TIER_IDS, dict_id, flat_id, kinexplore_specs

    rows = []
    for spec in kinexplore_specs():
        base = dict_id(spec.id)
        name = gym.registry[base].name
        tier = (name.removeprefix("Linkage").lower() if base in TIER_IDS
                else BASE_TIER if base in ENV_IDS else name)
        row: dict[str, Any] = {"id": spec.id, "tier": tier, "version": spec.version,
                               "flat": bool(spec.kwargs.get("flat"))}
        row.update({"of": base} if row["flat"] else {"flat_id": flat_id(spec.id)})
        rows.append(row)
    return rows


def agents() -> list[dict[str, str]]:
    """Every agent by name (``name``, ``kind`` of :data:`KINDS`), as ``evaluate`` takes them."""
    from ..agents.evaluation.privileged import ORACLE_NAME
    from ..agents.pretrained import PRETRAINED
    from ..baselines.agents import SCRIPTED_AGENTS

    return ([{"name": n, "kind": "scripted"} for n in SCRIPTED_AGENTS]
            + [{"name": n, "kind": "learned"} for n in PRETRAINED]
            + [{"name": ORACLE_NAME, "kind": "privileged"}])


def run(args: argparse.Namespace) -> int:
    from ..agents.names import SHIELD_SUFFIX
    from ..agents.records import UserError

    envs, names = environments(), agents()
    if not envs:
        raise UserError("no kinexplore environment is registered with Gymnasium")
    if args.json:
        print(dump_json({"environments": envs, "agents": names}))
        return 0
    id_width = max(len(e["id"]) for e in envs)
    tier_width = max(len(e["tier"]) for e in envs)
    lines = [f"{'environment':<{id_width}}  {'tier':<{tier_width}}  version  flat variant of"]
    for e in envs:
        lines.append(f"{e['id']:<{id_width}}  {e['tier']:<{tier_width}}  "
                     f"{'v' + str(e['version']):<7}  {e.get('of', '')}")
    name_width = max(len(a["name"]) for a in names)
    lines += ["", f"{'agent':<{name_width}}  kind"]
    lines += [f"{a['name']:<{name_width}}  {a['kind']}" for a in names]
    lines.append(f"every agent but the privileged one also takes the suffix {SHIELD_SUFFIX} "
                 "(behind the safety shield); a trained model is given by its .zip path")
    print("\n".join(lines))
    return 0
