#!/usr/bin/env bash
# Creates a separate virtual environment for gym-pusht, which needs pymunk < 7 and so cannot
# share the project's environment (pymunk 7).  Usage: benchmarks/make_pusht_venv.sh [VENV_DIR]
# The default directory is ../venv-pusht next to the repository checkout.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="${1:-$here/../../venv-pusht}"
python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet "gym-pusht==0.1.*" "pymunk<7"
"$venv/bin/python" -c "import gym_pusht, pymunk; print('gym-pusht ready, pymunk', pymunk.version)"
