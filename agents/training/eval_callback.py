"""Periodic evaluation during training through the one harness, on fixed seeds."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from ...baselines.contract import Agent
from ...envs.prior import PublicPrior
from ...envs.wrappers import ObservationScaler
from ...identification.kinematics import DualArmRobot
from ..evaluation.harness import evaluate
from ..evaluation.scores import episode_scores
from ..policies import make_policy_agent


class HarnessEvalCallback(BaseCallback):
    """Every ``every`` environment steps, score the current policy with
    :func:`~kinexplore.agents.evaluation.harness.evaluate` on seeds ``seed .. seed+episodes-1``;
    log the scores under ``eval/`` and append them to ``log_path`` (JSON lines).  With
    ``best_path``, the model with the lowest ``selection_score`` so far is saved there.
    ``env_kwargs`` are the training environment's own: the policy is evaluated on what it trains
    on."""

    def __init__(self, env_id: str, scaler: ObservationScaler, every: int, episodes: int,
                 seed: int, env_kwargs: dict | None = None,
                 log_path: Path | None = None, best_path: Path | None = None,
                 verbose: int = 0, shield: bool = False, best: float = math.inf) -> None:
        super().__init__(verbose)
        self.shield = bool(shield)
        self.env_id, self.scaler = env_id, scaler
        self.every, self.episodes, self.seed = int(every), int(episodes), int(seed)
        self.env_kwargs = dict(env_kwargs or {})
        self.log_path, self.best_path = log_path, best_path
        self.best = float(best)  # the score best_path holds already (a resumed run's)
        self._next = 0

    def _on_training_start(self) -> None:
        self._next = (self.num_timesteps // self.every + 1) * self.every
        if self.num_timesteps == 0:
            self.run()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            self.run()
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps > 0 and self.num_timesteps % self.every:
            self.run()

    def _write_now(self, values: dict[str, float]) -> None:
        """Write ``values`` to the logger's outputs (TensorBoard) at the current step.

        ``logger.record`` only stages a value until the algorithm's next dump: the step-0
        evaluation was then written at the end of the first rollout, and the evaluation at
        the end of training, after the last dump, was never written.  The other staged
        values are left for the algorithm's own dump."""
        for output in self.logger.output_formats:
            excluded: dict[str, Any] = {key: None for key in values}
            output.write(values, excluded, step=int(self.num_timesteps))

    def run(self) -> dict:
        """Evaluate now; return and record the scores."""
        if self.episodes == 0:
            return {}
        t0 = time.perf_counter()
        model = self.model

        def factory(robot: DualArmRobot, seed: int | None = None,
                    candidates: tuple[str, ...] = (), prior: PublicPrior | None = None) -> Agent:
            return make_policy_agent(model, self.scaler, robot, self.shield)

        episodes, _ = evaluate({"policy": factory}, [self.env_id], self.episodes, self.seed,
                               progress=False, env_kwargs=self.env_kwargs)
        scores = episode_scores(episodes)
        self._write_now({f"eval/{key}": value for key, value in scores.items()})
        record = {"timesteps": int(self.num_timesteps), "seconds": time.perf_counter() - t0,
                  "seeds": [self.seed, self.seed + self.episodes - 1], **scores}
        if self.best_path is not None and scores["selection_score"] < self.best:
            self.best = scores["selection_score"]
            model.save(str(self.best_path))
            record["saved_best"] = True
        if self.log_path is not None:
            with open(self.log_path, "a") as f:
                f.write(json.dumps(record) + "\n")
        if self.verbose:
            print(f"eval at {self.num_timesteps}: success {scores['success_rate']:.0%}, "
                  f"median steps to success {scores['median_steps_to_success']:.0f}, "
                  f"damaged {scores['damage_rate']:.0%}")
        return record
