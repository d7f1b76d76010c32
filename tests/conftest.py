import contextlib
import pickle
import signal
from collections.abc import Iterator

import numpy as np
import pytest

from kinexplore.identification import chain_model


def interruptible() -> None:
    """A child process's ``preexec_fn``: SIGINT back to its default, so that the child's Python
    installs its KeyboardInterrupt handler even where the tests run with SIGINT ignored (a
    shell's background job inherits it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def sample_chain(structure, x, n, rng, noise=1e-3, angle_range=1.2, slide_range=0.2):
    """Noisy relative poses of a chain moved through random joint values."""
    model = chain_model(structure)
    q = np.zeros((n, model.p))
    for j in range(model.p):
        span = angle_range if model.angle_joints[j] else slide_range
        q[:, j] = rng.uniform(-span, span, n)
    z = model.predict(x, q) + rng.normal(0.0, noise, (n, 3)) if noise else model.predict(x, q)
    return z, q


def random_params(structure, rng):
    """Constants of a random chain of a size two arms can hold (canonical form)."""
    model = chain_model(structure)
    x = np.where(model.angle_params, rng.uniform(-np.pi, np.pi, model.n_params),
                 rng.uniform(0.1, 0.4, model.n_params))
    return model.canonical(x)[0]


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def one_line_error(captured) -> str:
    """The single line a command-line error prints on stderr (``captured`` from capsys)."""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in captured.err, lines
    return lines[0]


RAY_CPUS = 2
"""CPUs of the tests' local Ray: the 2 cores the parallel goals are stated for."""


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray for one test module, shut down after it (skipped without the extra)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=RAY_CPUS, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


class Unpickled(AssertionError):
    """Raised by :func:`unpickling_closed` where something would have been unpickled."""

    MESSAGE = "something was unpickled"


@contextlib.contextmanager
def unpickling_closed() -> Iterator[type[Unpickled]]:
    """Every route to unpickling raises :class:`Unpickled` (pickle's and cloudpickle's
    ``load``/``loads``, ``pickle.Unpickler`` and ``torch.load`` without ``weights_only=True``),
    so that torch's weights-only reader is the only one left."""
    import cloudpickle
    import torch

    def refuse(*args, **kwargs):
        raise Unpickled(Unpickled.MESSAGE)

    class GuardedUnpickler(pickle.Unpickler):  # a class still, for code that subclasses it
        def load(self):
            refuse()

    load = torch.load

    def weights_only_load(*args, **kwargs):
        if kwargs.get("weights_only") is not True:
            refuse()
        return load(*args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        for module in (pickle, cloudpickle):
            patch.setattr(module, "loads", refuse)
            patch.setattr(module, "load", refuse)
        patch.setattr(pickle, "Unpickler", GuardedUnpickler)
        patch.setattr(torch, "load", weights_only_load)
        yield Unpickled


@pytest.fixture
def no_unpickling():
    """:func:`unpickling_closed` for a whole test."""
    with unpickling_closed() as error:
        yield error

