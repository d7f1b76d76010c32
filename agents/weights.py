"""Stable-baselines3 model files read as data: weights-only loading.

An SB3 ``.zip`` holds a ``data`` member (JSON) and the policy's tensors (``policy.pth``).
SB3's own ``load`` unpickles every ``:serialized:`` entry of ``data`` (base64 cloudpickle: the
policy class, the spaces, the schedules, buffers) and so runs any code a file holds.  Here
nothing is unpickled:

* every serialized entry is *read* with :mod:`pickletools` (which decodes opcodes and runs
  nothing) for the globals it would import; a model whose entries name anything beyond what SB3
  itself writes (:data:`SB3_GLOBALS`) is refused with :class:`UnsafeModelError`;
* the policy class is the whitelisted class (:data:`POLICY_CLASSES`) the ``policy_class``
  entry names, imported from SB3 by this module, never by the file; its keyword arguments are
  the ``data`` member's JSON ``policy_kwargs``; the spaces are the caller's, rebuilt from this
  package's own environment code and checked against the shapes ``data`` states in JSON;
* the tensors are read with ``torch.load(..., weights_only=True)``.

Resuming training reads a checkpoint the same way (:func:`resume_objects`).  Unpickling is an
explicit opt-in, named as NumPy names it (``np.load(allow_pickle=True)``):
:func:`load_pickled` takes SB3's own ``load`` path and warns with
:class:`UnsafePickleWarning`.
"""

from __future__ import annotations

import base64
import binascii
import inspect
import io
import json
import pickletools
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .optional import require_sb3
from .policy_classes import (
    ALGORITHMS,
    PLAYED_POLICY_CLASSES,
    POLICY_CLASSES,
    algorithm_name,
    imported,
    not_played,
    qualified_name,
)

if TYPE_CHECKING:  # stable-baselines3 and torch are the optional train extra
    import numpy as np
    from gymnasium import spaces
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.policies import BasePolicy


class ModelFileError(ValueError):
    """A model file that cannot be used: missing, not an SB3 zip, without the record of its
    training, or not safe to read."""


class UnsafeModelError(ModelFileError):
    """A model file that would run code when loaded (refused unless unpickling is allowed)."""


class UnsafePickleWarning(UserWarning):
    """A model file is being unpickled (``allow_pickle=True``): it can run any code."""


SB3_ZIP_MEMBER = "data"
"""The member every stable-baselines3 model zip holds (its JSON-serialized attributes)."""
POLICY_MEMBER = "policy.pth"
"""The member holding the policy's tensors (a torch state dict)."""
SERIALIZED = ":serialized:"
"""The key of an SB3 ``data`` entry that holds a base64 cloudpickle instead of JSON."""
ALLOW_PICKLE_OPTION = "--allow-pickle"
"""The command-line opt-in to unpickling (``allow_pickle=True`` in Python)."""

_NUMPY_CORES = ("numpy._core", "numpy.core")  # numpy 2 and numpy 1 module names
SB3_GLOBALS: frozenset[str] = frozenset({
    *POLICY_CLASSES,
    *(f"{core}.{name}" for core in _NUMPY_CORES
      for name in ("numeric._frombuffer", "multiarray._reconstruct", "multiarray.scalar")),
    "numpy.dtype", "numpy.ndarray",
    "numpy.random._pickle.__generator_ctor", "numpy.random._pickle.__bit_generator_ctor",
    "numpy.random._pickle.__randomstate_ctor", "numpy.random._pcg64.PCG64",
    "numpy.random._mt19937.MT19937", "numpy.random.bit_generator.SeedSequence",
    "numpy.random.bit_generator.__pyx_unpickle_SeedSequence",
    "collections.deque", "collections.OrderedDict", "builtins.slice",
    *(f"gymnasium.spaces.{module}" for module in (
        "box.Box", "discrete.Discrete", "multi_discrete.MultiDiscrete",
        "multi_binary.MultiBinary", "dict.Dict", "tuple.Tuple")),
    *(f"stable_baselines3.common.utils.{name}" for name in (
        "FloatSchedule", "ConstantSchedule", "LinearSchedule")),
    *(f"stable_baselines3.common.buffers.{name}" for name in (
        "RolloutBuffer", "DictRolloutBuffer", "ReplayBuffer", "DictReplayBuffer")),
    *(f"stable_baselines3.common.type_aliases.{name}" for name in (
        "TrainFreq", "TrainFrequencyUnit")),
    "torch.device",
})
"""The globals (``module.name``) of everything SB3 itself serializes into a model's zip:
numpy arrays, scalars and generators, deques, Gymnasium spaces, SB3's schedules, buffer and
policy classes.  A serialized entry naming anything else (``os.system``, ``builtins.eval``,
cloudpickle's code rebuilders, ...) is code, and the model is refused."""

