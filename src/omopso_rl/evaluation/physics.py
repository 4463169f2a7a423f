"""The physics backends of the direct engine: many MuJoCo episodes advanced in lockstep.

- :class:`BatchPhysics`, ``mujoco.batch.Batch``: one C++ call steps every live episode for
  ``frame_skip`` substeps on ``workers`` threads (bit-identical to one ``MjData`` per
  episode at any thread count);
- :class:`ThreadedPhysics`, for observations that need ``mj_rnePostConstraint``
  (``cfrc_ext`` of Ant and Humanoid), which ``Batch`` does not compute: per-thread
  ``MjData`` scratch objects loaded from and saved to ``mjSTATE_INTEGRATION`` rows, stepped
  from Python threads (``mj_step`` releases the GIL, nothing else here does).

Both expose the episodes' fields as live ``(nsim, ...)`` arrays (``field``) and report, per
step, the episodes that raised an instability warning since their reset.
"""

from __future__ import annotations

import ctypes
import os
from concurrent.futures import ThreadPoolExecutor

import mujoco
import mujoco.batch
import numpy as np

from . import kernels

_WARNING_IDS = list(kernels.INSTABILITY_WARNINGS)
# the same counters as a slice where they are adjacent (cheaper per episode)
_WARNINGS = (
    slice(_WARNING_IDS[0], _WARNING_IDS[-1] + 1)
    if _WARNING_IDS == list(range(_WARNING_IDS[0], _WARNING_IDS[-1] + 1))
    else _WARNING_IDS
)


def _holding_the_gil(name: str):
    """MuJoCo's C function ``name`` called without releasing the GIL, or the binding's.

    The bindings release the GIL around every call; for a call of a microsecond on a worker
    thread, winning it back from the other workers costs far more than the call (the
    environment's ``mj_rnePostConstraint`` after each step).
    """
    binding = getattr(mujoco, name)
    path = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
    if not (hasattr(mujoco.MjModel, "_address") and hasattr(mujoco.MjData, "_address")):
        return binding
    try:
        function = getattr(ctypes.PyDLL(path), name)
    except (OSError, AttributeError):  # another platform's library name, or another MuJoCo
        return binding
    function.argtypes, function.restype = (ctypes.c_void_p, ctypes.c_void_p), None
    return lambda model, data: function(model._address, data._address)


rne_post_constraint = _holding_the_gil("mj_rnePostConstraint")
_STAGE_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)


