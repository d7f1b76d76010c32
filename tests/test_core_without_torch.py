"""The core package imports without torch or stable-baselines3."""

import subprocess
import sys

CODE = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('torch', 'stable_baselines3'):
            raise ImportError('blocked ' + name)
sys.meta_path.insert(0, Block())
import gymnasium as gym
import kinexplore
import kinexplore.cli, kinexplore.agents.policies, kinexplore.agents.training.train
gym.make('kinexplore/Scissors-v0').reset(seed=0)
print('ok')
"""


def test_core_imports_without_torch():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
