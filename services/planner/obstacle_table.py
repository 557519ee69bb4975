"""An ObstacleList's tracks read once into one flat table, shared by the planner and the
command guard of a process.

Reading a list's tracks is one pydantic attribute read per field and track (some 600 for
30 tracks); the GOA planner, the baselines and the guard each need them every cycle. :func:`table`
reads them in one pass into a (n, len(COLUMNS)) float array and keeps it for the message
object it came from (a small cache of the last :data:`KEEP` lists, held by identity: a
message is not changed after it is made, so one read serves every reader of it in the
process). The table is read-only. :func:`once` keeps other small arrays made from a list
the same way.
"""
from __future__ import annotations

import threading
from operator import itemgetter
from typing import Callable

import numpy as np

from shared.messages import ObstacleList

__all__ = ["COLUMNS", "KIND", "CONFIRMED", "STATIC", "MOVING", "HITS", "once", "read", "table"]

COLUMNS = ("kind", "x", "y", "vx", "vy", "radius", "length", "width", "theta",
           "pos_cov_xx", "pos_cov_xy", "pos_cov_yx", "pos_cov_yy",
           "vel_cov_xx", "vel_cov_xy", "vel_cov_yx", "vel_cov_yy",
           "confirmed", "static", "moving", "hits")
KIND = {"circle": 1.0, "box": 2.0}   # column 0; any other shape 0.0
CONFIRMED, STATIC, MOVING, HITS = 17, 18, 19, 20
KEEP = 4                             # lists kept (the planner's, the guard's, a memory's)

_cache: list[tuple[ObstacleList, object, int, dict]] = []   # (message, its list, length, what was made)
_lock = threading.Lock()


_SCALARS = itemgetter("x", "y", "vx", "vy", "radius", "length", "width", "theta")


def read(msg: ObstacleList) -> np.ndarray:
    """The table of ``msg``'s tracks (one pass; not cached). The fields are read from
    each track's ``__dict__`` (pydantic's own store of them), the scalar ones in one
    ``itemgetter`` call: a quarter less than an attribute read each."""
    kind = KIND.get
    rows = []
    for o in msg.obstacles:
        d = o.__dict__
        motion = d["motion"]
        rows.append((kind(d["shape"], 0.0), *_SCALARS(d), *d["pos_cov"], *d["vel_cov"],
                     d["confirmed"], motion == "static", motion == "moving", d["hits"]))
    A = np.array(rows, float).reshape(-1, len(COLUMNS))
    A.flags.writeable = False
    return A


def once(msg: ObstacleList, key: object, make: Callable[[ObstacleList], np.ndarray]) -> np.ndarray:
    """``make(msg)`` (an array, made read-only), made once per message object and key
    (module doc)."""
    obs = msg.obstacles
    with _lock:
        for m, o, n, made in _cache:
            if m is msg and o is obs and n == len(obs):
                if key in made:
                    return made[key]
                break
        else:
            made = {}
            _cache.append((msg, obs, len(obs), made))
            del _cache[:-KEEP]
    out = make(msg)
    out.flags.writeable = False
    with _lock:
        made[key] = out
    return out


def table(msg: ObstacleList) -> np.ndarray:
    """The table of ``msg``'s tracks, read once per message object (module doc)."""
    return once(msg, "tracks", read)
