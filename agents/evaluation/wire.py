"""What crosses an agent's pipe (:mod:`.isolated`): observations and actions as their arrays'
bytes behind a layout, and a child's answers as a JSON head followed by an action's bytes.

The parent never unpickles what a child sends: an unpickled object can run code in the
harness's process, where the truth is.  An answer's head is JSON and its arrays are numbers of
the dtypes the head gives, nothing else (:data:`NUMERIC_KINDS`).  What the parent sends (an
observation, the factory's public arguments) is pickled: the child trusts its parent.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

NUMERIC_KINDS = "biuf"
"""Array kinds an action may hold (booleans, integers, floats): nothing else is decoded."""
MAX_HEADS = 64
"""Answer heads a parent keeps parsed (a run's steps repeat a few)."""


Layout = tuple[tuple[str, str, tuple[int, ...]], ...]
"""The arrays of an observation or action: each one's key, dtype and shape."""


def pack(arrays: dict[str, Any]) -> tuple[Layout, bytes]:
    """Numeric arrays as their layout and their bytes, one after another."""
    contiguous = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    layout = tuple((k, v.dtype.str, v.shape) for k, v in contiguous.items())
    return layout, b"".join(v.tobytes() for v in contiguous.values())


def unpack(layout: Any, data: bytes) -> dict[str, np.ndarray]:
    """The arrays :func:`pack` gave (fresh, writable copies); ValueError for a layout that is
    not numeric arrays or bytes that do not fill it exactly."""
    arrays, offset = {}, 0
    for key, dtype, shape in layout:
        kind = np.dtype(dtype)
        if kind.kind not in NUMERIC_KINDS:
            raise ValueError(f"an array of dtype {kind}")
        count = math.prod(shape)
        if count < 0:
            raise ValueError(f"an array of shape {shape}")
        arrays[str(key)] = np.frombuffer(data, kind, count, offset).reshape(shape).copy()
        offset += count * kind.itemsize
    if offset != len(data):
        raise ValueError(f"{len(data) - offset} bytes beyond the arrays")
    return arrays


HEAD_END = b"\0"
"""Ends an answer's JSON head (JSON never holds a raw NUL); the action's bytes follow it."""


def encode_answer(ok: bool, value: Any, action: dict[str, np.ndarray] | None = None) -> bytes:
    """An answer: a JSON head -- ``value`` (None, a whole number or an error's text) and the
    action's layout -- then the action's bytes (:func:`pack`)."""
    layout, data = pack(action) if action is not None else (None, b"")
    head = json.dumps({"ok": ok, "value": value, "action": layout})
    return head.encode() + HEAD_END + data


def decode_answer(data: bytes, heads: dict[bytes, Any]) -> tuple[bool, Any,
                                                         dict[str, np.ndarray] | None]:
    """An answer from its bytes; ValueError for anything that is not one.  The parent never
    unpickles what a child sends (an unpickled object can run code where the truth is): the
    head is JSON, parsed once for each head seen (``heads``: a step's is its previous one's),
    the action numbers of the dtypes its head gives."""
    head, end, body = data.partition(HEAD_END)
    if not end:
        raise ValueError("no head")
    if head not in heads:
        if len(heads) >= MAX_HEADS:
            heads.clear()
        reply = json.loads(head)
        heads[head] = (bool(reply["ok"]), reply["value"], reply["action"])
    ok, value, layout = heads[head]
    if value is not None and not isinstance(value, int | str):
        raise ValueError(f"an answer of type {type(value).__name__}")
    return ok, value, None if layout is None else unpack(layout, body)
