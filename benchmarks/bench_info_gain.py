"""The information-gain explorer against its peers on the same seeds: success, damage, false
identifications, median steps to success with 95 % intervals and the paired sign tests.

Run: python benchmarks/bench_info_gain.py [--env kinexplore/Linkage-v0] [--episodes 100]
     [--seed 5000] [--name info_gain_linkage] [--workers 1]

The peers are ``random`` and the shipped ``ppo-linkage`` policy behind the safety shield (the
like-for-like floor and learned agent), ``info-seeking`` and ``paper-pipeline``; each plays the
seeds ``seed, seed+1, ...`` through the evaluation harness.  Seeds below 1,000,000 are
development seeds.  The record is bench_pipeline.py's, at benchmarks/results/<name>/
(``table.txt``, ``success.png``, ``episodes.csv``, ``results.json``, ``stamp.json``), stamped
with the commit and the split.
"""

from __future__ import annotations

import argparse
import sys

from bench_pipeline import record

from kinexplore.agents.pretrained import pretrained_agent_factory
from kinexplore.agents.shield import shielded_factory
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.baselines.contract import AgentFactory

PEERS = ("info-gain", "random+shield", "ppo-linkage+shield", "info-seeking", "paper-pipeline")
"""The agents of the record, by name (``+shield``: behind the safety shield)."""


def factory(name: str) -> AgentFactory:
    """A scripted agent or the shipped policy by name, shielded when it ends in ``+shield``."""
    base = name.removesuffix("+shield")
    inner = SCRIPTED_AGENTS[base] if base in SCRIPTED_AGENTS else pretrained_agent_factory(base)
    return shielded_factory(inner) if name.endswith("+shield") else inner


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="kinexplore/Linkage-v0")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=5000)
    parser.add_argument("--agent", action="append", help=f"agents (default: {', '.join(PEERS)})")
    parser.add_argument("--name", default="info_gain_linkage", help="record folder in results/")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    agents = {name: factory(name) for name in (args.agent or PEERS)}
    print(record(agents, args, "benchmarks/bench_info_gain.py"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
