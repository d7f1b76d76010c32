"""The documentation: the site builds in strict mode, its environment pages come from the code,
and the README stays a short front door whose links resolve."""

from __future__ import annotations

import html
import importlib.util
import os
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HOOKS = ROOT / "docs" / "_hooks"
README_MAX_LINES = 200
"""DESIGN's "Documentation": the README is a user's front door of at most 200 lines."""


def load_hook(name: str):
    spec = importlib.util.spec_from_file_location(f"docs_hook_{name}", HOOKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def page_text(path: Path) -> str:
    """The visible text of a built page, whitespace collapsed."""
    text = html.unescape(re.sub(r"<[^>]+>", " ", path.read_text()))
    return " ".join(text.split())


def mkdocs_command() -> list[str]:
    """The ``mkdocs`` console script of this environment, as a user runs it (not ``python -m``,
    which puts the checkout first on ``sys.path`` and so hides what the script's folder holds)."""
    for module in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python"):
        pytest.importorskip(module, reason="the docs extra builds the site")
    script = shutil.which("mkdocs", path=str(Path(sys.executable).parent))
    assert script is not None, "the docs extra installs the mkdocs console script"
    return [script]


MKDOCS_ENV = dict(os.environ, NO_MKDOCS_2_WARNING="1")  # mkdocs-material's banner, not a warning


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    # run from another folder than the checkout: the build must not depend on where it starts
    proc = subprocess.run(
        [*mkdocs_command(), "build", "--strict", "--config-file", str(ROOT / "mkdocs.yml"),
         "--site-dir", str(out)],
        cwd=tmp_path_factory.mktemp("elsewhere"), env=MKDOCS_ENV, capture_output=True,
        text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


@pytest.mark.slow
def test_site_builds_in_strict_mode_with_every_page(site):
    for page in ("index", "getting-started/index", "identification/index", "agents/index",
                 "training/index", "benchmarks/index", "reproducing/index", "leaderboard/index",
                 "api/identification/index", "api/envs/index"):
        assert (site / f"{page}.html").is_file(), page
    # the API reference is rendered from the code, not left as a directive
    api = page_text(site / "api" / "identification" / "index.html")
    assert "Identify the constants of a chain of known" in api and ":::" not in api


@pytest.mark.slow
def test_mkdocs_serve_serves_the_api_pages(tmp_path):
    """``mkdocs serve``, as the README says to preview the site, builds strictly and serves the
    API reference (the page that fails when the package is looked up in the wrong place)."""
    command = mkdocs_command()
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    server = subprocess.Popen(
        [*command, "serve", "--strict", "--no-livereload", "--dev-addr", f"127.0.0.1:{port}"],
        cwd=ROOT, env=MKDOCS_ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 180.0
        page = None
        while page is None and time.monotonic() < deadline:
            assert server.poll() is None, server.stdout.read()
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/agents/",
                                            timeout=5) as reply:
                    page = reply.read().decode()
            except OSError:
                time.sleep(0.5)
        assert page is not None, "mkdocs serve answered nothing in 180 s"
        assert "kinexplore.agents" in page and ":::" not in page
    finally:
        server.terminate()
        server.wait(timeout=30)


@pytest.mark.slow
def test_the_leaderboard_page_is_built_from_the_submissions(site):
    from kinexplore.envs.registration import ENV_IDS

    text = page_text(site / "leaderboard" / "index.html")
    assert "<!-- leaderboard -->" not in text and "gap to oracle" in text
    for env_id in ENV_IDS:
        assert env_id in text, env_id
    assert "oracle *" in text and "info-gain" in text and "Left out" not in text


@pytest.mark.slow
def test_environment_pages_are_generated_from_the_code(site):
    import gymnasium as gym

    from kinexplore.envs.linkage_env import LinkageEnv
    from kinexplore.envs.registration import ENV_IDS

    headings = re.findall(r"^\s*## (.+)$", LinkageEnv.__doc__, re.M)
    assert len(headings) >= 5
    for env_id in ENV_IDS:
        name = env_id.split("/")[1].split("-")[0].lower()
        text = page_text(site / "environments" / name / "index.html")
        spec = gym.registry[env_id]
        assert f"linkage={spec.kwargs['linkage']!r}" in text, env_id
        assert f"max_episode_steps {spec.max_episode_steps}" in text, env_id
        for heading in headings:
            assert heading in text, (env_id, heading)


@pytest.mark.slow
def test_tier_pages_state_their_distributions(site):
    from kinexplore.envs.registration import TIER_IDS, TIERS

    parts = {"friction": ["dry friction, per joint", "stiction"],
             "fragile": ["travel stops, per joint", "damage thresholds, per object"],
             "hard": ["dry friction, per joint", "travel stops, per joint",
                      "damage thresholds, per object", "sensor noise"],
             "ood": ["link lengths and slide extensions", "first grasp angle"]}
    assert len(parts) == len(TIER_IDS)
    for env_id, page in zip(TIER_IDS, parts, strict=True):
        text = page_text(site / "environments" / page / "index.html")
        assert env_id in text and TIERS[env_id][:40] in text, env_id
        for part in parts[page]:
            assert part in text, (env_id, part)
    linkage = page_text(site / "environments" / "linkage" / "index.html")
    assert "dry friction, per joint" not in linkage and "sensor noise" not in linkage


def test_an_unknown_registration_marker_fails_the_build():
    pytest.importorskip("mkdocs")
    from mkdocs.exceptions import PluginError

    hook = load_hook("registration")
    with pytest.raises(PluginError, match="not registered"):
        hook.on_page_markdown("<!-- registration: kinexplore/Nothing-v0 -->", None, None, None)
    table = hook.on_page_markdown("<!-- registration: kinexplore/Scissors-v0 -->", None, None,
                                  None)
    assert "`linkage='scissors'`" in table and "a0 = 0.25 m" in table
    table = hook.on_page_markdown("<!-- registration: kinexplore/Linkage-v0 -->", None, None,
                                  None)
    assert "structures drawn at each reset | `rigid`, `R`, `P`, `RR`, `RP`, `PR` |" in table


def test_project_docstrings_become_numpy_and_markdown():
    pytest.importorskip("griffe")
    translate = load_hook("docstrings").translate
    text = ("Fit :func:`identify` with :class:`~kinexplore.envs.wrappers.BoxActionWrapper`::\n"
            "\n    code\n\nParameters\n----------\nz : relative poses (x m, y m, phi rad).\n"
            "method : ``\"II\"`` or ``\"I\"``\n    (rigid, R and P only).\n\nReturns\n-------\n"
            "x : float\n    kept as it is.")
    assert translate(text).splitlines() == [
        "Fit `identify` with `BoxActionWrapper`:", "", "    code", "", "Parameters",
        "----------", "z", "    relative poses (x m, y m, phi rad).", "method",
        "    ``\"II\"`` or ``\"I\"``", "    (rigid, R and P only).", "", "Returns", "-------",
        "x : float", "    kept as it is."]


def test_readme_is_a_short_front_door_whose_links_resolve():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= README_MAX_LINES
    targets = re.findall(r"\]\(([^)\s]+)\)", text)
    local = [t.split("#")[0] for t in targets if not re.match(r"[a-z]+:", t)]
    assert local, "the README links into the docs"
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing, missing


def test_readme_test_command_installs_every_extra():
    tomllib = pytest.importorskip("tomllib")
    extras = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
                 ["optional-dependencies"])
    command = re.findall(r"```bash\n(.+?)\n```", (ROOT / "README.md").read_text())[1]
    installed = re.search(r'pip install -c constraints\.txt -e "\.\[([^\]]+)\]"',
                          command).group(1).split(",")
    assert set(installed) == extras


def test_constraints_pin_everything_the_package_names():
    """constraints.txt holds exact pins only, one for every distribution pyproject.toml names
    (core and every extra), and the docs' tested-versions table is made from it."""
    tomllib = pytest.importorskip("tomllib")
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    hook = load_hook("tested_versions")
    text = (ROOT / "constraints.txt").read_text()
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    assert lines and all(hook.PIN.match(line) for line in lines), "exact name==version pins"
    pinned = hook.pins(text)
    assert len(pinned) == len(lines), "one pin per distribution"
    named = hook.requirement_names(pyproject)
    assert {"numpy", "mypy", "mkdocs", "stable-baselines3", "ray"} <= set(named)
    assert set(named) <= set(pinned), set(named) - set(pinned)
    rendered = hook.table(text, pyproject)
    assert f"| numpy | {pinned['numpy']} | core |" in rendered
    assert f"| mypy | {pinned['mypy']} | test |" in rendered
    # the package itself keeps ranges, so users get current releases
    assert not any("==" in r for r in pyproject["project"]["dependencies"])