_STRING_OPS = frozenset({"SHORT_BINUNICODE", "BINUNICODE", "BINUNICODE8", "UNICODE",
                         "SHORT_BINSTRING", "BINSTRING", "STRING"})
_GET_OPS = frozenset({"GET", "BINGET", "LONG_BINGET"})
_PUT_OPS = frozenset({"PUT", "BINPUT", "LONG_BINPUT"})
_NEUTRAL_OPS = frozenset({"FRAME", "PROTO"})  # change nothing on the stack


def pickle_globals(blob: bytes) -> set[str]:
    """The globals (``module.name``) the pickle ``blob`` would import, read from its opcodes
    without running it.  :class:`UnsafeModelError` if it imports by a route that cannot be read
    so (a ``STACK_GLOBAL`` whose names are not literal strings, or the copyreg extension
    registry), or if it is not a pickle.

    Every callable a pickle can call comes from such an import (pickle has no other way to
    reach code), so these names are everything loading ``blob`` could run."""
    found: set[str] = set()
    memo: dict[int, str | None] = {}
    pushed: list[str | None] = []  # what each opcode left on top of the stack (None: not a str)
    try:
        for op, arg, _ in pickletools.genops(blob):
            name = op.name
            if name in ("GLOBAL", "INST"):
                found.add(str(arg).replace(" ", "."))
                pushed.append(None)
            elif name == "STACK_GLOBAL":
                if len(pushed) < 2 or pushed[-1] is None or pushed[-2] is None:
                    raise UnsafeModelError("it imports a name it computes")
                found.add(f"{pushed[-2]}.{pushed[-1]}")
                pushed.append(None)
            elif name.startswith("EXT"):
                raise UnsafeModelError("it imports through the copyreg extension registry")
            elif name in _STRING_OPS:
                pushed.append(arg.decode("latin-1") if isinstance(arg, bytes) else str(arg))
            elif name in _GET_OPS:
                pushed.append(memo.get(arg) if isinstance(arg, int) else None)
            elif name == "MEMOIZE":
                memo[len(memo)] = pushed[-1] if pushed else None
            elif name in _PUT_OPS and isinstance(arg, int):
                memo[arg] = pushed[-1] if pushed else None
            elif name not in _NEUTRAL_OPS:
                pushed.append(None)
    except (ValueError, EOFError) as err:  # genops on bytes that are not a whole pickle
        raise UnsafeModelError(f"it is not a readable pickle ({err})") from err
    return found