def ids32(ids: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(ids, dtype=np.int32)


class BatchPhysics:
    """Episodes as simulations of one ``mujoco.batch.Batch``; fields as live (nsim, ...) arrays."""

    def __init__(self, model: mujoco.MjModel, nsim: int, workers: int, fields: tuple[str, ...]):
        self.batch = mujoco.batch.Batch(model, nsim, nthread=workers)
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.field = {name: self.batch.bind(name) for name in fields}
        self.field["qpos"], self.field["qvel"] = self.qpos, self.qvel
        self.warning = self.batch.warning  # (nsim, mjNWARNING, 2): mjWarningStat's fields
        self._number = self.warning[:, :, 1]  # (lastinfo, number): the counters
        self.after_reset = np.zeros(nsim, dtype=np.int64)
        core = getattr(self.batch, "_b", None)  # the C++ batch behind mujoco.batch.Batch
        self._step = getattr(core, "step", None) if hasattr(self.batch, "_check") else None

    def reset(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """``mj_resetData``, then ``set_state(qpos, qvel)`` (which ends with ``mj_forward``)."""
        ids = ids32(ids)
        self.batch.reset(ids, stage=_STAGE_NONE)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.batch.forward(ids)
        self.after_reset[ids] = self._warning_count(ids)

    def kernel_inputs(self) -> tuple:
        """What every kernel of :mod:`.kernels` reads first: state views, warning counters,
        and the counters' values after each simulation's reset."""
        return self.qpos, self.qvel, self.warning, self.after_reset

    def advance(self, ids: np.ndarray, ctrl: np.ndarray, nstep: int) -> None:
        """Apply ``ctrl`` for ``nstep`` substeps (``ids``: sorted unique int32)."""
        self.ctrl[ids] = ctrl
        if self._step is None:
            self.batch.step(ids, nstep=nstep)
        # Batch.step's argument checks cost as much as a few episodes' physics at a few
        # live episodes; the ids here are valid by construction, failures are still raised
        elif failures := self._step(ids, nstep, _STAGE_NONE):
            self.batch._check(ids, failures)

    def step(self, ids: np.ndarray, ctrl: np.ndarray, nstep: int) -> np.ndarray:
        """Apply ``ctrl`` for ``nstep`` substeps; True where the simulation became unstable."""
        ids = ids32(ids)
        self.advance(ids, ctrl, nstep)
        # as the reference: any instability warning since the reset
        return self._warning_count(ids) > self.after_reset[ids]

    def _warning_count(self, ids: np.ndarray) -> np.ndarray:
        return self._number[ids][:, _WARNING_IDS].sum(axis=1)


class ThreadedPhysics:
    """Episodes as ``mjSTATE_INTEGRATION`` rows, stepped on per-thread ``MjData`` objects.

    After each step it calls ``mj_rnePostConstraint``, as MuJoCo environments do, so that
    ``cfrc_ext`` is that of the environment; the fields named are copied out per episode.
    """

    _STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)

    def __init__(self, model: mujoco.MjModel, nsim: int, workers: int, fields: tuple[str, ...]):
        self.model = model
        self.state = np.zeros((nsim, mujoco.mj_stateSize(model, self._STATE)))
        self.datas = [mujoco.MjData(model) for _ in range(workers)]
        names = ("qpos", "qvel", *[f for f in fields if f not in ("qpos", "qvel")])
        template = self.datas[0]
        self.field = {name: np.zeros((nsim, *getattr(template, name).shape)) for name in names}
        self.qpos, self.qvel = self.field["qpos"], self.field["qvel"]
        # each scratch object's views of those fields, made once
        self._views = {id(d): [(self.field[n], getattr(d, n)) for n in names] for d in self.datas}
        self._unstable = np.zeros(nsim, dtype=bool)
        self._pool = ThreadPoolExecutor(workers - 1) if workers > 1 else None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()

    def _save(self, data: mujoco.MjData, k: int) -> None:
        mujoco.mj_getState(self.model, data, self.state[k], self._STATE)
        for rows, view in self._views[id(data)]:
            rows[k] = view

    def _reset_some(self, data, work, ids, qpos, qvel) -> None:
        for i in work:
            mujoco.mj_resetData(self.model, data)
            data.qpos[:] = qpos[i]
            data.qvel[:] = qvel[i]
            mujoco.mj_forward(self.model, data)
            self._save(data, ids[i])

    def _step_some(self, data, work, ids, ctrl, nstep) -> None:
        model, number = self.model, data.warning.number
        for i in work:
            k = ids[i]
            mujoco.mj_setState(model, data, self.state[k], self._STATE)
            data.ctrl[:] = ctrl[i]
            # the counters are the scratch object's, not the episode's: count from zero
            number[_WARNINGS] = 0
            mujoco.mj_step(model, data, nstep=nstep)  # the only call that lets the GIL go
            rne_post_constraint(model, data)
            self._unstable[k] = number[_WARNINGS].any()
            self._save(data, k)

    def _map(self, fn, ids, *arrays) -> None:
        """``fn`` over the episodes ``ids`` on every thread; each thread takes the next
        episode when it is free (the shared iterator), so uneven episodes balance out."""
        work, ids, pool = iter(range(len(ids))), ids.tolist(), self._pool
        # no pool: a single scratch object, the caller's thread does all the work
        futures = (
            []
            if pool is None
            else [pool.submit(fn, data, work, ids, *arrays) for data in self.datas[1:]]
        )
        fn(self.datas[0], work, ids, *arrays)
        for future in futures:
            future.result()

    def reset(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        self._map(self._reset_some, ids, qpos, qvel)

    def step(self, ids: np.ndarray, ctrl: np.ndarray, nstep: int) -> np.ndarray:
        self._map(lambda d, w, i, c: self._step_some(d, w, i, c, nstep), ids, ctrl)
        return self._unstable[ids]
