"""The rendered frame: fitted view, joint and grasp marks, slide tracks, the ghost, the text."""

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.envs import frame, hud, rendering, scene
from kinexplore.envs.linkage import random_linkage

HOLD = {"pas": np.array([1, 1, 1, 0]), "move": np.full(4, 0.4, np.float32)}
"""Three servoed joints moving: a steady push that changes the pose."""


def make_env(structure=None, preset="kinexplore/Scissors-v0", **kwargs):
    """An rgb_array env that does not end at an identification (tests set beliefs with
    :func:`set_belief`)."""
    if structure is not None:
        kwargs["linkage"] = random_linkage(np.random.default_rng(0), (structure,))
        preset = "kinexplore/Linkage-v0"
    return gym.make(preset, render_mode="rgb_array", terminate_on_identified=False,
                    **kwargs)


def belief(structure, estimate, prob=0.9, std=1e-3):
    """A stand-in with the Belief fields the renderer reads."""
    return SimpleNamespace(structure=structure, estimate=dict(estimate),
                           std={n: std for n in estimate},
                           probabilities={structure: prob})


def set_belief(env, stand_in) -> None:
    """Make the renderer see ``stand_in`` as the identifier's posterior."""
    env.unwrapped.identifier = SimpleNamespace(posterior=stand_in)


def colour_count(img, colour) -> int:
    """Pixels of exactly ``colour`` in the scene (between the text block and the legend)."""
    scene = img[frame.HEADER:frame.HEIGHT - frame.FOOTER]
    return int(np.sum(np.all(scene == np.array(colour, np.uint8), axis=-1)))


def test_frame_shape_and_view_fills_the_scene_box():
    pytest.importorskip("pygame")
    env = make_env()
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (frame.HEIGHT, frame.WIDTH, 3) and img.dtype == np.uint8
    top, bottom = frame.HEADER, frame.HEIGHT - frame.FOOTER
    content = np.any(img[top:bottom] != np.array(frame.BACKGROUND, np.uint8), axis=-1)
    rows, cols = np.nonzero(content)
    height = (rows.max() - rows.min()) / (bottom - top)
    width = (cols.max() - cols.min()) / frame.WIDTH
    assert max(height, width) > 0.75, (height, width)  # the limiting side is filled
    assert rows.min() < 0.3 * (bottom - top)  # the upper part of the frame is used


def test_render_before_reset_says_so():
    pytest.importorskip("pygame")
    env = make_env().unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.render()


def test_view_maps_points_into_its_box_and_only_widens():
    pts = np.array([[-0.6, 0.0], [0.6, 0.0], [0.1, 0.7]])
    box = (10, 100, 700, 400)
    view = rendering.View.around(pts, 0.1, box)
    px = np.array([view.px(p) for p in pts])
    assert np.all(px[:, 0] >= box[0]) and np.all(px[:, 0] <= box[0] + box[2])
    assert np.all(px[:, 1] >= box[1]) and np.all(px[:, 1] <= box[1] + box[3])
    assert np.allclose(view.world(view.px(pts[2])), pts[2])
    assert view.widened(pts * 0.5, 0.1) is view
    wide = view.widened(pts * 2.0, 0.1)
    assert wide.contains(pts * 2.0) and wide.scale < view.scale


@pytest.mark.parametrize("structure", ["P", "PR", "RP"])
def test_sliding_ghost_stays_on_the_object(structure):
    """A P chain's ghost ends at grasp 2 and spans no more than the object does."""
    env = make_env(structure)
    env.reset(seed=0)
    u = env.unwrapped
    truth = u.linkage
    x = truth.x.copy()
    x[0] += 1e-4  # an estimate 0.1 mm off
    names = truth.param_names
    q = u.world.joint_positions()
    ghost = scene.ghost_geometry(structure, dict(zip(names, x, strict=True)), u.robot, q)
    assert ghost is not None
    assert [k for k, _ in ghost["joints"]] == list(structure)
    grasp2 = u.world.grasp_frames()[1][:2]
    assert np.linalg.norm(ghost["end"] - grasp2) < 2e-3
    geometry = scene.truth_geometry(u)
    lo, hi = geometry["object_points"].min(axis=0), geometry["object_points"].max(axis=0)
    assert np.all(ghost["skeleton"] >= lo - 5e-3) and np.all(ghost["skeleton"] <= hi + 5e-3)


def test_ghost_drawn_in_its_own_colour_only_with_an_estimate():
    pytest.importorskip("pygame")
    env = make_env()
    env.reset(seed=0)
    for _ in range(5):
        env.step(HOLD)
    assert colour_count(env.render(), frame.GHOST) == 0  # no belief yet
    truth = env.unwrapped.linkage
    set_belief(env.unwrapped, belief("R", truth.params))
    assert colour_count(env.render(), frame.GHOST) > 100


def test_sliding_joint_has_a_track_and_revolute_has_none():
    pytest.importorskip("pygame")
    for structure, expect_track in (("P", True), ("R", False)):
        env = make_env(structure)
        env.reset(seed=0)
        img = env.render()
        assert (colour_count(img, frame.TRACK) > 100) is expect_track, structure
        env.close()


def test_status_lines_name_step_partition_belief_std_and_load():
    env = make_env()
    env.reset(seed=0)
    for _ in range(7):
        env.step(HOLD)
    u = env.unwrapped
    lines = hud.status_lines(u)
    assert "step 7 " in lines[0] and "arm 1 1 1, arm 2 1 0" in lines[0]
    assert "belief: none yet" in lines[1]
    assert lines[-1].startswith("load:") and "N of 150" in lines[-1]
    est = dict(u.linkage.params, a0=u.linkage.params["a0"] + 2e-3)
    set_belief(u, belief("R", est, prob=0.75, std=3e-4))
    lines = hud.status_lines(u)
    assert "belief: R, p = 0.75" in lines[1]
    assert "worst std: 0.3 mm" in lines[2] and "error vs truth: 2 mm" in lines[2]
    set_belief(u, belief("RR", {"a0": 0.2}, std=np.inf))
    lines = hud.status_lines(u)
    assert "unbounded" in lines[2] and "wrong structure" in lines[2]


def test_load_colour_runs_from_safe_to_damage():
    assert frame.load_colour(0.0) == frame.SAFE
    assert frame.load_colour(0.5) == frame.WARN
    assert frame.load_colour(1.0) == frame.DAMAGE
    assert frame.load_colour(7.0) == frame.DAMAGE


def test_human_mode_draws_to_a_window(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # a window without a display
    env = gym.make("kinexplore/Scissors-v0", render_mode="human")
    env.reset(seed=0)
    env.step(HOLD)
    assert env.render() is None
    env.close()
    env.reset(seed=1)  # a window opens again after close()
    assert env.render() is None
    env.close()