def check_model_file(path: str | Path) -> Path:
    """``path`` as a readable stable-baselines3 zip, else :class:`ModelFileError`."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"no such model file: {path}")
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.namelist()
    except (zipfile.BadZipFile, OSError) as err:
        raise ModelFileError(f"{path} is not a readable zip file ({err})") from err
    if SB3_ZIP_MEMBER not in members:
        raise ModelFileError(f"{path} is a zip but not a stable-baselines3 model (no "
                             f"'{SB3_ZIP_MEMBER}' member)")
    return path


def _refusal(path: Path, what: str, reason: str) -> UnsafeModelError:
    return UnsafeModelError(f"{path}: {what} {reason}; refused (models are read weights-only; "
                            f"{ALLOW_PICKLE_OPTION} unpickles a file you trust)")


def _data_json(path: Path, archive: zipfile.ZipFile) -> dict[str, Any]:
    """The ``data`` member of the SB3 zip ``archive`` as JSON, nothing checked."""
    try:
        data = json.loads(archive.read(SB3_ZIP_MEMBER))
    except (ValueError, OSError, zipfile.BadZipFile) as err:
        raise ModelFileError(f"{path}: its '{SB3_ZIP_MEMBER}' member is not JSON ({err})") \
            from err
    if not isinstance(data, dict):
        raise ModelFileError(f"{path}: its '{SB3_ZIP_MEMBER}' member is not a JSON object")
    return data


def refuse_other_class(path: Path, data: dict[str, Any]) -> None:
    """:class:`ModelFileError` if ``data``'s ``policy_class`` entry is a class reference
    (:func:`_class_reference`, read without unpickling) to a class not of
    :data:`PLAYED_POLICY_CLASSES`: said before anything else, read weights-only or unpickled
    (an entry that is more than a class reference is left to the checks that follow)."""
    entry = data.get("policy_class")
    if not (isinstance(entry, dict) and SERIALIZED in entry):
        return
    try:
        name = _class_reference(base64.b64decode(str(entry[SERIALIZED]), validate=True))
    except (binascii.Error, ValueError):
        return
    if name is not None and name not in PLAYED_POLICY_CLASSES:
        raise _unscored(path, name)


_REFERENCE_OPS = frozenset({"GLOBAL", "STACK_GLOBAL", "MEMOIZE", "STOP", *_STRING_OPS,
                            *_PUT_OPS, *_NEUTRAL_OPS})
"""The opcodes of a pickle that names a global and does nothing else."""


def _class_reference(blob: bytes) -> str | None:
    """The global (``module.name``) the pickle ``blob`` is nothing but a reference to, as SB3
    pickles a class; None if it does anything else (calls, builds) or is not a pickle."""
    try:
        ops = {op.name for op, _, _ in pickletools.genops(blob)}
        names = pickle_globals(blob)
    except (UnsafeModelError, ValueError, EOFError):
        return None
    return next(iter(names)) if len(names) == 1 and ops <= _REFERENCE_OPS else None


def read_data(path: Path, archive: zipfile.ZipFile) -> dict[str, Any]:
    """The ``data`` member of the SB3 zip ``archive`` as JSON, its policy class one the
    harness plays (:func:`refuse_other_class`) and every serialized entry checked by
    :func:`pickle_globals` against :data:`SB3_GLOBALS` (and left unread)."""
    data = _data_json(path, archive)
    refuse_other_class(path, data)
    for key, value in data.items():
        if not (isinstance(value, dict) and SERIALIZED in value):
            continue
        try:
            blob = base64.b64decode(str(value[SERIALIZED]), validate=True)
        except (binascii.Error, ValueError) as err:
            raise _refusal(path, f"its entry {key!r}", "is not base64") from err
        try:
            names = pickle_globals(blob)
        except UnsafeModelError as err:
            raise _refusal(path, f"its entry {key!r}", f"is suspect: {err}") from err
        foreign = sorted(names - SB3_GLOBALS)
        if foreign:
            raise _refusal(path, f"its entry {key!r}",
                           f"is a pickle that would call {', '.join(foreign)}")
    return data


def policy_class_name(path: Path, data: dict[str, Any]) -> str:
    """The policy class, rebuilt weights-only (a key of :data:`POLICY_CLASSES`), that ``data``'s
    ``policy_class`` entry names."""
    entry = data.get("policy_class")
    if not (isinstance(entry, dict) and SERIALIZED in entry):
        raise ModelFileError(f"{path}: no 'policy_class' entry: not a model that "
                             f"stable-baselines3 saved")
    names = pickle_globals(base64.b64decode(str(entry[SERIALIZED])))
    known = names & POLICY_CLASSES.keys()
    if len(names) != 1 or not known:
        raise _unscored(path, ", ".join(sorted(names)) or "?")
    return known.pop()


def check_policy_class(path: Path, policy: object) -> None:
    """:class:`ModelFileError` unless ``policy`` (an unpickled model's) is of a class of
    :data:`PLAYED_POLICY_CLASSES` itself: a subclass may predict otherwise than the harness
    calls it."""
    name = qualified_name(type(policy))
    if name not in PLAYED_POLICY_CLASSES:
        raise _unscored(path, name)


def _unscored(path: Path, name: str) -> ModelFileError:
    return ModelFileError(f"{path}: {not_played(name)}")


def _not_tensors(path: Path, tensors: bytes, err: Exception) -> ModelFileError:
    """Why torch's weights-only reader refused the ``tensors`` of ``path``: an
    :class:`UnsafeModelError` naming the globals beyond plain tensors that they would call
    (read by torch without unpickling), else a :class:`ModelFileError` naming torch's error
    (whose message, advice to unpickle included, is not repeated)."""
    from torch.serialization import get_unsafe_globals_in_checkpoint

    try:
        names = get_unsafe_globals_in_checkpoint(io.BytesIO(tensors))
    except Exception:  # noqa: BLE001 - not even a torch file: say what torch.load said
        names = []
    if names:
        return _refusal(path, f"its {POLICY_MEMBER}",
                        f"is a pickle that would call {', '.join(sorted(names))}")
    return ModelFileError(f"{path}: its {POLICY_MEMBER} is not readable tensors "
                          f"(torch.load(weights_only=True) raised {type(err).__name__})")


def _policy_class(name: str) -> type[BasePolicy]:
    """The class of :data:`POLICY_CLASSES` named ``name``."""
    cls: type[BasePolicy] = imported(name)
    return cls


SCORING_LEARNING_RATE = 0.0
"""The learning rate of a weights-only policy's optimizer: a scored policy is never trained,
so the saved schedule (a pickle) is not needed and not read."""


@dataclass
class WeightsOnlyModel:
    """A policy rebuilt from a model file's tensors and JSON, with the part of SB3's model
    interface that scoring uses (``predict``, ``observation_space``, ``set_random_seed``)."""

    policy: BasePolicy
    algo: str
    """The algorithm that trained it, a key of :data:`ALGORITHMS` (from its policy class)."""

    @property
    def observation_space(self) -> spaces.Space:
        return self.policy.observation_space

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        """The policy's action, as SB3's ``BaseAlgorithm.predict`` gives it."""
        return self.policy.predict(observation, state, episode_start, deterministic)

    def set_random_seed(self, seed: int) -> None:
        """Seed Python's, NumPy's and torch's global generators as SB3's
        ``BaseAlgorithm.set_random_seed`` does.  Not the action space: ``predict`` never samples
        it, and a seeded space would keep a generator in the loaded-model cache, where an
        in-process agent could reach it."""
        from stable_baselines3.common.utils import set_random_seed

        set_random_seed(seed)


def _saved_shape(data: dict[str, Any], key: str) -> tuple[int, ...] | None:
    """The shape ``data`` states in JSON beside its serialized space ``key`` (None if not)."""
    entry = data.get(key)
    shape = entry.get("_shape") if isinstance(entry, dict) else None
    return tuple(int(n) for n in shape) if isinstance(shape, list) else None


def check_shape(path: Path, kind: str, saved: tuple[int, ...] | None,
                space: spaces.Space) -> None:
    """:class:`ModelFileError` unless the model at ``path`` was saved for ``kind``
    (``"observation"``/``"action"``) of ``space``'s shape (``saved``: None if not stated)."""
    if saved is not None and tuple(saved) != space.shape:
        raise ModelFileError(f"{path}: the model expects {kind}s of shape {tuple(saved)}, its "
                             f"training record gives {space.shape}")


def load_weights_only(path: str | Path, observation_space: spaces.Box,
                      action_space: spaces.Box, algo: str | None = None) -> WeightsOnlyModel:
    """The policy saved at ``path`` (an SB3 zip), loaded without unpickling anything, on the
    given spaces (this package's own: the model's saved spaces are pickles and are only
    checked by the shapes stated beside them).  ``algo`` (a key of :data:`ALGORITHMS`, from a
    training record) must agree with the policy class.  :class:`UnsafeModelError` for a file
    that would run code, :class:`ModelFileError` for any other unusable file."""
    require_sb3()
    import torch

    path = check_model_file(path)
    try:
        with zipfile.ZipFile(path) as archive:
            data = read_data(path, archive)
            class_name = policy_class_name(path, data)
            if POLICY_MEMBER not in archive.namelist():
                raise ModelFileError(f"{path}: no '{POLICY_MEMBER}' member (the policy's "
                                     f"tensors)")
            tensors = archive.read(POLICY_MEMBER)
    except (zipfile.BadZipFile, OSError) as err:
        raise ModelFileError(f"{path} is not a readable zip file ({err})") from err
    owner = POLICY_CLASSES[class_name]
    if algo is not None and algo.lower() != owner:
        raise ModelFileError(f"{path}: its record says {algo}, its policy class is "
                             f"{algorithm_name(owner)}'s")
    check_shape(path, "observation", _saved_shape(data, "observation_space"), observation_space)
    check_shape(path, "action", _saved_shape(data, "action_space"), action_space)
    kwargs = data.get("policy_kwargs", {})
    if not isinstance(kwargs, dict) or SERIALIZED in kwargs:
        raise ModelFileError(f"{path}: its policy_kwargs are not plain JSON (only JSON-valued "
                             f"policy arguments are rebuilt)")
    try:
        state = torch.load(io.BytesIO(tensors), map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - torch raises UnpicklingError, RuntimeError, ...
        raise _not_tensors(path, tensors, err) from err
    try:
        policy = _policy_class(class_name)(observation_space, action_space,
                                     lambda _: SCORING_LEARNING_RATE,
                                     **{"use_sde": bool(data.get("use_sde", False)), **kwargs})
        policy.load_state_dict(state)
    except (TypeError, ValueError, RuntimeError, KeyError) as err:
        reason = str(err).strip().splitlines()[0]
        raise ModelFileError(f"{path}: its tensors do not fit its {algorithm_name(owner)} "
                             f"policy ({reason})") from err
    policy.set_training_mode(False)
    return WeightsOnlyModel(policy, owner)


def resume_objects(path: str | Path, algo: type[BaseAlgorithm], observation_space: spaces.Space,
                   action_space: spaces.Space, recipe: dict[str, Any]) -> dict[str, Any]:
    """SB3 ``load``'s ``custom_objects`` for resuming training from the checkpoint at ``path``
    with nothing unpickled: every serialized entry of its ``data`` (checked as
    :func:`read_data` does) replaced by a value rebuilt without it.  The policy class is the
    whitelisted one it names; the spaces are the training env's (``observation_space``,
    ``action_space``: checked against the shapes the file states); a constructor argument of
    ``algo`` (``clip_range``, ``train_freq``, a buffer class, ...) is the ``recipe``'s value
    (the keyword arguments the run builds ``algo`` with), else ``algo``'s default; anything
    else (the last observation, the episode-info buffers, the schedules SB3 rebuilds from the
    JSON learning rate) is None, which SB3 fills in afresh when training resumes.  SB3 reads
    the tensors and optimizer states weights-only itself."""
    path = check_model_file(path)
    with zipfile.ZipFile(path) as archive:
        data = read_data(path, archive)
    class_name = policy_class_name(path, data)
    if POLICY_CLASSES[class_name] != algo.__name__.lower():
        raise ModelFileError(f"{path}: a {algorithm_name(POLICY_CLASSES[class_name])} "
                             f"checkpoint, not {algo.__name__}")
    check_shape(path, "observation", _saved_shape(data, "observation_space"), observation_space)
    check_shape(path, "action", _saved_shape(data, "action_space"), action_space)
    defaults = {name: parameter.default for name, parameter
                in inspect.signature(algo.__init__).parameters.items()
                if parameter.default is not inspect.Parameter.empty}
    rebuilt = {**defaults, **recipe, "policy_class": _policy_class(class_name),
               "observation_space": observation_space, "action_space": action_space}
    return {key: rebuilt.get(key) for key, value in data.items()
            if isinstance(value, dict) and SERIALIZED in value}


def load_pickled(path: str | Path, observation_space: spaces.Box,
                 algo: str | None = None) -> BaseAlgorithm:
    """The opt-in (``allow_pickle=True``): SB3's own ``load``, which unpickles the file's
    serialized entries and so runs any code they hold; warns :class:`UnsafePickleWarning`.
    ``algo`` from the model's record, else every algorithm of :data:`ALGORITHMS` is tried in
    turn; the model must take observations of ``observation_space``'s shape and have a policy
    class of :data:`PLAYED_POLICY_CLASSES` (:func:`check_policy_class`)."""
    require_sb3()
    path = check_model_file(path)
    with zipfile.ZipFile(path) as archive:
        refuse_other_class(path, _data_json(path, archive))
    warnings.warn(f"{path}: unpickling its serialized entries (allow_pickle=True, "
                  f"{ALLOW_PICKLE_OPTION}), which runs any code the file holds: only for a "
                  f"file you trust", UnsafePickleWarning, stacklevel=2)
    if algo is not None and algo.lower() not in ALGORITHMS:
        raise ModelFileError(f"{path}: its record says {algo}, none of {', '.join(ALGORITHMS)}")
    names = [algo.lower()] if algo else list(ALGORITHMS)
    errors = []
    for name in names:
        try:
            model: BaseAlgorithm = imported(ALGORITHMS[name]).load(str(path), device="cpu")
        except Exception as err:  # noqa: BLE001 - SB3 raises assorted errors on a mismatch
            errors.append(f"{algorithm_name(name)}: {err}")
            continue
        check_shape(path, "observation", model.observation_space.shape, observation_space)
        check_policy_class(path, model.policy)
        return model
    raise ModelFileError(f"cannot load {path} as "
                         f"{' or '.join(map(algorithm_name, names))}: {'; '.join(errors)}")
