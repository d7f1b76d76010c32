"""Where each candidate's constants, joint variables and fixed symbols sit in the padded form
(:mod:`~kinexplore.identification.padded`), as index arrays for the online identifier's
vectorized passes over every candidate."""

from __future__ import annotations

import numpy as np

from ...constants import PARAM_SLOTS
from ..chain import CONST, FIXED, chain_model
from ..padded import PAD, SYMBOLS, PaddedChains
from ..scoring import ANGLE_LEVER, PRIOR_STD

SLOT_OF = {name: SYMBOLS.index(name) for name in SYMBOLS}
"""Padded slot of each symbol."""


class Layout:
    """Where each candidate's constants, joint variables and fixed symbols sit in the padded
    form."""

    def __init__(self, candidates: tuple[str, ...]) -> None:
        n = len(candidates)
        self.models = [chain_model(s) for s in candidates]
        self.const = np.zeros((n, PAD), dtype=bool)
        self.fixed = np.zeros((n, PAD))
        self.var_slot = np.zeros((n, 2), dtype=int)  # padded slot of joint variable j
        self.has_var = np.zeros((n, 2), dtype=bool)
        self.param_slots: list[np.ndarray] = []  # padded slot of each constant, model order
        self.obs_slots: list[np.ndarray] = []  # PARAM_SLOTS index of each constant
        self.n_params = np.array([m.n_params for m in self.models])
        self.p = np.array([m.p for m in self.models])
        for c, model in enumerate(self.models):
            for symbol in model.symbols:
                slot = SLOT_OF[symbol.name]
                if symbol.role == CONST:
                    self.const[c, slot] = True
                elif symbol.role == FIXED:
                    self.fixed[c, slot] = symbol.fixed_value
            for j, name in enumerate(model.joint_names):
                self.var_slot[c, j] = SLOT_OF[name]
                self.has_var[c, j] = True
            self.param_slots.append(np.array([SLOT_OF[n] for n in model.param_names], int))
            self.obs_slots.append(np.array([PARAM_SLOTS.index(n) for n in model.param_names],
                                           int))
        self.chains = PaddedChains(self.const, self.var_slot, self.has_var)
        self.revolute = self.chains.revolute  # angle joint variables
        self.lever = np.where(np.arange(PAD) % 2 == 0, ANGLE_LEVER, 1.0)
        self.angle = np.zeros(PAD, dtype=bool)
        self.angle[0::2] = True
        # Prior precision in natural units: lengths at PRIOR_STD, angles at PRIOR_STD through
        # the lever; slots that are no constant get 1 so that the padded matrix stays regular.
        prior = np.where(self.angle, (ANGLE_LEVER / PRIOR_STD) ** 2, PRIOR_STD**-2)
        self.prior = np.where(self.const, prior[None, :], 1.0)
